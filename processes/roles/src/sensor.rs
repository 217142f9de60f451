//! The sensor role: moves the `LookAhead{k}` samples of its [`SensorTask`] onto the bus, one
//! at each step a frame is due (it arrives, or is lost), at most [`topics::look_ahead_window`]
//! steps ahead of the run's progress (read from `ActuatorOutput{k}`, as the road does). It depends
//! on nothing of the run but the road, so it runs ahead and the controllers find their frame in.

use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;
use emsus_bus::{BusError, WaitStrategy};
use emsus_road::Road;
use emsus_types::{Role, Scenario};

use emsus_sensor::SensorTask;

/// Builds the road with `build` (telling the supervisor how far it is), then steps the sensor of
/// scenario `s` over it for every step of the run.
pub fn run<E: From<BusError>>(
    ctx: &RoleContext,
    build: impl FnOnce(&mut dyn FnMut(f64)) -> Result<Road, E>,
    s: &Scenario,
) -> Result<RoleReport, E> {
    let mut link = ctx.link(Role::Sensor)?;
    let road = crate::road::build_telling(&mut link, build)?;
    let mut task = SensorTask::new(s, &road, ctx.run_id);
    let steps = s.steps();
    let out = topics::look_ahead().publisher(&link.node, ctx.wait.may_block())?;
    let window = topics::look_ahead_window(task.sample_steps());
    let mut progress = topics::actuator_output().subscriber(
        &link.node,
        topics::ROAD_WINDOW as usize + 2,
        ctx.run_id,
        WaitStrategy::Interval,
    )?;
    link.ready()?;
    let (mut sent, mut seen) = (0, 0);
    for sample in task.before_run() {
        out.send(sample)?;
        sent += 1;
    }
    for k in 0..=steps {
        let Some(sample) = task.step(k) else {
            continue;
        };
        // Every output up to k - window, in order (the subscription takes each step).
        while seen + window <= k {
            progress.next(seen, ctx.sample_timeout)?;
            seen += 1;
        }
        out.send(sample)?;
        sent += 1;
    }
    Ok(link.done(RoleReport {
        handled: sent,
        ..RoleReport::finished(steps, progress.rejected())
    })?)
}
