//! The logger role: subscribes to the plant state, the actuator output (which carries the commands
//! the actuator acted on) and the role status off the critical path (its buffers are drained on an
//! interval), makes the [`StepRow`] of each step as the supervisor does, and hands its [`Frame`]
//! and the step's events to the writer thread.
//!
//! As fast as possible, nothing is dropped: when the writer falls behind, the channel fills, the
//! logger stops draining, its subscriber buffers fill and the publishers wait (iceoryx2's
//! retry-until-delivered). With `--realtime` a frame that finds the channel full is dropped and
//! counted instead, so the logger never delays a step.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use emsus_bus::bus::{BusError, Inbox, Stamped, WaitStrategy};
use emsus_bus::columns::StepRow;
use emsus_bus::events::{Event, EventKind};
use emsus_bus::faults::{Fault, Watcher};
use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::samples::{RoleState, RoleStatus};
use emsus_bus::{Role, health, topics};

use crate::recorder::{RecordError, Recorder, RunInfo, Sinks};
use crate::series::Frame;
use crate::writer::{Writer, WriterGone};

/// Why the logger stopped early.
#[derive(Debug, thiserror::Error)]
pub enum LoggerError {
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The writer thread failed.
    #[error(transparent)]
    Writer(#[from] WriterGone),
}

/// How long one wait for a sample lasts before the stop flag is looked at again.
const SLICE: Duration = Duration::from_millis(50);

/// The sample of step `k` from `inbox`, or `None` once `stop` is set.
fn wait<T: Stamped>(
    inbox: &mut Inbox<T>,
    k: u64,
    timeout: Duration,
    stop: &AtomicBool,
) -> Result<Option<T>, BusError> {
    inbox.next_watched(k, SLICE, timeout, || {
        Ok::<_, BusError>(!stop.load(Ordering::SeqCst))
    })
}

/// Runs the logger for a run of `steps` steps until the last step is recorded or `stop` is set
/// (SIGTERM); the recording is complete when this returns.
pub fn run(
    ctx: &RoleContext,
    sinks: &Sinks,
    info: &RunInfo,
    schedule: &[Fault],
    steps: u64,
    stop: &AtomicBool,
) -> Result<RoleReport, LoggerError> {
    let mut watcher = Watcher::new(schedule);
    let mut link = ctx.link(Role::Logger)?;
    let (interval, buffer, node) = (WaitStrategy::Interval, topics::COLLECTOR_BUFFER, &link.node);
    let mut states = topics::plant_state().subscriber(node, buffer, ctx.run_id, interval)?;
    let mut outputs = topics::actuator_output().subscriber(node, buffer, ctx.run_id, interval)?;
    let status_buffer = topics::STATUS_BUFFER;
    let mut status = topics::status().subscriber(node, status_buffer, ctx.run_id, interval)?;
    let mut writer = Writer::spawn(Recorder::create(sinks, info, &[""])?)?;
    // Told to stop before the start: the recording is closed with no step in it.
    let start = link.ready_while(|| !stop.load(Ordering::SeqCst))?;
    let realtime = start.is_some_and(|s| s.realtime_start_ns != 0);
    let dt_s = info.dt_s;
    writer.log(0, &Event::run_started(), dt_s)?;
    let mut recorded = 0u64;
    for k in (0..=steps).take_while(|_| start.is_some()) {
        let timeout = ctx.sample_timeout;
        let Some(state) = wait(&mut states, k, timeout, stop)? else {
            break;
        };
        let Some(output) = wait(&mut outputs, k, timeout, stop)? else {
            break;
        };
        let row = StepRow::new(&state, &output, steps, dt_s);
        writer.frame(0, Frame::of(&row), realtime)?;
        for e in watcher.step(k, &health::of_sample(&output)) {
            writer.log(0, &e, dt_s)?;
        }
        recorded += 1;
        role_events(&mut status, &mut writer, dt_s)?;
    }
    role_events(&mut status, &mut writer, dt_s)?;
    let stopped = recorded < steps + 1;
    let last = recorded.saturating_sub(1);
    let end = Event::run_end(recorded, steps);
    writer.log(0, &end, dt_s)?;
    let report = RoleReport {
        step: last,
        rejected: states.rejected() + outputs.rejected() + status.rejected(),
        dropped: writer.dropped(),
        handled: recorded - writer.dropped(),
        ..RoleReport::default()
    };
    let file = writer.finish()?;
    tracing::info!(
        frames = file.frames,
        bytes = file.bytes,
        finish_s = file.finish_s,
        dropped = report.dropped,
        "recording complete"
    );
    if stopped {
        link.report_done(report)?;
        Ok(report)
    } else {
        Ok(link.done(report)?)
    }
}

/// An event for every role that reported done since the last look.
fn role_events(
    status: &mut Inbox<RoleStatus>,
    writer: &mut Writer,
    dt_s: f64,
) -> Result<(), LoggerError> {
    while let Some(st) = status.try_next()? {
        if st.state == RoleState::Done as u32
            && let Some(role) = Role::from_code(st.role)
        {
            let text = format!("{role} done at step {}", st.step);
            writer.log(
                0,
                &Event::new(EventKind::RoleDone, st.step, None, text),
                dt_s,
            )?;
        }
    }
    Ok(())
}
