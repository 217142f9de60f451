//! The fault watcher: it follows the actuator health of every step and turns it into fault
//! records (injected, detected, handled, ended, recovered) and typed events.

use super::{Fault, Kind, Target};
use crate::events::{Event, EventKind};
use crate::health::Health;
use crate::stream;
use crate::{Corner, Role};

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
    /// Injected by hand into the running run (`emsus fault`), not scheduled by the scenario.
    pub manual: bool,
}

impl FaultRecord {
    /// The record of `f` before anything happened.
    fn of(f: &Fault, manual: bool) -> Self {
        Self {
            index: f.index,
            target: f.target_name.clone(),
            kind: f.kind_name,
            injected_step: f.start_step,
            detected_step: None,
            handled_step: None,
            ended_step: None,
            recovered_step: None,
            handling: String::new(),
            manual,
        }
    }
}

/// The health a fault shows on its corner, and the corner, for faults the actuator output
/// reveals.
fn shows_as(f: &Fault, health_now: &[Health; 4]) -> Option<(usize, Health)> {
    match (f.target, f.kind) {
        // A lost command, at whichever corner loses one first.
        (Target::Stream(stream::CURRENT_COMMAND), Kind::Drop(_)) => health_now
            .iter()
            .position(|&h| h == Health::CommandMissing)
            .map(|i| (i, Health::CommandMissing)),
        (Target::Actuator(c), Kind::OpenCircuit) => Some((c.index(), Health::OpenCircuit)),
        (Target::Actuator(c), Kind::ShortCircuit) => Some((c.index(), Health::ShortCircuit)),
        (Target::Actuator(c), Kind::StuckCurrent(_)) => Some((c.index(), Health::StuckCurrent)),
        (Target::Actuator(c), Kind::Derate(_)) => Some((c.index(), Health::Derated)),
        (Target::Controller(c), _) => Some((c.index(), Health::CommandInvalid)),
        (Target::Process(Role::Controller(c)), _) => Some((c.index(), Health::CommandMissing)),
        (Target::Process(Role::Actuator), _) => Some((0, Health::ActuatorLost)),
        _ => None,
    }
}

/// Follows the actuator health of every step and turns it into fault records and events.
#[derive(Debug, Clone)]
pub struct Watcher {
    schedule: Vec<Fault>,
    records: Vec<FaultRecord>,
    health: [Health; 4],
}

impl Watcher {
    /// A watcher of `schedule`.
    pub fn new(schedule: &[Fault]) -> Self {
        Self {
            records: schedule.iter().map(|f| FaultRecord::of(f, false)).collect(),
            schedule: schedule.to_vec(),
            health: [Health::Healthy; 4],
        }
    }

    /// Takes the corners' health of step `k`; returns the events of this step.
    pub fn step(&mut self, k: u64, health_now: &[Health; 4]) -> Vec<Event> {
        let mut events = Vec::new();
        for (f, r) in self.schedule.iter().zip(self.records.iter_mut()) {
            let corner_of = |t: Target| match t {
                Target::Actuator(c)
                | Target::Controller(c)
                | Target::Process(Role::Controller(c)) => Some(c),
                _ => None,
            };
            if k == f.start_step {
                events.push(Event::new(
                    EventKind::FaultInjected,
                    k,
                    corner_of(f.target),
                    format!("fault {} injected: {} {}", f.index, r.target, r.kind),
                ));
            }
            if f.end_step == Some(k) {
                r.ended_step = Some(k);
                events.push(Event::new(
                    EventKind::FaultEnded,
                    k,
                    corner_of(f.target),
                    format!("fault {} ended: {} {}", f.index, r.target, r.kind),
                ));
            }
            if let Some((corner, health)) = shows_as(f, health_now)
                && !matches!(f.kind, Kind::Drop(_))
                && r.detected_step.is_some()
                && r.recovered_step.is_none()
                && health_now[corner] != health
            {
                r.recovered_step = Some(k);
                events.push(Event::new(
                    EventKind::FaultRecovered,
                    k,
                    Some(Corner::ALL[corner]),
                    format!(
                        "fault {} recovered at step {k}: {} {}",
                        f.index,
                        Corner::ALL[corner],
                        health_now[corner].name()
                    ),
                ));
            }
            if let Some((corner, health)) = shows_as(f, health_now)
                && r.detected_step.is_none()
                && k >= f.start_step
                && health_now[corner] == health
            {
                r.detected_step = Some(k);
                r.handled_step = Some(k);
                // A lost actuator process is every corner's fallback, not one corner's.
                r.handling = if health == Health::ActuatorLost {
                    format!("all corners: {}", health.fallback())
                } else {
                    format!("{}: {}", Corner::ALL[corner], health.fallback())
                };
                events.push(Event::new(
                    EventKind::FaultDetected,
                    k,
                    Some(Corner::ALL[corner]),
                    format!(
                        "fault {} detected and handled at step {k}: {}",
                        f.index, r.handling
                    ),
                ));
            }
        }
        for (i, (&now, before)) in health_now.iter().zip(self.health.iter_mut()).enumerate() {
            if now != *before {
                events.push(Event::new(
                    EventKind::HealthChanged,
                    k,
                    Some(Corner::ALL[i]),
                    format!(
                        "{} actuator: {} -> {}",
                        Corner::ALL[i],
                        before.name(),
                        now.name()
                    ),
                ));
                *before = now;
            }
        }
        events
    }

    /// Watches a fault injected by hand from its `start_step` on (a step not yet taken).
    pub fn add_manual(&mut self, f: &Fault) {
        self.records.push(FaultRecord::of(f, true));
        self.schedule.push(f.clone());
    }

    /// The records so far.
    pub fn records(&self) -> &[FaultRecord] {
        &self.records
    }
}
