//! The logger role: reads the plant state, the actuator output (with the commands the actuator
//! acted on) and the role status off the critical path, makes each step's [`StepRow`] as the
//! supervisor does, and hands its [`Frame`] and events to the writer thread. As fast as possible
//! nothing is dropped (a full channel holds the bus back); with `--realtime` a frame that finds
//! the channel full is dropped and counted, so the logger never delays a step.

use std::sync::atomic::{AtomicBool, Ordering};

use emsus_bus::link::{RoleContext, RoleReport};
use emsus_bus::{BusError, Inbox, WaitStrategy, topics};
use emsus_logger::recorder::RecordError;
use emsus_logger::writer::WriterGone;
use emsus_logger::{Frame, Recorder, RunInfo, Sinks, Writer};
use emsus_types::columns::StepRow;
use emsus_types::events::Event;
use emsus_types::faults::{Fault, Watcher};
use emsus_types::samples::RoleStatus;
use emsus_types::{Role, health};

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

/// Runs the logger for a run of `steps` steps until the last step is recorded or `stop` is set
/// (SIGTERM); the recording is complete when this returns. With `sensor`, it draws what the
/// look-ahead sensor sent too.
pub fn run(
    ctx: &RoleContext,
    sinks: &Sinks,
    info: &RunInfo,
    (schedule, steps, sensor): (&[Fault], u64, bool),
    stop: &AtomicBool,
) -> Result<RoleReport, LoggerError> {
    let mut watcher = Watcher::new(schedule);
    let mut link = ctx.link(Role::Logger)?;
    let (interval, buffer, node) = (WaitStrategy::Interval, topics::COLLECTOR_BUFFER, &link.node);
    let mut states = topics::plant_state().subscriber(node, buffer, ctx.run_id, interval)?;
    let mut outputs = topics::actuator_output().subscriber(node, buffer, ctx.run_id, interval)?;
    let status_buffer = topics::STATUS_BUFFER;
    let mut status = topics::status().subscriber(node, status_buffer, ctx.run_id, interval)?;
    let mut sensed = match sensor {
        true => Some(topics::look_ahead().subscriber(
            node,
            topics::LOOK_AHEAD_BUFFER,
            ctx.run_id,
            interval,
        )?),
        false => None,
    };
    let mut writer = Writer::spawn(Recorder::create(sinks, info, &[""])?)?;
    // Told to stop before the start: the recording is closed with no step in it.
    let start = link.ready_while(|| !stop.load(Ordering::SeqCst))?;
    let realtime = start.is_some_and(|s| s.realtime_start_ns != 0);
    let dt_s = info.dt_s;
    writer.log(0, &Event::run_started(), dt_s)?;
    let mut recorded = 0u64;
    for k in (0..=steps).take_while(|_| start.is_some()) {
        let timeout = ctx.sample_timeout;
        let Some(state) = states.next_unless_stopped(k, timeout, stop)? else {
            break;
        };
        let Some(output) = outputs.next_unless_stopped(k, timeout, stop)? else {
            break;
        };
        let row = StepRow::new(&state, &output, steps, dt_s);
        writer.frame(0, Frame::of(&row), realtime)?;
        for e in watcher.step(k, &health::of_sample(&output)) {
            writer.log(0, &e, dt_s)?;
        }
        recorded += 1;
        role_events(&mut status, &mut writer, dt_s)?;
        while let Some(l) = sensed.as_mut().map(Inbox::try_next).transpose()?.flatten() {
            writer.sensed(0, &l)?;
        }
    }
    role_events(&mut status, &mut writer, dt_s)?;
    let stopped = recorded < steps + 1;
    writer.log(0, &Event::run_end(recorded, steps), dt_s)?;
    let report = RoleReport {
        step: recorded.saturating_sub(1),
        rejected: states.rejected() + outputs.rejected() + status.rejected(),
        dropped: writer.dropped(),
        handled: recorded - writer.dropped(),
        ..RoleReport::default()
    };
    let file = writer.finish()?;
    tracing::info!(
        frames = file.frames,
        bytes = file.bytes,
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
fn role_events(s: &mut Inbox<RoleStatus>, w: &mut Writer, dt_s: f64) -> Result<(), LoggerError> {
    while let Some(st) = s.try_next()? {
        if let Some(e) = Event::role_done(&st) {
            w.log(0, &e, dt_s)?;
        }
    }
    Ok(())
}
