//! The actuator role (all four corners): moves the four `CurrentCommand{k}` and `PlantState{k}`
//! from the bus to its [`ActuatorTask`] and the `ActuatorOutput{k}` back (see
//! `emsus_types::protocol`); when a controller is late, (`links`) decides.

use std::time::{Duration, Instant};

use emsus_bus::Delayed;
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;
use emsus_bus::{self as bus, BusError, Inbox, Progress};
use emsus_types::faults::Fault;
use emsus_types::samples::{CurrentCommand, PlantState};
use emsus_types::{Corner, Role};

use crate::links::{Link, Links, verdict};
use emsus_actuator::ActuatorTask;

/// The plant state of the step, while the actuator waits for commands: a controller can only be
/// late once the state it answers is out.
struct Waiting<'a> {
    plant: &'a mut Inbox<PlantState>,
    state: Option<(PlantState, Instant)>,
}

impl Waiting<'_> {
    /// How long the state of step `k` has been out (zero while it is not).
    fn out_for(&mut self, k: u64) -> Result<Duration, BusError> {
        if self.state.is_none() {
            match self.plant.next(k, Duration::ZERO) {
                Ok(s) => self.state = Some((s, Instant::now())),
                Err(BusError::Timeout { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(self.state.map_or(Duration::ZERO, |(_, t)| t.elapsed()))
    }
}

/// Waits for the command of step `k`: `None` and the new link when the controller died, or is
/// alive but has not answered within the stall limit of the state being out.
fn wait_for_command(
    ctx: &RoleContext,
    inbox: &mut Inbox<CurrentCommand>,
    k: u64,
    controller: &str,
    state: &mut Waiting<'_>,
) -> Result<(Option<f64>, Link), BusError> {
    let mut link = Link::Live;
    let got = inbox.next_watched(k, bus::LIVENESS_SLICE, ctx.sample_timeout, || {
        let alive = bus::node_alive(&ctx.config, controller)
            .inspect_err(|e| tracing::warn!(%controller, "cannot tell whether it lives: {e}"))
            .ok();
        link = verdict(alive, state.out_for(k)?, ctx.stall);
        Ok::<_, BusError>(link == Link::Live)
    })?;
    Ok((got.map(|c| c.current_a), link))
}

/// Runs `task` for `steps` steps, with the delay faults of `schedule` on its outputs.
pub fn run(
    ctx: &RoleContext,
    mut task: ActuatorTask,
    schedule: &[Fault],
    steps: u64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Actuator)?;
    let publisher = topics::actuator_output().publisher(&link.node, ctx.wait.may_block())?;
    let out = Delayed::new(publisher, schedule);
    let buffer = topics::STEP_BUFFER;
    let mut plant = topics::plant_state().subscriber(&link.node, buffer, ctx.run_id, ctx.wait)?;
    let mut commands = Corner::ALL
        .map(|c| topics::current_command(c).subscriber(&link.node, buffer, ctx.run_id, ctx.wait))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    // Once the controllers beside it have answered, the commands still missing come from the
    // other CPU: spin for them.
    let mates = ctx.mate_boards(&link.node, Role::Actuator)?;
    commands.iter_mut().for_each(|i| i.spin_when(mates.clone()));
    // The controllers beside it spin for the next state once this step's output is out.
    let progress = Progress::of(Role::Actuator).writer(&link.node, ctx.run_id)?;
    link.ready()?;
    let controllers = Corner::ALL.map(|c| Role::Controller(c).node_name());
    let mut links = Links::default();
    for k in 0..=steps {
        // The commands first: each was sent after PlantState{k} reached every subscriber, so the
        // state is then already here and reading it costs no wait.
        let mut command_a = [None; 4];
        let mut state = Waiting {
            plant: &mut plant,
            state: None,
        };
        for (i, inbox) in commands.iter_mut().enumerate() {
            if links.get(i) == Link::Stalled {
                command_a[i] = links.take_back(i, k, || inbox.try_next())?;
                if links.get(i) == Link::Live {
                    tracing::info!(step = k, corner = %Corner::ALL[i], "controller back");
                }
            }
            if links.get(i) != Link::Live || command_a[i].is_some() {
                continue;
            }
            let (got, now) = wait_for_command(ctx, inbox, k, &controllers[i], &mut state)?;
            command_a[i] = got;
            if now != Link::Live {
                tracing::warn!(step = k, controller = %controllers[i], link = ?now, "corner passive");
            }
            links.set(i, now);
        }
        let state = match state.state {
            Some((s, _)) => s,
            None => plant.next(k, ctx.sample_timeout)?,
        };
        out.send(task.step(k, &command_a, &state))?;
        progress.done(k);
    }
    let rejected =
        links.stale() + plant.rejected() + commands.iter().map(Inbox::rejected).sum::<u64>();
    link.done(RoleReport::finished(steps, rejected))
}
