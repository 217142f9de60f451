//! The roles of a run: each is its own OS process (`emsus role NAME ...`).

use std::fmt;
use std::str::FromStr;

use crate::Corner;

/// A role of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Role {
    /// The road generator.
    Road,
    /// The plant integrator.
    Plant,
    /// The controller of one corner.
    Controller(Corner),
    /// The four actuators.
    Actuator,
    /// The Rerun logger.
    Logger,
}

impl Role {
    /// The roles that step, in the order the supervisor starts them.
    pub const STEPPING: [Role; 7] = [
        Role::Road,
        Role::Plant,
        Role::Controller(Corner::FrontLeft),
        Role::Controller(Corner::FrontRight),
        Role::Controller(Corner::RearLeft),
        Role::Controller(Corner::RearRight),
        Role::Actuator,
    ];

    /// Code in [`crate::samples::RoleStatus::role`].
    pub fn code(self) -> u32 {
        match self {
            Role::Road => 1,
            Role::Plant => 2,
            Role::Controller(c) => 10 + c.index() as u32,
            Role::Actuator => 3,
            Role::Logger => 4,
        }
    }

    /// The role of a code.
    pub fn from_code(code: u32) -> Option<Role> {
        Self::STEPPING
            .into_iter()
            .chain([Role::Logger])
            .find(|r| r.code() == code)
    }

    /// The name of the role's iceoryx2 node: `plant`, `controller-FL`, ...
    pub fn node_name(self) -> String {
        self.to_string().replace(':', "-")
    }

    /// The role's command-line name: `road`, `plant`, `controller`, `actuator`, `logger`.
    pub fn command(self) -> &'static str {
        match self {
            Role::Road => "road",
            Role::Plant => "plant",
            Role::Controller(_) => "controller",
            Role::Actuator => "actuator",
            Role::Logger => "logger",
        }
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Role::Controller(c) => write!(f, "controller:{c}"),
            other => f.write_str(other.command()),
        }
    }
}

impl FromStr for Role {
    type Err = String;

    /// `road`, `plant`, `actuator`, `logger`, or `controller:FL` (FR, RL, RR).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.split_once(':') {
            Some(("controller", c)) => c.parse().map(Role::Controller).map_err(|e| e.to_string()),
            None => match s {
                "road" => Ok(Role::Road),
                "plant" => Ok(Role::Plant),
                "actuator" => Ok(Role::Actuator),
                "logger" => Ok(Role::Logger),
                _ => Err(format!(
                    "unknown role `{s}`; expected road, plant, controller:CORNER, actuator or logger"
                )),
            },
            _ => Err(format!("unknown role `{s}`")),
        }
    }
}

use std::time::Duration;

use iceoryx2::prelude::*;

use crate::bus::{self, BusError, Inbox, Outbox, RunId, WaitStrategy, topics};
use crate::samples::{Control, ControlCommand, RoleState, RoleStatus};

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
}

/// A role's link to the supervisor: its node, status and control ports.
pub struct RoleLink {
    /// The role's iceoryx2 node.
    pub node: Node<ipc::Service>,
    role: Role,
    run_id: RunId,
    control_timeout: Duration,
    status: Outbox<RoleStatus>,
    control: Inbox<Control>,
}

impl RoleContext {
    /// Creates the role's node and its status and control ports.
    pub fn link(&self, role: Role) -> Result<RoleLink, BusError> {
        let node = bus::node(&self.config, &role.node_name())?;
        let status = topics::status().publisher(&node, true)?;
        // Control is rare: always block on it.
        let control = topics::control().subscriber(&node, 16, self.run_id, WaitStrategy::Block)?;
        Ok(RoleLink {
            node,
            role,
            run_id: self.run_id,
            control_timeout: self.control_timeout,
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
        })
    }

    fn wait_for(&mut self, command: ControlCommand) -> Result<Control, BusError> {
        loop {
            let c = self.control.next(0, self.control_timeout)?;
            if c.command == command as u32 {
                return Ok(c);
            }
        }
    }

    /// Reports ready (every port is open) and waits for the start; returns the start command.
    pub fn ready(&mut self) -> Result<Control, BusError> {
        self.send_status(RoleState::Ready, RoleReport::default())?;
        self.wait_for(ControlCommand::Start)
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
