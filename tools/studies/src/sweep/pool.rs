//! A sweep's runs on a pool of workers: each result written atomically as it finishes, so a sweep
//! resumes; the share of a task; the results collected in run order.

#[allow(unused_imports)]
use super::*;

/// One finished run, as stored in the sweep directory (`runs/NNNNNN.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// Its index.
    pub index: usize,
    /// Axis values (key, TOML value).
    pub values: Vec<(String, String)>,
    /// Its metrics.
    pub metrics: Metrics,
}

/// A finished run as the tables use it: its index, its axis values and its metrics in column order
/// ([`metric_columns`]), about 1 KB: a sweep's tables hold one per run.
#[derive(Debug, Clone)]
pub struct Row {
    /// Its index.
    pub index: usize,
    /// Axis values (key, TOML value).
    pub values: Vec<(String, String)>,
    /// Its metrics, in the order of [`Results::names`].
    pub metrics: Vec<f64>,
}

/// The results of a sweep for its tables, in run order.
#[derive(Debug, Clone, Default)]
pub struct Results {
    /// The metric columns' names (those of the first run; every run has the same).
    pub names: Vec<String>,
    /// A row per run.
    pub rows: Vec<Row>,
}

impl Results {
    /// Adds a run's result (its metrics turned into a column vector).
    pub fn push(&mut self, r: &RunResult) {
        let columns = metric_columns(&r.metrics);
        if self.rows.is_empty() {
            self.names = columns.iter().map(|(n, _)| n.clone()).collect();
        }
        self.rows.push(Row {
            index: r.index,
            values: r.values.clone(),
            metrics: columns.into_iter().map(|(_, x)| x).collect(),
        });
    }

    /// Runs.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there is none.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// A run's metric by name.
    pub fn metric(&self, row: &Row, name: &str) -> Option<f64> {
        let i = self.names.iter().position(|n| n == name)?;
        row.metrics.get(i).copied()
    }
}

fn result_path(dir: &Path, index: usize) -> PathBuf {
    dir.join("runs").join(format!("{index:06}.json"))
}

/// Where a run's recording goes with `--record`.
pub(crate) fn recording_path(dir: &Path, index: usize) -> PathBuf {
    dir.join("recordings").join(format!("{index:06}.rrd"))
}

/// Runs `sweep` into `dir` on `workers` threads, skipping runs already done; every result is
/// written atomically when it finishes, and with `record` its recording
/// (`recordings/NNNNNN.rrd`) before it. Returns the results in run order, or `None` when `stop`
/// was set before every run was done.
pub fn execute(
    sweep: &Sweep,
    dir: &Path,
    workers: usize,
    share: Share,
    record: bool,
    stop: &AtomicBool,
    progress: &indicatif::ProgressBar,
) -> anyhow::Result<Option<Results>> {
    let mut made = vec![dir.join("runs")];
    if record {
        made.push(dir.join("recordings"));
    }
    for d in made {
        std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    // Every run is checked before the first starts; only its road's key is kept (a worker loads
    // its scenario again when it runs it), so memory does not grow with the sweep.
    let mine: Vec<&RunSpec> = sweep.runs.iter().filter(|r| share.has(r.index)).collect();
    let mut done = 0;
    // Runs that share a road (the same road parameters, seed, speed and car: only the controller
    // differs) go to one worker together, which makes the road once for them.
    let mut by_road: Vec<Vec<&RunSpec>> = Vec::new();
    let mut slot: BTreeMap<u64, usize> = BTreeMap::new();
    for &run in &mine {
        let (loaded, _) = sweep.load(run)?;
        input::check_road(&loaded)?;
        if result_path(dir, run.index).is_file() {
            done += 1;
            continue;
        }
        let at = *slot.entry(road_key(&loaded)).or_insert_with(|| {
            by_road.push(Vec::new());
            by_road.len() - 1
        });
        by_road[at].push(run);
    }
    progress.set_length(mine.len() as u64);
    progress.set_position(done);
    crate::pool::each(by_road.len(), workers, stop, |g| {
        let mut road = None;
        for &run in &by_road[g] {
            let (loaded, kind) = sweep.load(run)?;
            // The first run of the group makes the road the others share.
            match road.get_or_insert_with(|| input::road(&loaded)) {
                Ok(r) => run_one(dir, run, &loaded, r, kind, record, stop)?,
                Err(e) => anyhow::bail!("{e:#}"),
            };
            progress.inc(1);
        }
        Ok(())
    })?;
    if stop.load(Ordering::Relaxed) {
        return Ok(None);
    }
    let (results, missing) = collect(sweep, dir)?;
    Ok(missing.iter().all(|&i| !share.has(i)).then_some(results))
}

/// Which runs a process of a sweep does: run i is task `i mod of`'s (all of them by default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Share {
    /// This task.
    pub task: usize,
    /// The number of tasks.
    pub of: usize,
}

impl Share {
    /// Every run.
    pub const ALL: Share = Share { task: 0, of: 1 };

    /// Whether run `index` is this task's.
    pub fn has(self, index: usize) -> bool {
        index % self.of.max(1) == self.task
    }
}

/// The results found in `dir` (in run order) and the indices of the runs without one.
pub fn collect(sweep: &Sweep, dir: &Path) -> anyhow::Result<(Results, Vec<usize>)> {
    let mut results = Results::default();
    let mut missing = Vec::new();
    for run in &sweep.runs {
        let path = result_path(dir, run.index);
        let Ok(text) = std::fs::read_to_string(&path) else {
            missing.push(run.index);
            continue;
        };
        let mut r: RunResult = serde_json::from_str(&text)
            .with_context(|| format!("{} is damaged; run with --restart", path.display()))?;
        if r.index != run.index {
            bail!(
                "{} holds run {}, not run {}; run with --restart",
                path.display(),
                r.index,
                run.index
            );
        }
        // The run's axis values as this sweep file gives them (the directory's hash says it is
        // the file the results were made by): the tables of a directory whose runs were made from
        // other working directories, or by an older emsus spelling a scenario path otherwise,
        // are still the same.
        r.values.clone_from(&run.values);
        results.push(&r);
    }
    Ok((results, missing))
}

/// One run in process; its result written atomically (after its recording, with `record`: a run
/// with a result has its whole recording). `None` when stopped before its end.
fn run_one(
    dir: &Path,
    run: &RunSpec,
    loaded: &LoadedScenario,
    road: &emsus_road::Road,
    kind: Option<ControllerKind>,
    record: bool,
    stop: &AtomicBool,
) -> anyhow::Result<Option<()>> {
    let mut writer = match record {
        true => {
            let s = &loaded.scenario;
            let sinks = emsus_logger::Sinks {
                file: Some(recording_path(dir, run.index)),
                viewer: false,
            };
            let mut info = emsus_run::simulate::run_info(s, &s.controller.label(kind), "sweep");
            let values: Vec<String> = run.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
            info.name = format!("{} run {}: {}", s.name, run.index, values.join(", "));
            Some(emsus_run::simulate::start_recording(&sinks, &info, s.dt_s)?)
        }
        false => None,
    };
    // The scenario's Python controllers, in process: a process of theirs a run.
    let mut python = emsus_supervisor::python::InProcess::start(loaded, kind)?;
    let metrics = emsus_run::simulate::simulate_with(
        loaded,
        road,
        kind,
        stop,
        writer.as_mut().map(|w| (w, 0)),
        None,
        python
            .as_mut()
            .map(|p| p as &mut dyn emsus_run::simulate::External),
    )?;
    if let Some(mut w) = writer {
        let s = &loaded.scenario;
        let rows = if metrics.is_some() { s.steps() + 1 } else { 0 };
        if metrics.is_some() {
            w.log(
                0,
                &emsus_types::events::Event::run_end(rows, s.steps()),
                s.dt_s,
            )?;
        }
        w.finish()?;
    }
    let Some(metrics) = metrics else {
        return Ok(None);
    };
    let result = RunResult {
        index: run.index,
        values: run.values.clone(),
        metrics,
    };
    let path = result_path(dir, run.index);
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string(&result)?)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Some(()))
}

/// What a run's road depends on: its scenario but the controller (and the faults).
fn road_key(loaded: &LoadedScenario) -> u64 {
    let mut s = loaded.scenario.clone();
    s.controller = emsus_types::scenario::ControllerParams::default();
    s.faults.clear();
    emsus_types::scenario::fnv1a(toml::to_string(&s).unwrap_or_default().as_bytes())
}
