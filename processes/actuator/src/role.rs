//! The actuator role (all four corners): reads the four `CurrentCommand{k}` and the stroke from
//! `PlantState{k}`, publishes `ActuatorOutput{k}`.

use std::time::{Duration, Instant};

use emsus_bus::bus::{self, BusError, topics};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::{CurrentCommand, PlantState};
use emsus_bus::{Corner, Role};

use crate::{Actuator, stroke, to_sample};

/// How the actuator hears from a corner's controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Link {
    /// Every command is waited for.
    Live,
    /// Alive but silent for longer than the stall limit: zero current, and no waiting, until it
    /// answers again.
    Stalled,
    /// Its process is gone: zero current to the end.
    Retired,
}

/// The plant state of the step, while the actuator waits for commands: a controller can only be
/// late once the state it answers is out.
struct Waiting<'a> {
    plant: &'a mut bus::Inbox<PlantState>,
    state: Option<PlantState>,
    /// When the actuator first saw the state.
    since: Option<Instant>,
}

impl Waiting<'_> {
    /// How long the state of step `k` has been out (zero while it is not).
    fn out_for(&mut self, k: u64) -> Result<Duration, BusError> {
        if self.state.is_none() {
            match self.plant.next(k, Duration::ZERO) {
                Ok(s) => {
                    self.state = Some(s);
                    self.since = Some(Instant::now());
                }
                Err(BusError::Timeout { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        Ok(self.since.map_or(Duration::ZERO, |t| t.elapsed()))
    }
}

/// Waits for the command of step `k`: `None` and the new link when the controller died, or is
/// alive but has not answered within the stall limit of the state being out.
fn wait_for_command(
    ctx: &RoleContext,
    inbox: &mut bus::Inbox<CurrentCommand>,
    k: u64,
    controller: &str,
    state: &mut Waiting<'_>,
) -> Result<(Option<f64>, Link), BusError> {
    let mut link = Link::Live;
    // A command that does not come within a slice: is its controller still there, and for how
    // long has it kept the bus waiting?
    let got = inbox.next_watched(k, bus::LIVENESS_SLICE, ctx.sample_timeout, || {
        if !bus::node_alive(&ctx.config, controller) {
            link = Link::Retired;
        } else if state.out_for(k)? >= ctx.stall {
            link = Link::Stalled;
        }
        Ok::<_, BusError>(link == Link::Live)
    })?;
    Ok((got.map(|c| c.current_a), link))
}

/// Runs the actuator role for `steps` steps of `dt_s`.
pub fn run(
    ctx: &RoleContext,
    mut actuator: Actuator,
    schedule: &[emsus_bus::faults::Fault],
    steps: u64,
    dt_s: f64,
) -> Result<RoleReport, BusError> {
    let mut link = ctx.link(Role::Actuator)?;
    let out = topics::actuator_output()
        .publisher(&link.node, ctx.wait.may_block())?
        .delayed_by(schedule);
    let mut plant = topics::plant_state().subscriber(&link.node, 4, ctx.run_id, ctx.wait)?;
    let mut commands = Corner::ALL
        .map(|c| topics::current_command(c).subscriber(&link.node, 4, ctx.run_id, ctx.wait))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    // Once the controllers beside it have answered, the commands still missing come from the
    // other CPU: spin for them.
    let mates = ctx.mate_boards(&link.node, Role::Actuator)?;
    for inbox in &mut commands {
        inbox.spin_when(mates.clone());
    }
    // The controllers beside it spin for the next state once this step's output is out.
    let progress = bus::Progress::of(Role::Actuator).writer(&link.node, ctx.run_id)?;
    link.ready()?;
    let controllers = Corner::ALL.map(|c| Role::Controller(c).node_name());
    let mut links = [Link::Live; 4];
    let mut stale = 0;
    for k in 0..=steps {
        // The commands first: each was sent after PlantState{k} reached every subscriber, so the
        // state is then already here and reading it costs no wait.
        let mut command_a = [None; 4];
        let mut state = Waiting {
            plant: &mut plant,
            state: None,
            since: None,
        };
        for (i, inbox) in commands.iter_mut().enumerate() {
            if links[i] == Link::Stalled {
                // Never wait for a stalled controller; take it back once it answers the step
                // before this one (it is current again), and drop what it sent for older steps.
                let mut current = false;
                while let Some(c) = inbox.try_next()? {
                    match c.step {
                        s if s == k => command_a[i] = Some(c.current_a),
                        s if s + 1 == k => current = true,
                        _ => stale += 1,
                    }
                }
                if command_a[i].is_some() || current {
                    tracing::info!(step = k, corner = %Corner::ALL[i], "controller back");
                    links[i] = Link::Live;
                }
            }
            if links[i] != Link::Live || command_a[i].is_some() {
                continue;
            }
            let (got, link) = wait_for_command(ctx, inbox, k, &controllers[i], &mut state)?;
            command_a[i] = got;
            if link != Link::Live {
                tracing::warn!(step = k, controller = %controllers[i], ?link, "corner passive");
            }
            links[i] = link;
        }
        let state = match state.state {
            Some(s) => s,
            None => plant.next(k, ctx.sample_timeout)?,
        };
        let (s, v) = stroke(&state);
        let output = actuator.step_at(k, &command_a, &s, &v, dt_s);
        // A missing command is recorded as NaN: none came.
        let sent = command_a.map(|c| c.unwrap_or(f64::NAN));
        out.send(to_sample(ctx.run_id, k, &sent, &output))?;
        progress.done(k);
    }
    let rejected = stale + plant.rejected() + commands.iter().map(|i| i.rejected()).sum::<u64>();
    link.done(RoleReport::finished(steps, rejected))
}
