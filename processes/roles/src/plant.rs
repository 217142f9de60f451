//! The plant role: for each step moves `RoadSample{k}` to its [`PlantTask`], publishes the
//! `PlantState{k}` it returns, waits for `ActuatorOutput{k}` and has the task integrate (see
//! `emsus_types::protocol`). With `--realtime` it paces the steps ((`pacer`)).

use std::time::Instant;

use emsus_bus::BusError;
use emsus_bus::Delayed;
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;
use emsus_types::Role;
use emsus_types::columns::{self, StepRow};
use emsus_types::faults::Fault;
use emsus_types::samples::{ActuatorOutput, Stamped as _};

use crate::pacer::Pacer;
use emsus_plant::PlantTask;

/// Runs `task` for `steps` steps, with the delay faults of `schedule` on its states.
pub fn run(
    ctx: &RoleContext,
    mut task: PlantTask,
    schedule: &[Fault],
    steps: u64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Plant)?;
    // A stalled controller must not hold the plant back: its corner is passive meanwhile.
    let publisher =
        topics::plant_state().sparing_publisher(&link.node, ctx.wait.may_block(), ctx.stall)?;
    let out = Delayed::new(publisher, schedule);
    let road_buffer = topics::ROAD_WINDOW as usize + 2;
    let mut road = topics::road().subscriber(&link.node, road_buffer, ctx.run_id, ctx.wait)?;
    let mut forces = topics::actuator_output().subscriber(
        &link.node,
        topics::STEP_BUFFER,
        ctx.run_id,
        ctx.wait,
    )?;
    // Once the controllers beside it have answered, nothing on this CPU needs it: spin.
    forces.spin_when(ctx.mate_boards(&link.node, Role::Plant)?);
    // Speaks for the actuator once its process is gone, so that everyone else goes on.
    let stand_in = topics::actuator_output().publisher(&link.node, ctx.wait.may_block())?;
    let actuator = Role::Actuator.node_name();
    let mut actuator_lost = false;
    let start = link.ready()?;
    let expendable = out.outbox().find_expendable();
    tracing::debug!(
        expendable,
        "subscribers the plant may skip while they stall"
    );
    let mut pacer = Pacer::new(start.realtime_start_ns, task.dt_s());
    let stepping = Instant::now();
    for k in 0..=steps {
        let r = road.next(k, ctx.sample_timeout)?;
        let sent = pacer.wait_for_step(k);
        let state = task.state(&r);
        if !state.finite() {
            // Every subscriber would refuse it: the run ends here, saying why.
            let output = ActuatorOutput::default();
            let row = StepRow::new(&state, &output, steps, task.dt_s());
            let why = columns::divergence(&row).unwrap_or_else(|| "the plant diverged".into());
            return Err(BusError::Diverged(why));
        }
        out.send(state)?;
        let got = if actuator_lost {
            None
        } else {
            forces.next_while_alive(k, ctx.sample_timeout, &ctx.config, &actuator)?
        };
        let a = match got {
            Some(a) => a,
            None => {
                if !actuator_lost {
                    tracing::warn!(step = k, "actuator gone: no force from now on");
                    actuator_lost = true;
                }
                stand_in.send(task.lost_actuator(k))?;
                // The plant's own subscription gets the stand-in too: reading it back keeps that
                // buffer from filling (a full one would hold the stand-in publisher back).
                forces.next(k, ctx.sample_timeout)?
            }
        };
        pacer.record(k, sent);
        task.integrate(&r, &a);
    }
    let mut report = pacer.report();
    report.stepping_ns = stepping.elapsed().as_nanos() as u64;
    report.step = steps;
    report.rejected = road.rejected() + forces.rejected();
    report.dropped = out.outbox().skipped();
    link.done(report)
}
