//! The actuator role (all four corners): reads the four `CurrentCommand{k}` and the stroke from
//! `PlantState{k}`, publishes `ActuatorOutput{k}`.

use emsus_bus::bus::{BusError, topics};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::{Corner, Role};

use crate::{Actuator, stroke, to_sample};

/// Runs the actuator role for `steps` steps of `dt_s`.
pub fn run(
    ctx: &RoleContext,
    mut actuator: Actuator,
    steps: u64,
    dt_s: f64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Actuator)?;
    let out = topics::actuator_output().publisher(&link.node, ctx.wait.may_block())?;
    let mut plant = topics::plant_state().subscriber(&link.node, 4, ctx.run_id, ctx.wait)?;
    let mut commands = Corner::ALL
        .map(|c| topics::current_command(c).subscriber(&link.node, 4, ctx.run_id, ctx.wait))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    link.ready()?;
    for k in 0..=steps {
        // The commands first: each was sent after PlantState{k} reached every subscriber, so the
        // state is then already here and reading it costs no wait.
        let mut command_a = [0.0; 4];
        for (c, inbox) in command_a.iter_mut().zip(commands.iter_mut()) {
            *c = inbox.next(k, ctx.sample_timeout)?.current_a;
        }
        let state = plant.next(k, ctx.sample_timeout)?;
        let (s, v) = stroke(&state);
        let output = actuator.step(&command_a, &s, &v, dt_s);
        out.send(to_sample(ctx.run_id, k, &command_a, &output))?;
    }
    let rejected = plant.rejected() + commands.iter().map(|i| i.rejected()).sum::<u64>();
    link.done(RoleReport::finished(steps, rejected))
}
