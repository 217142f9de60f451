//! The road role: publishes `RoadSample{k}` for every step, at most `ROAD_WINDOW` steps ahead of
//! the plant (it watches the plant's progress, so no publisher ever waits on a full buffer).

use emsus_bus::Role;
use emsus_bus::bus::{BusError, WaitStrategy, topics};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::RoadSample;

use crate::Road;

/// Runs the road role for `steps` steps of `dt_s`.
pub fn run(ctx: &RoleContext, road: &Road, steps: u64, dt_s: f64) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Road)?;
    let out = topics::road().publisher(&link.node, ctx.wait.may_block())?;
    let window = topics::ROAD_WINDOW;
    // The road is off the critical path: it polls the plant's progress on an interval.
    let mut plant = topics::plant_state().subscriber(
        &link.node,
        window as usize + 2,
        ctx.run_id,
        WaitStrategy::Interval,
    )?;
    link.ready()?;
    for k in 0..=steps {
        if k >= window {
            plant.next(k - window, ctx.sample_timeout)?;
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
    link.done(RoleReport::finished(steps, plant.rejected()))
}
