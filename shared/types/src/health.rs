//! The health of one corner's actuator, as the actuator output carries it
//! ([`crate::samples::ActuatorCorner::health`] holds its code).

/// The health of one corner's actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[repr(u32)]
pub enum Health {
    /// Working.
    #[default]
    Healthy = 0,
    /// Open circuit: no force.
    OpenCircuit = 1,
    /// Short circuit: a passive damper.
    ShortCircuit = 2,
    /// Current stuck.
    StuckCurrent = 3,
    /// Force derated.
    Derated = 4,
    /// The command was invalid (not finite, beyond the limit): zero current instead.
    CommandInvalid = 5,
    /// The command did not come (its controller is dead or late): zero current instead.
    CommandMissing = 6,
    /// The actuator process is gone: no force (the plant reports this for it).
    ActuatorLost = 7,
}

impl Health {
    /// Every health, in code order.
    pub const ALL: [Health; 8] = [
        Health::Healthy,
        Health::OpenCircuit,
        Health::ShortCircuit,
        Health::StuckCurrent,
        Health::Derated,
        Health::CommandInvalid,
        Health::CommandMissing,
        Health::ActuatorLost,
    ];

    /// The code on the bus.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// The health of a code on the bus; an unknown code (a sample of a newer layout) is `None`.
    pub fn from_code(code: u32) -> Option<Health> {
        Self::ALL.into_iter().find(|h| h.code() == code)
    }

    /// A name for events and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Health::Healthy => "healthy",
            Health::OpenCircuit => "open circuit",
            Health::ShortCircuit => "short circuit",
            Health::StuckCurrent => "stuck current",
            Health::Derated => "derated",
            Health::CommandInvalid => "invalid command, zero current",
            Health::CommandMissing => "missing command, zero current",
            Health::ActuatorLost => "actuator process lost, no force",
        }
    }

    /// What the corner does in this health, for the fault records.
    pub fn fallback(self) -> &'static str {
        match self {
            Health::CommandInvalid | Health::CommandMissing => "zero current (passive)",
            Health::OpenCircuit => "no force (passive strut)",
            Health::ActuatorLost => "no force (passive struts)",
            Health::ShortCircuit => "passive electromagnetic damper",
            Health::Healthy | Health::StuckCurrent | Health::Derated => {
                "actuator degraded, still driven"
            }
        }
    }
}

/// The health of each corner of an actuator output sample (an unknown code reads as healthy:
/// validation of the sample's layout version keeps it from happening).
pub fn of_sample(s: &crate::samples::ActuatorOutput) -> [Health; 4] {
    s.corners
        .map(|c| Health::from_code(c.health).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_names_differ() {
        for h in Health::ALL {
            assert_eq!(Health::from_code(h.code()), Some(h));
        }
        assert_eq!(Health::from_code(99), None);
        let names: std::collections::BTreeSet<_> = Health::ALL.iter().map(|h| h.name()).collect();
        assert_eq!(names.len(), Health::ALL.len());
    }
}
