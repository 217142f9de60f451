//! The logger role: subscribes to every stream of the run off the critical path (its buffers are
//! drained on an interval), assembles one [`Frame`] per step and hands it to the writer thread.
//!
//! As fast as possible, nothing is dropped: when the writer falls behind, the channel fills, the
//! logger stops draining, its subscriber buffers fill and the publishers wait (iceoryx2's
//! retry-until-delivered). With `--realtime` a frame that finds the channel full is dropped and
//! counted instead, so the logger never delays a step.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use emsus_bus::bus::{self, BusError, Inbox, Stamped, WaitStrategy, topics};
use emsus_bus::faults::{Fault, Watcher, health};
use emsus_bus::role::{RoleContext, RoleReport};
use emsus_bus::samples::{CurrentCommand, RoleState, RoleStatus};
use emsus_bus::{Corner, Role};

use crate::recorder::{Level, RecordError, Recorder, RunInfo, Sinks};
use crate::series::Frame;
use crate::writer::{Item, Writer, WriterGone};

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

/// Every inbox of the logger.
struct Streams {
    road: Inbox<emsus_bus::samples::RoadSample>,
    states: Inbox<emsus_bus::samples::PlantState>,
    commands: Vec<Inbox<CurrentCommand>>,
    outputs: Inbox<emsus_bus::samples::ActuatorOutput>,
    status: Inbox<RoleStatus>,
    /// The controllers' node names, for the liveness check of a late command.
    controller_nodes: [String; 4],
}

impl Streams {
    fn rejected(&self) -> u64 {
        self.road.rejected()
            + self.states.rejected()
            + self.commands.iter().map(Inbox::rejected).sum::<u64>()
            + self.outputs.rejected()
            + self.status.rejected()
    }
}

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

/// Runs the logger for a run of `steps` steps of `dt_s` until the last step is recorded or `stop`
/// is set (SIGTERM); the recording is complete when this returns.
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
    let interval = WaitStrategy::Interval;
    let buffer = topics::COLLECTOR_BUFFER;
    let node = &link.node;
    let mut s = Streams {
        road: topics::road().subscriber(node, buffer, ctx.run_id, interval)?,
        states: topics::plant_state().subscriber(node, buffer, ctx.run_id, interval)?,
        commands: Corner::ALL
            .map(|c| topics::current_command(c).subscriber(node, buffer, ctx.run_id, interval))
            .into_iter()
            .collect::<Result<_, _>>()?,
        outputs: topics::actuator_output().subscriber(node, buffer, ctx.run_id, interval)?,
        status: topics::status().subscriber(node, 256, ctx.run_id, interval)?,
        controller_nodes: Corner::ALL.map(|c| Role::Controller(c).node_name()),
    };
    let mut writer = Writer::spawn(Recorder::create(sinks, info, &[""])?)?;
    let start = link.ready()?;
    let realtime = start.realtime_start_ns != 0;
    let dt_s = info.dt_s;
    writer.event(event(0, dt_s, Level::Info, "run started".into()))?;
    let mut recorded = 0u64;
    for k in 0..=steps {
        let Some((frame, health)) = next_frame(&mut s, k, ctx, dt_s, stop)? else {
            break;
        };
        writer.frame(0, frame, realtime)?;
        for text in watcher.step(k, &health) {
            let level = if text.starts_with("fault") {
                Level::Warn
            } else {
                Level::Info
            };
            writer.event(event(k, dt_s, level, text))?;
        }
        recorded += 1;
        role_events(&mut s.status, &mut writer, dt_s)?;
    }
    role_events(&mut s.status, &mut writer, dt_s)?;
    let stopped = recorded < steps + 1;
    let last = recorded.saturating_sub(1);
    let text = if stopped {
        format!("run stopped after step {last}")
    } else {
        format!("run finished: {recorded} steps recorded")
    };
    let level = if stopped { Level::Warn } else { Level::Info };
    writer.event(event(last, dt_s, level, text))?;
    let report = RoleReport {
        step: last,
        rejected: s.rejected(),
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
            writer.event(event(
                st.step,
                dt_s,
                Level::Info,
                format!("{role} done at step {}", st.step),
            ))?;
        }
    }
    Ok(())
}

fn event(step: u64, dt_s: f64, level: Level, text: String) -> Item {
    Item::Event {
        run: 0,
        step,
        t_s: step as f64 * dt_s,
        level,
        text,
    }
}

/// Every sample of step `k`, as one frame; `None` once `stop` is set.
fn next_frame(
    s: &mut Streams,
    k: u64,
    ctx: &RoleContext,
    dt_s: f64,
    stop: &AtomicBool,
) -> Result<Option<(Frame, [u32; 4])>, BusError> {
    let (timeout, config) = (ctx.sample_timeout, &ctx.config);
    let Some(state) = wait(&mut s.states, k, timeout, stop)? else {
        return Ok(None);
    };
    let Some(output) = wait(&mut s.outputs, k, timeout, stop)? else {
        return Ok(None);
    };
    let mut commands: [CurrentCommand; 4] = std::array::from_fn(|i| CurrentCommand {
        corner: i as u32,
        ..CurrentCommand::default()
    });
    for ((c, inbox), out) in commands
        .iter_mut()
        .zip(s.commands.iter_mut())
        .zip(&output.corners)
    {
        // A corner whose controller is gone has no command to wait for: the actuator says so.
        if out.health == health::COMMAND_MISSING {
            c.current_a = f64::NAN;
            continue;
        }
        // Its controller may die between its delivery to the actuator and to the logger: a
        // command that is late and whose controller is gone is recorded as missing.
        let controller = &s.controller_nodes[c.corner as usize];
        let got = inbox.next_watched(k, SLICE, timeout, || {
            Ok::<_, BusError>(!stop.load(Ordering::SeqCst) && bus::node_alive(config, controller))
        })?;
        match got {
            Some(got) => *c = got,
            None if stop.load(Ordering::SeqCst) => return Ok(None),
            None => c.current_a = f64::NAN,
        }
        // With the actuator gone no command was acted on: recorded as NaN, as in the CSV.
        if out.health == health::ACTUATOR_LOST {
            c.current_a = f64::NAN;
        }
    }
    let Some(road) = wait(&mut s.road, k, timeout, stop)? else {
        return Ok(None);
    };
    Ok(Some((
        Frame::from_samples(dt_s, &state, &commands, &output, &road),
        output.corners.map(|c| c.health),
    )))
}
