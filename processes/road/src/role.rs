//! The road role: moves the `RoadSample{k}` of its [`RoadTask`] onto the bus for every step, at
//! most `ROAD_WINDOW` steps ahead of the plant (it watches the run's progress, so no publisher
//! ever waits on a full buffer). Progress is read from `ActuatorOutput{k}`: the plant needs road
//! sample k + 1 only after it, and the plant state, on the critical path, then has one subscriber
//! fewer to deliver to.

use emsus_bus::bus::{BusError, WaitStrategy};
use emsus_bus::faults::{Delayed, Fault};
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::{Role, topics};

use crate::RoadTask;

/// Runs `task` for `steps` steps, with the delay faults of `schedule` on its samples.
pub fn run(
    ctx: &RoleContext,
    mut task: RoadTask<'_>,
    schedule: &[Fault],
    steps: u64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Road)?;
    let out = Delayed::new(
        topics::road().publisher(&link.node, ctx.wait.may_block())?,
        schedule,
    );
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
        out.send(task.step(k))?;
    }
    link.done(RoleReport::finished(steps, progress.rejected()))
}
