//! The scenario schema: typed sections with `deny_unknown_fields`, the paper's values as defaults,
//! and [`Scenario::validate`], which returns every problem it finds (not the first only).
//!
//! Keys that only apply to one `kind` (for example `road.file` for `kind = "profile"`) are
//! `Option`s, so that a key given for the wrong kind is reported instead of silently ignored.

use serde::{Deserialize, Serialize};

use crate::faults::FaultSpec;
use crate::problems::{Problem, Problems};

mod actuator;
mod controller;
pub mod params;
mod road;
pub mod sensor;
mod vehicle;
mod view;

pub use actuator::{ActuatorParams, CoilModel};
pub use controller::{ControllerKind, ControllerParams, PreviewSource, RuleTable};
pub use params::{PARAMS, Param};
pub use road::{IsoClass, RoadKind, RoadParams, Synthesis, Tracks};
pub use sensor::SensorParams;
pub use vehicle::VehicleParams;
pub use view::{MAX_EXAGGERATION, ViewParams};

/// The longest scenario name (characters): it names the run directory.
pub const MAX_NAME_CHARS: usize = 120;

/// The most steps a run may take: ten hours at 1 kHz (the rows stream to disk, but the road and
/// the recording grow with the run).
pub const MAX_STEPS: f64 = 36e6;

/// The longest road a run may need (m): its grid lives in memory, 16 bytes per 5 mm.
pub const MAX_ROAD_M: f64 = 5.0e5;

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the scenario, used for the run directory.
    pub name: String,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Integration step (s). Default 0.001.
    #[serde(default = "default_dt_s")]
    pub dt_s: f64,
    /// Constant forward speed (km/h).
    pub speed_kmh: f64,
    /// Seed of every random number of the run (road phases). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Vehicle parameters (Table 7 of the paper by default).
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// The road under the car.
    pub road: RoadParams,
    /// The per-corner controller (the same kind at each corner).
    #[serde(default)]
    pub controller: ControllerParams,
    /// The electromagnetic actuator at each corner.
    #[serde(default)]
    pub actuator: ActuatorParams,
    /// The look-ahead sensor (`controller.preview_source = "sensor"`); its defaults when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorParams>,
    /// Scheduled faults (see `crate::faults` for how they land on the step grid).
    #[serde(default, rename = "fault", skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
    /// How the recording shows the car in 3D (recording only: not part of the run).
    #[serde(default, skip_serializing_if = "ViewParams::is_default")]
    pub view: ViewParams,
}

fn default_dt_s() -> f64 {
    0.001
}

/// FNV-1a, 64 bits: a stable hash of bytes (not for adversaries: to tell two inputs apart).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Scenario {
    /// The hash of this scenario as run with `kind` controllers at every corner (`--controller`),
    /// or with its own: of its TOML text, so that every value (and a changed default) counts.
    /// Two roles with the same fingerprint step the same run.
    pub fn fingerprint(&self, kind: Option<ControllerKind>) -> u64 {
        let mut s = self.clone();
        // What the recording shows is not part of the run.
        s.view = ViewParams::default();
        if let Some(kind) = kind {
            s.controller.kind = kind;
        }
        fnv1a(toml::to_string(&s).unwrap_or_default().as_bytes())
    }

    /// Forward speed (m/s).
    pub fn speed_m_per_s(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// Number of steps of the run: the outputs are reported at t_k = k dt for k = 0 ..= steps.
    pub fn steps(&self) -> u64 {
        // Round rather than truncate so that 4.0 / 0.001 gives 4000, not 3999.
        (self.duration_s / self.dt_s).round() as u64
    }

    /// The look-ahead sensor: `[sensor]`, or its defaults.
    pub fn sensor(&self) -> SensorParams {
        self.sensor.clone().unwrap_or_default()
    }

    /// The fault schedule of the run on its step grid.
    pub fn fault_schedule(&self) -> Vec<crate::faults::Fault> {
        crate::faults::schedule(&self.faults, self.dt_s)
    }

    /// Every problem of the scenario, in key order of the file's sections.
    pub fn validate(&self) -> Vec<Problem> {
        let mut p = Problems::default();
        if self.name.trim().is_empty() {
            p.add("name", "must not be empty".into());
        }
        if self.name.chars().count() > MAX_NAME_CHARS {
            p.add(
                "name",
                format!(
                    "must be at most {MAX_NAME_CHARS} characters (it names the run directory), \
                     got {}",
                    self.name.chars().count()
                ),
            );
        }
        p.positive("duration_s", self.duration_s);
        p.positive("dt_s", self.dt_s);
        p.positive("speed_kmh", self.speed_kmh);
        if self.duration_s > 0.0 && self.dt_s.is_finite() && self.dt_s >= self.duration_s {
            p.add(
                "dt_s",
                format!("must be shorter than duration_s = {}", self.duration_s),
            );
        }
        let steps = self.duration_s / self.dt_s;
        if self.duration_s > 0.0 && self.dt_s > 0.0 && (steps.is_nan() || steps > MAX_STEPS) {
            p.add(
                "duration_s",
                format!(
                    "the run would take {steps:.3e} steps of dt_s = {}, more than the {MAX_STEPS:.0} \
                     this version runs (ten hours at 1 kHz)",
                    self.dt_s
                ),
            );
        }
        let road_m = self.duration_s * self.speed_m_per_s();
        if self.duration_s > 0.0 && self.speed_kmh > 0.0 && (road_m.is_nan() || road_m > MAX_ROAD_M)
        {
            p.add(
                "duration_s",
                format!(
                    "the car would travel {:.3e} km, more than the {} km of road this version \
                     builds in memory (about 1.6 GB at its 5 mm grid)",
                    road_m / 1000.0,
                    MAX_ROAD_M / 1000.0
                ),
            );
        }
        self.vehicle.validate(&mut p, self.dt_s);
        self.road.validate(&mut p);
        self.controller.validate(&mut p);
        self.actuator.validate(&mut p);
        if self.sensor.is_some() || self.controller.reads_sensor(None) {
            self.sensor()
                .validate(&mut p, self.speed_m_per_s(), self.dt_s);
        }
        self.view.validate(&mut p);
        for (i, fault) in self.faults.iter().enumerate() {
            fault.validate(&mut p, i, self.duration_s);
        }
        p.0
    }
}
