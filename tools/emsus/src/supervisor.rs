//! The supervisor of a multi-process run: it creates every service of the run (roles only open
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
use std::fs::File;
use std::io::IsTerminal as _;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, anyhow, bail};
use crossbeam_channel::{Receiver, bounded};
use emsus_bus::bus::{self, BusError, Inbox, RunId, WaitStrategy, topics};
use emsus_bus::samples::{
    ActuatorOutput, Control, ControlCommand, PlantState, RoleState, RoleStatus,
};
use emsus_bus::{Corner, Role, Scenario};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use serde::Serialize;

use emsus_bus::faults::{self, Fault, Kind, Target};

use crate::clean;
use crate::runner::StepRow;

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
    /// Controller kind at every corner.
    pub controller: emsus_bus::scenario::ControllerKind,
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

/// The CPU of each role when the machine has fewer CPUs than the six roles on the critical path
/// (plant, four controllers, actuator), else none.
///
/// Measured on two cores (`emsus bench`): yielding processes that share a core take turns, and
/// the pipeline runs best with the plant and two controllers on one core and the actuator and the
/// other two on the other: about 40 000 steps/s against 35 000 unpinned. A round robin over
/// plant, actuator, FL, RL, FR, RR gives exactly that; the road and the logger, off the critical
/// path, go on the last CPU (on two cores the actuator's): with the logger recording, 43 300
/// steps/s there against 41 100 to 42 600 unpinned and 41 200 to 42 900 beside the plant.
pub fn cpu_layout(pin: bool) -> BTreeMap<Role, usize> {
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let order = [
        Role::Plant,
        Role::Actuator,
        Role::Controller(Corner::FrontLeft),
        Role::Controller(Corner::RearLeft),
        Role::Controller(Corner::FrontRight),
        Role::Controller(Corner::RearRight),
    ];
    if !pin || cpus >= order.len() || cpus < 2 {
        return BTreeMap::new();
    }
    let mut layout: BTreeMap<Role, usize> = order
        .iter()
        .enumerate()
        .map(|(i, r)| (*r, i % cpus))
        .collect();
    layout.insert(Role::Road, cpus - 1);
    layout.insert(Role::Logger, cpus - 1);
    layout
}

/// The other critical-path roles pinned to the same CPU as `role` (see
/// [`emsus_bus::role::spin_rule`]). The road and the logger, off the critical path and asleep
/// between polls, are not: the scheduler lets them in when they wake.
pub fn mates(layout: &BTreeMap<Role, usize>, role: Role) -> Vec<Role> {
    let critical = |r: &Role| !matches!(r, Role::Road | Role::Logger);
    let Some(cpu) = layout.get(&role).filter(|_| critical(&role)) else {
        return Vec::new();
    };
    layout
        .iter()
        .filter(|&(r, c)| c == cpu && *r != role && critical(r))
        .map(|(r, _)| *r)
        .collect()
}

/// The wait strategy of a run without `--wait`: yield as fast as possible, hybrid when paced.
///
/// Measured with `emsus bench` on two cores: yield is the fastest (about 55 000 steps/s against
/// 50 000 for hybrid, whose publishers also notify an event service after every send, for
/// subscribers that may be asleep). A paced run waits most of each step for the wall clock, so
/// there the roles should sleep, not poll: hybrid yields for 200 us, then blocks.
pub fn default_wait(realtime: bool) -> WaitStrategy {
    if realtime {
        WaitStrategy::Hybrid
    } else {
        WaitStrategy::Yield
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
    /// Plant states not delivered to a stalled controller (its corner was passive meanwhile).
    pub skipped_for_stalled: u64,
    /// What the logger recorded, when there was one (moved to the run's summary).
    #[serde(skip)]
    pub recording: Option<RecordingReport>,
}

/// What the logger role did.
#[derive(Debug, Clone, Serialize, Default)]
pub struct RecordingReport {
    /// The `.rrd` file, if one was written.
    pub file: Option<String>,
    /// The logger reported a complete recording.
    pub complete: bool,
    /// The logger process died; the run went on without it.
    pub logger_died: bool,
    /// Frames recorded (one per step).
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
    /// The file of `sinks` and its size now; nothing else known yet.
    fn of_file(sinks: &emsus_logger::Sinks) -> Self {
        Self {
            file: sinks.file.as_ref().map(|f| f.display().to_string()),
            bytes: sinks
                .file
                .as_ref()
                .and_then(|f| std::fs::metadata(f).ok())
                .map_or(0, |m| m.len()),
            ..Self::default()
        }
    }
}

/// A spawned role.
struct Child {
    role: Role,
    pid: Pid,
    log: PathBuf,
}

/// An exit of a role, from its watcher thread.
struct Exit {
    role: Role,
    status: std::io::Result<ExitStatus>,
}

/// What the run becomes without `role`, if it can go on: controllers, the actuator and the
/// logger can be lost; the road and the plant cannot.
fn survivable(role: Role) -> Option<&'static str> {
    match role {
        Role::Controller(_) => Some("its corner gets zero current (a passive strut)"),
        Role::Actuator => Some("no actuator force at any corner (passive struts)"),
        Role::Logger => Some("the recording stops here"),
        Role::Road | Role::Plant => None,
    }
}

/// What the supervisor watches while it waits: its children's exits and the interrupt flag.
struct Watch<'a> {
    children: &'a [Child],
    exits: &'a Receiver<Exit>,
    interrupt: &'a AtomicBool,
    prefix: &'a str,
    /// The logger was spawned.
    with_logger: bool,
    /// Roles that died and that the run goes on without (controllers, actuator, logger), with the
    /// step the supervisor had collected when it saw them go.
    lost: std::cell::RefCell<BTreeMap<Role, u64>>,
    /// The last step collected.
    step: std::cell::Cell<u64>,
}

impl Watch<'_> {
    fn interrupted(&self) -> bool {
        self.interrupt.load(Ordering::SeqCst)
    }

    /// The roles whose states the supervisor waits for: the stepping ones and the logger, less
    /// those lost.
    fn expected(&self) -> Vec<Role> {
        let mut roles = self.stepping();
        if self.logger_alive() {
            roles.push(Role::Logger);
        }
        roles
    }

    /// The stepping roles still there.
    fn stepping(&self) -> Vec<Role> {
        let lost = self.lost.borrow();
        Role::STEPPING
            .into_iter()
            .filter(|r| !lost.contains_key(r))
            .collect()
    }

    fn logger_alive(&self) -> bool {
        self.with_logger && !self.lost.borrow().contains_key(&Role::Logger)
    }

    fn logger_died(&self) -> bool {
        self.lost.borrow().contains_key(&Role::Logger)
    }

    fn pid_of(&self, role: Role) -> Option<Pid> {
        self.children.iter().find(|c| c.role == role).map(|c| c.pid)
    }

    fn log_of(&self, role: Role) -> PathBuf {
        self.children
            .iter()
            .find(|c| c.role == role)
            .map(|c| c.log.clone())
            .unwrap_or_default()
    }

    /// Fails with the role's name and log tail if a role has exited (unless it is in `done`).
    /// A logger that dies is reported and left behind: the run goes on without a recording.
    fn check_exits(&self, done: &BTreeMap<Role, RoleStatus>) -> anyhow::Result<()> {
        while let Ok(exit) = self.exits.try_recv() {
            let ok = matches!(&exit.status, Ok(s) if s.success());
            if ok && done.contains_key(&exit.role) {
                continue;
            }
            let log = self.log_of(exit.role);
            let how = match exit.status {
                Ok(s) => s.to_string(),
                Err(e) => e.to_string(),
            };
            if let Some(consequence) = survivable(exit.role) {
                self.lost.borrow_mut().insert(exit.role, self.step.get());
                eprintln!(
                    "warning: the {} ended ({how}) at about step {}; the run goes on: {consequence}; \
                     last lines of {}:\n{}",
                    exit.role,
                    self.step.get(),
                    log.display(),
                    tail(&log, 6)
                );
                tracing::info!(role = %exit.role, %how, "role lost; the run goes on");
                // Its subscriptions would hold the publishers back once full: release them.
                clean::clean_prefix(self.prefix);
                continue;
            }
            bail!(
                "role {} ended ({how}) before the run did; last lines of {}:\n{}",
                exit.role,
                log.display(),
                tail(&log, 12)
            );
        }
        Ok(())
    }
}

fn new_run_id() -> RunId {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut x = nanos ^ (u64::from(std::process::id()) << 40);
    // SplitMix64's finaliser: nearby times and pids give unrelated ids.
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The command line that starts `role` for this run.
fn role_args(role: Role, run_id: RunId, scenario: &Path, opts: &Options) -> Vec<String> {
    let mut args = vec!["role".to_string(), role.command().to_string()];
    if let Role::Controller(c) = role {
        args.extend([
            "--corner".to_string(),
            c.name().to_string(),
            "--controller".to_string(),
            opts.controller.name().to_string(),
        ]);
    }
    args.extend([
        "--run-id".to_string(),
        format!("{run_id:016x}"),
        "--scenario".to_string(),
        scenario.display().to_string(),
        "--wait".to_string(),
        opts.wait.name().to_string(),
        "--sample-timeout-ms".to_string(),
        opts.sample_timeout.as_millis().to_string(),
        "--stall-us".to_string(),
        opts.stall.as_micros().to_string(),
    ]);
    if role == Role::Logger {
        args.extend([
            "--controller".to_string(),
            opts.controller.name().to_string(),
        ]);
        if let Some(file) = &opts.record.file {
            args.extend(["--record".to_string(), file.display().to_string()]);
        }
        if opts.record.viewer {
            args.push("--viewer".to_string());
        }
    }
    let layout = cpu_layout(opts.pin);
    if let Some(cpu) = layout.get(&role) {
        args.extend(["--cpu".to_string(), cpu.to_string()]);
    }
    let beside = mates(&layout, role);
    if !beside.is_empty() {
        let names: Vec<String> = beside.iter().map(|r| r.to_string()).collect();
        args.extend(["--mates".to_string(), names.join(",")]);
    }
    args
}

/// The last lines of a log, for error messages.
fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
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

/// Runs `scenario` (already resolved: seed, controller) over the bus, handing each row to
/// `on_row`. `dir` is the run directory (the roles' scenario copy and logs go there).
pub fn run(
    scenario: &Scenario,
    dir: &Path,
    opts: &Options,
    interrupt: &AtomicBool,
    mut on_row: impl FnMut(&StepRow),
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

    let config = bus::run_config(&prefix)?;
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
        skipped_for_stalled: 0,
        failure: None,
        recording: None,
    };
    let result = {
        let mut services = Services::create(&config, run_id)?;
        let (children, exits) = spawn_roles(run_id, &scenario_path, &logs, opts)?;
        write_roles(dir, run_id, &prefix, &children)?;
        let watch = Watch {
            children: &children,
            exits: &exits,
            interrupt,
            prefix: &prefix,
            with_logger: opts.logger(),
            lost: std::cell::RefCell::new(BTreeMap::new()),
            step: std::cell::Cell::new(0),
        };
        let outcome = supervise(
            scenario,
            &mut services,
            &watch,
            opts,
            &mut report,
            &mut on_row,
        );
        if outcome.is_err() || report.interrupted {
            // The stepping roles stop at once; the logger is asked to close its recording.
            for c in &children {
                let signal = if c.role == Role::Logger {
                    Signal::SIGTERM
                } else {
                    Signal::SIGKILL
                };
                let _ = kill(c.pid, signal);
            }
        }
        let gone: Vec<Role> = watch.lost.borrow().keys().copied().collect();
        wait_for_exits(&children, &exits, &gone, Duration::from_secs(10));
        if opts.logger() && report.recording.is_none() {
            // Stopped early: the logger closed what it had.
            report.recording = Some(RecordingReport::of_file(&opts.record));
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
        outcome
    };
    // Every port and service of the supervisor is dropped here; remove what dead roles left.
    clean::clean_prefix(&prefix);
    report.leftover_resources = clean::resources_of(&prefix);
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

/// The file of a running run that names its processes, for `emsus fault`.
pub const ROLES_FILE: &str = "roles.json";

/// Writes `roles.json`: the run id, the prefix and every spawned role's pid.
fn write_roles(dir: &Path, run_id: RunId, prefix: &str, children: &[Child]) -> anyhow::Result<()> {
    let pids: BTreeMap<String, i32> = children
        .iter()
        .map(|c| (c.role.to_string(), c.pid.as_raw()))
        .collect();
    let doc = serde_json::json!({
        "run_id": format!("{run_id:016x}"),
        "prefix": prefix,
        "supervisor_pid": std::process::id(),
        "pids": pids,
    });
    let path = dir.join(ROLES_FILE);
    std::fs::write(&path, format!("{doc:#}\n"))
        .with_context(|| format!("cannot write {}", path.display()))
}

fn write_resolved_scenario(scenario: &Scenario, path: &Path) -> anyhow::Result<()> {
    let mut s = scenario.clone();
    if let Some(file) = &s.road.file {
        // The copy lives in the run directory: make the profile path independent of it.
        s.road.file = Some(
            std::fs::canonicalize(file)
                .with_context(|| format!("cannot resolve {}", file.display()))?,
        );
    }
    let text = toml::to_string(&s).context("cannot write the resolved scenario")?;
    let back = emsus_bus::parse_scenario(path, &text, &[])
        .map_err(|e| anyhow!("the resolved scenario does not read back: {e}"))?;
    if back.scenario != s {
        bail!("the resolved scenario does not read back identically");
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Every service of the run, owned by the supervisor, and its own ports.
struct Services {
    _node: iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    _topics: Vec<Box<dyn std::any::Any>>,
    states: Inbox<PlantState>,
    outputs: Inbox<ActuatorOutput>,
    status: Inbox<RoleStatus>,
    control: bus::Outbox<Control>,
    run_id: RunId,
}

impl Services {
    fn create(config: &iceoryx2::prelude::Config, run_id: RunId) -> Result<Self, BusError> {
        let node = bus::node(config, "supervisor")?;
        let mut held: Vec<Box<dyn std::any::Any>> = vec![
            Box::new(topics::road().create(&node)?),
            Box::new(topics::plant_state().create(&node)?),
            Box::new(topics::actuator_output().create(&node)?),
            Box::new(topics::status().create(&node)?),
            Box::new(topics::control().create(&node)?),
            Box::new(bus::Progress::of(Role::Actuator).create(&node)?),
        ];
        for c in Corner::ALL {
            held.push(Box::new(topics::current_command(c).create(&node)?));
            held.push(Box::new(
                bus::Progress::of(Role::Controller(c)).create(&node)?,
            ));
        }
        // Off the critical path: the supervisor drains its buffers on an interval.
        let states = topics::plant_state().subscriber(
            &node,
            topics::COLLECTOR_BUFFER,
            run_id,
            WaitStrategy::Interval,
        )?;
        let outputs = topics::actuator_output().subscriber(
            &node,
            topics::COLLECTOR_BUFFER,
            run_id,
            WaitStrategy::Interval,
        )?;
        let status = topics::status().subscriber(&node, 256, run_id, WaitStrategy::Block)?;
        let control = topics::control().publisher(&node, true)?;
        Ok(Self {
            _node: node,
            _topics: held,
            states,
            outputs,
            status,
            control,
            run_id,
        })
    }

    fn send(&self, command: ControlCommand, realtime_start_ns: u64) -> Result<(), BusError> {
        self.control.send(Control {
            run_id: self.run_id,
            step: 0,
            command: command as u32,
            reserved: 0,
            realtime_start_ns,
        })
    }
}

/// SCHED_FIFO priority of the stepping roles with `--realtime`.
const FIFO_PRIORITY: &str = "10";

/// Whether the stepping roles run under SCHED_FIFO: with `--realtime`, a wait strategy that
/// sleeps (a FIFO process that only yields would starve everything else on its core), and where
/// the system allows it. Measured on two cores, 60 s at 1 kHz: 92 missed deadlines and a 3.5 ms
/// worst step without it, none and 0.7 ms with it.
fn fifo_wanted(opts: &Options) -> bool {
    static AVAILABLE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    opts.realtime
        && opts.wait.may_block()
        && *AVAILABLE.get_or_init(|| {
            let ok = Command::new("chrt")
                .args(["-f", FIFO_PRIORITY, "true"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if !ok {
                tracing::warn!(
                    "SCHED_FIFO is not available (chrt failed): real-time deadlines may be missed"
                );
            }
            ok
        })
}

fn spawn_roles(
    run_id: RunId,
    scenario: &Path,
    logs: &Path,
    opts: &Options,
) -> anyhow::Result<(Vec<Child>, Receiver<Exit>)> {
    let exe = std::env::current_exe().context("cannot find the emsus executable")?;
    let fifo = fifo_wanted(opts);
    let (tx, rx) = bounded::<Exit>(16);
    let mut children = Vec::new();
    let logger = opts.logger().then_some(Role::Logger);
    for role in Role::STEPPING.into_iter().chain(logger) {
        let args = role_args(role, run_id, scenario, opts);
        if opts.external.contains(&role) {
            println!(
                "start {role} yourself, within {} s:\n  {} {}",
                opts.ready_timeout.as_secs(),
                exe.display(),
                args.join(" ")
            );
            continue;
        }
        let log = logs.join(format!("{}.log", role.to_string().replace(':', "-")));
        let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        let err = out.try_clone()?;
        // The logger is off the critical path: it never runs under SCHED_FIFO.
        let mut command = if fifo && role != Role::Logger {
            let mut c = Command::new("chrt");
            c.args(["-f", FIFO_PRIORITY]).arg(&exe);
            c
        } else {
            Command::new(&exe)
        };
        let mut child = command
            .args(&args)
            .args(["--supervisor-pid", &std::process::id().to_string()])
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            // Its own process group: a terminal's Ctrl-C goes to the supervisor only.
            .process_group(0)
            .spawn()
            .with_context(|| format!("cannot start role {role}"))?;
        let pid = Pid::from_raw(child.id() as i32);
        let tx = tx.clone();
        std::thread::spawn(move || {
            let status = child.wait();
            let _ = tx.send(Exit { role, status });
        });
        tracing::info!(%role, pid = pid.as_raw(), "spawned");
        children.push(Child { role, pid, log });
    }
    Ok((children, rx))
}

/// Waits for every child not in `gone` (whose exits were seen already) to exit; kills the rest.
fn wait_for_exits(children: &[Child], exits: &Receiver<Exit>, gone: &[Role], deadline: Duration) {
    let until = Instant::now() + deadline;
    let mut left: Vec<Role> = children
        .iter()
        .map(|c| c.role)
        .filter(|r| !gone.contains(r))
        .collect();
    while !left.is_empty() {
        let now = Instant::now();
        if now >= until {
            break;
        }
        match exits.recv_timeout(until - now) {
            Ok(exit) => left.retain(|r| *r != exit.role),
            Err(_) => break,
        }
    }
    for c in children.iter().filter(|c| left.contains(&c.role)) {
        tracing::warn!(role = %c.role, "did not exit in time; killed");
        let _ = kill(c.pid, Signal::SIGKILL);
    }
}

/// Waits for every role of `roles()` (asked again after each wait, as a logger may die
/// meanwhile) to report `state`; `None` when interrupted first.
fn wait_for_state(
    services: &mut Services,
    watch: &Watch,
    roles: &dyn Fn() -> Vec<Role>,
    state: RoleState,
    timeout: Duration,
) -> anyhow::Result<Option<BTreeMap<Role, RoleStatus>>> {
    let until = Instant::now() + timeout;
    let slice = Duration::from_millis(20);
    let mut seen = BTreeMap::new();
    while roles().iter().any(|r| !seen.contains_key(r)) {
        if watch.interrupted() {
            return Ok(None);
        }
        // While waiting for Done, a role that finished and exited is fine; before, it is not.
        let none = BTreeMap::new();
        watch.check_exits(if state == RoleState::Done {
            &seen
        } else {
            &none
        })?;
        if Instant::now() >= until {
            let missing: Vec<String> = roles()
                .iter()
                .filter(|r| !seen.contains_key(r))
                .map(Role::to_string)
                .collect();
            bail!(
                "roles not {state:?} within {} s: {}",
                timeout.as_secs_f64(),
                missing.join(", ")
            );
        }
        if let Some(s) = services.status.next_any(slice)?
            && s.state == state as u32
            && let Some(role) = Role::from_code(s.role)
        {
            seen.insert(role, s);
        }
    }
    Ok(Some(seen))
}

fn supervise(
    scenario: &Scenario,
    services: &mut Services,
    watch: &Watch,
    opts: &Options,
    report: &mut BusReport,
    on_row: &mut impl FnMut(&StepRow),
) -> anyhow::Result<()> {
    let spawned = Instant::now();
    let with_logger = || watch.expected();
    if wait_for_state(
        services,
        watch,
        &with_logger,
        RoleState::Ready,
        opts.ready_timeout,
    )?
    .is_none()
    {
        report.interrupted = true;
        return Ok(());
    }
    report.startup_s = spawned.elapsed().as_secs_f64();
    // Every port exists now: nothing of the run stays readable or writable by other users.
    let widened = clean::make_owner_only(watch.prefix);
    tracing::info!(?widened, "made owner-only");
    tracing::info!(startup_s = report.startup_s, "all roles ready");
    let realtime_start_ns = if opts.realtime {
        let start = SystemTime::now() + Duration::from_millis(20);
        start
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0)
    } else {
        0
    };
    services.send(ControlCommand::Start, realtime_start_ns)?;
    let stepping = Instant::now();

    let steps = scenario.steps();
    // Process faults the supervisor carries out, at the step it collects.
    let kills: Vec<Fault> = faults::schedule(scenario)
        .into_iter()
        .filter(|f| {
            matches!(
                (f.target, f.kind),
                (Target::Process(_), Kind::Kill | Kind::Stop)
            )
        })
        .collect();
    let progress = Progress::new(opts.progress, steps);
    let slice = Duration::from_millis(100);
    // Stopped controllers and the step each is continued at.
    let mut stopped: Vec<(Pid, Option<u64>)> = Vec::new();
    for k in 0..=steps {
        if watch.interrupted() {
            report.interrupted = true;
            break;
        }
        if k.is_multiple_of(EXIT_CHECK_STEPS) {
            // Samples may keep coming while a role is gone (a dead logger): look now and then.
            watch.check_exits(&BTreeMap::new())?;
        }
        let state = collect(&mut services.states, k, slice, opts.sample_timeout, watch)?;
        let output = collect(&mut services.outputs, k, slice, opts.sample_timeout, watch)?;
        let (Some(state), Some(output)) = (state, output) else {
            report.interrupted = true;
            break;
        };
        on_row(&StepRow::from_samples(
            &state,
            &output,
            steps,
            scenario.dt_s,
        ));
        report.rows += 1;
        progress.step(k);
        watch.step.set(k);
        stopped.retain(|&(pid, end)| {
            let ends = end == Some(k);
            if ends {
                eprintln!("continuing a stopped controller at step {k}");
                let _ = kill(pid, Signal::SIGCONT);
            }
            !ends
        });
        for f in kills.iter().filter(|f| f.start_step == k) {
            let Target::Process(role) = f.target else {
                continue;
            };
            match watch.pid_of(role) {
                Some(pid) if f.kind == Kind::Kill => {
                    tracing::info!(%role, step = k, "fault {}: killing", f.index);
                    eprintln!("fault {}: killing {role} at step {k}", f.index);
                    let _ = kill(pid, Signal::SIGKILL);
                }
                Some(pid) if matches!(role, Role::Controller(_)) => {
                    // The bus goes on without a stalled controller, so sim time runs during the
                    // stop and times it: continued at the step the fault ends.
                    eprintln!("fault {}: stopping {role} at step {k}", f.index);
                    let _ = kill(pid, Signal::SIGSTOP);
                    stopped.push((pid, f.end_step));
                }
                Some(pid) => {
                    let wall = stop_duration(f, scenario.dt_s);
                    eprintln!(
                        "fault {}: stopping {role} at step {k} for {:.3} s of wall time",
                        f.index,
                        wall.as_secs_f64()
                    );
                    let _ = kill(pid, Signal::SIGSTOP);
                    // The fault's own duration, not a synchronisation: the bus waits for the
                    // stopped role meanwhile (back-pressure) and goes on when it is back.
                    std::thread::spawn(move || {
                        std::thread::sleep(wall);
                        let _ = kill(pid, Signal::SIGCONT);
                    });
                }
                None => eprintln!(
                    "warning: fault {}: {role} is not a process of this supervisor",
                    f.index
                ),
            }
        }
    }
    progress.finish();
    // A stop that lasts to the end of the run ends with it: the controller finishes by itself.
    for (pid, _) in stopped {
        let _ = kill(pid, Signal::SIGCONT);
    }
    report.stepping_s = stepping.elapsed().as_secs_f64();
    report.rejected_samples.insert(
        "supervisor".into(),
        services.states.rejected() + services.outputs.rejected(),
    );
    if report.interrupted {
        return Ok(());
    }
    let last_step = Instant::now();
    let stepping_roles = || watch.stepping();
    let Some(mut done) = wait_for_state(
        services,
        watch,
        &stepping_roles,
        RoleState::Done,
        Duration::from_secs(10),
    )?
    else {
        report.interrupted = true;
        return Ok(());
    };
    if opts.logger() {
        let logger = wait_for_logger(services, watch, &mut done, LOGGER_FINISH_TIMEOUT)?;
        let mut r = RecordingReport {
            logger_died: watch.logger_died(),
            ..RecordingReport::of_file(&opts.record)
        };
        if let Some(s) = logger {
            r.complete = s.handled + s.dropped == steps + 1;
            r.frames = s.handled;
            r.dropped = s.dropped;
            r.finish_s = last_step.elapsed().as_secs_f64();
        }
        report.recording = Some(r);
    }
    for (role, s) in &done {
        report.rejected_samples.insert(role.to_string(), s.rejected);
        if *role == Role::Plant {
            report.skipped_for_stalled = s.dropped;
            report.plant_stepping_s = s.stepping_ns as f64 * 1e-9;
        }
        if *role == Role::Plant && opts.realtime {
            report.realtime = Some(RealtimeReport {
                sched_fifo: fifo_wanted(opts),
                deadline_misses: s.deadline_misses,
                latency_p99_s: s.latency_p99_ns as f64 * 1e-9,
                latency_max_s: s.latency_max_ns as f64 * 1e-9,
            });
        }
    }
    services.send(ControlCommand::Finish, 0)?;
    Ok(())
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

/// Waits for the logger's done (a finished recording); `None` when it died or did not finish in
/// time, which is reported but does not fail the run.
fn wait_for_logger(
    services: &mut Services,
    watch: &Watch,
    done: &mut BTreeMap<Role, RoleStatus>,
    timeout: Duration,
) -> anyhow::Result<Option<RoleStatus>> {
    // Its done may have come in while the stepping roles' were awaited.
    if let Some(status) = done.get(&Role::Logger) {
        return Ok(Some(*status));
    }
    let logger = || {
        if watch.logger_alive() {
            vec![Role::Logger]
        } else {
            Vec::new()
        }
    };
    match wait_for_state(services, watch, &logger, RoleState::Done, timeout) {
        Ok(Some(seen)) => {
            let status = seen.get(&Role::Logger).copied();
            done.extend(seen);
            Ok(status)
        }
        Ok(None) => Ok(None),
        Err(e) if watch.logger_alive() => {
            eprintln!("warning: the logger did not finish its recording: {e:#}");
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// The sample of step `k`, waiting in slices so that exits and interrupts are seen; `None` when
/// interrupted.
fn collect<T: bus::Stamped>(
    inbox: &mut Inbox<T>,
    k: u64,
    slice: Duration,
    timeout: Duration,
    watch: &Watch,
) -> anyhow::Result<Option<T>> {
    inbox
        .next_watched(k, slice, timeout, || {
            if watch.interrupted() {
                return Ok(false);
            }
            watch.check_exits(&BTreeMap::new())?;
            Ok::<_, anyhow::Error>(true)
        })
        .context("a role is stuck")
}

/// A progress bar on a terminal, a plain line at each quarter otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    steps: u64,
    enabled: bool,
    start: Instant,
    next_line: std::cell::Cell<u64>,
}

impl Progress {
    fn new(enabled: bool, steps: u64) -> Self {
        let bar = (enabled && std::io::stderr().is_terminal()).then(|| {
            let bar = indicatif::ProgressBar::new(steps + 1);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} steps  {per_sec}")
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            steps,
            enabled,
            start: Instant::now(),
            next_line: std::cell::Cell::new(steps / 4),
        }
    }

    fn step(&self, k: u64) {
        if !self.enabled {
            return;
        }
        match &self.bar {
            Some(bar) if k.is_multiple_of(256) => bar.set_position(k + 1),
            Some(_) => {}
            None if k >= self.next_line.get() && k > 0 && k < self.steps => {
                self.next_line.set(k + (self.steps / 4).max(1));
                let rate = k as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
                eprintln!("step {k}/{} ({rate:.0} steps/s)", self.steps);
            }
            None => {}
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mates_are_the_other_critical_roles_on_the_same_cpu() {
        let fl = Role::Controller(Corner::FrontLeft);
        let fr = Role::Controller(Corner::FrontRight);
        let rl = Role::Controller(Corner::RearLeft);
        let rr = Role::Controller(Corner::RearRight);
        let layout: BTreeMap<Role, usize> = [
            (Role::Plant, 0),
            (fl, 0),
            (fr, 0),
            (Role::Actuator, 1),
            (rl, 1),
            (rr, 1),
            (Role::Road, 1),
        ]
        .into_iter()
        .collect();
        assert_eq!(mates(&layout, Role::Plant), vec![fl, fr]);
        // The road shares the CPU but is off the critical path.
        assert_eq!(mates(&layout, Role::Actuator), vec![rl, rr]);
        assert_eq!(mates(&layout, rl), vec![rr, Role::Actuator]);
        assert!(mates(&layout, Role::Logger).is_empty());
        assert!(
            mates(&layout, Role::Road).is_empty(),
            "off the critical path"
        );
        let mut with_logger = layout.clone();
        with_logger.insert(Role::Logger, 1);
        assert_eq!(mates(&with_logger, Role::Actuator), vec![rl, rr]);
        assert!(mates(&BTreeMap::new(), Role::Plant).is_empty());
    }
}
