//! The actuator role (all four corners): reads the four `CurrentCommand{k}` and the stroke from
//! `PlantState{k}`, publishes `ActuatorOutput{k}`.

use std::time::Duration;

use emsus_bus::bus::{self, BusError, topics};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::{Corner, Role};

use crate::{Actuator, stroke, to_sample};

/// How long a command may be late before the actuator checks that its controller lives.
pub const LIVENESS_SLICE: Duration = Duration::from_millis(5);

/// Runs the actuator role for `steps` steps of `dt_s`.
pub fn run(
    ctx: &RoleContext,
    mut actuator: Actuator,
    schedule: &[emsus_bus::faults::Fault],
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
    // Corners whose controller is gone: their commands are missing (zero current) to the end.
    let mut retired = [false; 4];
    let controllers = Corner::ALL.map(|c| Role::Controller(c).node_name());
    for k in 0..=steps {
        // The commands first: each was sent after PlantState{k} reached every subscriber, so the
        // state is then already here and reading it costs no wait.
        let mut command_a = [None; 4];
        for (i, inbox) in commands.iter_mut().enumerate() {
            if retired[i] {
                continue;
            }
            let controller = &controllers[i];
            // A command that does not come within a slice: is its controller still there?
            let got = inbox.next_watched(k, LIVENESS_SLICE, ctx.sample_timeout, || {
                Ok::<_, BusError>(bus::node_alive(&ctx.config, controller))
            })?;
            match got {
                Some(c) => command_a[i] = Some(c.current_a),
                None => {
                    retired[i] = true;
                    tracing::warn!(step = k, %controller, "controller gone: corner passive");
                }
            }
        }
        let state = plant.next(k, ctx.sample_timeout)?;
        let (s, v) = stroke(&state);
        let output = actuator.step_at(k, &command_a, &s, &v, dt_s);
        // A missing command is recorded as NaN: none came.
        let sent = command_a.map(|c| c.unwrap_or(f64::NAN));
        emsus_bus::faults::delay_stream(schedule, "actuator-output", k);
        out.send(to_sample(ctx.run_id, k, &sent, &output))?;
    }
    let rejected = plant.rejected() + commands.iter().map(|i| i.rejected()).sum::<u64>();
    link.done(RoleReport::finished(steps, rejected))
}
