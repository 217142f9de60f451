//! `emsus bench`: steps per second in process and over the bus for each wait strategy.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use emsus_bus::WaitStrategy;
use emsus_types::columns::StepRow;
use emsus_types::scenario::ControllerKind;
use emsus_types::{Scenario, parse_scenario};
use serde::Serialize;

use emsus_run::input::{self, InputError};
use emsus_run::metrics::MetricsAccumulator;
use emsus_run::runner::Simulation;
use emsus_run::simulate::RECORDING;
use emsus_supervisor as supervisor;

/// The shipped C-grade road scenario, the default workload of `emsus bench`.
const C_GRADE_ROAD: &str = include_str!("../../../../scenarios/c-grade-road.toml");

#[derive(Serialize)]
struct Bench {
    scenario: String,
    controller: String,
    steps: u64,
    repeats: u32,
    /// In process, best and median (none when a corner's controller is a Python script: it
    /// runs on the bus only).
    #[serde(skip_serializing_if = "Option::is_none")]
    in_process_steps_per_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    in_process_steps_per_s_median: Option<f64>,
    setup_s: f64,
    /// Multi-process, default wait strategy, no logger (timed by the supervisor).
    #[serde(skip_serializing_if = "Option::is_none")]
    multi_process_steps_per_s: Option<f64>,
    /// The same runs timed by the plant (without the supervisor's 5 ms collection interval).
    #[serde(skip_serializing_if = "Option::is_none")]
    multi_process_plant_steps_per_s: Option<f64>,
    /// Multi-process steps/s per wait strategy (spin is measured over fewer steps: it starves).
    multi_process_by_wait: BTreeMap<&'static str, MultiBench>,
    /// Time per hop on the critical path (plant -> controller -> actuator -> plant), derived:
    /// (multi-process step time - in-process step time) / 3, default wait strategy (us).
    #[serde(skip_serializing_if = "Option::is_none")]
    hop_latency_us: Option<f64>,
    /// Multi-process, default wait strategy, with the logger recording.
    #[serde(skip_serializing_if = "Option::is_none")]
    multi_process_with_logger: Option<MultiBench>,
    /// The same runs without the logger, taken in turn with those.
    #[serde(skip_serializing_if = "Option::is_none")]
    multi_process_without_logger: Option<MultiBench>,
    /// `multi_process_with_logger` over `multi_process_without_logger`.
    #[serde(skip_serializing_if = "Option::is_none")]
    logger_ratio: Option<f64>,
}

#[derive(Serialize)]
struct MultiBench {
    steps: u64,
    /// Timed by the supervisor, from its start command to the last row it collected (it
    /// collects every 5 ms).
    steps_per_s: f64,
    /// Timed by the plant, from its first step to its last.
    plant_steps_per_s: f64,
    startup_s: f64,
    /// With the logger: size of recording.rrd per simulated minute (bytes).
    #[serde(skip_serializing_if = "Option::is_none")]
    recording_bytes_per_sim_minute: Option<f64>,
    /// With the logger: from the last step to a finished recording (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    recording_finish_s: Option<f64>,
}

/// Runs with the logger and without it, taken in turn, for the logger's cost.
const LOGGER_PAIRS: u32 = 5;

/// The sample with the median rate.
fn median(mut samples: Vec<MultiBench>) -> MultiBench {
    samples.sort_by(|a, b| a.steps_per_s.total_cmp(&b.steps_per_s));
    samples.swap_remove(samples.len() / 2)
}

/// The median of `runs` multi-process runs of `sc` with `wait`, with or without the logger.
fn bench_multi(
    sc: &Scenario,
    wait: WaitStrategy,
    record: bool,
    runs: u32,
    kind: Option<ControllerKind>,
    interrupt: &std::sync::atomic::AtomicBool,
) -> anyhow::Result<MultiBench> {
    let mut samples = Vec::new();
    for run in 0..runs {
        let dir = std::env::temp_dir().join(format!(
            "emsus-bench-{}-{}-{record}-{run}",
            std::process::id(),
            wait.name()
        ));
        std::fs::create_dir_all(&dir)?;
        let opts = supervisor::Options {
            wait,
            realtime: false,
            external: Vec::new(),
            ready_timeout: Duration::from_secs(10),
            sample_timeout: Duration::from_secs(30),
            stall: supervisor::DEFAULT_STALL,
            progress: false,
            controller: kind,
            pin: true,
            record: emsus_logger::Sinks {
                file: record.then(|| dir.join(RECORDING)),
                viewer: false,
            },
        };
        let mut acc = MetricsAccumulator::new(sc.dt_s);
        let r = supervisor::run(sc, &dir, &opts, interrupt, &mut |row: &StepRow| {
            acc.add(row);
        });
        let _ = std::fs::remove_dir_all(&dir);
        let r = r?;
        // Stopped by Ctrl-C or SIGTERM: no figure of a run that did not happen.
        if r.interrupted || interrupt.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(emsus_run::Interrupted.into());
        }
        let n = r.rows.saturating_sub(1);
        let recording = r.recording.as_ref();
        samples.push(MultiBench {
            steps: n,
            steps_per_s: n as f64 / r.stepping_s.max(1e-9),
            plant_steps_per_s: n as f64 / r.plant_stepping_s.max(1e-9),
            startup_s: r.startup_s,
            recording_bytes_per_sim_minute: recording
                .map(|x| x.bytes as f64 / sc.duration_s.max(1e-9) * 60.0),
            recording_finish_s: recording.map(|x| x.finish_s),
        });
    }
    Ok(median(samples))
}

/// What `emsus bench` measures.
pub struct BenchArgs<'a> {
    /// Print JSON.
    pub json: bool,
    /// The scenario (default: the shipped C-grade road).
    pub scenario: Option<&'a Path>,
    /// In-process repeats.
    pub repeats: u32,
    /// Only the in-process loop.
    pub in_process_only: bool,
    /// `--controller`.
    pub controller: Option<ControllerKind>,
    /// `--controller-script`.
    pub controller_script: Option<&'a Path>,
    /// `--controller-fmu`.
    pub controller_fmu: Option<&'a Path>,
}

pub fn run(a: &BenchArgs) -> anyhow::Result<()> {
    let BenchArgs {
        json,
        scenario,
        repeats,
        in_process_only,
        ..
    } = *a;
    let mut loaded = match scenario {
        Some(path) => input::load(path, &[], None)?,
        None => parse_scenario(Path::new("scenarios/c-grade-road.toml"), C_GRADE_ROAD, &[])
            .map_err(|e| InputError(e.to_string()))?,
    };
    let kind = emsus_supervisor::python::apply_script(
        &mut loaded,
        a.controller,
        a.controller_script,
        "--controller-script",
    )?;
    let kind =
        emsus_supervisor::fmu::apply_fmu(&mut loaded, kind, a.controller_fmu, "--controller-fmu")?;
    emsus_supervisor::fmu::check_fmus(&loaded, kind)?;
    // In process an FMU unpacks into a private folder of the bench's, removed after.
    let scratch = tempfile::Builder::new()
        .prefix("emsus-bench-")
        .tempdir()
        .map_err(|e| anyhow::anyhow!("cannot make a folder for the bench: {e}"))?;
    emsus_controller::fmu::unpack_into(&scratch.path().join("fmu"));
    let python = !emsus_supervisor::python::corners(&loaded.scenario, kind).is_empty();
    if python {
        if in_process_only {
            return Err(InputError(
                "error: a Python controller runs on the bus only; drop --in-process".into(),
            )
            .into());
        }
        emsus_supervisor::python::check_scripts(&loaded, kind)?;
    }
    let s = &loaded.scenario;
    let setup = Instant::now();
    let road = input::road(&loaded)?;
    let setup_s = setup.elapsed().as_secs_f64();
    let mut rates = Vec::new();
    let mut steps = s.steps();
    let interrupt = supervisor::interrupt_flag()?;
    for _ in 0..if python { 0 } else { repeats.max(1) } {
        let mut acc = MetricsAccumulator::new(s.dt_s);
        let start = Instant::now();
        let rows = Simulation::new(s, &road, kind)?.run(&interrupt, |row| acc.add(row));
        if rows < s.steps() + 1 {
            return Err(emsus_run::Interrupted.into());
        }
        steps = rows - 1;
        let wall = start.elapsed().as_secs_f64();
        std::hint::black_box(acc.finish());
        rates.push(steps as f64 / wall.max(1e-9));
    }
    rates.sort_by(f64::total_cmp);
    let in_process = rates.get(rates.len() / 2).copied();
    let mut by_wait = BTreeMap::new();
    let mut with_logger = None;
    if !in_process_only {
        for wait in WaitStrategy::ALL {
            let mut sc = s.clone();
            if wait == WaitStrategy::Spin {
                // Seven spinning processes on two cores crawl; a short run tells enough.
                sc.duration_s = sc.duration_s.min(0.2);
            }
            // The median of three runs (one for spin, which crawls): the scheduler makes single
            // runs of a few thousand steps scatter by a few thousand steps/s.
            let runs = if wait == WaitStrategy::Spin { 1 } else { 3 };
            by_wait.insert(
                wait.name(),
                bench_multi(&sc, wait, false, runs, kind, &interrupt)?,
            );
        }
        // The logger's cost: runs with and without it taken in turn, so that the machine's drift
        // over the bench (other load, clocks) falls on both alike; the median of each.
        let wait = supervisor::default_wait(false);
        let (mut with, mut without) = (Vec::new(), Vec::new());
        for _ in 0..LOGGER_PAIRS {
            without.push(bench_multi(s, wait, false, 1, kind, &interrupt)?);
            with.push(bench_multi(s, wait, true, 1, kind, &interrupt)?);
        }
        with_logger = Some((median(with), median(without)));
    }
    let default_wait = supervisor::default_wait(false).name();
    let multi = by_wait.get(default_wait).map(|m| m.steps_per_s);
    let (with_logger, logger_baseline) = with_logger.unzip();
    let b = Bench {
        scenario: s.name.clone(),
        controller: s.controller.label(kind),
        steps,
        repeats: repeats.max(1),
        in_process_steps_per_s: rates.last().copied(),
        in_process_steps_per_s_median: in_process,
        setup_s,
        multi_process_steps_per_s: multi,
        multi_process_plant_steps_per_s: by_wait.get(default_wait).map(|m| m.plant_steps_per_s),
        hop_latency_us: multi
            .zip(in_process)
            .map(|(m, i)| (1.0 / m - 1.0 / i) / 3.0 * 1e6),
        multi_process_by_wait: by_wait,
        logger_ratio: with_logger
            .as_ref()
            .zip(logger_baseline.as_ref())
            .map(|(l, m)| l.steps_per_s / m.steps_per_s),
        multi_process_with_logger: with_logger,
        multi_process_without_logger: logger_baseline,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        match (b.in_process_steps_per_s, b.in_process_steps_per_s_median) {
            (Some(best), Some(median)) => println!(
                "{} ({}), {} steps: in-process {best:.0} steps/s best of {}, {median:.0} median; \
                 road set-up {:.3} s",
                b.scenario, b.controller, b.steps, b.repeats, b.setup_s
            ),
            _ => println!(
                "{} ({}): over the bus only (a Python controller); road set-up {:.3} s",
                b.scenario, b.controller, b.setup_s
            ),
        }
        for (wait, m) in &b.multi_process_by_wait {
            println!(
                "multi-process, wait {wait:<6}: {:>9.0} steps/s over {} steps ({:.0} by the \
                 plant's clock), start-up {:.0} ms",
                m.steps_per_s,
                m.steps,
                m.plant_steps_per_s,
                m.startup_s * 1e3
            );
        }
        if let Some(h) = b.hop_latency_us {
            println!("per hop (derived, {default_wait}): {h:.2} us");
        }
        if let (Some(l), Some(w), Some(ratio)) = (
            &b.multi_process_with_logger,
            &b.multi_process_without_logger,
            b.logger_ratio,
        ) {
            println!(
                "multi-process with the logger ({default_wait}): {:.0} steps/s against {:.0} \
                 without ({:.0} %; medians of {LOGGER_PAIRS} runs of each, taken in turn), \
                 recording {:.1} MB per simulated minute, finished {:.0} ms after the last step",
                l.steps_per_s,
                w.steps_per_s,
                ratio * 100.0,
                l.recording_bytes_per_sim_minute.unwrap_or(0.0) / 1e6,
                l.recording_finish_s.unwrap_or(0.0) * 1e3
            );
        }
    }
    Ok(())
}
