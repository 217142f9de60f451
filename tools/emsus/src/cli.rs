//! The command line: one definition (clap derive) and the commands it resolves to.
//!
//! Exit codes: 0 success, 1 a failure of the run itself (for example a file that cannot be
//! written), 2 bad input (scenario, profile, points file or command line), with a message naming
//! the file, the line and the key.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use emsus_bus::scenario::ControllerKind;
use emsus_bus::{LoadedScenario, parse_scenario};
use emsus_controller::fuzzy::{self, RuleTable};
use emsus_road::Road;
use serde::Serialize;

use crate::compare::Comparison;
use crate::input::{self, InputError};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::output::{self, CsvWriter, Summary};
use crate::runner::Simulation;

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
    /// Measure stepping speed.
    Bench {
        /// Measure the in-process loop (the only runner of this version).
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
}

/// Arguments of `emsus run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The scenario file.
    pub scenario: PathBuf,
    /// Run every part in this process, in one thread (the only runner of this version).
    #[arg(long)]
    pub in_process: bool,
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

fn parse_controller(s: &str) -> Result<ControllerKind, String> {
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
            in_process: _,
            json,
            scenario,
            repeats,
        } => cmd_bench(json, scenario.as_deref(), repeats),
        Command::Modes { scenario } => cmd_modes(scenario.as_deref()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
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

/// Logs go to stderr (warnings, or `RUST_LOG`) and, for a run, to `emsus.log` in its directory.
fn init_logging(dir: Option<&Path>) -> anyhow::Result<()> {
    use tracing_subscriber::prelude::*;
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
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

/// One run's result.
struct RunResult {
    metrics: Metrics,
    steps: u64,
    wall_s: f64,
}

/// Steps a loaded scenario in process with `kind` controllers; rows also go to `csv` if given.
fn simulate(
    loaded: &LoadedScenario,
    road: &Road,
    kind: ControllerKind,
    mut csv: Option<&mut CsvWriter>,
) -> anyhow::Result<RunResult> {
    let s = &loaded.scenario;
    let mut acc = MetricsAccumulator::new(s.dt_s);
    let mut write_error = None;
    let start = Instant::now();
    let steps = Simulation::new(s, road, kind).run(|row| {
        acc.add(row);
        if let Some(w) = csv.as_deref_mut()
            && write_error.is_none()
            && let Err(e) = w.write(row)
        {
            write_error = Some(e);
        }
    });
    let wall_s = start.elapsed().as_secs_f64();
    if let Some(e) = write_error {
        return Err(e);
    }
    Ok(RunResult {
        metrics: acc.finish(),
        steps,
        wall_s,
    })
}

fn cmd_run(a: &RunArgs) -> anyhow::Result<()> {
    let loaded = input::load(&a.scenario, &a.set, a.seed)?;
    let s = &loaded.scenario;
    let kind = a.controller.unwrap_or(s.controller.kind);
    // Every input problem (the profile file too) is found before anything is written.
    let road = input::road(&loaded)?;
    let dir = output::run_dir(a.out.as_deref(), &s.name, "")?;
    init_logging(Some(&dir))?;
    let span =
        tracing::info_span!("run", scenario = %s.name, seed = s.seed, controller = kind.name());
    let _guard = span.enter();
    tracing::info!(dir = %dir.display(), "in-process run");
    if !s.faults.is_empty() {
        tracing::warn!(
            count = s.faults.len(),
            "scheduled faults are validated but not applied by this version"
        );
    }
    let mut csv = if a.csv {
        Some(CsvWriter::create(&dir)?)
    } else {
        None
    };
    let r = simulate(&loaded, &road, kind, csv.as_mut())?;
    if let Some(w) = csv {
        w.finish()?;
    }
    let summary = Summary {
        scenario: s.name.clone(),
        scenario_file: a.scenario.display().to_string(),
        seed: s.seed,
        controller: kind.name().to_string(),
        emsus_version: env!("CARGO_PKG_VERSION"),
        mode: "in-process",
        steps: r.steps,
        dt_s: s.dt_s,
        duration_s: s.duration_s,
        wall_s: r.wall_s,
        steps_per_s: r.steps as f64 / r.wall_s.max(1e-9),
        faults_not_applied: s.faults.len(),
        metrics: r.metrics,
    };
    output::write_json(&dir.join("summary.json"), &summary)?;
    println!(
        "{} ({}, seed {}, {} steps of {} s, in-process, {:.0} steps/s)",
        s.name,
        kind.name(),
        s.seed,
        summary.steps,
        s.dt_s,
        summary.steps_per_s
    );
    print!("{}", output::metrics_table(&summary.metrics));
    println!("wrote {}", dir.display());
    tracing::info!(steps = summary.steps, wall_s = summary.wall_s, "done");
    Ok(())
}

fn cmd_validate(path: &Path, set: &[String]) -> anyhow::Result<()> {
    let loaded = input::load(path, set, None)?;
    input::road(&loaded)?;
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
    input::road(&base)?;
    let dir = output::run_dir(a.out.as_deref(), &base.scenario.name, "-compare")?;
    init_logging(Some(&dir))?;
    let seeds: Vec<u64> = (0..a.seeds)
        .map(|i| base.scenario.seed.wrapping_add(i))
        .collect();
    let mut pairs = Vec::new();
    for &seed in &seeds {
        let mut loaded = base.clone();
        loaded.scenario.seed = seed;
        let road = input::road(&loaded)?;
        let passive = simulate(&loaded, &road, ControllerKind::Passive, None)?;
        let active = simulate(&loaded, &road, kind, None)?;
        pairs.push((passive.metrics, active.metrics));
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
}

fn cmd_bench(json: bool, scenario: Option<&Path>, repeats: u32) -> anyhow::Result<()> {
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
    let b = Bench {
        scenario: s.name.clone(),
        controller: kind.name().to_string(),
        steps,
        repeats: repeats.max(1),
        in_process_steps_per_s: rates[rates.len() - 1],
        in_process_steps_per_s_median: rates[rates.len() / 2],
        setup_s,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        println!(
            "{} ({}), {} steps x {}: in-process {:.0} steps/s best, {:.0} median; road set-up {:.3} s",
            b.scenario,
            b.controller,
            b.steps,
            b.repeats,
            b.in_process_steps_per_s,
            b.in_process_steps_per_s_median,
            b.setup_s
        );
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
