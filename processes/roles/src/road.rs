//! The road role: moves the `RoadSample{k}` of its [`RoadTask`] onto the bus for every step, at
//! most `ROAD_WINDOW` steps ahead of the plant (it watches the run's progress, so no publisher
//! ever waits on a full buffer). Progress is read from `ActuatorOutput{k}`: the plant needs road
//! sample k + 1 only after it, and the plant state, on the critical path, then has one subscriber
//! fewer to deliver to.

use emsus_bus::Delayed;
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;
use emsus_bus::{BusError, WaitStrategy};
use emsus_types::Role;
use emsus_types::faults::Fault;

use std::time::{Duration, Instant};

use emsus_road::{Road, RoadTask};

/// How often, at most, the road says how far its synthesis is, and the least progress between two
/// reports (so that a very long road sends at most a hundred).
const PREPARING_EVERY: Duration = Duration::from_millis(250);
const PREPARING_STEP: f64 = 0.01;

/// Builds the road with `build`, telling the supervisor over `link` how far it is (so that it
/// waits for a long synthesis).
pub(crate) fn build_telling<E: From<BusError>>(
    link: &mut emsus_bus::link::RoleLink,
    build: impl FnOnce(&mut dyn FnMut(f64)) -> Result<Road, E>,
) -> Result<Road, E> {
    let (mut last, mut told, mut sent) = (Instant::now(), 0.0, Ok(()));
    let road = build(&mut |done| {
        if sent.is_ok() && done - told >= PREPARING_STEP && last.elapsed() >= PREPARING_EVERY {
            sent = link.preparing(done);
            (last, told) = (Instant::now(), done);
        }
    })?;
    sent?;
    Ok(road)
}

/// Builds the road with `build` (telling the supervisor how far it is, so that it waits for a
/// long synthesis), then steps it for `steps` steps of `dt_s`, with the delay faults of
/// `schedule` on its samples.
pub fn run<E: From<BusError>>(
    ctx: &RoleContext,
    build: impl FnOnce(&mut dyn FnMut(f64)) -> Result<Road, E>,
    dt_s: f64,
    schedule: &[Fault],
    steps: u64,
) -> Result<RoleReport, E> {
    let mut link = ctx.link(Role::Road)?;
    let road = build_telling(&mut link, build)?;
    let mut task = RoadTask::new(&road, dt_s, ctx.run_id);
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
    Ok(link.done(RoleReport::finished(steps, progress.rejected()))?)
}
