//! The controller role of one corner: moves `PlantState{k}` from the bus to its
//! [`ControllerTask`] and the `CurrentCommand{k}` it returns back (see `emsus_types::protocol`).

use emsus_bus::Delayed;
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::topics;
use emsus_bus::{BusError, Progress};
use emsus_types::Role;
use emsus_types::faults::Fault;

use emsus_controller::ControllerTask;

/// Runs `task` for `steps` steps, with the delay faults of `schedule` on its commands; hands the
/// task to `before_done` before it reports done.
pub fn run(
    ctx: &RoleContext,
    mut task: ControllerTask,
    schedule: &[Fault],
    steps: u64,
    before_done: impl FnOnce(&ControllerTask) -> Result<(), String>,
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
    // The rear-axle preview: a front corner publishes the road under it (sparing: a stalled or
    // dead rear does not hold it back), a rear corner takes its front's without waiting (the
    // front sends it before its command, so it is in before the next plant state).
    let preview_out = match task.publishes_preview() {
        true => Some(
            topics::road_preview(task.corner()).sparing_publisher(&link.node, false, ctx.stall)?,
        ),
        false => None,
    };
    let mut preview_in = match task.previews_from() {
        Some(front) => Some(topics::road_preview(front).expendable_subscriber(
            &link.node,
            topics::PREVIEW_BUFFER,
            ctx.run_id,
            emsus_bus::WaitStrategy::Interval,
        )?),
        None => None,
    };
    let mut look_in = crate::look::LookIn::open(&link, ctx, &task)?;
    let plant_node = Role::Plant.node_name();
    let progress = Progress::of(role).writer(&link.node, ctx.run_id)?;
    // Beside the actuator, it may spin for the next state: see `spin_rule`.
    plant.spin_when(ctx.mate_boards(&link.node, role)?);
    link.ready()?;
    let (mut last, mut answered, mut k) = (None, 0, 0);
    let (mut carried, mut stale): (Option<emsus_types::samples::RoadPreview>, u64) = (None, 0);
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
        if let Some(inbox) = &mut preview_in {
            // The front's sample of the step before. The front may already have sent the one of
            // this step (it has this state too): that one is kept for the next step.
            let want = state.step.checked_sub(1);
            let mut got = carried.take().filter(|p| Some(p.step) == want);
            while let Some(p) = inbox.try_next()? {
                match Some(p.step).cmp(&want) {
                    std::cmp::Ordering::Equal => got = Some(p),
                    std::cmp::Ordering::Greater => carried = Some(p),
                    std::cmp::Ordering::Less => stale += 1,
                }
            }
            task.take_preview(got);
        }
        crate::look::hand(look_in.as_mut(), &mut task, (k, state.step), ctx)?;
        let command = task.step(&state);
        // A failed FMU is a failed controller: it sends nothing more, as a crashed one.
        if let Some(why) = task.failure() {
            return Err(BusError::Failed(format!(
                "step {}: the controller failed: {why}",
                state.step
            )));
        }
        if let (Some(outbox), Some(p)) = (&preview_out, task.preview_sample()) {
            outbox.send(p)?;
        }
        out.send(command)?;
        progress.done(state.step);
        last = Some(state.step);
        answered += 1;
        k = state.step + 1;
    }
    // A rear corner with a preview reports its steps without it as dropped.
    let preview = task.preview_counts().unwrap_or_default();
    let preview_rejected = preview_in.as_ref().map_or(0, |i| i.rejected())
        + look_in.as_ref().map_or(0, |l| l.rejected())
        + stale;
    before_done(&task).map_err(BusError::Failed)?;
    link.done(RoleReport {
        handled: answered,
        dropped: preview.without,
        ..RoleReport::finished(last.unwrap_or(0), plant.rejected() + preview_rejected)
    })
}
