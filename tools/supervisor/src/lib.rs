//! `emsus-supervisor`: launching a run ([`launch`]: in process or over the bus, with its outputs)
//! and the supervisor of a multi-process run: it creates every service of the run (roles only open
//! them), spawns each role as its own OS process, waits for all to be ready, starts the run,
//! collects `PlantState{k}` and `ActuatorOutput{k}` into the same rows as the in-process runner,
//! and at the end lets the roles go, removes every resource of the run and checks that none is
//! left.
//!
//! Signals: the supervisor owns Ctrl-C and SIGTERM (roles run in their own process group, so a
//! terminal's Ctrl-C reaches only the supervisor, and iceoryx2's own handlers are disabled
//! everywhere). On a request it stops collecting, kills the roles, cleans up and reports the run
//! as interrupted.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use emsus_bus::{self as bus, WaitStrategy};
use emsus_types::columns::StepRow;
use emsus_types::faults::Fault;
use emsus_types::{Role, Scenario};
use nix::sys::signal::{Signal, kill};
use serde::Serialize;

mod child;
pub mod clean;
pub mod fmu;
mod inject;
pub mod launch;
mod layout;
pub mod look;
mod progress;
pub mod protocol;
pub mod python;
mod requests;
pub mod role;
mod services;
mod spawn;
mod step;
mod summary;
mod watch;
mod watchdog;

pub use layout::{cpu_layout, default_wait, mates};
pub use requests::{Answer, REQUESTS_DIR, Request, ask, wait_for};
pub use spawn::ROLES_FILE;
pub use summary::{CommandCounts, Summary};

use inject::Injector;
use requests::Mailbox;
use watchdog::Watchdog;

use services::Services;
pub(crate) use spawn::write_resolved_scenario;
use spawn::{Spawn, new_run_id, spawn_roles, wait_for_exits, write_roles};
use step::{Parts, supervise};
use watch::Watch;

/// How to run the roles.
#[derive(Debug, Clone)]
pub struct Options {
    /// Wait strategy of every role and of the supervisor's collection.
    pub wait: WaitStrategy,
    /// Pace the steps to the wall clock.
    pub realtime: bool,
    /// Roles the user starts by hand.
    pub external: Vec<Role>,
    /// Longest wait for every role to be ready.
    pub ready_timeout: Duration,
    /// Longest wait for any one sample while stepping.
    pub sample_timeout: Duration,
    /// How long a live controller may hold the bus back before it counts as stalled.
    pub stall: Duration,
    /// Show a progress bar (on a terminal) or progress lines.
    pub progress: bool,
    /// Controller kind at every corner (`--controller`), else the scenario's own per corner.
    pub controller: Option<emsus_types::scenario::ControllerKind>,
    /// Pin roles to CPUs when there are fewer CPUs than critical-path roles.
    pub pin: bool,
    /// Where the logger role records the run; no logger when neither a file nor a viewer.
    pub record: emsus_logger::Sinks,
}

impl Options {
    fn logger(&self) -> bool {
        self.record.file.is_some() || self.record.viewer
    }
}

/// What a multi-process run reports besides its rows.
#[derive(Debug, Clone, Serialize)]
pub struct BusReport {
    /// The run's id.
    pub run_id: String,
    /// The iceoryx2 prefix of the run's resources.
    pub prefix: String,
    /// Wait strategy.
    pub wait: &'static str,
    /// From the first spawn to every role ready (s).
    pub startup_s: f64,
    /// Rows collected.
    pub rows: u64,
    /// From the start command to the last row (s). The supervisor collects every 5 ms, so this
    /// is as fine as that.
    pub stepping_s: f64,
    /// From the plant's first step to its last, by its own clock (s): the stepping without the
    /// supervisor's collection interval.
    pub plant_stepping_s: f64,
    /// Samples rejected for a wrong run id or step, per role (the supervisor included).
    pub rejected_samples: BTreeMap<String, u64>,
    /// Real-time figures, with `--realtime`.
    pub realtime: Option<RealtimeReport>,
    /// Stopped by Ctrl-C or SIGTERM.
    pub interrupted: bool,
    /// Resources of the run still in /dev/shm or the iceoryx2 root after clean-up (should be none).
    pub leftover_resources: Vec<String>,
    /// Why the run stopped before its end (a role it cannot go on without), after stepping began.
    pub failure: Option<String>,
    /// Roles that died while the run went on, with the step collected when they were seen gone.
    pub lost_roles: BTreeMap<String, u64>,
    /// How each of them ended: the exit and the last line of its log (for a Python controller
    /// that raised, the exception; the traceback is in that log).
    pub lost_role_ends: BTreeMap<String, String>,
    /// Plant states not delivered to a stalled controller (its corner was passive meanwhile).
    pub skipped_for_stalled: u64,
    /// Signals of the fault injector that failed (a kill, stop or continue), with the reason.
    pub signal_failures: Vec<String>,
    /// Roles found stopped by another process (not by a fault of this run) and continued.
    pub continued_stops: Vec<String>,
    /// What the logger recorded, when there was one (moved to the run's summary).
    #[serde(skip)]
    pub recording: Option<RecordingReport>,
    /// What each rear corner's preview did, from its controller's last status (moved to the
    /// run's summary).
    #[serde(skip)]
    pub preview: [Option<emsus_controller::PreviewCounts>; 4],
}

/// What the logger role did.
#[derive(Debug, Clone, Serialize, Default)]
pub struct RecordingReport {
    /// The `.rrd` file, if one was written.
    pub file: Option<String>,
    /// The file holds every step the run collected and was closed properly.
    pub complete: bool,
    /// The file was closed properly (its footer written): it decodes to its end.
    pub closed: bool,
    /// The logger process died; the run went on without it.
    pub logger_died: bool,
    /// Frames the file holds (one per step).
    pub frames: u64,
    /// Frames dropped because the writer fell behind (only with `--realtime`).
    pub dropped: u64,
    /// From the last step to the logger's report of a finished file (s).
    pub finish_s: f64,
    /// Size of the file (bytes).
    pub bytes: u64,
}

/// Real-time pacing results.
#[derive(Debug, Clone, Serialize)]
pub struct RealtimeReport {
    /// The stepping roles ran under SCHED_FIFO.
    pub sched_fifo: bool,
    /// Steps whose force arrived after the next step's start.
    pub deadline_misses: u64,
    /// 99th percentile of step latency (s).
    pub latency_p99_s: f64,
    /// Largest step latency (s).
    pub latency_max_s: f64,
}

impl RecordingReport {
    /// What the file of `sinks` holds after a run that collected `rows` rows: the logger's own
    /// account when it sent one (`done`), else what the file decodes to (a logger that was
    /// killed, stuck or stopped before it could report).
    pub fn of_logger(
        sinks: &emsus_logger::Sinks,
        done: Option<&emsus_types::samples::RoleStatus>,
        rows: u64,
    ) -> Self {
        let file = sinks.file.as_ref();
        let mut r = Self {
            file: file.map(|f| f.display().to_string()),
            bytes: file
                .and_then(|f| std::fs::metadata(f).ok())
                .map_or(0, |m| m.len()),
            ..Self::default()
        };
        match (done, file) {
            (Some(s), _) => {
                r.closed = true;
                r.frames = s.handled;
                r.dropped = s.dropped;
            }
            (None, Some(f)) => match emsus_logger::read(f) {
                Ok(rec) => {
                    r.closed = rec.closed;
                    r.frames = rec.frames();
                }
                Err(e) => tracing::warn!("the recording does not decode: {e}"),
            },
            (None, None) => {}
        }
        r.complete = r.closed && r.frames + r.dropped >= rows;
        r
    }
}

/// Ctrl-C and SIGTERM set this flag (installed once per process).
pub fn interrupt_flag() -> anyhow::Result<Arc<AtomicBool>> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    if let Some(f) = FLAG.get() {
        return Ok(f.clone());
    }
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || f.store(true, Ordering::SeqCst))
        .context("cannot install the Ctrl-C handler")?;
    Ok(FLAG.get_or_init(|| flag).clone())
}

/// What a run hands its caller while it goes on.
pub trait Collector {
    /// The row of a step, in step order.
    fn row(&mut self, row: &StepRow);
    /// A fault injected by hand (`emsus fault`), active from its `start_step`, told before that
    /// step's row.
    fn manual_fault(&mut self, _fault: &Fault) {}
}

impl<F: FnMut(&StepRow)> Collector for F {
    fn row(&mut self, row: &StepRow) {
        self(row);
    }
}

/// Runs `scenario` (already resolved: seed, controller) over the bus, handing each row and each
/// fault injected by hand to `sink`. `dir` is the run directory (the roles' scenario copy, logs
/// and the mailbox of `emsus fault` go there).
pub fn run(
    scenario: &Scenario,
    dir: &Path,
    opts: &Options,
    interrupt: &AtomicBool,
    sink: &mut impl Collector,
) -> anyhow::Result<BusReport> {
    let run_id = new_run_id();
    let prefix = bus::run_prefix(run_id);
    let span = tracing::info_span!("supervisor", run_id = %format!("{run_id:016x}"));
    let _guard = span.enter();
    clean::clean_dead_runs();

    let scenario_path = dir.join("scenario.toml");
    write_resolved_scenario(scenario, &scenario_path)?;
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display()))?;
    let mut mailbox = Mailbox::create(dir)?;
    let mut injector = Injector::new(scenario, opts.sample_timeout);

    let config = bus::run_config(&prefix)?;
    // Owner-only from its birth: iceoryx2 would create it open to every user of the machine.
    let segment = bus::create_domain_segment(&prefix)?;
    let mut report = BusReport {
        run_id: format!("{run_id:016x}"),
        prefix: prefix.clone(),
        wait: opts.wait.name(),
        startup_s: 0.0,
        rows: 0,
        stepping_s: 0.0,
        plant_stepping_s: 0.0,
        rejected_samples: BTreeMap::new(),
        realtime: None,
        interrupted: false,
        leftover_resources: Vec::new(),
        lost_roles: BTreeMap::new(),
        lost_role_ends: BTreeMap::new(),
        skipped_for_stalled: 0,
        signal_failures: Vec::new(),
        continued_stops: Vec::new(),
        failure: None,
        recording: None,
        preview: [None; 4],
    };
    let result = {
        // What the roles will read: the copy, its profile path made absolute.
        let scenario_hash = emsus_run::input::load(&scenario_path, &[], None)?
            .scenario
            .fingerprint(opts.controller);
        let mut services = Services::create(&config, run_id, scenario_hash)?;
        let spawn = Spawn {
            run_id,
            prefix: &prefix,
            scenario,
            scenario_path: &scenario_path,
            scenario_hash,
            dir,
        };
        let (children, exits) = spawn_roles(&spawn, &logs, opts)?;
        write_roles(dir, run_id, &prefix, &children)?;
        let watch = Watch {
            children: &children,
            exits: &exits,
            interrupt,
            prefix: &prefix,
            with_logger: opts.logger(),
            with_sensor: spawn::with_sensor(scenario, opts),
            lost: std::cell::RefCell::new(BTreeMap::new()),
            ends: std::cell::RefCell::new(BTreeMap::new()),
            step: std::cell::Cell::new(0),
        };
        let watchdog = Watchdog::spawn(
            children.iter().map(|c| (c.role, c.pid)).collect(),
            injector.held(),
        );
        let parts = Parts {
            services: &mut services,
            watch: &watch,
            injector: &mut injector,
            mailbox: &mut mailbox,
        };
        let outcome = supervise(scenario, parts, opts, &mut report, sink);
        let mut gone: Vec<Role> = watch.lost.borrow().keys().copied().collect();
        if outcome.is_err() || report.interrupted {
            gone.extend(end_early(&injector, &watch, report.startup_s > 0.0));
        }
        // Nothing stays stopped, whichever way the run ended.
        report.signal_failures = injector.finish();
        wait_for_exits(&children, &exits, &gone, Duration::from_secs(10));
        report.continued_stops = watchdog.finish();
        for p in mailbox.take(true) {
            p.answer(
                false,
                "the run ended before the fault could be injected".into(),
            );
        }
        if opts.logger() && report.recording.is_none() {
            // Stopped early: the logger closed what it had and said so, unless it was lost.
            let done = services.logger_done()?;
            let r = RecordingReport::of_logger(&opts.record, done.as_ref(), report.rows);
            report.recording = Some(r);
        }
        if let Some(r) = report.recording.as_mut() {
            r.logger_died |= watch.logger_died();
        }
        report.lost_roles = watch
            .lost
            .borrow()
            .iter()
            .map(|(r, k)| (r.to_string(), *k))
            .collect();
        report.lost_role_ends = watch
            .ends
            .borrow()
            .iter()
            .map(|(r, e)| (r.to_string(), e.clone()))
            .collect();
        outcome
    };
    // Every port and service of the supervisor is dropped here; remove what dead roles left,
    // and the segment once this run no longer holds it.
    drop(segment);
    // A role killed in the middle of making a port may be reaped a moment after the others (its
    // process, seen alive, keeps the files it made from being removed by hand): look again until
    // nothing of the run is left, for a second at most.
    let until = Instant::now() + Duration::from_secs(1);
    loop {
        clean::clean_prefix(&prefix);
        report.leftover_resources = clean::resources_of(&prefix);
        if report.leftover_resources.is_empty() || Instant::now() >= until {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    if !report.leftover_resources.is_empty() {
        tracing::warn!(left = ?report.leftover_resources, "resources of the run were left behind");
    }
    match result {
        // Once stepping has begun, the rows so far are the run's outputs: the caller writes them
        // and then reports the failure.
        Err(e) if report.startup_s > 0.0 => {
            report.failure = Some(format!("{e:#}"));
            Ok(report)
        }
        other => other.map(|()| report),
    }
}

/// Ends a run that stops early: the logger first, asked to close its recording (SIGTERM) while
/// the stepping roles are held stopped, so that it takes the samples they sent and no others; then
/// the stepping roles (SIGKILL ends a stopped process too). Before the start (`stepping` false)
/// there is nothing to take and a role may be in the middle of making its ports: all at once.
/// The roles seen exiting meanwhile.
fn end_early(injector: &Injector, watch: &Watch, stepping: bool) -> Vec<Role> {
    let mut exited = Vec::new();
    if !stepping {
        for c in watch.children {
            let signal = match c.role {
                Role::Logger => Signal::SIGTERM,
                _ => Signal::SIGKILL,
            };
            let _ = kill(c.pid, signal);
        }
        return exited;
    }
    injector.freeze(watch);
    if watch.logger_alive()
        && let Some(pid) = watch.pid_of(Role::Logger)
    {
        // A logger held by a stop fault could not act on the signal.
        injector.release(pid, Role::Logger);
        let _ = kill(pid, Signal::SIGTERM);
        let until = Instant::now() + LOGGER_FINISH_TIMEOUT;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match watch.exits.recv_timeout(left) {
                Ok(exit) => {
                    exited.push(exit.role);
                    if exit.role == Role::Logger {
                        break;
                    }
                }
                Err(_) => break,
            }
        }
    }
    for c in watch.children.iter().filter(|c| c.role != Role::Logger) {
        if !exited.contains(&c.role) {
            let _ = kill(c.pid, Signal::SIGKILL);
        }
    }
    exited
}

/// Steps between two looks at the roles' exits while samples flow.
const EXIT_CHECK_STEPS: u64 = 256;

/// How long a `stop` fault holds its process, in wall time: its length in sim time (to the end of
/// the run without `until_s`). As fast as possible the bus waits for the stopped role, so sim time
/// stands still meanwhile and cannot time it.
pub fn stop_duration(f: &Fault, dt_s: f64) -> Duration {
    let steps = f.end_step.map_or(u64::MAX, |e| e - f.start_step);
    Duration::from_secs_f64((steps as f64 * dt_s).min(STOP_LIMIT.as_secs_f64()))
}

/// How long a live controller may hold the bus back before it counts as stalled, by default:
/// long against any scheduling hiccup of a loaded machine (so that an undisturbed run stays
/// deterministic), short against a stop.
pub const DEFAULT_STALL: Duration = Duration::from_millis(200);

/// The stall limit of a run: `ms` if given, else five steps of wall time when paced (a command
/// later than that has missed five deadlines), else [`DEFAULT_STALL`].
pub fn stall_limit(ms: Option<f64>, realtime: bool, dt_s: f64) -> Duration {
    match ms {
        Some(ms) => Duration::from_secs_f64(ms / 1000.0),
        None if realtime => Duration::from_secs_f64(5.0 * dt_s),
        None => DEFAULT_STALL,
    }
}

/// The longest stop: beyond it the roles' sample deadline would end the run.
pub const STOP_LIMIT: Duration = Duration::from_secs(60);

/// Longest wait for the logger to close its recording after the last step.
const LOGGER_FINISH_TIMEOUT: Duration = Duration::from_secs(60);
