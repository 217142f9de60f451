//! `emsus run`: the raw arguments resolved into a [`RunPlan`] (every input checked, every default
//! chosen, nothing written yet), which `emsus_supervisor::launch::execute` then carries out.

use std::time::Duration;

use emsus_run::input::{self, InputError};
use emsus_supervisor as supervisor;
use emsus_supervisor::launch::{RunPlan, Runner};
use emsus_types::faults::{Fault, Kind, Target};

use super::RunArgs;

fn bad(message: String) -> anyhow::Error {
    InputError(format!("error: {message}")).into()
}

/// The longest stall limit a run takes (ms): an hour.
const MAX_STALL_MS: f64 = 3_600_000.0;

/// The longest ready deadline a run takes (s): a day, for a role started by hand.
const MAX_READY_S: f64 = 86_400.0;

/// A duration from the command line: a finite number greater than 0 and at most `max`.
fn within(flag: &str, value: f64, max: f64, unit: &str) -> anyhow::Result<()> {
    if value.is_finite() && value > 0.0 && value <= max {
        Ok(())
    } else {
        Err(bad(format!(
            "{flag} must be a number of {unit} greater than 0 and at most {max}, got {value}"
        )))
    }
}

/// Checks the arguments and the scenario (its profile file too) and chooses every default.
pub fn resolve(a: &RunArgs) -> anyhow::Result<RunPlan> {
    if let Some(ms) = a.stall_ms {
        within("--stall-ms", ms, MAX_STALL_MS, "milliseconds")?;
    }
    if let Some(s) = a.ready_timeout_s {
        within("--ready-timeout-s", s, MAX_READY_S, "seconds")?;
    }
    if a.in_process {
        let bus_only = [
            ("--external", !a.external.is_empty()),
            ("--realtime", a.realtime),
        ];
        if let Some((flag, _)) = bus_only.iter().find(|(_, given)| *given) {
            return Err(bad(format!(
                "{flag} applies to a run over the bus; it cannot be combined with --in-process"
            )));
        }
    }
    // The kind comes first: every override is then checked against the kind that runs.
    let kind = a
        .controller
        .filter(|_| a.controller_script.is_none() && a.controller_fmu.is_none());
    let mut loaded = input::load_as(&a.scenario, &a.set, a.seed, kind)?;
    let controller = supervisor::python::apply_script(
        &mut loaded,
        a.controller,
        a.controller_script.as_deref(),
        "--controller-script",
    )?;
    let controller = supervisor::fmu::apply_fmu(
        &mut loaded,
        controller,
        a.controller_fmu.as_deref(),
        "--controller-fmu",
    )?;
    supervisor::fmu::check_fmus(&loaded, controller)?;
    let s = &loaded.scenario;
    let label = s.controller.label(controller);
    supervisor::python::check_scripts(&loaded, controller)?;
    if !a.in_process {
        // Each built-in corner controller is designed here once before its process is
        // spawned, so that one which cannot be (an LQR's Riccati equation, a preview at a
        // speed that leaves it no step) is an input error, not a lost role.
        for c in emsus_types::Corner::ALL {
            // An FMU is checked above; it is instantiated in its own process only.
            let k = s.controller.at(c, controller).kind;
            if k.is_builtin() && k != emsus_types::scenario::ControllerKind::Fmu {
                emsus_controller::ControllerTask::new(c, controller, s, 0)
                    .map_err(|e| bad(format!("{e}")))?;
            }
        }
    }
    let schedule = s.fault_schedule();
    let not_applied = schedule
        .iter()
        .filter(|f| !applied(f, a.in_process))
        .map(|f| f.index)
        .collect();
    // Every input problem (the profile file too) is found before anything is written; the
    // road itself is built where it steps: here in process, else in the road role.
    let runner = if a.in_process {
        Runner::InProcess(Box::new(input::road(&loaded)?))
    } else {
        input::check_road(&loaded)?;
        let ready_s = a
            .ready_timeout_s
            .unwrap_or(if a.external.is_empty() { 10.0 } else { 300.0 });
        Runner::Bus(Box::new(supervisor::Options {
            wait: a.wait.unwrap_or(supervisor::default_wait(a.realtime)),
            realtime: a.realtime,
            external: a.external.clone(),
            ready_timeout: Duration::from_secs_f64(ready_s),
            // Longer than any stop fault, so that the roles wait out a stopped one.
            sample_timeout: Duration::from_secs(10) + longest_stop(&schedule, s.dt_s),
            stall: supervisor::stall_limit(a.stall_ms, a.realtime, s.dt_s),
            progress: true,
            controller,
            pin: !a.no_pin,
            // The run directory is made in `execute`, which sets the recording's sinks.
            record: emsus_logger::Sinks::default(),
        }))
    };
    Ok(RunPlan {
        scenario_file: a.scenario.clone(),
        controller,
        label,
        runner,
        out: a.out.clone(),
        force: a.force,
        csv: a.csv,
        record: !a.no_record,
        viewer: a.viewer,
        schedule,
        not_applied,
        loaded,
    })
}

/// The longest `stop` fault of a schedule, in wall time.
fn longest_stop(schedule: &[Fault], dt_s: f64) -> Duration {
    schedule
        .iter()
        .filter(|f| f.kind == Kind::Stop)
        .map(|f| supervisor::stop_duration(f, dt_s))
        .max()
        .unwrap_or_default()
}

/// Whether this version applies a fault's kind (in process there are no processes to kill).
fn applied(f: &Fault, in_process: bool) -> bool {
    let hardware_or_output = matches!(f.target, Target::Actuator(_) | Target::Controller(_));
    match f.kind {
        Kind::OpenCircuit
        | Kind::ShortCircuit
        | Kind::StuckCurrent(_)
        | Kind::Derate(_)
        | Kind::Nan
        | Kind::OutOfRange => hardware_or_output,
        Kind::Kill | Kind::Stop => !in_process && matches!(f.target, Target::Process(_)),
        Kind::Delay(_) => !in_process && matches!(f.target, Target::Stream(_)),
        // Applied by the receiver, the same way in both runners.
        Kind::Drop(_) => matches!(f.target, Target::Stream(_)),
        // Applied by the sensor, the same way in both runners.
        Kind::Lost | Kind::Frozen | Kind::Noisy(_) | Kind::Blind => f.target == Target::Sensor,
    }
}
