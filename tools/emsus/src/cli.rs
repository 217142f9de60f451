//! The command line: one definition (clap derive) and the commands it resolves to.
//!
//! Exit codes: 0 success, 1 a failure of the run itself (for example a file that cannot be
//! written), 2 bad input (scenario, profile, points file or command line), with a message naming
//! the file, the line and the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use emsus_bus::bus::WaitStrategy;
use emsus_bus::scenario::ControllerKind;
use emsus_bus::{LoadedScenario, Role, Scenario, parse_scenario};
use emsus_controller::fuzzy::{self, RuleTable};
use emsus_road::Road;
use serde::Serialize;

use crate::compare::Comparison;
use crate::input::{self, InputError};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::output::{self, CsvWriter, Summary};
use crate::runner::{Simulation, StepRow};
use crate::supervisor;

/// The shipped C-grade road scenario, the default workload of `emsus bench`.
const C_GRADE_ROAD: &str = include_str!("../../../scenarios/c-grade-road.toml");

/// emsus: an electromagnetic active suspension on a 7-DOF full car, simulated step by step.
#[derive(Debug, Parser)]
#[command(name = "emsus", version, about, propagate_version = true)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario and write its run directory (summary.json, printed table, timeseries.csv).
    Run(RunArgs),
    /// Check a scenario (and its profile file) without running it.
    Validate {
        /// The scenario file.
        scenario: PathBuf,
        /// Override a key before validation, e.g. `--set vehicle.body_mass_kg=1500`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Passive versus the scenario's controller on the same road and seeds, next to the paper.
    Compare(CompareArgs),
    /// Evaluate a fuzzy rule table: `e,ec,u` CSV on a grid or at the points of a file.
    FuzzySurface {
        /// Which table.
        #[arg(long)]
        table: SurfaceTable,
        /// CSV file of `e,ec` rows (a header line is allowed); without it, a grid over [-3, 3].
        #[arg(long)]
        points: Option<PathBuf>,
        /// Grid spacing without --points.
        #[arg(long, default_value_t = 0.5)]
        step: f64,
    },
    /// Measure stepping speed: in-process, and multi-process for each wait strategy.
    Bench {
        /// Measure only the in-process loop.
        #[arg(long)]
        in_process: bool,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Scenario to step (default: the shipped C-grade road).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// How many times to run it; the best and median are reported.
        #[arg(long, default_value_t = 5)]
        repeats: u32,
    },
    /// Print the undamped natural modes of a scenario's vehicle (default: the paper's car).
    Modes {
        /// The scenario file.
        scenario: Option<PathBuf>,
    },
    /// The actuator's design tools: its magnet field, force characteristics, and the L9 analysis.
    #[command(subcommand)]
    Magnet(MagnetCommand),
    /// Remove the shared-memory resources of dead runs (through iceoryx2's dead-node clean-up).
    Clean,
    /// Inject a fault into a running bus run: `process:ROLE kill` or `process:ROLE stop` (other
    /// faults are scheduled in the scenario).
    Fault {
        /// The run directory of the running run (it holds roles.json).
        run: PathBuf,
        /// process:road|plant|actuator|logger or process:controller:CORNER.
        target: String,
        /// kill (SIGKILL) or stop (SIGSTOP, then SIGCONT after --for-s).
        kind: String,
        /// How long a stop lasts (s of wall time); the command returns when it is over.
        #[arg(long, default_value_t = 1.0)]
        for_s: f64,
    },
    /// Run one role of a run (started by the supervisor, or by hand with `--external`).
    #[command(hide = true)]
    Role(crate::role::RoleArgs),
}

/// `emsus magnet ...`.
#[derive(Debug, Subcommand)]
pub enum MagnetCommand {
    /// B_y along the air gap from the paper's surface-current model (Eq. 1-6): min, max, peaks.
    Field {
        /// Print `x_mm,b_t` CSV instead.
        #[arg(long)]
        csv: bool,
        /// Remanence of the magnets (T); the paper gives 1.38-1.44.
        #[arg(long, default_value_t = 1.41)]
        remanence_t: f64,
        /// Radius of the line along which B_y is evaluated (mm); default mid-gap, 29.3.
        #[arg(long)]
        radius_mm: Option<f64>,
        /// Points along the 90 mm.
        #[arg(long, default_value_t = 901)]
        points: usize,
    },
    /// The current-force characteristic (-1.8 to 1.8 A) and the displacement-force curves at
    /// 0.5, 1.0 and 1.5 A (the paper's Figure 9), of a scenario's actuator or the paper's.
    Force {
        /// Print CSV (`current_a,force_n`, then the stroke curves) instead.
        #[arg(long)]
        csv: bool,
        /// The scenario whose `[actuator]` to use.
        #[arg(long)]
        scenario: Option<PathBuf>,
    },
    /// The L9 orthogonal analysis recomputed from the paper's Table 2.
    Orthogonal,
}

/// Arguments of `emsus run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Run every part in this process, in one thread, instead of one process per role.
    #[arg(long)]
    pub in_process: bool,
    /// How roles wait for samples: block, spin, yield or hybrid (yield, then block). Default:
    /// yield as fast as possible (the fastest, measured), hybrid with --realtime (it sleeps
    /// between the paced steps).
    #[arg(long, value_parser = parse_wait)]
    pub wait: Option<WaitStrategy>,
    /// Pace the steps to the wall clock and count missed deadlines.
    #[arg(long)]
    pub realtime: bool,
    /// Do not spawn this role; print its command line and wait for it (repeatable):
    /// road, plant, actuator or controller:FL (FR, RL, RR).
    #[arg(long, value_parser = parse_role)]
    pub external: Vec<Role>,
    /// Do not pin roles to CPUs (by default they are pinned when there are fewer CPUs than the six
    /// roles on the critical path).
    #[arg(long)]
    pub no_pin: bool,
    /// Longest wait for every role to be ready (s); default 10, or 300 with --external.
    #[arg(long)]
    pub ready_timeout_s: Option<f64>,
    /// How long a live controller may hold the bus back (ms) before its corner goes passive
    /// (zero current) and the bus goes on without it until it catches up. Default 200 as fast as
    /// possible, five steps with --realtime.
    #[arg(long)]
    pub stall_ms: Option<f64>,
    /// Use this controller instead of the scenario's: fuzzy-pid, pid, skyhook or passive.
    #[arg(long, value_parser = parse_controller)]
    pub controller: Option<ControllerKind>,
    /// Use this seed instead of the scenario's.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override a scenario key, e.g. `--set road.class=D` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also write timeseries.csv.
    #[arg(long)]
    pub csv: bool,
    /// Do not write recording.rrd (and, multi-process, start no logger unless --viewer).
    #[arg(long)]
    pub no_record: bool,
    /// Also stream the run to a Rerun viewer: a running one, or `rerun` from PATH.
    #[arg(long)]
    pub viewer: bool,
    /// Run directory (default runs/<scenario>-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Arguments of `emsus compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// The scenario file; its controller is the active one.
    pub scenario: PathBuf,
    /// Number of seeds: the scenario's seed and the ones after it.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub seeds: u64,
    /// Use this active controller instead of the scenario's.
    #[arg(long, value_parser = parse_controller)]
    pub controller: Option<ControllerKind>,
    /// Override a scenario key (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Do not write recording.rrd (the first seed's passive and active runs side by side).
    #[arg(long)]
    pub no_record: bool,
    /// Also stream the comparison to a Rerun viewer.
    #[arg(long)]
    pub viewer: bool,
    /// Output directory (default runs/<scenario>-compare-<UTC time>/).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Rule tables `fuzzy-surface` can evaluate.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SurfaceTable {
    /// The paper's Table 8 (Delta-Kp, C road).
    PaperC,
    /// The paper's Table 9 (Delta-Kp, speed bump).
    PaperBump,
    /// The classic Delta-Ki table.
    Ki,
    /// The classic Delta-Kd table.
    Kd,
}

impl SurfaceTable {
    fn rules(self) -> &'static RuleTable {
        match self {
            SurfaceTable::PaperC => &fuzzy::PAPER_TABLE_8,
            SurfaceTable::PaperBump => &fuzzy::PAPER_TABLE_9,
            SurfaceTable::Ki => &fuzzy::CLASSIC_DELTA_KI,
            SurfaceTable::Kd => &fuzzy::CLASSIC_DELTA_KD,
        }
    }
}

/// `--wait` values.
pub fn parse_wait(s: &str) -> Result<WaitStrategy, String> {
    WaitStrategy::from_name(s).ok_or_else(|| {
        format!("unknown wait strategy `{s}`; expected block, spin, yield or hybrid")
    })
}

/// A stepping role: `--external` and `emsus role --mates` values.
pub fn parse_role(s: &str) -> Result<Role, String> {
    match s.parse::<Role>()? {
        Role::Logger => Err("the logger is not a stepping role".to_string()),
        r => Ok(r),
    }
}

/// `--controller` values.
pub fn parse_controller(s: &str) -> Result<ControllerKind, String> {
    ControllerKind::ALL
        .into_iter()
        .find(|k| k.name() == s)
        .ok_or_else(|| {
            let names: Vec<&str> = ControllerKind::ALL.iter().map(|k| k.name()).collect();
            format!(
                "unknown controller `{s}`; expected one of {}",
                names.join(", ")
            )
        })
}

/// Runs a parsed command line and maps failures to exit codes (see the module doc).
pub fn run(args: Args) -> ExitCode {
    let result = match args.command {
        Command::Run(a) => cmd_run(&a),
        Command::Validate { scenario, set } => cmd_validate(&scenario, &set),
        Command::Compare(a) => cmd_compare(&a),
        Command::FuzzySurface {
            table,
            points,
            step,
        } => cmd_fuzzy_surface(table, points.as_deref(), step),
        Command::Bench {
            in_process,
            json,
            scenario,
            repeats,
        } => cmd_bench(json, scenario.as_deref(), repeats, in_process),
        Command::Modes { scenario } => cmd_modes(scenario.as_deref()),
        Command::Magnet(m) => cmd_magnet(m),
        Command::Clean => cmd_clean(),
        Command::Fault {
            run,
            target,
            kind,
            for_s,
        } => cmd_fault(&run, &target, &kind, for_s),
        Command::Role(a) => crate::role::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<Interrupted>() => {
            eprintln!("interrupted: outputs are complete up to the last step");
            ExitCode::from(130)
        }
        Err(e) => match e.downcast_ref::<InputError>() {
            Some(input) => {
                eprintln!("{input}");
                ExitCode::from(2)
            }
            None => {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        },
    }
}

/// A run stopped by Ctrl-C or SIGTERM (exit code 130) after writing its outputs.
#[derive(Debug, thiserror::Error)]
#[error("interrupted")]
pub struct Interrupted;

/// Logs go to stderr (warnings, or `RUST_LOG`) and, for a run, to `emsus.log` in its directory.
fn init_logging(dir: Option<&Path>) -> anyhow::Result<()> {
    use tracing_subscriber::prelude::*;
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        );
    let file = match dir {
        Some(dir) => {
            let path = dir.join("emsus.log");
            let f = std::fs::File::create(&path)
                .with_context(|| format!("cannot create {}", path.display()))?;
            Some(
                tracing_subscriber::fmt::layer()
                    .with_ansi(false)
                    .with_writer(std::sync::Mutex::new(f))
                    .with_filter(tracing_subscriber::filter::LevelFilter::INFO),
            )
        }
        None => None,
    };
    // A second initialisation (tests calling twice) keeps the first subscriber; that is fine.
    let _ = tracing_subscriber::registry()
        .with(stderr)
        .with(file)
        .try_init();
    Ok(())
}

/// The metrics of an in-process run of a loaded scenario with `kind` controllers; its frames go
/// to run `run` of `record` when given.
fn simulate_metrics(
    loaded: &LoadedScenario,
    road: &Road,
    kind: ControllerKind,
    mut record: Option<(&mut emsus_logger::Writer, usize)>,
) -> anyhow::Result<Metrics> {
    let mut acc = MetricsAccumulator::new(loaded.scenario.dt_s);
    let mut sent = Ok(());
    Simulation::new(&loaded.scenario, road, kind).run(|row| {
        acc.add(row);
        if let Some((w, run)) = record.as_mut()
            && sent.is_ok()
        {
            sent = w.frame(*run, row.frame(), false);
        }
    });
    sent?;
    Ok(acc.finish())
}

fn cmd_run(a: &RunArgs) -> anyhow::Result<()> {
    if let Some(ms) = a.stall_ms
        && !(ms.is_finite() && ms > 0.0)
    {
        return Err(InputError(format!(
            "error: --stall-ms must be a positive number of milliseconds, got {ms}"
        ))
        .into());
    }
    let loaded = input::load(&a.scenario, &a.set, a.seed)?;
    let s = &loaded.scenario;
    let kind = a.controller.unwrap_or(s.controller.kind);
    // Every input problem (the profile file too) is found before anything is written; the
    // road itself is built where it steps: here in process, else in the road role.
    let road = if a.in_process {
        Some(input::road(&loaded)?)
    } else {
        input::check_road(&loaded)?;
        None
    };
    let dir = output::run_dir(a.out.as_deref(), &s.name, "")?;
    init_logging(Some(&dir))?;
    let span =
        tracing::info_span!("run", scenario = %s.name, seed = s.seed, controller = kind.name());
    let _guard = span.enter();
    let schedule = emsus_bus::faults::schedule(s);
    let not_applied: Vec<usize> = schedule
        .iter()
        .filter(|f| !applied(f, a.in_process))
        .map(|f| f.index)
        .collect();
    if !not_applied.is_empty() {
        eprintln!(
            "warning: faults {not_applied:?} are validated but this version does not apply their \
             kind yet, or not in process (process faults and stream delays need the bus)"
        );
    }
    let mut watcher = emsus_bus::faults::Watcher::new(&schedule);
    // Metrics before the first fault and from it on, to see what it did.
    let split = schedule.iter().map(|f| f.start_step).min();
    let mut before = MetricsAccumulator::new(s.dt_s);
    let mut after = MetricsAccumulator::new(s.dt_s);
    let mut csv = if a.csv {
        Some(CsvWriter::create(&dir)?)
    } else {
        None
    };
    let sinks = emsus_logger::Sinks {
        file: (!a.no_record).then(|| dir.join(RECORDING)),
        viewer: a.viewer,
    };
    // In process the rows go straight to a writer thread; over the bus the logger role records.
    let mut writer = match (&road, sinks.file.is_some() || sinks.viewer) {
        (Some(_), true) => {
            let info = run_info(s, kind, "in-process");
            let mut w =
                emsus_logger::Writer::spawn(emsus_logger::Recorder::create(&sinks, &info, &[""])?)?;
            w.event(event(0, s.dt_s, "run started"))?;
            Some(w)
        }
        _ => None,
    };
    let mut acc = MetricsAccumulator::new(s.dt_s);
    let mut write_error = None;
    let mut on_row = |row: &StepRow| {
        acc.add(row);
        match split {
            Some(at) if row.k >= at => after.add(row),
            Some(_) => before.add(row),
            None => {}
        }
        for text in watcher.step(row.k, &row.actuator.map(|a| a.health)) {
            tracing::info!(step = row.k, "{text}");
            if text.starts_with("fault") {
                eprintln!("{text}");
            }
            if let Some(w) = writer.as_mut()
                && write_error.is_none()
                && let Err(e) = w.event(emsus_logger::Item::Event {
                    run: 0,
                    step: row.k,
                    t_s: row.t_s,
                    level: emsus_logger::Level::Warn,
                    text,
                })
            {
                write_error = Some(anyhow::Error::from(e));
            }
        }
        if let Some(w) = csv.as_mut()
            && write_error.is_none()
            && let Err(e) = w.write(row)
        {
            write_error = Some(e.context("timeseries.csv"));
        }
        if let Some(w) = writer.as_mut()
            && write_error.is_none()
            && let Err(e) = w.frame(0, row.frame(), false)
        {
            write_error = Some(anyhow::Error::from(e));
        }
    };
    let (steps, wall_s, mut bus) = if let Some(road) = &road {
        tracing::info!(dir = %dir.display(), "in-process run");
        let start = Instant::now();
        let steps = Simulation::new(s, road, kind).run(&mut on_row);
        (steps, start.elapsed().as_secs_f64(), None)
    } else {
        let wait = a.wait.unwrap_or(supervisor::default_wait(a.realtime));
        tracing::info!(dir = %dir.display(), wait = wait.name(), "multi-process run");
        let interrupt = supervisor::interrupt_flag()?;
        let ready_s = a
            .ready_timeout_s
            .unwrap_or(if a.external.is_empty() { 10.0 } else { 300.0 });
        let opts = supervisor::Options {
            wait,
            realtime: a.realtime,
            external: a.external.clone(),
            ready_timeout: Duration::from_secs_f64(ready_s.max(0.1)),
            // Longer than any stop fault, so that the roles wait out a stopped one.
            sample_timeout: Duration::from_secs(10) + longest_stop(&schedule, s.dt_s),
            stall: supervisor::stall_limit(a.stall_ms, a.realtime, s.dt_s),
            progress: true,
            controller: kind,
            pin: !a.no_pin,
            record: sinks.clone(),
        };
        let report = supervisor::run(s, &dir, &opts, &interrupt, &mut on_row)?;
        (
            report.rows.saturating_sub(1),
            report.stepping_s,
            Some(report),
        )
    };
    if let Some(e) = write_error {
        return Err(e);
    }
    if let Some(w) = csv {
        w.finish()?;
    }
    let recording = match writer.take() {
        Some(mut w) => {
            w.event(event(
                steps,
                s.dt_s,
                &format!("run finished: {} steps recorded", steps + 1),
            ))?;
            let r = w.finish()?;
            Some(supervisor::RecordingReport {
                file: sinks.file.as_ref().map(|f| f.display().to_string()),
                complete: r.frames == steps + 1,
                logger_died: false,
                frames: r.frames,
                dropped: 0,
                finish_s: r.finish_s,
                bytes: r.bytes,
            })
        }
        None => bus.as_mut().and_then(|b| b.recording.take()),
    };
    let interrupted = bus.as_ref().is_some_and(|b| b.interrupted);
    let summary = Summary {
        scenario: s.name.clone(),
        scenario_file: a.scenario.display().to_string(),
        seed: s.seed,
        controller: kind.name().to_string(),
        emsus_version: env!("CARGO_PKG_VERSION"),
        mode: if a.in_process {
            "in-process"
        } else {
            "multi-process"
        },
        steps,
        dt_s: s.dt_s,
        duration_s: s.duration_s,
        wall_s,
        steps_per_s: steps as f64 / wall_s.max(1e-9),
        interrupted,
        faults_not_applied: not_applied,
        faults: watcher.records().to_vec(),
        metrics_before_fault: split.map(|_| before.finish()),
        metrics_after_fault: split.map(|_| after.finish()),
        metrics: acc.finish(),
        bus,
        recording,
    };
    output::write_json(&dir.join("summary.json"), &summary)?;
    println!(
        "{} ({}, seed {}, {} steps of {} s, {}, {:.0} steps/s{})",
        s.name,
        kind.name(),
        s.seed,
        summary.steps,
        s.dt_s,
        summary.mode,
        summary.steps_per_s,
        if interrupted { ", interrupted" } else { "" }
    );
    if let Some(rt) = summary.bus.as_ref().and_then(|b| b.realtime.as_ref()) {
        println!(
            "real time: {} missed deadlines, step latency p99 {:.1} us, max {:.1} us",
            rt.deadline_misses,
            rt.latency_p99_s * 1e6,
            rt.latency_max_s * 1e6
        );
    }
    print!("{}", output::metrics_table(&summary.metrics));
    println!("wrote {}", dir.display());
    tracing::info!(
        steps = summary.steps,
        wall_s = summary.wall_s,
        interrupted,
        "done"
    );
    if let Some(failure) = summary.bus.as_ref().and_then(|b| b.failure.clone()) {
        return Err(anyhow::anyhow!(
            "{failure}\nthe run stopped after step {}: its outputs hold every step up to there",
            summary.steps
        ));
    }
    if interrupted {
        return Err(Interrupted.into());
    }
    Ok(())
}

/// The longest `stop` fault of a schedule, in wall time.
fn longest_stop(schedule: &[emsus_bus::faults::Fault], dt_s: f64) -> Duration {
    schedule
        .iter()
        .filter(|f| f.kind == emsus_bus::faults::Kind::Stop)
        .map(|f| supervisor::stop_duration(f, dt_s))
        .max()
        .unwrap_or_default()
}

/// Whether this version applies a fault's kind (in process there are no processes to kill).
fn applied(f: &emsus_bus::faults::Fault, in_process: bool) -> bool {
    use emsus_bus::faults::{Kind, Target};
    match (f.target, f.kind) {
        (Target::Actuator(_) | Target::Controller(_), _) => true,
        (Target::Process(_), Kind::Kill | Kind::Stop) => !in_process,
        (Target::Stream(_), Kind::Delay(_)) => !in_process,
        // Applied by the receiver, the same way in both runners.
        (Target::Stream(_), Kind::Drop(_)) => true,
        _ => false,
    }
}

/// The entity prefixes of the two runs in a comparison's recording.
pub const COMPARE_RUNS: [&str; 2] = ["passive", "active"];

/// The recording's file name in a run directory.
pub const RECORDING: &str = "recording.rrd";

/// The properties of a recording of `s` with `kind` controllers.
fn run_info(s: &Scenario, kind: ControllerKind, run_id: &str) -> emsus_logger::RunInfo {
    emsus_logger::RunInfo {
        name: format!("{} ({})", s.name, kind.name()),
        scenario: s.name.clone(),
        seed: s.seed,
        run_id: run_id.to_string(),
        dt_s: s.dt_s,
    }
}

/// An info event of run 0 at `step`.
fn event(step: u64, dt_s: f64, text: &str) -> emsus_logger::Item {
    emsus_logger::Item::Event {
        run: 0,
        step,
        t_s: step as f64 * dt_s,
        level: emsus_logger::Level::Info,
        text: text.to_string(),
    }
}

fn cmd_fault(run: &Path, target: &str, kind: &str, for_s: f64) -> anyhow::Result<()> {
    let bad = |msg: String| anyhow::Error::from(InputError(format!("error: {msg}")));
    let kinds = emsus_bus::scenario::FaultSpec::kinds_for_target(target).map_err(bad)?;
    if !kinds.contains(&kind) {
        return Err(bad(format!(
            "unknown kind `{kind}` for target `{target}`; expected one of {}",
            kinds.join(", ")
        )));
    }
    let Some(role) = target.strip_prefix("process:") else {
        return Err(bad(format!(
            "`{target}` cannot be injected into a running run by this version; only \
             process:ROLE kill and stop can. Schedule it in the scenario ([[fault]])"
        )));
    };
    let limit = supervisor::STOP_LIMIT.as_secs_f64();
    if kind == "stop" && !(for_s > 0.0 && for_s <= limit) {
        return Err(bad(format!(
            "--for-s must be a number of seconds in (0, {limit}], got {for_s}"
        )));
    }
    let path = run.join(supervisor::ROLES_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        bad(format!(
            "{}: {e}; expected the directory of a running bus run",
            path.display()
        ))
    })?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a roles file: {e}", path.display())))?;
    let run_id = doc["run_id"].as_str().unwrap_or_default();
    let pid = doc["pids"][role].as_i64().ok_or_else(|| {
        bad(format!(
            "{}: no process `{role}` in this run",
            path.display()
        ))
    })?;
    // The pid must still be that role of that run, not a process that reused the number.
    let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let args: Vec<&str> = cmdline.split('\0').collect();
    let same_run = args.windows(2).any(|w| w == ["--run-id", run_id]);
    if !same_run {
        anyhow::bail!("{role} of run {run_id} is not running (the run ended, or the role did)");
    }
    use nix::sys::signal::{Signal, kill};
    let pid = nix::unistd::Pid::from_raw(pid as i32);
    if kind == "kill" {
        kill(pid, Signal::SIGKILL).with_context(|| format!("cannot kill {role} (pid {pid})"))?;
        println!("killed {role} (pid {pid}) of run {run_id}");
        return Ok(());
    }
    kill(pid, Signal::SIGSTOP).with_context(|| format!("cannot stop {role} (pid {pid})"))?;
    println!("stopped {role} (pid {pid}) of run {run_id} for {for_s} s");
    // The fault's own length, not a synchronisation.
    std::thread::sleep(Duration::from_secs_f64(for_s));
    // The run may have ended meanwhile (and the pid gone with it): nothing to continue then.
    let _ = kill(pid, Signal::SIGCONT);
    println!("continued {role} (pid {pid})");
    Ok(())
}

fn cmd_magnet(m: MagnetCommand) -> anyhow::Result<()> {
    let bad = |msg: String| anyhow::Error::from(InputError(format!("error: {msg}")));
    let text = match m {
        MagnetCommand::Field {
            csv,
            remanence_t,
            radius_mm,
            points,
        } => {
            if !(remanence_t.is_finite() && remanence_t > 0.0) {
                return Err(bad(format!(
                    "--remanence-t must be a positive number of tesla, got {remanence_t}"
                )));
            }
            let m = crate::magnet::array(remanence_t, radius_mm);
            let (small, _) = m.small;
            let (large, _) = m.large;
            if !(m.radius_m.is_finite() && m.radius_m > small && m.radius_m < large) {
                return Err(bad(format!(
                    "--radius-mm must lie between the layers' centre lines, {:.1} and {:.1} mm",
                    small * 1e3,
                    large * 1e3
                )));
            }
            if points < 2 {
                return Err(bad(format!("--points must be at least 2, got {points}")));
            }
            crate::magnet::field(&m, points, csv)
        }
        MagnetCommand::Force { csv, scenario } => {
            let params = match scenario {
                Some(path) => input::load(&path, &[], None)?.scenario.actuator,
                None => emsus_bus::scenario::ActuatorParams::default(),
            };
            crate::magnet::force(&params, csv)
        }
        MagnetCommand::Orthogonal => crate::magnet::orthogonal_table(),
    };
    print!("{text}");
    Ok(())
}

fn cmd_clean() -> anyhow::Result<()> {
    let cleaned = crate::clean::clean_dead_runs();
    let mut dead = 0;
    for (prefix, c) in &cleaned {
        dead += c.dead_nodes;
        let left = crate::clean::resources_of(prefix);
        println!(
            "{prefix}: {} dead node(s) cleaned, {} alive, {} file(s) left",
            c.dead_nodes,
            c.alive_nodes,
            left.len()
        );
    }
    println!("{} run(s) seen, {dead} dead node(s) cleaned", cleaned.len());
    Ok(())
}

fn cmd_validate(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let loaded = input::load(path, set, None)?;
    input::check_road(&loaded)?;
    let s = &loaded.scenario;
    println!(
        "ok: {} ({}: {} steps of {} s, road {}, controller {}, {} fault{})",
        path.display(),
        s.name,
        s.steps(),
        s.dt_s,
        s.road.kind.name(),
        s.controller.kind.name(),
        s.faults.len(),
        if s.faults.len() == 1 { "" } else { "s" }
    );
    Ok(())
}

fn cmd_compare(a: &CompareArgs) -> anyhow::Result<()> {
    let base = input::load(&a.scenario, &a.set, None)?;
    let kind = a.controller.unwrap_or(base.scenario.controller.kind);
    input::check_road(&base)?;
    let dir = output::run_dir(a.out.as_deref(), &base.scenario.name, "-compare")?;
    init_logging(Some(&dir))?;
    let seeds: Vec<u64> = (0..a.seeds)
        .map(|i| base.scenario.seed.wrapping_add(i))
        .collect();
    // One recording of the first seed, the two cars side by side for the viewer to overlay.
    let mut writer = if a.no_record {
        None
    } else {
        let sinks = emsus_logger::Sinks {
            file: Some(dir.join(RECORDING)),
            viewer: a.viewer,
        };
        let mut info = run_info(&base.scenario, kind, "compare");
        info.name = format!("{}: passive against {}", base.scenario.name, kind.name());
        Some(emsus_logger::Writer::spawn(
            emsus_logger::Recorder::create(&sinks, &info, &COMPARE_RUNS)?,
        )?)
    };
    let mut pairs = Vec::new();
    for (i, &seed) in seeds.iter().enumerate() {
        let mut loaded = base.clone();
        loaded.scenario.seed = seed;
        let road = input::road(&loaded)?;
        let first = i == 0;
        let passive = simulate_metrics(
            &loaded,
            &road,
            ControllerKind::Passive,
            writer.as_mut().filter(|_| first).map(|w| (w, 0)),
        )?;
        let active = simulate_metrics(
            &loaded,
            &road,
            kind,
            writer.as_mut().filter(|_| first).map(|w| (w, 1)),
        )?;
        pairs.push((passive, active));
    }
    if let Some(w) = writer {
        w.finish()?;
    }
    let cmp = Comparison::new(
        &base.scenario.name,
        kind.name(),
        base.scenario.road.kind,
        seeds,
        &pairs,
    );
    let table = cmp.table();
    output::write_json(&dir.join("compare.json"), &cmp)?;
    std::fs::write(dir.join("compare.txt"), &table)
        .with_context(|| format!("cannot write {}", dir.display()))?;
    print!("{table}");
    println!("wrote {}", dir.display());
    Ok(())
}

fn cmd_fuzzy_surface(table: SurfaceTable, points: Option<&Path>, step: f64) -> anyhow::Result<()> {
    let rules = table.rules();
    let pts: Vec<(f64, f64)> = match points {
        Some(path) => read_points(path)?,
        None => {
            if !(step.is_finite() && step > 0.0) {
                return Err(InputError(format!(
                    "error: --step must be a positive number, got {step}"
                ))
                .into());
            }
            let n = (6.0 / step).round() as i64;
            let axis: Vec<f64> = (0..=n).map(|i| -3.0 + 6.0 * i as f64 / n as f64).collect();
            axis.iter()
                .flat_map(|&e| axis.iter().map(move |&ec| (e, ec)))
                .collect()
        }
    };
    let mut out = String::from("e,ec,u\n");
    for (e, ec) in pts {
        out.push_str(&format!(
            "{e:.6},{ec:.6},{:.6}\n",
            fuzzy::infer(rules, e, ec)
        ));
    }
    print!("{out}");
    Ok(())
}

fn read_points(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError(format!(
            "error: cannot read points file {}: {e}",
            path.display()
        ))
    })?;
    let mut pts = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || (i == 0 && line.starts_with(|c: char| c.is_ascii_alphabetic())) {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Option<Vec<f64>> = fields
            .iter()
            .take(2)
            .map(|f| f.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect();
        match parsed {
            Some(v) if v.len() == 2 => pts.push((v[0], v[1])),
            _ => {
                return Err(InputError(format!(
                    "error: {}:{}: expected two finite numbers `e,ec`, found `{line}`",
                    path.display(),
                    i + 1
                ))
                .into());
            }
        }
    }
    Ok(pts)
}

#[derive(Serialize)]
struct Bench {
    scenario: String,
    controller: String,
    steps: u64,
    repeats: u32,
    in_process_steps_per_s: f64,
    in_process_steps_per_s_median: f64,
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
    /// `multi_process_with_logger` over `multi_process_steps_per_s`.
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

/// The median of `runs` multi-process runs of `sc` with `wait`, with or without the logger.
fn bench_multi(
    sc: &Scenario,
    wait: WaitStrategy,
    record: bool,
    runs: u32,
    kind: ControllerKind,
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
        let r = supervisor::run(sc, &dir, &opts, interrupt, |row| acc.add(row));
        let _ = std::fs::remove_dir_all(&dir);
        let r = r?;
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
    samples.sort_by(|a, b| a.steps_per_s.total_cmp(&b.steps_per_s));
    Ok(samples.swap_remove(samples.len() / 2))
}

fn cmd_bench(
    json: bool,
    scenario: Option<&Path>,
    repeats: u32,
    in_process_only: bool,
) -> anyhow::Result<()> {
    let loaded = match scenario {
        Some(path) => input::load(path, &[], None)?,
        None => parse_scenario(Path::new("scenarios/c-grade-road.toml"), C_GRADE_ROAD, &[])
            .map_err(|e| InputError(e.to_string()))?,
    };
    let s = &loaded.scenario;
    let kind = s.controller.kind;
    let setup = Instant::now();
    let road = input::road(&loaded)?;
    let setup_s = setup.elapsed().as_secs_f64();
    let mut rates = Vec::new();
    let mut steps = 0;
    for _ in 0..repeats.max(1) {
        let mut acc = MetricsAccumulator::new(s.dt_s);
        let start = Instant::now();
        steps = Simulation::new(s, &road, kind).run(|row| acc.add(row));
        let wall = start.elapsed().as_secs_f64();
        std::hint::black_box(acc.finish());
        rates.push(steps as f64 / wall.max(1e-9));
    }
    rates.sort_by(f64::total_cmp);
    let in_process = rates[rates.len() / 2];
    let mut by_wait = BTreeMap::new();
    let mut with_logger = None;
    if !in_process_only {
        let interrupt = supervisor::interrupt_flag()?;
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
        with_logger = Some(bench_multi(
            s,
            supervisor::default_wait(false),
            true,
            3,
            kind,
            &interrupt,
        )?);
    }
    let default_wait = supervisor::default_wait(false).name();
    let multi = by_wait.get(default_wait).map(|m| m.steps_per_s);
    let b = Bench {
        scenario: s.name.clone(),
        controller: kind.name().to_string(),
        steps,
        repeats: repeats.max(1),
        in_process_steps_per_s: rates[rates.len() - 1],
        in_process_steps_per_s_median: in_process,
        setup_s,
        multi_process_steps_per_s: multi,
        multi_process_plant_steps_per_s: by_wait.get(default_wait).map(|m| m.plant_steps_per_s),
        hop_latency_us: multi.map(|m| (1.0 / m - 1.0 / in_process) / 3.0 * 1e6),
        multi_process_by_wait: by_wait,
        logger_ratio: with_logger
            .as_ref()
            .zip(multi)
            .map(|(l, m)| l.steps_per_s / m),
        multi_process_with_logger: with_logger,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        println!(
            "{} ({}), {} steps: in-process {:.0} steps/s best of {}, {:.0} median; road set-up {:.3} s",
            b.scenario,
            b.controller,
            b.steps,
            b.in_process_steps_per_s,
            b.repeats,
            b.in_process_steps_per_s_median,
            b.setup_s
        );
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
        if let (Some(l), Some(ratio)) = (&b.multi_process_with_logger, b.logger_ratio) {
            println!(
                "multi-process with the logger ({default_wait}): {:.0} steps/s ({:.0} % of \
                 without), recording {:.1} MB per simulated minute, finished {:.0} ms after the \
                 last step",
                l.steps_per_s,
                ratio * 100.0,
                l.recording_bytes_per_sim_minute.unwrap_or(0.0) / 1e6,
                l.recording_finish_s.unwrap_or(0.0) * 1e3
            );
        }
    }
    Ok(())
}

fn cmd_modes(scenario: Option<&Path>) -> anyhow::Result<()> {
    let vehicle = match scenario {
        Some(path) => input::load(path, &[], None)?.scenario.vehicle,
        None => emsus_bus::scenario::VehicleParams::default(),
    };
    println!("{:<12} {:>10}", "mode", "f (Hz)");
    for m in emsus_plant::natural_modes(&vehicle) {
        println!("{:<12} {:>10.3}", format!("{:?}", m.shape), m.frequency_hz);
    }
    Ok(())
}
