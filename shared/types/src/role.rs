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
    /// The look-ahead sensor (a run whose controllers read it: `[sensor]`).
    Sensor,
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
            Role::Sensor => 5,
        }
    }

    /// The role of a code.
    pub fn from_code(code: u32) -> Option<Role> {
        Self::STEPPING
            .into_iter()
            .chain([Role::Logger, Role::Sensor])
            .find(|r| r.code() == code)
    }

    /// The name of the role's iceoryx2 node: `plant`, `controller-FL`, ...
    pub fn node_name(self) -> String {
        self.to_string().replace(':', "-")
    }

    /// The role's command-line name: `road`, `plant`, `controller`, `actuator`, `logger`,
    /// `sensor`.
    pub fn command(self) -> &'static str {
        match self {
            Role::Road => "road",
            Role::Plant => "plant",
            Role::Controller(_) => "controller",
            Role::Actuator => "actuator",
            Role::Logger => "logger",
            Role::Sensor => "sensor",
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
                "sensor" => Ok(Role::Sensor),
                _ => Err(format!(
                    "unknown role `{s}`; expected road, plant, controller:CORNER, actuator, \
                     logger or sensor"
                )),
            },
            _ => Err(format!("unknown role `{s}`")),
        }
    }
}
