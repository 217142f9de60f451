//! The fault grammar: how a scenario writes a fault (`[[fault]]`), the one table of fault kinds
//! (which targets each fits, which parameter it takes), and the checks of a written fault.
//! Validation and scheduling both read [`KINDS`]: a new kind is one row here and the code that
//! applies it.

use serde::{Deserialize, Serialize};

use super::{Kind, Target};
use crate::problems::Problems;
use crate::stream;
use crate::{Corner, Role};

/// A scheduled fault as written in the scenario; [`super::schedule`] types it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Sim time the fault starts (s), inside the run.
    pub at_s: f64,
    /// Sim time the fault ends (s); absent: until the end of the run.
    pub until_s: Option<f64>,
    /// What it hits: `actuator:FL`, `controller:RR`, `process:plant`, `process:controller:FL`,
    /// `stream:NAME`, ...
    pub target: String,
    /// What happens; which kinds fit which target is checked.
    pub kind: String,
    /// derate: force factor in [0, 1].
    pub factor: Option<f64>,
    /// stuck-current: the current it sticks at (A); default the current at the fault.
    pub current_a: Option<f64>,
    /// stream delay (ms).
    pub delay_ms: Option<f64>,
    /// stream drop: fraction of samples dropped, in [0, 1].
    pub fraction: Option<f64>,
    /// sensor noisy: the noise added to the sensor's model (standard deviation, m).
    pub noise_m: Option<f64>,
}

/// The parameter keys of a fault; each kind takes at most one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKey {
    /// `factor`, in [0, 1].
    Factor,
    /// `current_a`, finite (A).
    CurrentA,
    /// `delay_ms`, 0 or more (ms).
    DelayMs,
    /// `fraction`, in [0, 1].
    Fraction,
    /// `noise_m`, 0 or more (m).
    NoiseM,
}

impl ParamKey {
    /// Every parameter key, in the order problems are reported.
    pub const ALL: [ParamKey; 5] = [
        ParamKey::Factor,
        ParamKey::CurrentA,
        ParamKey::DelayMs,
        ParamKey::Fraction,
        ParamKey::NoiseM,
    ];

    /// The key in the scenario.
    pub fn name(self) -> &'static str {
        match self {
            ParamKey::Factor => "factor",
            ParamKey::CurrentA => "current_a",
            ParamKey::DelayMs => "delay_ms",
            ParamKey::Fraction => "fraction",
            ParamKey::NoiseM => "noise_m",
        }
    }

    /// Its value in a written fault.
    pub fn of(self, f: &FaultSpec) -> Option<f64> {
        match self {
            ParamKey::Factor => f.factor,
            ParamKey::CurrentA => f.current_a,
            ParamKey::DelayMs => f.delay_ms,
            ParamKey::Fraction => f.fraction,
            ParamKey::NoiseM => f.noise_m,
        }
    }

    fn check(self, key: &str, v: f64, p: &mut Problems) {
        match self {
            ParamKey::Factor | ParamKey::Fraction => {
                if !(0.0..=1.0).contains(&v) {
                    p.add(key, format!("must be between 0 and 1, got {v}"));
                }
            }
            ParamKey::CurrentA => {
                p.finite(key, v);
            }
            ParamKey::DelayMs | ParamKey::NoiseM => p.non_negative(key, v),
        }
    }
}

/// One fault kind: its name, the targets it fits, its parameter and how it is typed.
pub struct KindInfo {
    /// The name in the scenario.
    pub name: &'static str,
    /// Whether it fits a target.
    pub fits: fn(&Target) -> bool,
    /// Its parameter, if any, and whether it must be given.
    pub param: Option<(ParamKey, bool)>,
    /// The typed kind, from the parameter's value.
    make: fn(Option<f64>) -> Kind,
}

fn actuator(t: &Target) -> bool {
    matches!(t, Target::Actuator(_))
}
fn controller(t: &Target) -> bool {
    matches!(t, Target::Controller(_))
}
fn process(t: &Target) -> bool {
    matches!(t, Target::Process(_))
}
fn sensor(t: &Target) -> bool {
    matches!(t, Target::Sensor)
}
fn any_stream(t: &Target) -> bool {
    matches!(t, Target::Stream(_))
}
/// A `drop` may hit a command (a passive step at its corner) or a state (a step on the
/// controller's last measurement). The road and the force carry the lock-step itself, so losing
/// one of their samples has no meaning the physics could show.
fn droppable_stream(t: &Target) -> bool {
    matches!(t, Target::Stream(s) if DROPPABLE_STREAMS.contains(s))
}

/// Streams a `drop` may hit.
pub const DROPPABLE_STREAMS: [&str; 2] = [stream::PLANT_STATE, stream::CURRENT_COMMAND];

/// Every fault kind, in the order error messages list them.
pub const KINDS: [KindInfo; 14] = [
    KindInfo {
        name: "open-circuit",
        fits: actuator,
        param: None,
        make: |_| Kind::OpenCircuit,
    },
    KindInfo {
        name: "short-circuit",
        fits: actuator,
        param: None,
        make: |_| Kind::ShortCircuit,
    },
    KindInfo {
        name: "stuck-current",
        fits: actuator,
        param: Some((ParamKey::CurrentA, false)),
        make: Kind::StuckCurrent,
    },
    KindInfo {
        name: "derate",
        fits: actuator,
        param: Some((ParamKey::Factor, true)),
        make: |v| Kind::Derate(v.unwrap_or(1.0)),
    },
    KindInfo {
        name: "nan",
        fits: controller,
        param: None,
        make: |_| Kind::Nan,
    },
    KindInfo {
        name: "out-of-range",
        fits: controller,
        param: None,
        make: |_| Kind::OutOfRange,
    },
    KindInfo {
        name: "kill",
        fits: process,
        param: None,
        make: |_| Kind::Kill,
    },
    KindInfo {
        name: "stop",
        fits: process,
        param: None,
        make: |_| Kind::Stop,
    },
    KindInfo {
        name: "delay",
        fits: any_stream,
        param: Some((ParamKey::DelayMs, true)),
        make: |v| Kind::Delay(v.unwrap_or(0.0)),
    },
    KindInfo {
        name: "drop",
        fits: droppable_stream,
        param: Some((ParamKey::Fraction, true)),
        make: |v| Kind::Drop(v.unwrap_or(0.0)),
    },
    KindInfo {
        name: "lost",
        fits: sensor,
        param: None,
        make: |_| Kind::Lost,
    },
    KindInfo {
        name: "frozen",
        fits: sensor,
        param: None,
        make: |_| Kind::Frozen,
    },
    KindInfo {
        name: "noisy",
        fits: sensor,
        param: Some((ParamKey::NoiseM, true)),
        make: |v| Kind::Noisy(v.unwrap_or(0.0)),
    },
    KindInfo {
        name: "blind",
        fits: sensor,
        param: None,
        make: |_| Kind::Blind,
    },
];

/// The row of a kind's name.
pub fn kind_info(name: &str) -> Option<&'static KindInfo> {
    KINDS.iter().find(|k| k.name == name)
}

/// Processes a `process:` fault may name.
const PROCESS_NAMES: [&str; 5] = ["road", "plant", "actuator", "logger", "sensor"];

/// A target as written (`actuator:FL`, `process:controller:RR`, `stream:plant-state`), or why it
/// is not one.
pub fn parse_target(s: &str) -> Result<Target, String> {
    let parts: Vec<&str> = s.split(':').collect();
    let corner = |c: &str| c.parse::<Corner>().ok();
    let target = match parts.as_slice() {
        ["actuator", c] => corner(c).map(Target::Actuator),
        ["controller", c] => corner(c).map(Target::Controller),
        ["sensor"] => Some(Target::Sensor),
        ["process", "controller", c] => corner(c).map(|c| Target::Process(Role::Controller(c))),
        ["process", name] if PROCESS_NAMES.contains(name) => name.parse().ok().map(Target::Process),
        ["stream", name] => stream::ALL
            .iter()
            .find(|n| *n == name)
            .map(|n| Target::Stream(n)),
        _ => None,
    };
    target.ok_or_else(|| {
        format!(
            "unknown target `{s}`; expected actuator:CORNER, controller:CORNER, sensor, \
             process:road|plant|actuator|logger|sensor, process:controller:CORNER or \
             stream:{} (CORNER is FL, FR, RL or RR)",
            stream::ALL.join("|")
        )
    })
}

/// The names of the kinds that fit a target as written, or why the target is unknown.
pub fn kinds_for_target(target: &str) -> Result<Vec<&'static str>, String> {
    let t = parse_target(target)?;
    Ok(KINDS
        .iter()
        .filter(|k| (k.fits)(&t))
        .map(|k| k.name)
        .collect())
}

/// The typed target and kind of a written fault, or the problem with them (`key`, message).
pub fn typed(f: &FaultSpec) -> Result<(Target, Kind), (&'static str, String)> {
    let target = parse_target(&f.target).map_err(|m| ("target", m))?;
    let info = kind_info(&f.kind)
        .filter(|k| (k.fits)(&target))
        .ok_or_else(|| {
            let kinds: Vec<&str> = KINDS
                .iter()
                .filter(|k| (k.fits)(&target))
                .map(|k| k.name)
                .collect();
            (
                "kind",
                format!(
                    "unknown kind `{}` for target `{}`; expected one of {}",
                    f.kind,
                    f.target,
                    kinds.join(", ")
                ),
            )
        })?;
    Ok((target, (info.make)(info.param.and_then(|(k, _)| k.of(f)))))
}

impl FaultSpec {
    /// Every problem of the `i`-th fault of a run of `duration_s`.
    pub(crate) fn validate(&self, p: &mut Problems, i: usize, duration_s: f64) {
        let key = |k: &str| format!("fault[{i}].{k}");
        if p.finite(&key("at_s"), self.at_s) && !(0.0..duration_s).contains(&self.at_s) {
            p.add(
                &key("at_s"),
                format!(
                    "must be inside the run, 0 <= at_s < duration_s = {duration_s}, got {}",
                    self.at_s
                ),
            );
        }
        if let Some(u) = self.until_s
            && p.finite(&key("until_s"), u)
            && (u <= self.at_s || u > duration_s)
        {
            p.add(
                &key("until_s"),
                format!(
                    "must be after at_s = {} and at most duration_s = {duration_s}, got {u}",
                    self.at_s
                ),
            );
        }
        if let Err((k, message)) = typed(self) {
            p.add(&key(k), message);
        }
        // The parameters, by the kind's row (an unknown kind takes none).
        let wanted = kind_info(&self.kind).and_then(|k| k.param);
        for param in ParamKey::ALL {
            let v = param.of(self);
            match wanted {
                Some((w, required)) if w == param => {
                    if required && v.is_none() {
                        p.add(
                            &key(param.name()),
                            format!("is required for kind = \"{}\"", self.kind),
                        );
                    }
                }
                _ => p.not_for(&key(param.name()), &v, &self.kind),
            }
            if let Some(v) = v {
                param.check(&key(param.name()), v, p);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_parse_and_every_target_kind_has_kinds() {
        assert_eq!(
            parse_target("actuator:FL"),
            Ok(Target::Actuator(Corner::FrontLeft))
        );
        assert_eq!(
            parse_target("process:controller:RR"),
            Ok(Target::Process(Role::Controller(Corner::RearRight)))
        );
        assert_eq!(
            parse_target("process:logger"),
            Ok(Target::Process(Role::Logger))
        );
        assert_eq!(
            parse_target("stream:plant-state"),
            Ok(Target::Stream("plant-state"))
        );
        assert!(parse_target("actuator:XX").is_err());
        assert!(parse_target("process:controller").is_err());
        assert_eq!(
            kinds_for_target("stream:road"),
            Ok(vec!["delay"]),
            "the road cannot be dropped"
        );
        assert_eq!(
            kinds_for_target("stream:current-command"),
            Ok(vec!["delay", "drop"])
        );
        assert_eq!(
            kinds_for_target("actuator:RL"),
            Ok(vec![
                "open-circuit",
                "short-circuit",
                "stuck-current",
                "derate"
            ])
        );
    }

    #[test]
    fn a_kind_types_with_its_parameter() {
        let spec = |kind: &str, target: &str| FaultSpec {
            at_s: 0.0,
            until_s: None,
            target: target.into(),
            kind: kind.into(),
            factor: Some(0.5),
            current_a: None,
            delay_ms: None,
            fraction: None,
            noise_m: None,
        };
        assert_eq!(
            typed(&spec("derate", "actuator:FL")),
            Ok((Target::Actuator(Corner::FrontLeft), Kind::Derate(0.5)))
        );
        assert_eq!(
            typed(&spec("stuck-current", "actuator:FL")).map(|t| t.1),
            Ok(Kind::StuckCurrent(None))
        );
        assert!(matches!(
            typed(&spec("drop", "stream:road")),
            Err(("kind", _))
        ));
    }
}
