//! The supervisor's part of a run once every role is spawned: the ready barrier, the start, the
//! collection of every step's row, the fault injection, the done barrier and the finish.

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use emsus_types::columns::StepRow;
use emsus_types::faults::{Kind, Target};
use emsus_types::samples::{ControlCommand, RoleState};
use emsus_types::{Corner, Health, Role, Scenario};

use super::inject::Injector;
use super::progress::Progress;
use super::requests::Mailbox;
use super::services::Services;
use super::spawn::fifo_wanted;
use super::watch::{Watch, collect, done_within, wait_for_logger, wait_for_state};
use super::{
    BusReport, Collector, EXIT_CHECK_STEPS, LOGGER_FINISH_TIMEOUT, Options, RealtimeReport,
    RecordingReport,
};
use crate::clean;

/// The parts of the supervisor a run's stepping uses.
pub(super) struct Parts<'a, 'w> {
    pub(super) services: &'a mut Services,
    pub(super) watch: &'a Watch<'w>,
    pub(super) injector: &'a mut Injector,
    pub(super) mailbox: &'a mut Mailbox,
}

/// The controllers still stepping that had no command at the last step: behind (a stall, or a
/// stop that ended late), or one whose last command was lost.
fn behind_at_the_end(watch: &Watch, last_health: &[Health; 4]) -> Vec<Role> {
    Corner::ALL
        .into_iter()
        .filter(|c| last_health[c.index()] == Health::CommandMissing)
        .map(Role::Controller)
        .filter(|r| watch.stepping().contains(r))
        .collect()
}

/// Ends each controller of `behind` that did not report done in the grace after the last step:
/// the states it waits for are gone, so it never could. It is counted as a lost role, its corner
/// having been passive since it fell behind; `stopped` are those a stop fault held.
fn end_controllers_left_behind(watch: &Watch, behind: &[Role], stopped: &[Role]) {
    for &role in behind {
        if let Some(child) = watch.children.iter().find(|ch| ch.role == role) {
            let _ = nix::sys::signal::kill(child.pid, nix::sys::signal::Signal::SIGKILL);
        }
        tracing::warn!(%role, "still behind after the last step: ended");
        let why = match stopped.contains(&role) {
            true => "held by its stop fault until too late to catch up",
            false => "stalled (slower than the stall limit)",
        };
        watch.lost.borrow_mut().insert(role, watch.step.get());
        watch.ends.borrow_mut().insert(
            role,
            format!(
                "{why}: no command at the last step nor done within {} s of it; ended by the \
                 supervisor",
                BEHIND_GRACE.as_secs_f64()
            ),
        );
    }
}

/// How long a controller without a command at the last step may take to report done.
const BEHIND_GRACE: Duration = Duration::from_secs(1);

/// Steps between two looks at the clock for the mailbox (it is read every 20 ms).
const MAILBOX_STEPS: u64 = 16;

pub(super) fn supervise(
    scenario: &Scenario,
    parts: Parts,
    opts: &Options,
    report: &mut BusReport,
    sink: &mut impl Collector,
) -> anyhow::Result<()> {
    let Parts {
        services,
        watch,
        injector,
        mailbox,
    } = parts;
    let spawned = Instant::now();
    let with_logger = || watch.expected();
    if wait_for_state(
        services,
        watch,
        &with_logger,
        RoleState::Ready,
        opts.ready_timeout,
    )?
    .is_none()
    {
        report.interrupted = true;
        return Ok(());
    }
    report.startup_s = spawned.elapsed().as_secs_f64();
    // Every port exists now: nothing of the run stays readable or writable by other users.
    let widened = clean::make_owner_only(watch.prefix);
    tracing::info!(?widened, "made owner-only");
    tracing::info!(startup_s = report.startup_s, "all roles ready");
    let realtime_start_ns = if opts.realtime {
        let start = SystemTime::now() + Duration::from_millis(20);
        start
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0)
    } else {
        0
    };
    services.send(ControlCommand::Start, realtime_start_ns)?;
    let stepping = Instant::now();

    let steps = scenario.steps();
    let progress = Progress::new(opts.progress, steps);
    let slice = Duration::from_millis(100);
    let mut last_health = [Health::Healthy; 4];
    let mut stopped_by_hand = Vec::new();
    // The step to collect next, and its state when the interrupt came between state and output.
    let (mut next, mut taken) = (0, None);
    for k in 0..=steps {
        next = k;
        if watch.interrupted() {
            report.interrupted = true;
            break;
        }
        if k.is_multiple_of(EXIT_CHECK_STEPS) {
            // Samples may keep coming while a role is gone (a dead logger): look now and then.
            watch.check_exits(&BTreeMap::new())?;
        }
        let Some(state) = collect(&mut services.states, k, slice, opts.sample_timeout, watch)?
        else {
            report.interrupted = true;
            break;
        };
        let Some(output) = collect(&mut services.outputs, k, slice, opts.sample_timeout, watch)?
        else {
            (report.interrupted, taken) = (true, Some(state));
            break;
        };
        sink.row(&StepRow::new(&state, &output, steps, scenario.dt_s));
        last_health = emsus_types::health::of_sample(&output);
        report.rows += 1;
        progress.step(k);
        watch.step.set(k);
        injector.at_step(k, watch);
        if k.is_multiple_of(MAILBOX_STEPS) && k < steps {
            for p in mailbox.take(false) {
                if let Some(f) = injector.manual(&p, k, watch) {
                    sink.manual_fault(&f);
                    stopped_by_hand.push(f.target);
                }
            }
        }
    }
    if report.interrupted {
        // Every step the roles completed is a row, as it is a frame of the recording: the logger
        // reads the same samples and ends where they end.
        injector.freeze(watch);
        for k in next..=steps {
            let state = match taken.take() {
                Some(s) => s,
                None => match services.states.next(k, Duration::ZERO) {
                    Ok(s) => s,
                    Err(_) => break,
                },
            };
            let Ok(output) = services.outputs.next(k, Duration::ZERO) else {
                break;
            };
            sink.row(&StepRow::new(&state, &output, steps, scenario.dt_s));
            report.rows += 1;
            watch.step.set(k);
        }
    }
    progress.finish();
    report.stepping_s = stepping.elapsed().as_secs_f64();
    report.rejected_samples.insert(
        "supervisor".into(),
        services.states.rejected() + services.outputs.rejected(),
    );
    if report.interrupted {
        return Ok(());
    }
    let last_step = Instant::now();
    // The controllers a stop (scheduled or by hand) may have left behind.
    let stopped: Vec<Role> = scenario
        .fault_schedule()
        .iter()
        .filter(|f| f.kind == Kind::Stop)
        .map(|f| f.target)
        .chain(stopped_by_hand)
        .filter_map(|t| match t {
            Target::Process(r @ Role::Controller(_)) => Some(r),
            _ => None,
        })
        .collect();
    // The others report done at once; one behind may still catch up, else it is ended.
    let behind = behind_at_the_end(watch, &last_health);
    let on_time = || {
        let mut roles = watch.stepping();
        roles.retain(|r| !behind.contains(r));
        roles
    };
    let Some(mut done) = wait_for_state(
        services,
        watch,
        &on_time,
        RoleState::Done,
        Duration::from_secs(10),
    )?
    else {
        report.interrupted = true;
        return Ok(());
    };
    let pending: Vec<Role> = behind
        .iter()
        .copied()
        .filter(|r| !done.contains_key(r))
        .collect();
    if !pending.is_empty() {
        done.extend(done_within(services, watch, &pending, BEHIND_GRACE)?);
        let left: Vec<Role> = pending
            .iter()
            .copied()
            .filter(|r| !done.contains_key(r) && watch.stepping().contains(r))
            .collect();
        end_controllers_left_behind(watch, &left, &stopped);
    }
    if opts.logger() {
        let logger = wait_for_logger(services, watch, &mut done, LOGGER_FINISH_TIMEOUT)?;
        let mut r = RecordingReport::of_logger(&opts.record, logger.as_ref(), steps + 1);
        if logger.is_some() {
            r.finish_s = last_step.elapsed().as_secs_f64();
        }
        r.logger_died = watch.logger_died();
        report.recording = Some(r);
    }
    for (role, s) in &done {
        report.rejected_samples.insert(role.to_string(), s.rejected);
        // A rear controller with a preview reports its steps without it as dropped.
        if let Role::Controller(c) = role
            && scenario.controller.rear_previews(*c, opts.controller)
        {
            report.preview[c.index()] = Some(emsus_controller::PreviewCounts {
                with: s.handled.saturating_sub(s.dropped),
                without: s.dropped,
            });
        }
        if *role == Role::Plant {
            report.skipped_for_stalled = s.dropped;
            report.plant_stepping_s = s.stepping_ns as f64 * 1e-9;
        }
        if *role == Role::Plant && opts.realtime {
            report.realtime = Some(RealtimeReport {
                sched_fifo: fifo_wanted(opts),
                deadline_misses: s.deadline_misses,
                latency_p99_s: s.latency_p99_ns as f64 * 1e-9,
                latency_max_s: s.latency_max_ns as f64 * 1e-9,
            });
        }
    }
    services.send(ControlCommand::Finish, 0)?;
    Ok(())
}
