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
mod road;
mod vehicle;

pub use actuator::{ActuatorParams, CoilModel};
pub use controller::{ControllerKind, ControllerParams, RuleTable};
pub use road::{IsoClass, RoadKind, RoadParams, Tracks};
pub use vehicle::VehicleParams;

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
    /// Scheduled faults (see `crate::faults` for how they land on the step grid).
    #[serde(default, rename = "fault", skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
}

fn default_dt_s() -> f64 {
    0.001
}

impl Scenario {
    /// Forward speed (m/s).
    pub fn speed_m_per_s(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// Number of steps of the run: the outputs are reported at t_k = k dt for k = 0 ..= steps.
    pub fn steps(&self) -> u64 {
        // Round rather than truncate so that 4.0 / 0.001 gives 4000, not 3999.
        (self.duration_s / self.dt_s).round() as u64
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
        p.positive("duration_s", self.duration_s);
        p.positive("dt_s", self.dt_s);
        p.positive("speed_kmh", self.speed_kmh);
        if self.duration_s > 0.0 && self.dt_s.is_finite() && self.dt_s >= self.duration_s {
            p.add(
                "dt_s",
                format!("must be shorter than duration_s = {}", self.duration_s),
            );
        }
        self.vehicle.validate(&mut p, self.dt_s);
        self.road.validate(&mut p);
        self.controller.validate(&mut p);
        self.actuator.validate(&mut p);
        for (i, fault) in self.faults.iter().enumerate() {
            fault.validate(&mut p, i, self.duration_s);
        }
        p.0
    }
}
