//! The controller role of one corner: moves `PlantState{k}` from the bus to its
//! [`ControllerTask`] and the `CurrentCommand{k}` it returns back (see `emsus_bus::protocol`).

use emsus_bus::Role;
use emsus_bus::bus::{BusError, Progress};
use emsus_bus::faults::{Delayed, Fault};
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;

use crate::ControllerTask;

/// Runs `task` for `steps` steps, with the delay faults of `schedule` on its commands.
pub fn run(
    ctx: &RoleContext,
    mut task: ControllerTask,
    schedule: &[Fault],
    steps: u64,
) -> Result<RoleReport, BusError> {
    let role = Role::Controller(task.corner());
    let mut link = ctx.link(role)?;
    let out = Delayed::new(
        topics::current_command(task.corner()).publisher(&link.node, ctx.wait.may_block())?,
        schedule,
    );
    // Expendable: if this process stalls, the plant goes on without it and it catches up on the
    // newest state when it is back, never answering a step the bus has left behind.
    let mut plant = topics::plant_state().expendable_subscriber(
        &link.node,
        topics::STEP_BUFFER,
        ctx.run_id,
        ctx.wait,
    )?;
    let plant_node = Role::Plant.node_name();
    let progress = Progress::of(role).writer(&link.node, ctx.run_id)?;
    // Beside the actuator, it may spin for the next state: see `spin_rule`.
    plant.spin_when(ctx.mate_boards(&link.node, role)?);
    link.ready()?;
    let (mut last, mut answered, mut k) = (None, 0, 0);
    while k <= steps {
        // The plant may finish while this controller is away (its last states skipped): then
        // there is nothing left to answer.
        let Some(state) =
            plant.next_while_alive(k, ctx.sample_timeout, &ctx.config, &plant_node)?
        else {
            tracing::warn!(
                step = k,
                "the plant finished while this controller was away"
            );
            break;
        };
        if state.step > k {
            tracing::warn!(from = k, to = state.step, "caught up after a stall");
        }
        out.send(task.step(&state))?;
        progress.done(state.step);
        last = Some(state.step);
        answered += 1;
        k = state.step + 1;
    }
    link.done(RoleReport {
        handled: answered,
        ..RoleReport::finished(last.unwrap_or(0), plant.rejected())
    })
}
