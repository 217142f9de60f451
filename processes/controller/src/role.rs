//! The controller role of one corner: reads its corner of `PlantState{k}` and publishes
//! `CurrentCommand{k, corner}`.

use emsus_bus::bus::{BusError, topics};
use emsus_bus::faults::{self, Fault};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::CurrentCommand;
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
    let out = topics::current_command(corner).publisher(&link.node, ctx.wait.may_block())?;
    let mut plant = topics::plant_state().subscriber(&link.node, 4, ctx.run_id, ctx.wait)?;
    link.ready()?;
    for k in 0..=steps {
        let state = plant.next(k, ctx.sample_timeout)?;
        let current_a = controller.next_current(&measurement(&state.corners[corner.index()]), dt_s);
        let current_a = faults::controller_output(schedule, corner, k, current_a, limit_a);
        faults::delay_stream(schedule, "current-command", k);
        out.send(CurrentCommand {
            run_id: ctx.run_id,
            step: k,
            corner: corner.index() as u32,
            reserved: 0,
            current_a,
        })?;
    }
    link.done(RoleReport::finished(steps, plant.rejected()))
}
