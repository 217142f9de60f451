//! Sweeps: the product (or zip) of a base scenario's axes, each run in process on a pool of
//! workers, every run's result written atomically as it finishes (so a sweep resumes), and the
//! tables of the whole: `runs.csv` (a row per run) and `summary.csv` (grouped by every axis but
//! `seed`). The tables are the same whatever the number of workers: each run's result depends on
//! its scenario only, and the tables are made in run order.
//!
//! A sweep file:
//!
//! ```toml
//! scenario = "../c-grade-road.toml"    # relative to the sweep file
//! zip = [["speed_kmh", "duration_s"]]  # optional: axes that go together instead of crossed
//!
//! [axes]
//! seed = "1..=100"                     # a range "a..=b" or "a..b" of integers, or a list
//! speed_kmh = [20, 40]
//! duration_s = [5.0, 2.5]
//! "road.class" = ["B", "C", "D"]       # any key that --set takes
//! "controller.kind" = ["passive", "fuzzy-pid"]
//! ```
//!
//! `controller.kind` is applied as `--controller` is (every corner that kind, the scenario's own
//! parameters kept for the kinds they apply to); `scenario` as an axis is a list of base scenario
//! files. Every other axis is a `--set KEY=VALUE` of the run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context as _, bail};
use emsus_bus::LoadedScenario;
use emsus_bus::scenario::ControllerKind;
use serde::{Deserialize, Serialize};

use crate::input::{self, InputError};
use crate::metrics::Metrics;

/// The sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// The base scenario, relative to the sweep file (unless `scenario` is an axis).
    scenario: Option<PathBuf>,
    /// Groups of axes that vary together (same lengths) instead of being crossed.
    #[serde(default)]
    zip: Vec<Vec<String>>,
    /// The axes: a key and its values, in the file's order.
    axes: toml::Table,
}

/// One axis: its key and its values as TOML literals.
#[derive(Debug, Clone)]
pub struct Axis {
    /// The scenario key (`seed`, `road.class`, ...).
    pub key: String,
    /// The values, as they go after `KEY=` (TOML).
    pub values: Vec<String>,
}

/// One run of a sweep: its index and the value of each axis.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Its index in the sweep (the product's order).
    pub index: usize,
    /// `(key, value)` per axis, in the axes' order.
    pub values: Vec<(String, String)>,
}

/// A sweep read and expanded.
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// FNV-1a of the sweep file's text and of every base scenario's (a changed sweep is refused
    /// in a directory of the old one).
    pub hash: u64,
    /// The axes, in the file's order.
    pub axes: Vec<Axis>,
    /// Every run.
    pub runs: Vec<RunSpec>,
    /// The axes zipped with `controller.kind` (it included): they say which controller a run
    /// has (a tuned one's gains), so its passive twin has other values of them.
    pub controller_axes: Vec<String>,
    base: Option<PathBuf>,
}

fn bad(file: &Path, message: String) -> anyhow::Error {
    InputError(format!("error: {}: {message}", file.display())).into()
}

/// The values of an axis: a list of TOML values, or an integer range `"a..=b"` / `"a..b"`.
fn axis_values(file: &Path, key: &str, v: &toml::Value) -> anyhow::Result<Vec<String>> {
    let literal = |v: &toml::Value| match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    };
    match v {
        toml::Value::Array(items) if !items.is_empty() => Ok(items.iter().map(literal).collect()),
        toml::Value::String(s) => {
            let (a, b, inclusive) = if let Some((a, b)) = s.split_once("..=") {
                (a, b, true)
            } else if let Some((a, b)) = s.split_once("..") {
                (a, b, false)
            } else {
                return Err(bad(
                    file,
                    format!("axis `{key}`: `{s}` is not a range (`a..=b`) nor a list"),
                ));
            };
            let parse = |x: &str| x.trim().parse::<i64>();
            match (parse(a), parse(b)) {
                (Ok(a), Ok(b)) => {
                    let end = if inclusive { b } else { b - 1 };
                    if end < a {
                        return Err(bad(file, format!("axis `{key}`: the range `{s}` is empty")));
                    }
                    Ok((a..=end).map(|i| i.to_string()).collect())
                }
                _ => Err(bad(
                    file,
                    format!("axis `{key}`: the range `{s}` needs integer ends"),
                )),
            }
        }
        toml::Value::Table(_) => Err(bad(
            file,
            format!("axis `{key}`: a table; quote dotted keys (\"road.class\" = [...])"),
        )),
        _ => Err(bad(
            file,
            format!("axis `{key}`: expected a non-empty list of values or a range \"a..=b\""),
        )),
    }
}

/// Flattens nested tables of `[axes]` into dotted keys (`road.class`), in the file's order.
fn flatten(
    file: &Path,
    prefix: &str,
    t: &toml_edit::Table,
    out: &mut Vec<(String, toml::Value)>,
) -> anyhow::Result<()> {
    for (k, item) in t.iter() {
        let key = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        match item {
            toml_edit::Item::Table(inner) => flatten(file, &key, inner, out)?,
            toml_edit::Item::Value(toml_edit::Value::InlineTable(inner)) => {
                flatten(file, &key, &inner.clone().into_table(), out)?
            }
            toml_edit::Item::Value(v) => {
                let parsed: toml::Value = toml::from_str(&format!("x = {v}"))
                    .ok()
                    .and_then(|t: toml::Table| t.get("x").cloned())
                    .ok_or_else(|| bad(file, format!("axis `{key}`: cannot read its value")))?;
                out.push((key, parsed));
            }
            _ => {}
        }
    }
    Ok(())
}

/// The base scenario a `scenario` axis value names: relative to the sweep file's directory.
fn scenario_path(sweep_file: &Path, value: &str) -> PathBuf {
    let dir = sweep_file.parent().unwrap_or(Path::new("."));
    dir.join(value.trim_matches('"'))
}

impl Sweep {
    /// Reads a sweep file and expands its runs; every problem is bad input (exit 2).
    pub fn read(file: &Path) -> anyhow::Result<Sweep> {
        let text = emsus_bus::load::read_text_file(file, 1 << 20)
            .map_err(|e| bad(file, format!("cannot read it: {e}")))?;
        let parsed: SweepFile =
            toml::from_str(&text).map_err(|e| bad(file, e.message().to_string()))?;
        let doc: toml_edit::DocumentMut = text
            .parse()
            .map_err(|e: toml_edit::TomlError| bad(file, e.to_string()))?;
        let mut flat = Vec::new();
        if let Some(axes) = doc.get("axes").and_then(|a| a.as_table()) {
            flatten(file, "", axes, &mut flat)?;
        }
        let _ = parsed.axes;
        if flat.is_empty() {
            return Err(bad(file, "`[axes]` names no axis".into()));
        }
        let base_dir = file.parent().unwrap_or(Path::new("."));
        let mut axes = Vec::new();
        for (key, v) in &flat {
            // A `scenario` value stays as written (relative to the sweep file), so the tables do
            // not depend on the directory the sweep was started from, nor on how its file was
            // named: a Slurm task names it by its absolute path.
            axes.push(Axis {
                key: key.clone(),
                values: axis_values(file, key, v)?,
            });
        }
        if parsed.scenario.is_none() && !axes.iter().any(|a| a.key == "scenario") {
            return Err(bad(
                file,
                "`scenario` is missing: the base scenario file (or a `scenario` axis)".into(),
            ));
        }
        // Zipped groups: one combined axis each, in the place of its first member.
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut zipped = vec![false; axes.len()];
        for g in &parsed.zip {
            let mut members = Vec::new();
            for k in g {
                let Some(i) = axes.iter().position(|a| &a.key == k) else {
                    return Err(bad(file, format!("zip: `{k}` is not an axis")));
                };
                if zipped[i] {
                    return Err(bad(file, format!("zip: `{k}` is in two groups")));
                }
                zipped[i] = true;
                members.push(i);
            }
            let n = axes[members[0]].values.len();
            if let Some(&m) = members.iter().find(|&&m| axes[m].values.len() != n) {
                return Err(bad(
                    file,
                    format!(
                        "zip: `{}` has {} values, `{}` has {}; zipped axes need as many",
                        axes[members[0]].key,
                        n,
                        axes[m].key,
                        axes[m].values.len()
                    ),
                ));
            }
            groups.push(members);
        }
        // The product's factors, in the axes' order: a lone axis, or a zipped group.
        let mut factors: Vec<Vec<usize>> = Vec::new();
        for (i, &z) in zipped.iter().enumerate() {
            if !z {
                factors.push(vec![i]);
            } else if let Some(g) = groups.iter().find(|g| g[0] == i) {
                factors.push(g.clone());
            }
        }
        let mut runs = Vec::new();
        let sizes: Vec<usize> = factors.iter().map(|f| axes[f[0]].values.len()).collect();
        let total: usize = sizes.iter().product();
        for index in 0..total {
            // The last factor varies fastest.
            let mut rest = index;
            let mut pick = vec![0; factors.len()];
            for (j, &n) in sizes.iter().enumerate().rev() {
                pick[j] = rest % n;
                rest /= n;
            }
            let mut values = vec![(String::new(), String::new()); axes.len()];
            for (f, &p) in factors.iter().zip(&pick) {
                for &a in f {
                    values[a] = (axes[a].key.clone(), axes[a].values[p].clone());
                }
            }
            runs.push(RunSpec { index, values });
        }
        let base = parsed.scenario.map(|p| base_dir.join(p));
        let mut hashed = text.clone();
        let mut bases: Vec<PathBuf> = base.iter().cloned().collect();
        if let Some(a) = axes.iter().find(|a| a.key == "scenario") {
            bases.extend(a.values.iter().map(|v| scenario_path(file, v)));
        }
        for b in &bases {
            hashed += &std::fs::read_to_string(b).unwrap_or_default();
        }
        let controller_axes = groups
            .iter()
            .find(|g| g.iter().any(|&i| axes[i].key == "controller.kind"))
            .map_or_else(
                || vec!["controller.kind".to_string()],
                |g| g.iter().map(|&i| axes[i].key.clone()).collect(),
            );
        Ok(Sweep {
            file: file.to_path_buf(),
            hash: emsus_bus::scenario::fnv1a(hashed.as_bytes()),
            axes,
            runs,
            controller_axes,
            base,
        })
    }

    /// The scenario of one run, loaded and validated (its axis values as overrides) with the
    /// `--controller` kind of its `controller.kind` axis.
    pub fn load(&self, run: &RunSpec) -> anyhow::Result<(LoadedScenario, Option<ControllerKind>)> {
        let mut base = self.base.clone();
        let mut sets = Vec::new();
        let mut kind = None;
        for (key, value) in &run.values {
            match key.as_str() {
                "scenario" => base = Some(scenario_path(&self.file, value)),
                "controller.kind" => {
                    let name = value.trim_matches('"');
                    kind = Some(name.parse::<ControllerKind>().map_err(|e| {
                        bad(
                            &self.file,
                            format!("axis `controller.kind`, value {value}: {e}"),
                        )
                    })?);
                }
                _ => sets.push(format!("{key}={value}")),
            }
        }
        let base = base.unwrap_or_default();
        let loaded = input::load(&base, &sets, None).map_err(|e| {
            InputError(format!(
                "{}\n(in run {} of sweep {}: {})",
                e.0,
                run.index,
                self.file.display(),
                describe(run)
            ))
        })?;
        if let Some(k) = kind.filter(|k| !k.is_builtin()) {
            return Err(bad(
                &self.file,
                format!(
                    "axis `controller.kind`, value \"{}\": a sweep runs in process, built-in kinds only",
                    k.name()
                ),
            ));
        }
        Ok((loaded, kind))
    }
}

/// `key=value, ...` of a run.
pub fn describe(run: &RunSpec) -> String {
    run.values
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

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
pub fn recording_path(dir: &Path, index: usize) -> PathBuf {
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
    let next = AtomicUsize::new(0);
    let failed: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1) {
            scope.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed)
                        || failed.lock().map(|f| f.is_some()).unwrap_or(true)
                    {
                        return;
                    }
                    let Some(runs) = by_road.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        return;
                    };
                    let mut road = None;
                    for &run in runs {
                        let outcome = sweep.load(run).and_then(|(loaded, kind)| {
                            // The first run of the group makes the road the others share.
                            match road.get_or_insert_with(|| input::road(&loaded)) {
                                Ok(r) => run_one(dir, run, &loaded, r, kind, record, stop),
                                Err(e) => Err(anyhow::anyhow!("{e:#}")),
                            }
                        });
                        match outcome {
                            Ok(_) => progress.inc(1),
                            Err(e) => {
                                if let Ok(mut f) = failed.lock() {
                                    f.get_or_insert(e);
                                }
                                return;
                            }
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failed.into_inner().ok().flatten() {
        return Err(e);
    }
    if stop.load(Ordering::Relaxed) {
        return Ok(None);
    }
    let (results, missing) = collect(sweep, dir)?;
    Ok(missing.iter().all(|&i| !share.has(i)).then_some(results))
}

/// Which runs a process of a sweep does: run i is task `i mod of`'s (all of them by default).
#[derive(Debug, Clone, Copy)]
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
            let mut info = crate::cli::run_info(s, &s.controller.label(kind), "sweep");
            let values: Vec<String> = run.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
            info.name = format!("{} run {}: {}", s.name, run.index, values.join(", "));
            Some(crate::cli::start_recording(&sinks, &info, s.dt_s)?)
        }
        false => None,
    };
    let metrics = crate::cli::simulate_metrics(
        loaded,
        road,
        kind,
        stop,
        writer.as_mut().map(|w| (w, 0)),
        None,
    )?;
    if let Some(mut w) = writer {
        let s = &loaded.scenario;
        let rows = if metrics.is_some() { s.steps() + 1 } else { 0 };
        if metrics.is_some() {
            w.log(
                0,
                &emsus_bus::events::Event::run_end(rows, s.steps()),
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
    s.controller = emsus_bus::scenario::ControllerParams::default();
    s.faults.clear();
    emsus_bus::scenario::fnv1a(toml::to_string(&s).unwrap_or_default().as_bytes())
}

/// The metrics of a run as named numbers (arrays per corner: `_fl` ... `_rr`), in a fixed order.
pub fn metric_columns(m: &Metrics) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let v = serde_json::to_value(m).unwrap_or_default();
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
        const CORNERS: [&str; 4] = ["fl", "fr", "rl", "rr"];
        match v {
            serde_json::Value::Number(n) => {
                out.push((prefix.to_string(), n.as_f64().unwrap_or(f64::NAN)))
            }
            serde_json::Value::Array(items) if items.len() == 4 => {
                for (c, item) in CORNERS.iter().zip(items) {
                    walk(&format!("{prefix}_{c}"), item, out);
                }
            }
            serde_json::Value::Object(map) => {
                for (k, item) in map {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}_{k}")
                    };
                    walk(&name, item, out);
                }
            }
            _ => {}
        }
    }
    walk("", &v, &mut out);
    out
}

fn csv_value(v: &str) -> String {
    let v = v.trim_matches('"');
    if v.contains(',') || v.contains('"') {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

/// `runs.csv`: a row per run, its axis values and every metric.
pub fn write_runs_csv(
    sweep: &Sweep,
    results: &Results,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    // Row by row into the writer: a table of 10 000 runs is 9 MB of text.
    write!(out, "run")?;
    for a in &sweep.axes {
        write!(out, ",{}", a.key)?;
    }
    for n in &results.names {
        write!(out, ",{n}")?;
    }
    writeln!(out)?;
    for r in &results.rows {
        write!(out, "{}", r.index)?;
        for (_, v) in &r.values {
            write!(out, ",{}", csv_value(v))?;
        }
        for x in &r.metrics {
            write!(out, ",{x}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}

/// Mean, standard deviation (n - 1), the half-width of the 95 % confidence interval of the mean
/// (Student's t), min and max.
pub fn stats(xs: &[f64]) -> [f64; 5] {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 {
        xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    let std = var.sqrt();
    let ci = if xs.len() > 1 {
        t95(xs.len() - 1) * std / n.sqrt()
    } else {
        f64::NAN
    };
    let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [mean, std, ci, min, max]
}

/// The two-sided 95 % quantile of Student's t with `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        1..=30 => T[dof - 1],
        31..=60 => 2.042 - (dof - 30) as f64 * (2.042 - 2.000) / 30.0,
        61..=120 => 2.000 - (dof - 60) as f64 * (2.000 - 1.980) / 60.0,
        _ => 1.960,
    }
}

/// A group of runs: its axis values (all but `seed`) and the indices of its runs in `results`.
pub type Group = (Vec<(String, String)>, Vec<usize>);

/// The groups of a sweep (every axis but `seed`), each with its runs, in first-run order.
pub fn groups(sweep: &Sweep, results: &Results) -> Vec<Group> {
    let mut order: Vec<Vec<(String, String)>> = Vec::new();
    let mut members: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    let _ = sweep;
    for (i, r) in results.rows.iter().enumerate() {
        let key: Vec<(String, String)> = r
            .values
            .iter()
            .filter(|(k, _)| k != "seed")
            .cloned()
            .collect();
        let g = match order.iter().position(|k| *k == key) {
            Some(g) => g,
            None => {
                order.push(key);
                order.len() - 1
            }
        };
        members.entry(g).or_default().push(i);
    }
    order
        .into_iter()
        .enumerate()
        .map(|(g, k)| (k, members.remove(&g).unwrap_or_default()))
        .collect()
}

/// The axes a sweep's groups are made by: every one but `seed`.
fn grouping_axes(sweep: &Sweep) -> Vec<&str> {
    sweep
        .axes
        .iter()
        .map(|a| a.key.as_str())
        .filter(|k| *k != "seed")
        .collect()
}

/// `summary.csv`: per group, the runs and mean, std, ci95, min, max of every metric.
pub fn summary_csv(sweep: &Sweep, results: &Results) -> String {
    let axes = grouping_axes(sweep);
    let names = &results.names;
    let mut out = axes.join(",");
    if !out.is_empty() {
        out.push(',');
    }
    out += "runs";
    for n in names {
        for s in ["mean", "std", "ci95", "min", "max"] {
            out += &format!(",{n}_{s}");
        }
    }
    out.push('\n');
    for (key, runs) in groups(sweep, results) {
        let mut row: Vec<String> = key.iter().map(|(_, v)| csv_value(v)).collect();
        row.push(runs.len().to_string());
        for m in 0..names.len() {
            let xs: Vec<f64> = runs
                .iter()
                .map(|&i| results.rows[i].metrics.get(m).copied().unwrap_or(f64::NAN))
                .collect();
            row.extend(stats(&xs).iter().map(|x| x.to_string()));
        }
        out += &row.join(",");
        out.push('\n');
    }
    out
}

/// The printed table: per group, body acceleration RMS (mean +- ci95) and a few more.
pub fn table(sweep: &Sweep, results: &Results) -> String {
    let pick = [
        "heave_acc_rms",
        "roll_acc_rms",
        "pitch_acc_rms",
        "heave_acc_wk_rms",
    ];
    let mut out = format!("{:<48} {:>5}", "group", "runs");
    for p in pick {
        out += &format!(" {:>22}", p);
    }
    out.push('\n');
    for (key, runs) in groups(sweep, results) {
        let name = if key.is_empty() {
            "all".to_string()
        } else {
            describe(&RunSpec {
                index: 0,
                values: key,
            })
        };
        out += &format!("{name:<48} {:>5}", runs.len());
        for p in pick {
            let xs: Vec<f64> = runs
                .iter()
                .filter_map(|&i| results.metric(&results.rows[i], p))
                .collect();
            let [mean, _, ci, _, _] = stats(&xs);
            out += &format!(" {:>22}", format!("{mean:.4} +- {ci:.4}"));
        }
        out.push('\n');
    }
    out
}

/// The quantities of the change table and how each is read from a run: one metric, or the
/// mean of the four corners' changes.
const CHANGES: [(&str, &[&str]); 7] = [
    ("heave_acc_rms", &["heave_acc_rms"]),
    ("pitch_acc_rms", &["pitch_acc_rms"]),
    ("roll_acc_rms", &["roll_acc_rms"]),
    ("heave_acc_wk_rms", &["heave_acc_wk_rms"]),
    (
        "deflection_rms (mean of corners)",
        &[
            "deflection_rms_fl",
            "deflection_rms_fr",
            "deflection_rms_rl",
            "deflection_rms_rr",
        ],
    ),
    (
        "tyre_load_rms (mean of corners)",
        &[
            "tyre_load_rms_fl",
            "tyre_load_rms_fr",
            "tyre_load_rms_rl",
            "tyre_load_rms_rr",
        ],
    ),
    ("energy_drawn_j (J, not %)", &["energy_drawn_j"]),
];

/// Each non-passive group's change against the passive car, paired run by run (the same values of
/// every other axis, seed included; axes zipped with `controller.kind` go with the controller):
/// per quantity the mean of (active - passive) / passive in % with the half-width of its 95 %
/// interval (Student's t); the energy drawn as itself (J), the passive car drawing none. `None`
/// unless the sweep has a `controller.kind` axis with `passive` among its values.
pub fn changes(sweep: &Sweep, results: &Results) -> Option<(String, String)> {
    const KIND: &str = "controller.kind";
    let axis = sweep.axes.iter().find(|a| a.key == KIND)?;
    if !axis.values.iter().any(|v| v.trim_matches('"') == "passive") {
        return None;
    }
    let kind_of = |r: &Row| {
        r.values
            .iter()
            .find(|(k, _)| k == KIND)
            .map(|(_, v)| v.trim_matches('"').to_string())
    };
    // The passive twin: the same values of every axis but the controller's (the kind and what
    // is zipped with it).
    let twin_key = |r: &Row| -> Vec<(String, String)> {
        r.values
            .iter()
            .filter(|(k, _)| !sweep.controller_axes.contains(k))
            .cloned()
            .collect()
    };
    let passive: BTreeMap<Vec<(String, String)>, &Row> = results
        .rows
        .iter()
        .filter(|r| kind_of(r).as_deref() == Some("passive"))
        .map(|r| (twin_key(r), r))
        .collect();
    let axes = grouping_axes(sweep);
    let mut csv = axes.join(",");
    csv += ",runs";
    for (q, _) in CHANGES {
        let q = q.split(' ').next().unwrap_or(q);
        csv += &format!(",{q}_change_mean,{q}_change_ci95");
    }
    csv.push('\n');
    let mut table = format!("{:<48} {:>5}", "change against passive (%)", "runs");
    for (q, _) in CHANGES {
        table += &format!(" {:>26}", q.split(' ').next().unwrap_or(q));
    }
    table.push('\n');
    for (key, runs) in groups(sweep, results) {
        let active: Vec<&Row> = runs.iter().map(|&i| &results.rows[i]).collect();
        if active.first().and_then(|r| kind_of(r)).as_deref() == Some("passive") {
            continue;
        }
        let pairs: Vec<(&Row, &Row)> = active
            .iter()
            .filter_map(|r| passive.get(&twin_key(r)).map(|p| (*r, *p)))
            .collect();
        let mut row: Vec<String> = key.iter().map(|(_, v)| csv_value(v)).collect();
        row.push(pairs.len().to_string());
        let name = describe(&RunSpec {
            index: 0,
            values: key,
        });
        table += &format!("{name:<48} {:>5}", pairs.len());
        for (q, metrics) in CHANGES {
            let absolute = q.contains("not %");
            let xs: Vec<f64> = pairs
                .iter()
                .filter_map(|(a, p)| {
                    let each: Option<Vec<f64>> = metrics
                        .iter()
                        .map(|m| {
                            let (va, vp) = (results.metric(a, m)?, results.metric(p, m)?);
                            if absolute {
                                Some(va)
                            } else if va == vp {
                                // No change, also of a quantity both cars keep at 0 (roll on
                                // the bump).
                                Some(0.0)
                            } else if vp == 0.0 {
                                // No relative change from nothing: left out.
                                None
                            } else {
                                Some((va - vp) / vp * 100.0)
                            }
                        })
                        .collect();
                    let each = each?;
                    Some(each.iter().sum::<f64>() / each.len() as f64)
                })
                .collect();
            let [mean, _, ci, _, _] = stats(&xs);
            row.push(mean.to_string());
            row.push(ci.to_string());
            let cell = if mean.is_nan() {
                "-".to_string()
            } else {
                format!("{mean:.2} +- {ci:.2}")
            };
            table += &format!(" {cell:>26}");
        }
        csv += &row.join(",");
        csv.push('\n');
        table.push('\n');
    }
    Some((csv, table))
}

/// Checks (or records) the sweep's hash in `dir`: a directory of another sweep file is refused
/// unless `restart`, which empties its results (of this sweep too: it starts again).
pub fn claim_dir(sweep: &Sweep, dir: &Path, restart: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let stamp = dir.join("sweep.hash");
    let ours = format!("{:016x}\n", sweep.hash);
    // Which sweep file the directory is of, for `emsus sweep collect DIR`.
    let file = std::fs::canonicalize(&sweep.file).unwrap_or_else(|_| sweep.file.clone());
    std::fs::write(dir.join("sweep.file"), format!("{}\n", file.display()))
        .with_context(|| format!("cannot write {}", dir.display()))?;
    match std::fs::read_to_string(&stamp) {
        Ok(theirs) if theirs == ours && !restart => {}
        Ok(theirs) if !restart => bail!(InputError(format!(
            "error: {} holds the results of another version of the sweep (hash {}, this file's is {}); \
             use --restart to start it again there, or another --out",
            dir.display(),
            theirs.trim(),
            ours.trim()
        ))),
        _ => {
            let _ = std::fs::remove_dir_all(dir.join("runs"));
            let _ = std::fs::remove_dir_all(dir.join("recordings"));
            std::fs::write(&stamp, ours)
                .with_context(|| format!("cannot write {}", stamp.display()))?;
        }
    }
    Ok(())
}

/// One line of the plot: its name and per x its mean and the half-width of its 95 % interval.
type Line = (String, Vec<(f64, f64, f64)>);

/// The lines of the plot: body acceleration RMS against the first numeric axis (not `seed`),
/// one line per `controller.kind` value (one line without that axis). `None` without a numeric
/// axis of two values or more.
pub fn plot_lines(sweep: &Sweep, results: &Results) -> Option<(String, Vec<Line>)> {
    let axis = sweep.axes.iter().find(|a| {
        a.key != "seed" && a.values.len() > 1 && a.values.iter().all(|v| v.parse::<f64>().is_ok())
    })?;
    let value_of = |r: &Row, key: &str| {
        r.values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
    };
    let kinds: Vec<String> = match sweep.axes.iter().find(|a| a.key == "controller.kind") {
        Some(a) => a.values.clone(),
        None => vec![String::new()],
    };
    let mut lines = Vec::new();
    for kind in kinds {
        let mut points = Vec::new();
        for x in &axis.values {
            let xs: Vec<f64> = results
                .rows
                .iter()
                .filter(|r| value_of(r, &axis.key).as_deref() == Some(x.as_str()))
                .filter(|r| {
                    kind.is_empty()
                        || value_of(r, "controller.kind").as_deref() == Some(kind.as_str())
                })
                .filter_map(|r| results.metric(r, "heave_acc_rms"))
                .collect();
            if xs.is_empty() {
                continue;
            }
            let [mean, _, ci, _, _] = stats(&xs);
            points.push((
                x.parse::<f64>().unwrap_or(f64::NAN),
                mean,
                if ci.is_finite() { ci } else { 0.0 },
            ));
        }
        let name = if kind.is_empty() {
            "all runs".to_string()
        } else {
            kind.trim_matches('"').to_string()
        };
        lines.push((name, points));
    }
    Some((axis.key.clone(), lines))
}

/// Draws `plot.png`: body acceleration RMS against the first numeric axis, a line per controller
/// with its 95 % confidence band. `Ok(false)` when the sweep has no such axis.
pub fn plot(sweep: &Sweep, results: &Results, path: &Path) -> anyhow::Result<bool> {
    use plotters::prelude::*;
    let Some((axis, lines)) = plot_lines(sweep, results) else {
        return Ok(false);
    };
    let all: Vec<&(f64, f64, f64)> = lines.iter().flat_map(|(_, p)| p).collect();
    let (x0, x1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let y1 = all.iter().map(|p| p.1 + p.2).fold(0.0_f64, f64::max) * 1.1;
    crate::picture::png(path, (1000, 620), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("body acceleration RMS against {axis} (95 % confidence band)"),
                ("sans-serif", 22),
            )
            .margin(20)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), 0.0..y1.max(1e-9))?;
        chart
            .configure_mesh()
            .x_desc(axis.clone())
            .y_desc("body acceleration RMS (m/s^2)")
            .label_style(("sans-serif", 15))
            .draw()?;
        for (i, (name, points)) in lines.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let mut band: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1 + p.2)).collect();
            band.extend(points.iter().rev().map(|p| (p.0, p.1 - p.2)));
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
        Ok(())
    })?;
    Ok(true)
}
