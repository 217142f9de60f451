//! The road role: publishes `RoadSample{k}` for every step, at most `ROAD_WINDOW` steps ahead of
//! the plant (it watches the run's progress, so no publisher ever waits on a full buffer).
//! Progress is read from `ActuatorOutput{k}`: the plant needs road sample k + 1 only after it, and
//! the plant state, on the critical path, then has one subscriber fewer to deliver to.

use emsus_bus::Role;
use emsus_bus::bus::{BusError, WaitStrategy, topics};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::RoadSample;

use crate::Road;

/// Runs the road role for `steps` steps of `dt_s`.
pub fn run(
    ctx: &RoleContext,
    road: &Road,
    schedule: &[emsus_bus::faults::Fault],
    steps: u64,
    dt_s: f64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Road)?;
    let out = topics::road()
        .publisher(&link.node, ctx.wait.may_block())?
        .delayed_by(schedule);
    let window = topics::ROAD_WINDOW;
    // The road is off the critical path: it polls the run's progress on an interval.
    let mut progress = topics::actuator_output().subscriber(
        &link.node,
        window as usize + 2,
        ctx.run_id,
        WaitStrategy::Interval,
    )?;
    link.ready()?;
    for k in 0..=steps {
        if k >= window {
            progress.next(k - window, ctx.sample_timeout)?;
        }
        let w = road.window(k, dt_s);
        out.send(RoadSample {
            run_id: ctx.run_id,
            step: k,
            start_m: w.start_m,
            mid_m: w.mid_m,
            end_m: w.end_m,
        })?;
    }
    link.done(RoleReport::finished(steps, progress.rejected()))
}
