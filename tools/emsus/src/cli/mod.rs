//! The command line: one definition (clap derive) of every command, resolved and run by one
//! module per command (`run`, `compare`, `bench`, `fault`, `tools` for the small ones).
//!
//! Exit codes: 0 success, 1 a failure of the run itself (for example a file that cannot be
//! written), 2 bad input (scenario, profile, points file or command line), with a message naming
//! the file, the line and the key.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use emsus_bus::WaitStrategy;
use emsus_controller::fuzzy::{self, RuleTable};
use emsus_types::Role;
use emsus_types::scenario::ControllerKind;

use emsus_run::input::InputError;
use emsus_supervisor::role::stepping_role;

mod bench;
mod compare;
mod fault;
mod fmu;
mod replay;
pub mod run;
mod sweep;
mod tools;
mod tune;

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
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
        repeats: u32,
        /// Use this controller instead of the scenario's (`python` needs --controller-script or
        /// the scenario's `controller.script`).
        #[arg(long)]
        controller: Option<ControllerKind>,
        /// Run this Python controller at every corner.
        #[arg(long, value_name = "FILE", conflicts_with = "controller_fmu")]
        controller_script: Option<PathBuf>,
        /// Run this controller FMU at every corner.
        #[arg(long, value_name = "FILE")]
        controller_fmu: Option<PathBuf>,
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
    /// Print the layout of every sample type on the bus (type name, size, alignment, fields), for
    /// roles written in other languages.
    Layout {
        /// As JSON.
        #[arg(long)]
        json: bool,
    },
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
    /// Feed a recorded run's controller inputs, step by step and without the bus, to a
    /// controller (the run's own, --controller KIND or --script FILE) and compare its commands
    /// with the recorded ones: exit 0 when identical, 1 when not.
    Replay(replay::ReplayArgs),
    /// Run a sweep: the product (or zip) of a base scenario's axes, in process on a pool of
    /// workers, resumable; runs.csv and summary.csv (mean, std, 95 % CI per group).
    Sweep(sweep::SweepArgs),
    /// Tune a controller's parameters (Nelder-Mead) for the least body acceleration with the tyre
    /// load and deflection held to the passive car's, on training seeds; report it on held-out
    /// test seeds; write tuned.toml, history.csv and history.png.
    Tune(tune::TuneArgs),
    /// FMI: `emsus fmu export SCENARIO --out car.fmu`, the car as an FMI 2.0 co-simulation FMU.
    #[command(subcommand)]
    Fmu(fmu::FmuCommand),
    /// Run one role of a run (started by the supervisor, or by hand with `--external`).
    #[command(hide = true)]
    Role(emsus_supervisor::role::RoleArgs),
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
    #[arg(long)]
    pub wait: Option<WaitStrategy>,
    /// Pace the steps to the wall clock and count missed deadlines.
    #[arg(long)]
    pub realtime: bool,
    /// Do not spawn this role; print its command line and wait for it (repeatable):
    /// road, plant, actuator or controller:FL (FR, RL, RR).
    #[arg(long, value_parser = stepping_role)]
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
    /// Use this controller instead of the scenario's (any `controller.kind`).
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// Run this Python controller at every corner (`controller.kind = "python"` with this
    /// `controller.script`).
    #[arg(long, value_name = "FILE", conflicts_with = "controller_fmu")]
    pub controller_script: Option<PathBuf>,
    /// Run this controller FMU (FMI 2.0 or 3.0 co-simulation) at every corner
    /// (`controller.kind = "fmu"` with this `controller.fmu`).
    #[arg(long, value_name = "FILE")]
    pub controller_fmu: Option<PathBuf>,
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
    /// Run directory (default runs/<scenario>-<UTC time>/). An existing one must be empty.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Empty an existing --out directory first.
    #[arg(long)]
    pub force: bool,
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
    #[arg(long)]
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
    /// Output directory (default runs/<scenario>-compare-<UTC time>/). An existing one must be
    /// empty.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Empty an existing --out directory first.
    #[arg(long)]
    pub force: bool,
    /// Also write report.html: the scenario, the table, the plots and how to reproduce it, in one
    /// self-contained page.
    #[arg(long)]
    pub report: bool,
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

/// Runs a parsed command line and maps failures to exit codes (see the module doc).
pub fn run(args: Args) -> ExitCode {
    // iceoryx2's own warnings (the default configuration it uses to clean up a node killed
    // before it wrote its details, say) are not the user's business; IOX2_LOG_LEVEL shows them.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    if matches!(
        args.command,
        Command::Layout { .. }
            | Command::FuzzySurface { .. }
            | Command::Modes { .. }
            | Command::Magnet(_)
            | Command::Replay(_)
    ) {
        quiet_on_closed_pipe();
    }
    let result = match args.command {
        Command::Run(a) => run::resolve(&a).and_then(emsus_supervisor::launch::execute),
        Command::Validate { scenario, set } => tools::validate(&scenario, &set),
        Command::Compare(a) => compare::run(&a),
        Command::FuzzySurface {
            table,
            points,
            step,
        } => tools::fuzzy_surface(table, points.as_deref(), step),
        Command::Bench {
            in_process,
            json,
            scenario,
            repeats,
            controller,
            controller_script,
            controller_fmu,
        } => bench::run(&bench::BenchArgs {
            json,
            scenario: scenario.as_deref(),
            repeats,
            in_process_only: in_process,
            controller,
            controller_script: controller_script.as_deref(),
            controller_fmu: controller_fmu.as_deref(),
        }),
        Command::Modes { scenario } => tools::modes(scenario.as_deref()),
        Command::Magnet(m) => tools::magnet(m),
        Command::Clean => tools::clean(),
        Command::Layout { json } => tools::layout(json),
        Command::Fault {
            run,
            target,
            kind,
            for_s,
        } => fault::run(&run, &target, &kind, for_s),
        Command::Replay(a) => replay::command(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::Tune(a) => tune::run(&a),
        Command::Fmu(c) => fmu::run(&c),
        Command::Role(a) => emsus_supervisor::role::run(&a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<emsus_run::Interrupted>() => {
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

/// Ends the process quietly, as Unix tools do, when what it prints into is closed (`emsus layout |
/// head`); Rust ignores SIGPIPE and the next print would panic. Only for commands that just
/// print: a run keeps going and reports a failed write as an error.
#[allow(unsafe_code)]
fn quiet_on_closed_pipe() {
    use nix::sys::signal::{SigHandler, Signal, signal};
    // SAFETY: restoring the default disposition installs no handler code, and nothing else in
    // this process has changed SIGPIPE's.
    let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
}
