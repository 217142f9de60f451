//! A role's link to its run: what the supervisor gives every role process ([`RoleContext`]),
//! its handshake (ready, start, done, finish) and when it may spin instead of yielding
//! ([`spin_rule`]).

use std::time::Duration;

use iceoryx2::prelude::*;

use emsus_types::Role;
use emsus_types::samples::{Control, ControlCommand, RoleState, RoleStatus};

use crate as bus;
use crate::{BusError, Inbox, Outbox, RunId, WaitStrategy, topics};

/// When `role`, waiting for its sample of step k, may spin instead of yielding: once each listed
/// role's progress board ([`bus::Progress`]) shows at least k + lead steps done. `mates` are the
/// other critical-path roles on its CPU; an empty rule means never spin.
///
/// The rule is that nobody else on the CPU has work before the awaited sample arrives:
/// - the plant, waiting for the actuator's output k: every mate is a controller that has
///   answered k (lead 1). A mate that is not a controller: never.
/// - the actuator, waiting for the commands of k: the same.
/// - a controller, waiting for the plant's state k: never beside the plant (it makes the state
///   on this CPU); else once every mate has done step k - 1 (lead 0): the actuator has sent its
///   output and now waits for the commands of k, and the other controllers have answered and
///   now wait for the same state. Whichever of them has the CPU when the state lands takes it
///   at once; the others follow when it yields.
pub fn spin_rule(role: Role, mates: &[Role]) -> Vec<(Role, u64)> {
    let controllers_answered = || -> Vec<(Role, u64)> {
        if mates.iter().all(|m| matches!(m, Role::Controller(_))) {
            mates.iter().map(|&m| (m, 1)).collect()
        } else {
            Vec::new()
        }
    };
    match role {
        Role::Plant | Role::Actuator => controllers_answered(),
        Role::Controller(_) => {
            if mates.contains(&Role::Plant) {
                return Vec::new();
            }
            mates.iter().map(|&m| (m, 0)).collect()
        }
        Role::Road | Role::Logger | Role::Sensor => Vec::new(),
    }
}

/// How often a role waiting for a control command looks at its own stop flag.
pub const CONTROL_SLICE: Duration = Duration::from_millis(50);

/// What every role process is given by the supervisor.
#[derive(Debug, Clone)]
pub struct RoleContext {
    /// The run's id (stamped into and checked on every sample).
    pub run_id: RunId,
    /// The run's iceoryx2 configuration (its prefix).
    pub config: Config,
    /// How to wait for samples.
    pub wait: WaitStrategy,
    /// Longest wait for any one sample while stepping before the role gives up.
    pub sample_timeout: Duration,
    /// Longest wait for the supervisor's start and finish.
    pub control_timeout: Duration,
    /// How long a live controller may keep the bus waiting before it counts as stalled: its
    /// corner gets zero current and the plant stops waiting for it until it catches up.
    pub stall: Duration,
    /// The other critical-path roles pinned to this role's CPU (see [`spin_rule`]). Empty:
    /// never spin.
    pub mates: Vec<Role>,
    /// `Scenario::fingerprint` of the scenario this role steps, sent in its handshake:
    /// the supervisor refuses a role whose scenario is not the run's.
    pub scenario_hash: u64,
}

/// A role's link to the supervisor: its node, status and control ports.
pub struct RoleLink {
    /// The role's iceoryx2 node.
    pub node: Node<ipc::Service>,
    role: Role,
    run_id: RunId,
    control_timeout: Duration,
    scenario_hash: u64,
    status: Outbox<RoleStatus>,
    control: Inbox<Control>,
}

impl RoleContext {
    /// Reads the progress boards of [`spin_rule`] for `role` and its mates.
    pub fn mate_boards(
        &self,
        node: &Node<ipc::Service>,
        role: Role,
    ) -> Result<std::rc::Rc<bus::Mates>, BusError> {
        bus::Mates::of(node, &spin_rule(role, &self.mates), self.run_id).map(std::rc::Rc::new)
    }

    /// Creates the role's node and its status and control ports.
    pub fn link(&self, role: Role) -> Result<RoleLink, BusError> {
        let node = bus::node(&self.config, &role.node_name())?;
        let status = topics::status().publisher(&node, true)?;
        // Control is rare: always block on it.
        let control = topics::control().subscriber(
            &node,
            topics::CONTROL_BUFFER,
            self.run_id,
            WaitStrategy::Block,
        )?;
        Ok(RoleLink {
            node,
            role,
            run_id: self.run_id,
            control_timeout: self.control_timeout,
            scenario_hash: self.scenario_hash,
            status,
            control,
        })
    }
}

/// What a role reports when done.
#[derive(Debug, Clone, Copy, Default)]
pub struct RoleReport {
    /// Last step handled.
    pub step: u64,
    /// Samples rejected for a wrong run or step.
    pub rejected: u64,
    /// Real-time deadline misses.
    pub deadline_misses: u64,
    /// p99 step latency (ns).
    pub latency_p99_ns: u64,
    /// Largest step latency (ns).
    pub latency_max_ns: u64,
    /// Samples dropped (logger in `--realtime`).
    pub dropped: u64,
    /// Steps handled (the logger: frames recorded).
    pub handled: u64,
    /// From the start to the last step, by the role's own clock (ns; the plant).
    pub stepping_ns: u64,
}

impl RoleReport {
    /// The report of a role that handled every step up to `step`.
    pub fn finished(step: u64, rejected: u64) -> Self {
        Self {
            step,
            rejected,
            handled: step + 1,
            ..Self::default()
        }
    }
}

impl RoleLink {
    fn send_status(&self, state: RoleState, r: RoleReport) -> Result<(), BusError> {
        self.status.send(RoleStatus {
            run_id: self.run_id,
            step: r.step,
            role: self.role.code(),
            state: state as u32,
            rejected: r.rejected,
            deadline_misses: r.deadline_misses,
            latency_p99_ns: r.latency_p99_ns,
            latency_max_ns: r.latency_max_ns,
            dropped: r.dropped,
            handled: r.handled,
            stepping_ns: r.stepping_ns,
            scenario_hash: self.scenario_hash,
            version: emsus_types::version::CODE,
        })
    }

    fn wait_for(&mut self, command: ControlCommand) -> Result<Control, BusError> {
        self.wait_for_while(command, || true)?
            .ok_or(BusError::Timeout {
                topic: "control",
                step: 0,
                waited_ms: self.control_timeout.as_millis(),
            })
    }

    /// Waits for `command` while `go_on()` (asked every [`CONTROL_SLICE`]); `None` once it
    /// says no.
    fn wait_for_while(
        &mut self,
        command: ControlCommand,
        mut go_on: impl FnMut() -> bool,
    ) -> Result<Option<Control>, BusError> {
        let timeout = self.control_timeout;
        loop {
            let next = self
                .control
                .next_watched(0, CONTROL_SLICE, timeout, || Ok::<_, BusError>(go_on()))?;
            let Some(c) = next else {
                return Ok(None);
            };
            if c.command == ControlCommand::Refuse as u32 {
                return Err(BusError::Refused {
                    ours: self.scenario_hash,
                    run: c.scenario_hash,
                    our_version: emsus_types::version::TEXT.to_string(),
                    run_version: emsus_types::version::text(c.version),
                });
            }
            if c.command == command as u32 {
                return Ok(Some(c));
            }
        }
    }

    /// Reports ready (every port is open) and waits for the start; returns the start command.
    pub fn ready(&mut self) -> Result<Control, BusError> {
        self.send_status(RoleState::Ready, RoleReport::default())?;
        self.wait_for(ControlCommand::Start)
    }

    /// [`Self::ready`], giving up (`None`) once `go_on()` says no: a role told to stop before
    /// the run started.
    pub fn ready_while(
        &mut self,
        go_on: impl FnMut() -> bool,
    ) -> Result<Option<Control>, BusError> {
        self.send_status(RoleState::Ready, RoleReport::default())?;
        self.wait_for_while(ControlCommand::Start, go_on)
    }

    /// Reports that the role is still preparing, `fraction` (0 to 1) done: the supervisor waits
    /// for a role that shows progress.
    pub fn preparing(&self, fraction: f64) -> Result<(), BusError> {
        let report = RoleReport {
            handled: (fraction.clamp(0.0, 1.0) * 1000.0) as u64,
            ..RoleReport::default()
        };
        self.send_status(RoleState::Preparing, report)
    }

    /// Reports done without waiting for the supervisor (a role that was told to stop).
    pub fn report_done(&self, report: RoleReport) -> Result<(), BusError> {
        self.send_status(RoleState::Done, report)
    }

    /// Reports done and waits until the supervisor has collected the whole run, so that no
    /// sample this role published disappears with it before it is read.
    pub fn done(&mut self, report: RoleReport) -> Result<RoleReport, BusError> {
        self.send_status(RoleState::Done, report)?;
        self.wait_for(ControlCommand::Finish).map(|_| report)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::Corner::*;

    const FL: Role = Role::Controller(FrontLeft);
    const FR: Role = Role::Controller(FrontRight);
    const RL: Role = Role::Controller(RearLeft);
    const RR: Role = Role::Controller(RearRight);

    #[test]
    fn the_plant_and_the_actuator_spin_once_the_controllers_beside_them_have_answered() {
        assert_eq!(spin_rule(Role::Plant, &[FL, FR]), vec![(FL, 1), (FR, 1)]);
        assert_eq!(spin_rule(Role::Actuator, &[RL, RR]), vec![(RL, 1), (RR, 1)]);
        // Beside each other, each makes what the other waits for: never.
        assert!(spin_rule(Role::Plant, &[Role::Actuator, FL]).is_empty());
        assert!(spin_rule(Role::Actuator, &[Role::Plant]).is_empty());
    }

    #[test]
    fn a_controller_spins_only_away_from_the_plant_once_its_mates_have_done_the_last_step() {
        assert!(spin_rule(FL, &[Role::Plant, FR]).is_empty());
        assert_eq!(
            spin_rule(RL, &[Role::Actuator, RR]),
            vec![(Role::Actuator, 0), (RR, 0)]
        );
    }

    #[test]
    fn alone_or_unpinned_nobody_spins() {
        for role in [Role::Plant, Role::Actuator, FL, Role::Road, Role::Logger] {
            assert!(spin_rule(role, &[]).is_empty(), "{role}");
        }
        assert!(spin_rule(Role::Road, &[FL]).is_empty());
    }
}
