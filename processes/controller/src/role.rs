//! The controller role of one corner: reads its corner of `PlantState{k}` and publishes
//! `CurrentCommand{k, corner}`.

use emsus_bus::bus::{BusError, Progress, topics};
use emsus_bus::faults::{self, Fault};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::CurrentCommand;
use emsus_bus::scenario::stream;
use emsus_bus::{Corner, Role};

use crate::{Controller, measurement};

/// Runs the controller of `corner` for `steps` steps of `dt_s`, with the controller faults of
/// `schedule` on its output (`limit_a`: the actuator's current limit).
pub fn run(
    ctx: &RoleContext,
    corner: Corner,
    mut controller: Controller,
    (schedule, limit_a): (&[Fault], f64),
    steps: u64,
    dt_s: f64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Controller(corner))?;
    let out = topics::current_command(corner)
        .publisher(&link.node, ctx.wait.may_block())?
        .delayed_by(schedule);
    // Expendable: if this process stalls, the plant goes on without it and it catches up on the
    // newest state when it is back, never answering a step the bus has left behind.
    let mut plant =
        topics::plant_state().expendable_subscriber(&link.node, 4, ctx.run_id, ctx.wait)?;
    let plant_node = Role::Plant.node_name();
    let progress = Progress::of(Role::Controller(corner)).writer(&link.node, ctx.run_id)?;
    // Beside the actuator, it may spin for the next state: see `spin_rule`.
    plant.spin_when(ctx.mate_boards(&link.node, Role::Controller(corner))?);
    link.ready()?;
    let mut last: Option<u64> = None;
    let mut answered = 0;
    let mut measured = None;
    let mut k = 0;
    while k <= steps {
        // The plant may finish while this controller is away (its last states skipped): then
        // there is nothing left to answer.
        let got = plant.next_while_alive(k, ctx.sample_timeout, &ctx.config, &plant_node)?;
        let Some(state) = got else {
            tracing::warn!(
                step = k,
                "the plant finished while this controller was away"
            );
            break;
        };
        let step = state.step;
        if step > k {
            tracing::warn!(from = k, to = step, "caught up after a stall");
        }
        // After a stall the controller's memory spans the whole gap.
        let gap = last.map_or(1, |l| step - l) as f64;
        let fresh = measurement(&state.corners[corner.index()]);
        let m = faults::held(
            schedule,
            (stream::PLANT_STATE, step, corner),
            fresh,
            &mut measured,
        );
        let current_a = controller.next_current(&m, dt_s * gap);
        let current_a = faults::controller_output(schedule, corner, step, current_a, limit_a);
        out.send(CurrentCommand {
            run_id: ctx.run_id,
            step,
            corner: corner.index() as u32,
            reserved: 0,
            current_a,
        })?;
        progress.done(step);
        last = Some(step);
        answered += 1;
        k = step + 1;
    }
    link.done(RoleReport {
        handled: answered,
        ..RoleReport::finished(last.unwrap_or(0), plant.rejected())
    })
}
