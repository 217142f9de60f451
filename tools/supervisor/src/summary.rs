//! `summary.json` of a launched run: what it ran, how fast, what faults did, its metrics, and
//! what the bus and the recording say of it.

use emsus_run::metrics::Metrics;
use serde::Serialize;

/// `summary.json` of a run.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario file as given.
    pub scenario_file: String,
    /// Seed used.
    pub seed: u64,
    /// Controller kind used at every corner.
    pub controller: String,
    /// emsus version.
    pub emsus_version: &'static str,
    /// How the run was executed.
    pub mode: &'static str,
    /// Steps integrated.
    pub steps: u64,
    /// Step (s).
    pub dt_s: f64,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Wall time of the stepping loop (s).
    pub wall_s: f64,
    /// Steps per wall second.
    pub steps_per_s: f64,
    /// Stopped by Ctrl-C or SIGTERM: the outputs hold the steps up to then.
    pub interrupted: bool,
    /// The plant diverged: its first quantity that was not a finite number, and the step; the
    /// run stopped there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<String>,
    /// Indices of scheduled faults whose kind this version does not apply yet.
    pub faults_not_applied: Vec<usize>,
    /// Every scheduled fault: injected, detected and handled (steps; t = step dt_s).
    pub faults: Vec<emsus_types::faults::FaultRecord>,
    /// The metrics.
    pub metrics: Metrics,
    /// Per corner, the steps at which the actuator gave zero current for want of a usable
    /// command: `invalid` (not finite or beyond the limit: a controller fault, or a Python
    /// controller's return) and `missing` (none came: a dead or stalled controller, a lost
    /// command).
    pub commands: std::collections::BTreeMap<&'static str, CommandCounts>,
    /// With `controller.preview`: what each rear corner's preview did (steps with it and
    /// without it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub preview: Option<std::collections::BTreeMap<&'static str, emsus_controller::PreviewCounts>>,
    /// With `controller.preview_source = "sensor"`: what each corner's look-ahead did (steps with
    /// the feed-forward and on feedback only, frames received and rejected, the stretches it fell
    /// back to feedback only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub look_ahead: Option<
        std::collections::BTreeMap<&'static str, emsus_controller::lookahead::LookAheadReport>,
    >,
    /// With faults: the metrics before the first fault's step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics_before_fault: Option<Metrics>,
    /// With faults: the metrics from the first fault's step on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub metrics_after_fault: Option<Metrics>,
    /// The bus of a multi-process run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bus: Option<crate::BusReport>,
    /// The Rerun recording (`recording.rrd`), unless `--no-record`.
    pub recording: Option<crate::RecordingReport>,
}

/// The steps of one corner without a usable command (see [`Summary::commands`]).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct CommandCounts {
    /// Not finite or beyond the current limit.
    pub invalid: u64,
    /// None came in time.
    pub missing: u64,
}
