//! Starting the roles: the run id, each role's command line, SCHED_FIFO, the spawn itself, the
//! files a running run keeps (`roles.json`, the resolved scenario), and waiting for the exits.

use std::collections::BTreeMap;
use std::fs::File;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, anyhow, bail};
use crossbeam_channel::{Receiver, bounded};
use emsus_types::RunId;
use emsus_types::{Role, Scenario};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use super::Options;
use super::layout::{cpu_layout, mates};
use super::watch::{Child, Exit};
use crate::role::RoleArgs;

pub(super) fn new_run_id() -> RunId {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    // SplitMix64's finaliser: nearby times and pids give unrelated ids.
    emsus_types::rng::mix(nanos ^ (u64::from(std::process::id()) << 40))
}

/// The command line that starts `role` for this run.
pub(super) fn role_args(role: Role, run_id: RunId, scenario: &Path, opts: &Options) -> RoleArgs {
    let layout = cpu_layout(opts.pin);
    let mut args = RoleArgs::of(role, run_id, scenario);
    // Every role: the controllers step it, the logger names it, and every role's handshake
    // fingerprints the scenario as run with it.
    args.controller = opts.controller;
    args.wait = opts.wait;
    args.sample_timeout_ms = opts.sample_timeout.as_millis() as u64;
    args.stall_us = opts.stall.as_micros() as u64;
    if role == Role::Logger {
        args.record = opts.record.file.clone();
        args.viewer = opts.record.viewer;
    }
    args.cpu = layout.get(&role).copied();
    args.mates = mates(&layout, role);
    args
}

/// The file of a running run that names its processes, for `emsus fault`.
pub const ROLES_FILE: &str = "roles.json";

/// Writes `roles.json`: the run id, the prefix and every spawned role's pid.
pub(super) fn write_roles(
    dir: &Path,
    run_id: RunId,
    prefix: &str,
    children: &[Child],
) -> anyhow::Result<()> {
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
    // Written whole or not at all: `emsus fault` (and a watcher) may read it at any moment.
    let path = dir.join(ROLES_FILE);
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, format!("{doc:#}\n"))
        .and_then(|()| std::fs::rename(&tmp, &path))
        .with_context(|| format!("cannot write {}", path.display()))
}

pub(crate) fn write_resolved_scenario(scenario: &Scenario, path: &Path) -> anyhow::Result<()> {
    let mut s = scenario.clone();
    if let Some(file) = &s.road.file {
        // The copy lives in the run directory: make the profile path independent of it.
        s.road.file = Some(
            std::fs::canonicalize(file)
                .with_context(|| format!("cannot resolve {}", file.display()))?,
        );
    }
    let text = toml::to_string(&s).context("cannot write the resolved scenario")?;
    let back = emsus_types::parse_scenario(path, &text, &[])
        .map_err(|e| anyhow!("the resolved scenario does not read back: {e}"))?;
    if back.scenario != s {
        bail!("the resolved scenario does not read back identically");
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// SCHED_FIFO priority of the stepping roles with `--realtime`.
const FIFO_PRIORITY: &str = "10";

/// Whether the stepping roles run under SCHED_FIFO: with `--realtime`, a wait strategy that
/// sleeps (a FIFO process that only yields would starve everything else on its core), and where
/// the system allows it. Measured on two cores, 60 s at 1 kHz: 92 missed deadlines and a 3.5 ms
/// worst step without it, none and 0.7 ms with it.
pub(super) fn fifo_wanted(opts: &Options) -> bool {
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

/// What the roles of a run are spawned from.
pub(super) struct Spawn<'a> {
    pub(super) run_id: RunId,
    /// The run's iceoryx2 prefix.
    pub(super) prefix: &'a str,
    /// The resolved scenario and its copy in the run directory.
    pub(super) scenario: &'a Scenario,
    pub(super) scenario_path: &'a Path,
    pub(super) scenario_hash: u64,
    /// The run directory.
    pub(super) dir: &'a Path,
}

/// The program and arguments of a role: the emsus binary, or the Python controller role from its
/// role file (written here) for a corner whose controller is a script.
fn role_program(
    role: Role,
    args: &RoleArgs,
    sp: &Spawn,
    opts: &Options,
) -> anyhow::Result<(PathBuf, Vec<String>, Option<&'static crate::python::Python>)> {
    if let Role::Controller(corner) = role
        && !sp
            .scenario
            .controller
            .at(corner, opts.controller)
            .kind
            .is_builtin()
    {
        let python = crate::python::Python::find()?;
        let file = crate::python::write_role_file(
            &sp.dir.join("roles"),
            &crate::python::RoleSetup {
                scenario: sp.scenario,
                corner,
                kind: opts.controller,
                run_id: sp.run_id,
                prefix: sp.prefix,
                args,
                scenario_hash: sp.scenario_hash,
            },
        )?;
        // The run id on its command line too, as a Rust role has it: `emsus clean` tells a live
        // role of a run by it.
        let argv = vec![
            "-m".into(),
            "emsus.role".into(),
            file.display().to_string(),
            "--run-id".into(),
            format!("{:016x}", sp.run_id),
        ];
        return Ok((python.interpreter.clone(), argv, Some(python)));
    }
    let exe = std::env::current_exe().context("cannot find the emsus executable")?;
    Ok((exe, args.to_args(), None))
}

/// Whether the run has a sensor role: a controller reads the look-ahead sensor.
pub(super) fn with_sensor(s: &Scenario, opts: &Options) -> bool {
    s.controller.reads_sensor(opts.controller)
}

pub(super) fn spawn_roles(
    sp: &Spawn,
    logs: &Path,
    opts: &Options,
) -> anyhow::Result<(Vec<Child>, Receiver<Exit>)> {
    let fifo = fifo_wanted(opts);
    let (tx, rx) = bounded::<Exit>(16);
    let mut children = Vec::new();
    let logger = opts.logger().then_some(Role::Logger);
    let sensor = with_sensor(sp.scenario, opts).then_some(Role::Sensor);
    for role in Role::STEPPING.into_iter().chain(sensor).chain(logger) {
        let mut args = role_args(role, sp.run_id, sp.scenario_path, opts);
        if opts.external.contains(&role) {
            let (program, argv, python) = role_program(role, &args, sp, opts)?;
            let line = match python {
                Some(p) => p.role_line(&argv[2..]),
                None => format!("{} {}", program.display(), argv.join(" ")),
            };
            println!(
                "start {role} yourself, within {} s:\n  {line}",
                opts.ready_timeout.as_secs(),
            );
            continue;
        }
        args.supervisor_pid = Some(std::process::id() as i32);
        let (program, argv, python) = role_program(role, &args, sp, opts)?;
        let log = logs.join(format!("{}.log", role.to_string().replace(':', "-")));
        let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        let err = out.try_clone()?;
        // The logger is off the critical path: it never runs under SCHED_FIFO.
        let mut command = if fifo && role != Role::Logger {
            let mut c = Command::new("chrt");
            c.args(["-f", FIFO_PRIORITY]).arg(&program);
            c
        } else {
            Command::new(&program)
        };
        if let Some(p) = python {
            p.set_env(&mut command);
        }
        let mut child = command
            .args(argv)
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
pub(super) fn wait_for_exits(
    children: &[Child],
    exits: &Receiver<Exit>,
    gone: &[Role],
    deadline: Duration,
) {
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
    // What a role started and left in its process group (a Python controller's forked child)
    // ends with the run: it would hold the run's shared memory, and with its `--run-id` command
    // line keep the run's files from being cleaned.
    for c in children {
        let _ = nix::sys::signal::killpg(c.pid, Signal::SIGKILL);
    }
}
