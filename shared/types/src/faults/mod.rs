//! Faults: the grammar and table of kinds ([`table`]), the schedule of a run (the scenario's
//! validated `[[fault]]` entries as typed faults on the step grid, so that every role and both
//! runners apply a fault at the same step), the receiver-side stream faults, the publisher-side
//! delay (applied by the bus's `Delayed` outbox) and the watcher that turns the actuator's health into records and events
//! ([`Watcher`]).
//!
//! A fault at `at_s` is active from the first step k with t_k >= at_s up to, not including, the
//! first step with t_k >= until_s (to the end of the run without `until_s`).

pub mod table;
mod watch;

pub use table::FaultSpec;
pub use watch::{FaultRecord, Watcher};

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
    /// The look-ahead sensor (`[sensor]`).
    Sensor,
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
    /// The sensor sends no frame any more.
    Lost,
    /// The sensor sends its last frame again and again, stamped as new.
    Frozen,
    /// The sensor's heights carry this much more noise (standard deviation, m) than its model.
    Noisy(f64),
    /// The sensor is blinded (sun, spray): its frames are lost for the stretch.
    Blind,
}

/// One scheduled fault on the step grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Fault {
    /// Its index among the scenario's `[[fault]]` entries.
    pub index: usize,
    /// The scenario's target string, e.g. `actuator:FL`.
    pub target_name: String,
    /// The kind's name in the scenario, e.g. `open-circuit`.
    pub kind_name: &'static str,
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

/// Every fault of a validated scenario's `[[fault]]` entries on a grid of `dt_s`, in the
/// scenario's order. (Validation has checked targets and kinds, so none is left out.)
pub fn schedule(specs: &[FaultSpec], dt_s: f64) -> Vec<Fault> {
    specs
        .iter()
        .enumerate()
        .filter_map(|(index, f)| {
            let (target, kind) = table::typed(f).ok()?;
            Some(Fault {
                index,
                target_name: f.target.clone(),
                kind_name: table::kind_info(&f.kind)?.name,
                target,
                kind,
                start_step: step_at(f.at_s, dt_s),
                end_step: f.until_s.map(|u| step_at(u, dt_s)),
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
        // The others are not a controller's (the faults table refuses them for one).
        Some(
            Kind::OpenCircuit
            | Kind::ShortCircuit
            | Kind::StuckCurrent(_)
            | Kind::Derate(_)
            | Kind::Kill
            | Kind::Stop
            | Kind::Delay(_)
            | Kind::Drop(_)
            | Kind::Lost
            | Kind::Frozen
            | Kind::Noisy(_)
            | Kind::Blind,
        )
        | None => command,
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

/// One corner's sample of one step of a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SampleAt {
    /// The stream, by its fault name.
    pub stream: &'static str,
    /// The step.
    pub step: u64,
    /// The corner.
    pub corner: Corner,
}

/// The key of a dropped sample's hash: the fault's index shifted by the first, the corner's by the
/// second, xor the step.
pub const DROP_KEY_SHIFTS: (u32, u32) = (56, 48);

/// Whether the sample `at` (step `k` of `stream` for `corner`) is lost to an active `drop` fault.
/// The receiver applies it (it finds the sample missing at once instead of after a deadline),
/// and the choice is a hash of the fault, the step and the corner: the same samples are lost in
/// every run and in both runners.
pub fn dropped(schedule: &[Fault], at: SampleAt) -> bool {
    let SampleAt {
        stream,
        step: k,
        corner,
    } = at;
    schedule.iter().any(|f| match (f.target, f.kind) {
        (Target::Stream(name), Kind::Drop(fraction)) if name == stream && f.active(k) => {
            let (index_shift, corner_shift) = DROP_KEY_SHIFTS;
            let key = (f.index as u64) << index_shift ^ (corner.index() as u64) << corner_shift ^ k;
            uniform(key) < fraction
        }
        _ => false,
    })
}

/// What a receiver works with for sample `at`: the fresh sample, or, when that one is dropped,
/// the last one it got (a zero-order hold), which `last` keeps.
pub fn held<T: Copy>(schedule: &[Fault], at: SampleAt, fresh: T, last: &mut Option<T>) -> T {
    if dropped(schedule, at)
        && let Some(l) = *last
    {
        return l;
    }
    *last = Some(fresh);
    fresh
}

/// A uniform number in [0, 1) from a key (one SplitMix64 step from it).
fn uniform(key: u64) -> f64 {
    crate::rng::SplitMix64::at(key).next_f64()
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
    fn a_fault_is_active_from_its_start_to_before_its_end() {
        let f = Fault {
            index: 0,
            target_name: "actuator:FL".into(),
            kind_name: "open-circuit",
            target: Target::Actuator(Corner::FrontLeft),
            kind: Kind::OpenCircuit,
            start_step: 10,
            end_step: Some(20),
        };
        assert!(!f.active(9) && f.active(10) && f.active(19) && !f.active(20));
    }
}
