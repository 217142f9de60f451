//! What the supervisor watches while it waits: its children's exits, the interrupt flag, the
//! roles' states, and the samples it collects.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::bail;
use crossbeam_channel::Receiver;
use emsus_bus::{self as bus, Inbox};
use emsus_types::Role;
use emsus_types::samples::{ControlCommand, RoleState, RoleStatus};
use nix::unistd::Pid;

use super::services::Services;
use crate::clean;

/// A spawned role.
pub(super) struct Child {
    pub(super) role: Role,
    pub(super) pid: Pid,
    pub(super) log: PathBuf,
}

/// An exit of a role, from its watcher thread.
pub(super) struct Exit {
    pub(super) role: Role,
    pub(super) status: std::io::Result<ExitStatus>,
}

/// What the run becomes without `role`, if it can go on: controllers, the actuator and the
/// logger can be lost; the road and the plant cannot.
pub(super) fn survivable(role: Role) -> Option<&'static str> {
    match role {
        Role::Controller(_) => Some("its corner gets zero current (a passive strut)"),
        Role::Actuator => Some("no actuator force at any corner (passive struts)"),
        Role::Logger => Some("the recording stops here"),
        Role::Sensor => Some("the look-ahead controllers go on with feedback only"),
        Role::Road | Role::Plant => None,
    }
}

/// What the supervisor watches while it waits: its children's exits and the interrupt flag.
pub(super) struct Watch<'a> {
    pub(super) children: &'a [Child],
    pub(super) exits: &'a Receiver<Exit>,
    pub(super) interrupt: &'a AtomicBool,
    pub(super) prefix: &'a str,
    /// The logger was spawned.
    pub(super) with_logger: bool,
    /// The sensor was spawned (a controller reads it).
    pub(super) with_sensor: bool,
    /// Roles that died and that the run goes on without (controllers, actuator, logger), with the
    /// step the supervisor had collected when it saw them go.
    pub(super) lost: std::cell::RefCell<BTreeMap<Role, u64>>,
    /// How each lost role ended: its exit and the last line of its log (a Python controller's
    /// exception, say).
    pub(super) ends: std::cell::RefCell<BTreeMap<Role, String>>,
    /// The last step collected.
    pub(super) step: std::cell::Cell<u64>,
}

impl Watch<'_> {
    pub(super) fn interrupted(&self) -> bool {
        self.interrupt.load(Ordering::SeqCst)
    }

    /// The roles whose states the supervisor waits for: the stepping ones and the logger, less
    /// those lost.
    pub(super) fn expected(&self) -> Vec<Role> {
        let mut roles = self.stepping();
        if self.logger_alive() {
            roles.push(Role::Logger);
        }
        roles
    }

    /// The stepping roles still there.
    pub(super) fn stepping(&self) -> Vec<Role> {
        let lost = self.lost.borrow();
        let sensor = self.with_sensor.then_some(Role::Sensor);
        Role::STEPPING
            .into_iter()
            .chain(sensor)
            .filter(|r| !lost.contains_key(r))
            .collect()
    }

    pub(super) fn logger_alive(&self) -> bool {
        self.with_logger && !self.lost.borrow().contains_key(&Role::Logger)
    }

    pub(super) fn logger_died(&self) -> bool {
        self.lost.borrow().contains_key(&Role::Logger)
    }

    pub(super) fn pid_of(&self, role: Role) -> Option<Pid> {
        self.children.iter().find(|c| c.role == role).map(|c| c.pid)
    }

    pub(super) fn log_of(&self, role: Role) -> PathBuf {
        self.children
            .iter()
            .find(|c| c.role == role)
            .map(|c| c.log.clone())
            .unwrap_or_default()
    }

    /// Fails with the role's name and log tail if a role has exited (unless it is in `done`).
    /// A logger that dies is reported and left behind: the run goes on without a recording.
    pub(super) fn check_exits(&self, done: &BTreeMap<Role, RoleStatus>) -> anyhow::Result<()> {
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
                let last = match tail(&log, 1) {
                    l if l.trim().is_empty() => "(its log is empty)".to_string(),
                    l => l,
                };
                let name = log.file_name().map(|n| n.to_string_lossy().into_owned());
                self.ends.borrow_mut().insert(
                    exit.role,
                    format!("{how}; logs/{}: {last}", name.unwrap_or_default()),
                );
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
                "role {} ended ({how}) before the run did: {}\nlast lines of {}:\n{}",
                exit.role,
                tail(&log, 1).trim(),
                log.display(),
                tail(&log, 12)
            );
        }
        Ok(())
    }
}

/// The last lines of a log, for error messages.
pub(super) fn tail(path: &Path, lines: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let all: Vec<&str> = text.lines().collect();
    all[all.len().saturating_sub(lines)..].join("\n")
}

/// Waits for every role of `roles()` (asked again after each wait, as a logger may die
/// meanwhile) to report `state`; `None` when interrupted first.
pub(super) fn wait_for_state(
    services: &mut Services,
    watch: &Watch,
    roles: &dyn Fn() -> Vec<Role>,
    state: RoleState,
    timeout: Duration,
) -> anyhow::Result<Option<BTreeMap<Role, RoleStatus>>> {
    let mut until = Instant::now() + timeout;
    let slice = Duration::from_millis(20);
    let mut seen = BTreeMap::new();
    // The first word on a preparing role comes once the wait outlasts its deadline (or after
    // the usual interval, if that is sooner), then one every interval.
    let mut tell_at = Instant::now() + timeout.min(TELL_PREPARING_EVERY);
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
        let status = services.status.next_any(slice)?;
        if let Some(s) = status
            && state == RoleState::Ready
            && s.state == RoleState::Preparing as u32
            && let Some(role) = Role::from_code(s.role)
        {
            // A role that shows progress is waited for: the deadline counts from its last word.
            until = Instant::now() + timeout;
            if Instant::now() >= tell_at || s.handled >= 1000 {
                tell_at = Instant::now() + TELL_PREPARING_EVERY;
                let pct = s.handled as f64 / 10.0;
                eprintln!("waiting for the {role}: preparing, {pct:.0}% done");
                tracing::info!(%role, pct, "preparing");
            }
        }
        if let Some(s) = status
            && s.state == state as u32
            && let Some(role) = Role::from_code(s.role)
        {
            if state == RoleState::Ready {
                refuse_another_run(services, role, &s)?;
            }
            seen.insert(role, s);
        }
    }
    Ok(Some(seen))
}

/// The done reports of `roles` that come within `timeout` (those that exit meanwhile are lost).
pub(super) fn done_within(
    services: &mut Services,
    watch: &Watch,
    roles: &[Role],
    timeout: Duration,
) -> anyhow::Result<BTreeMap<Role, RoleStatus>> {
    let until = Instant::now() + timeout;
    let mut seen = BTreeMap::new();
    while roles
        .iter()
        .any(|r| !seen.contains_key(r) && watch.stepping().contains(r))
    {
        let Some(left) = until.checked_duration_since(Instant::now()) else {
            break;
        };
        watch.check_exits(&seen)?;
        if let Some(s) = services
            .status
            .next_any(left.min(Duration::from_millis(20)))?
            && s.state == RoleState::Done as u32
            && let Some(role) = Role::from_code(s.role)
        {
            seen.insert(role, s);
        }
    }
    Ok(seen)
}

/// How often the supervisor says how far a preparing role is.
const TELL_PREPARING_EVERY: Duration = Duration::from_secs(2);

/// Refuses a role that steps another scenario or is another emsus version: the run does not
/// start, and the role is told so.
fn refuse_another_run(services: &Services, role: Role, s: &RoleStatus) -> anyhow::Result<()> {
    let version = emsus_types::version::CODE;
    if s.scenario_hash == services.scenario_hash && s.version == version {
        return Ok(());
    }
    services.send(ControlCommand::Refuse, 0)?;
    bail!(
        "refused the {role}: it steps scenario {:016x} with emsus {}, this run is scenario {:016x} \
         (its copy scenario.toml in the run directory) with emsus {}; start it with the command \
         printed above, whose --scenario is that copy",
        s.scenario_hash,
        emsus_types::version::text(s.version),
        services.scenario_hash,
        emsus_types::version::TEXT
    )
}

/// Waits for the logger's done (a finished recording); `None` when it died or did not finish in
/// time, which is reported but does not fail the run.
pub(super) fn wait_for_logger(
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
pub(super) fn collect<T: bus::Stamped>(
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
        .map_err(|e| match e.downcast_ref::<bus::BusError>() {
            Some(bus::BusError::Timeout { .. }) => e.context("a role is stuck"),
            _ => e,
        })
}
