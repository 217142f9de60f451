//! The fault schedule of a run: the scenario's validated `[[fault]]` entries as typed faults on
//! the step grid, so that every role and both runners apply a fault at the same step.
//!
//! A fault at `at_s` is active from the first step k with t_k >= at_s up to, not including, the
//! first step with t_k >= until_s (to the end of the run without `until_s`).

use crate::scenario::{FaultSpec, Scenario, stream};
use crate::{Corner, Role};

/// What a fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// The actuator hardware of one corner.
    Actuator(Corner),
    /// The output of one corner's controller.
    Controller(Corner),
    /// A role's process.
    Process(Role),
    /// A stream, by topic label.
    Stream(&'static str),
}

/// What happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    /// The coil circuit is open: no current, no force.
    OpenCircuit,
    /// The coil terminals are shorted: the back-EMF drives the current, the actuator is a passive
    /// electromagnetic damper.
    ShortCircuit,
    /// The current sticks: at this value (A), or at the current when the fault starts.
    StuckCurrent(Option<f64>),
    /// The force is scaled by this factor in [0, 1].
    Derate(f64),
    /// The controller sends NaN.
    Nan,
    /// The controller sends a current far beyond the actuator's limit.
    OutOfRange,
    /// SIGKILL.
    Kill,
    /// SIGSTOP, then SIGCONT at the end.
    Stop,
    /// Samples delayed (ms).
    Delay(f64),
    /// A fraction of the samples dropped.
    Drop(f64),
}

impl Kind {
    /// The scenario's name of the kind.
    pub fn name(&self) -> &'static str {
        match self {
            Kind::OpenCircuit => "open-circuit",
            Kind::ShortCircuit => "short-circuit",
            Kind::StuckCurrent(_) => "stuck-current",
            Kind::Derate(_) => "derate",
            Kind::Nan => "nan",
            Kind::OutOfRange => "out-of-range",
            Kind::Kill => "kill",
            Kind::Stop => "stop",
            Kind::Delay(_) => "delay",
            Kind::Drop(_) => "drop",
        }
    }
}

/// One scheduled fault on the step grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Its index among the scenario's `[[fault]]` entries.
    pub index: usize,
    /// The scenario's target string, e.g. `actuator:FL`.
    pub target_name: String,
    /// What it hits.
    pub target: Target,
    /// What happens.
    pub kind: Kind,
    /// First step it is active.
    pub start_step: u64,
    /// First step it is no longer active; `None`: to the end of the run.
    pub end_step: Option<u64>,
}

impl Fault {
    /// Whether it is active at step `k`.
    pub fn active(&self, k: u64) -> bool {
        k >= self.start_step && self.end_step.is_none_or(|e| k < e)
    }
}

/// The first step k with k dt >= t (to round-off: a time on the grid gives its own step).
pub fn step_at(t_s: f64, dt_s: f64) -> u64 {
    let k = t_s / dt_s;
    let nearest = k.round();
    if (k - nearest).abs() < 1e-9 * nearest.max(1.0) {
        nearest as u64
    } else {
        k.ceil() as u64
    }
}

fn parse_target(s: &str) -> Option<Target> {
    let parts: Vec<&str> = s.split(':').collect();
    let corner = |c: &str| c.parse::<Corner>().ok();
    Some(match parts.as_slice() {
        ["actuator", c] => Target::Actuator(corner(c)?),
        ["controller", c] => Target::Controller(corner(c)?),
        ["process", "controller", c] => Target::Process(Role::Controller(corner(c)?)),
        ["process", name] => Target::Process(name.parse().ok()?),
        ["stream", name] => Target::Stream(
            crate::scenario::STREAM_NAMES
                .iter()
                .find(|n| *n == name)
                .copied()?,
        ),
        _ => return None,
    })
}

fn parse_kind(f: &FaultSpec) -> Option<Kind> {
    Some(match f.kind.as_str() {
        "open-circuit" => Kind::OpenCircuit,
        "short-circuit" => Kind::ShortCircuit,
        "stuck-current" => Kind::StuckCurrent(f.current_a),
        "derate" => Kind::Derate(f.factor?),
        "nan" => Kind::Nan,
        "out-of-range" => Kind::OutOfRange,
        "kill" => Kind::Kill,
        "stop" => Kind::Stop,
        "delay" => Kind::Delay(f.delay_ms?),
        "drop" => Kind::Drop(f.fraction?),
        _ => return None,
    })
}

/// Every fault of a validated scenario, in the scenario's order. (Validation has checked targets
/// and kinds, so none is left out.)
pub fn schedule(s: &Scenario) -> Vec<Fault> {
    s.faults
        .iter()
        .enumerate()
        .filter_map(|(index, f)| {
            Some(Fault {
                index,
                target_name: f.target.clone(),
                target: parse_target(&f.target)?,
                kind: parse_kind(f)?,
                start_step: step_at(f.at_s, s.dt_s),
                end_step: f.until_s.map(|u| step_at(u, s.dt_s)),
            })
        })
        .collect()
}

/// The command corner `corner`'s controller sends at step `k`: `command`, unless a controller
/// fault of `schedule` is active (`nan`: NaN; `out-of-range`: a thousand times `limit_a`).
pub fn controller_output(
    schedule: &[Fault],
    corner: Corner,
    k: u64,
    command: f64,
    limit_a: f64,
) -> f64 {
    let fault = schedule
        .iter()
        .find(|f| f.target == Target::Controller(corner) && f.active(k));
    match fault.map(|f| f.kind) {
        Some(Kind::Nan) => f64::NAN,
        Some(Kind::OutOfRange) => 1000.0 * limit_a.max(1.0),
        _ => command,
    }
}

/// How long the publisher of `stream` holds its sample of step `k` back, if a `delay` fault on
/// that stream is active then (the publishing role sleeps before it sends: the fault itself).
pub fn stream_delay(schedule: &[Fault], stream: &str, k: u64) -> Option<std::time::Duration> {
    schedule.iter().find_map(|f| match (f.target, f.kind) {
        (Target::Stream(name), Kind::Delay(ms)) if name == stream && f.active(k) => {
            Some(std::time::Duration::from_secs_f64(ms.max(0.0) / 1000.0))
        }
        _ => None,
    })
}

/// Whether the sample of step `k` of `stream` for `corner` is lost to an active `drop` fault.
/// The receiver applies it (it finds the sample missing at once instead of after a deadline),
/// and the choice is a hash of the fault, the step and the corner: the same samples are lost in
/// every run and in both runners.
pub fn dropped(schedule: &[Fault], stream: &str, k: u64, corner: Corner) -> bool {
    schedule.iter().any(|f| match (f.target, f.kind) {
        (Target::Stream(name), Kind::Drop(fraction)) if name == stream && f.active(k) => {
            let key = (f.index as u64) << 56 ^ (corner.index() as u64) << 48 ^ k;
            uniform(key) < fraction
        }
        _ => false,
    })
}

/// What a receiver of `stream` works with at step `k`: the fresh sample, or, when that one is
/// dropped, the last one it got (a zero-order hold), which `last` keeps.
pub fn held<T: Copy>(
    schedule: &[Fault],
    (stream, k, corner): (&str, u64, Corner),
    fresh: T,
    last: &mut Option<T>,
) -> T {
    if dropped(schedule, stream, k, corner)
        && let Some(l) = *last
    {
        return l;
    }
    *last = Some(fresh);
    fresh
}

/// A uniform number in [0, 1) from a key (splitmix64's finaliser).
fn uniform(key: u64) -> f64 {
    let mut z = key.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// What became of one scheduled fault, in steps (t = step dt).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultRecord {
    /// Index among the scenario's faults.
    pub index: usize,
    /// Target, as in the scenario.
    pub target: String,
    /// Kind, as in the scenario.
    pub kind: &'static str,
    /// The step it was injected at.
    pub injected_step: u64,
    /// The step the run first showed it (a corner's health), if it did.
    pub detected_step: Option<u64>,
    /// The step from which the corner was in its fallback, if it was.
    pub handled_step: Option<u64>,
    /// The step it ended at (`until_s`), if it did.
    pub ended_step: Option<u64>,
    /// The first step after detection at which its corner left the fallback (a controller back
    /// from a stall, say), if it did.
    pub recovered_step: Option<u64>,
    /// How it was handled.
    pub handling: String,
}

/// The health code a fault shows on its corner, and the corner, for faults the actuator output
/// reveals.
fn shows_as(f: &Fault, health_now: &[u32; 4]) -> Option<(usize, u32)> {
    match (f.target, f.kind) {
        // A lost command, at whichever corner loses one first.
        (Target::Stream(stream::CURRENT_COMMAND), Kind::Drop(_)) => health_now
            .iter()
            .position(|&h| h == health::COMMAND_MISSING)
            .map(|i| (i, health::COMMAND_MISSING)),
        (Target::Actuator(c), Kind::OpenCircuit) => Some((c.index(), health::OPEN_CIRCUIT)),
        (Target::Actuator(c), Kind::ShortCircuit) => Some((c.index(), health::SHORT_CIRCUIT)),
        (Target::Actuator(c), Kind::StuckCurrent(_)) => Some((c.index(), health::STUCK_CURRENT)),
        (Target::Actuator(c), Kind::Derate(_)) => Some((c.index(), health::DERATED)),
        (Target::Controller(c), _) => Some((c.index(), health::COMMAND_INVALID)),
        (Target::Process(Role::Controller(c)), _) => Some((c.index(), health::COMMAND_MISSING)),
        (Target::Process(Role::Actuator), _) => Some((0, health::ACTUATOR_LOST)),
        _ => None,
    }
}

/// Follows the actuator health of every step and turns it into fault records and events.
#[derive(Debug, Clone)]
pub struct Watcher {
    schedule: Vec<Fault>,
    records: Vec<FaultRecord>,
    health: [u32; 4],
}

impl Watcher {
    /// A watcher of `schedule`.
    pub fn new(schedule: &[Fault]) -> Self {
        Self {
            records: schedule
                .iter()
                .map(|f| FaultRecord {
                    index: f.index,
                    target: f.target_name.clone(),
                    kind: f.kind.name(),
                    injected_step: f.start_step,
                    detected_step: None,
                    handled_step: None,
                    ended_step: None,
                    recovered_step: None,
                    handling: String::new(),
                })
                .collect(),
            schedule: schedule.to_vec(),
            health: [health::HEALTHY; 4],
        }
    }

    /// Takes the corners' health of step `k`; returns the events of this step.
    pub fn step(&mut self, k: u64, health_now: &[u32; 4]) -> Vec<String> {
        let mut events = Vec::new();
        for (f, r) in self.schedule.iter().zip(self.records.iter_mut()) {
            if k == f.start_step {
                events.push(format!(
                    "fault {} injected: {} {}",
                    f.index, r.target, r.kind
                ));
            }
            if f.end_step == Some(k) {
                r.ended_step = Some(k);
                events.push(format!("fault {} ended: {} {}", f.index, r.target, r.kind));
            }
            if let Some((corner, code)) = shows_as(f, health_now)
                && !matches!(f.kind, Kind::Drop(_))
                && r.detected_step.is_some()
                && r.recovered_step.is_none()
                && health_now[corner] != code
            {
                r.recovered_step = Some(k);
                events.push(format!(
                    "fault {} recovered at step {k}: {} {}",
                    f.index,
                    Corner::ALL[corner],
                    health::name(health_now[corner])
                ));
            }
            if let Some((corner, code)) = shows_as(f, health_now)
                && r.detected_step.is_none()
                && k >= f.start_step
                && health_now[corner] == code
            {
                r.detected_step = Some(k);
                r.handled_step = Some(k);
                r.handling = format!(
                    "{}: {}",
                    Corner::ALL[corner],
                    match code {
                        health::COMMAND_INVALID | health::COMMAND_MISSING =>
                            "zero current (passive)",
                        health::OPEN_CIRCUIT => "no force (passive strut)",
                        health::ACTUATOR_LOST => "no force at any corner (passive struts)",
                        health::SHORT_CIRCUIT => "passive electromagnetic damper",
                        _ => "actuator degraded, still driven",
                    }
                );
                events.push(format!(
                    "fault {} detected and handled at step {k}: {}",
                    f.index, r.handling
                ));
            }
        }
        for (i, (&now, before)) in health_now.iter().zip(self.health.iter_mut()).enumerate() {
            if now != *before {
                events.push(format!(
                    "{} actuator: {} -> {}",
                    Corner::ALL[i],
                    health::name(*before),
                    health::name(now)
                ));
                *before = now;
            }
        }
        events
    }

    /// The records so far.
    pub fn records(&self) -> &[FaultRecord] {
        &self.records
    }
}

/// Health codes in [`crate::samples::ActuatorCorner::health`].
pub mod health {
    /// Working.
    pub const HEALTHY: u32 = 0;
    /// Open circuit: no force.
    pub const OPEN_CIRCUIT: u32 = 1;
    /// Short circuit: a passive damper.
    pub const SHORT_CIRCUIT: u32 = 2;
    /// Current stuck.
    pub const STUCK_CURRENT: u32 = 3;
    /// Force derated.
    pub const DERATED: u32 = 4;
    /// The command was invalid (not finite, beyond the limit): zero current instead.
    pub const COMMAND_INVALID: u32 = 5;
    /// The command did not come (its controller is dead or late): zero current instead.
    pub const COMMAND_MISSING: u32 = 6;
    /// The actuator process is gone: no force (the plant reports this for it).
    pub const ACTUATOR_LOST: u32 = 7;

    /// A name for events and summaries.
    pub fn name(code: u32) -> &'static str {
        match code {
            HEALTHY => "healthy",
            OPEN_CIRCUIT => "open circuit",
            SHORT_CIRCUIT => "short circuit",
            STUCK_CURRENT => "stuck current",
            DERATED => "derated",
            COMMAND_INVALID => "invalid command, zero current",
            COMMAND_MISSING => "missing command, zero current",
            ACTUATOR_LOST => "actuator process lost, no force",
            _ => "unknown",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_land_on_the_step_grid() {
        assert_eq!(step_at(2.0, 0.001), 2000);
        assert_eq!(step_at(0.0, 0.001), 0);
        assert_eq!(step_at(0.0015, 0.001), 2);
        assert_eq!(step_at(0.3, 0.1), 3, "0.3 / 0.1 is 2.9999999999999996");
    }

    #[test]
    fn targets_and_kinds_parse() {
        assert_eq!(
            parse_target("actuator:FL"),
            Some(Target::Actuator(Corner::FrontLeft))
        );
        assert_eq!(
            parse_target("process:controller:RR"),
            Some(Target::Process(Role::Controller(Corner::RearRight)))
        );
        assert_eq!(
            parse_target("process:logger"),
            Some(Target::Process(Role::Logger))
        );
        assert_eq!(
            parse_target("stream:plant-state"),
            Some(Target::Stream("plant-state"))
        );
        assert_eq!(parse_target("actuator:XX"), None);
        let f = Fault {
            index: 0,
            target_name: "actuator:FL".into(),
            target: Target::Actuator(Corner::FrontLeft),
            kind: Kind::OpenCircuit,
            start_step: 10,
            end_step: Some(20),
        };
        assert!(!f.active(9) && f.active(10) && f.active(19) && !f.active(20));
    }
}
