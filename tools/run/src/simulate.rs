//! One in-process run to its metrics, and the recording of in-process runs: what `compare`,
//! `sweep` and `tune` share with `run --in-process`.

use std::sync::atomic::AtomicBool;

use emsus_road::Road;
use emsus_types::scenario::ControllerKind;
use emsus_types::{LoadedScenario, Scenario};

use crate::metrics::{Metrics, MetricsAccumulator};
use crate::runner::Simulation;

/// Controllers outside Rust that give some corners' commands each step (the scenario's Python
/// controllers, over a pipe).
pub trait External {
    /// The corners it commands (FL FR RL RR).
    fn corners(&self) -> [bool; 4];
    /// Sets the commands of its corners for step `k` of `state`.
    fn commands(
        &mut self,
        k: u64,
        state: &emsus_types::samples::PlantState,
        out: &mut [Option<f64>; 4],
    ) -> anyhow::Result<()>;
}

/// The metrics of an in-process run of a loaded scenario with `kind` controllers; its frames go
/// to run `run` of `record` when given. `None` when `stop` was set before its last step.
pub fn simulate_metrics(
    loaded: &LoadedScenario,
    road: &Road,
    kind: Option<ControllerKind>,
    stop: &AtomicBool,
    record: Option<(&mut emsus_logger::Writer, usize)>,
    series: Option<&mut crate::psd::Series>,
) -> anyhow::Result<Option<Metrics>> {
    simulate_with(loaded, road, kind, stop, record, series, None)
}

/// [`simulate_metrics`] with the corners of `external` commanded by it.
pub fn simulate_with(
    loaded: &LoadedScenario,
    road: &Road,
    kind: Option<ControllerKind>,
    stop: &AtomicBool,
    mut record: Option<(&mut emsus_logger::Writer, usize)>,
    mut series: Option<&mut crate::psd::Series>,
    mut external: Option<&mut dyn External>,
) -> anyhow::Result<Option<Metrics>> {
    let mut acc = MetricsAccumulator::new(loaded.scenario.dt_s);
    let mut sent = Ok(());
    let corners = external.as_ref().map_or([false; 4], |e| e.corners());
    let sim = Simulation::with_external(&loaded.scenario, road, kind, corners)
        .map_err(|e| crate::input::InputError(format!("error: {e}")))?;
    let commands =
        |k: u64, state: &emsus_types::samples::PlantState, out: &mut [Option<f64>; 4]| {
            match external.as_mut() {
                Some(e) => e.commands(k, state, out),
                None => Ok(()),
            }
        };
    let rows = sim
        .run_with(stop, commands, |row| {
            acc.add(row);
            if let Some(s) = series.as_mut() {
                s.add(row);
            }
            if let Some((w, run)) = record.as_mut()
                && sent.is_ok()
            {
                sent = w.frame(*run, emsus_logger::Frame::of(row), false);
            }
        })?
        .rows;
    sent?;
    Ok((rows == loaded.scenario.steps() + 1).then(|| acc.finish()))
}

/// A recording of one in-process run (at the root) begun: its writer, with the run's start logged.
pub fn start_recording(
    sinks: &emsus_logger::Sinks,
    info: &emsus_logger::RunInfo,
    dt_s: f64,
) -> anyhow::Result<emsus_logger::Writer> {
    let mut w = emsus_logger::Writer::spawn(emsus_logger::Recorder::create(sinks, info, &[""])?)?;
    w.log(0, &emsus_types::events::Event::run_started(), dt_s)?;
    Ok(w)
}

/// The entity prefixes of the two runs in a comparison's recording.
pub const COMPARE_RUNS: [&str; 2] = ["passive", "active"];

/// The recording's file name in a run directory.
pub const RECORDING: &str = "recording.rrd";

/// The properties of a recording of `s` with the controllers of `label`
/// ([`emsus_types::scenario::ControllerParams::label`]).
pub fn run_info(s: &Scenario, label: &str, run_id: &str) -> emsus_logger::RunInfo {
    emsus_logger::RunInfo {
        name: format!("{} ({label})", s.name),
        scenario: s.name.clone(),
        seed: s.seed,
        run_id: run_id.to_string(),
        dt_s: s.dt_s,
        car: emsus_logger::CarView::of(s),
    }
}

/// [`run_info`] of a run with `kind` at every corner (or the scenario's own): a run whose
/// controllers read the look-ahead sensor shows the road as far ahead as it sees.
pub fn run_info_as(
    s: &Scenario,
    kind: Option<emsus_types::scenario::ControllerKind>,
    label: &str,
    run_id: &str,
) -> emsus_logger::RunInfo {
    let mut info = run_info(s, label, run_id);
    if s.controller.reads_sensor(kind) {
        info.car = info.car.map(|c| c.seeing(s.sensor().far_m));
    }
    info
}
