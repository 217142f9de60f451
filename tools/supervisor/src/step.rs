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
use super::watch::{Watch, collect, wait_for_logger, wait_for_state};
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

/// Ends the controllers of `stopped` (a stop fault's targets) that are still behind once every
/// row is collected: the actuator had no command of theirs at the last step (the stop ended in
/// the run's last steps), so the states they wait for are gone and they could never report done.
/// Each is killed and counted as a lost role, its corner having been passive since its stall.
fn end_controllers_left_behind(watch: &Watch, last_health: &[Health; 4], stopped: &[Role]) {
    for c in Corner::ALL {
        let role = Role::Controller(c);
        if last_health[c.index()] != Health::CommandMissing
            || !stopped.contains(&role)
            || !watch.stepping().contains(&role)
        {
            continue;
        }
        if let Some(child) = watch.children.iter().find(|ch| ch.role == role) {
            let _ = nix::sys::signal::kill(child.pid, nix::sys::signal::Signal::SIGKILL);
        }
        tracing::warn!(%role, "still behind after the last step: ended");
        watch.lost.borrow_mut().insert(role, watch.step.get());
        watch.ends.borrow_mut().insert(
            role,
            "still behind after the last step (no command at the end of the run): ended by the \
             supervisor"
                .into(),
        );
    }
}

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
    for k in 0..=steps {
        if watch.interrupted() {
            report.interrupted = true;
            break;
        }
        if k.is_multiple_of(EXIT_CHECK_STEPS) {
            // Samples may keep coming while a role is gone (a dead logger): look now and then.
            watch.check_exits(&BTreeMap::new())?;
        }
        let state = collect(&mut services.states, k, slice, opts.sample_timeout, watch)?;
        let output = collect(&mut services.outputs, k, slice, opts.sample_timeout, watch)?;
        let (Some(state), Some(output)) = (state, output) else {
            report.interrupted = true;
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
    end_controllers_left_behind(watch, &last_health, &stopped);
    let stepping_roles = || watch.stepping();
    let Some(mut done) = wait_for_state(
        services,
        watch,
        &stepping_roles,
        RoleState::Done,
        Duration::from_secs(10),
    )?
    else {
        report.interrupted = true;
        return Ok(());
    };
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
