//! The scenario schema: typed sections with `deny_unknown_fields`, the paper's values as defaults,
//! and [`Scenario::validate`], which returns every problem it finds (not the first only).
//!
//! Keys that only apply to one `kind` (for example `road.file` for `kind = "profile"`) are
//! `Option`s, so that a key given for the wrong kind is reported instead of silently ignored.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::Corner;

/// One problem found by validation, located by its dotted key path (`vehicle.body_mass_kg`,
/// `fault[1].at_s`). The loader turns the key path into a line of the scenario file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// Dotted key path of the offending value.
    pub key: String,
    /// What is wrong and what was expected.
    pub message: String,
}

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

/// Collects problems; helpers for the common checks.
#[derive(Default)]
struct Problems(Vec<Problem>);

impl Problems {
    fn add(&mut self, key: &str, message: String) {
        self.0.push(Problem {
            key: key.to_string(),
            message,
        });
    }

    fn finite(&mut self, key: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.add(key, format!("must be a finite number, got {v}"));
            false
        }
    }

    fn positive(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v <= 0.0 {
            self.add(key, format!("must be greater than 0, got {v}"));
        }
    }

    fn non_negative(&mut self, key: &str, v: f64) {
        if self.finite(key, v) && v < 0.0 {
            self.add(key, format!("must be 0 or greater, got {v}"));
        }
    }

    fn positive4(&mut self, key: &str, v: &[f64; 4]) {
        for (c, x) in Corner::ALL.iter().zip(v) {
            if !x.is_finite() || *x <= 0.0 {
                self.add(
                    key,
                    format!("the {c} value must be a finite number greater than 0, got {x}"),
                );
            }
        }
    }

    /// A key that was given although it does not apply to the chosen kind.
    fn not_for<T>(&mut self, key: &str, v: &Option<T>, kind: &str) {
        if v.is_some() {
            self.add(
                key,
                format!("does not apply to kind = \"{kind}\"; remove it"),
            );
        }
    }
}

/// Vehicle parameters of the 7-DOF full car. Four-element arrays are FL, FR, RL, RR.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Sprung (body) mass m_s (kg). Default 1836.
    pub body_mass_kg: f64,
    /// Unsprung (wheel) mass per corner m_w (kg). Default 50 each.
    pub wheel_mass_kg: [f64; 4],
    /// Pitch inertia I_p (kg m^2). Default 3411.
    pub pitch_inertia_kg_m2: f64,
    /// Roll inertia I_r (kg m^2). Default 676.
    pub roll_inertia_kg_m2: f64,
    /// Suspension spring k_s per corner (N/m). Default 57 000 front, 64 000 rear.
    pub spring_n_per_m: [f64; 4],
    /// Hydraulic damper c_s per corner (N s/m). Default 1800 front, 2000 rear.
    pub damping_n_s_per_m: [f64; 4],
    /// Tyre stiffness k_t per corner (N/m). Default 230 000 each.
    pub tyre_n_per_m: [f64; 4],
    /// Distance from the centre of gravity to the front axle a (m). Default 1.455.
    pub cg_to_front_m: f64,
    /// Distance from the centre of gravity to the rear axle b (m). Default 1.514.
    pub cg_to_rear_m: f64,
    /// Half track of the front axle t_f (m). Default 0.805.
    pub half_track_front_m: f64,
    /// Half track of the rear axle t_r (m). Default 0.805.
    pub half_track_rear_m: f64,
    /// Gravity (m/s^2), used for the static tyre loads. Default 9.81.
    pub gravity_m_per_s2: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            body_mass_kg: 1836.0,
            wheel_mass_kg: [50.0; 4],
            pitch_inertia_kg_m2: 3411.0,
            roll_inertia_kg_m2: 676.0,
            spring_n_per_m: [57_000.0, 57_000.0, 64_000.0, 64_000.0],
            damping_n_s_per_m: [1800.0, 1800.0, 2000.0, 2000.0],
            tyre_n_per_m: [230_000.0; 4],
            cg_to_front_m: 1.455,
            cg_to_rear_m: 1.514,
            half_track_front_m: 0.805,
            half_track_rear_m: 0.805,
            gravity_m_per_s2: 9.81,
        }
    }
}

impl VehicleParams {
    /// Wheelbase a + b (m).
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    fn validate(&self, p: &mut Problems, dt_s: f64) {
        p.positive("vehicle.body_mass_kg", self.body_mass_kg);
        p.positive4("vehicle.wheel_mass_kg", &self.wheel_mass_kg);
        p.positive("vehicle.pitch_inertia_kg_m2", self.pitch_inertia_kg_m2);
        p.positive("vehicle.roll_inertia_kg_m2", self.roll_inertia_kg_m2);
        p.positive4("vehicle.spring_n_per_m", &self.spring_n_per_m);
        for (c, x) in Corner::ALL.iter().zip(&self.damping_n_s_per_m) {
            if !x.is_finite() || *x < 0.0 {
                p.add(
                    "vehicle.damping_n_s_per_m",
                    format!("the {c} value must be a finite number of 0 or more, got {x}"),
                );
            }
        }
        p.positive4("vehicle.tyre_n_per_m", &self.tyre_n_per_m);
        p.positive("vehicle.cg_to_front_m", self.cg_to_front_m);
        p.positive("vehicle.cg_to_rear_m", self.cg_to_rear_m);
        p.positive("vehicle.half_track_front_m", self.half_track_front_m);
        p.positive("vehicle.half_track_rear_m", self.half_track_rear_m);
        p.positive("vehicle.gravity_m_per_s2", self.gravity_m_per_s2);
        // RK4 needs the fastest mode well resolved: the wheel hop, m_w against k_s + k_t.
        // Twenty steps per period keeps RK4's amplitude and phase error far below 1 %.
        let hop_period_s = Corner::ALL
            .iter()
            .map(|c| {
                let i = c.index();
                let k = self.spring_n_per_m[i] + self.tyre_n_per_m[i];
                2.0 * std::f64::consts::PI * (self.wheel_mass_kg[i] / k).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        if hop_period_s.is_finite() && dt_s.is_finite() && dt_s > hop_period_s / 20.0 {
            p.add(
                "dt_s",
                format!(
                    "is too long for the wheel-hop mode (period {:.4} s): use at most {:.5} s",
                    hop_period_s,
                    hop_period_s / 20.0
                ),
            );
        }
    }
}

/// Kind of road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoadKind {
    /// Random road of an ISO 8608 class, by harmonic superposition.
    Iso8608,
    /// The paper's trapezoid deceleration strip on both tracks.
    Bump,
    /// A measured profile from a CSV file `distance_m,left_m,right_m`.
    Profile,
    /// A sine wave, the same on both tracks.
    Sine,
    /// A flat road.
    Flat,
}

impl RoadKind {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            RoadKind::Iso8608 => "iso8608",
            RoadKind::Bump => "bump",
            RoadKind::Profile => "profile",
            RoadKind::Sine => "sine",
            RoadKind::Flat => "flat",
        }
    }
}

/// ISO 8608 road class. G_d(n0) = 16e-6 m^3 for A, times 4 for each class after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    /// Displacement PSD at n0 = 0.1 cycle/m, G_d(n0) (m^3).
    pub fn gd_n0_m3(self) -> f64 {
        16e-6 * 4f64.powi(self as i32)
    }
}

/// How the left and right tracks relate (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Tracks {
    /// Independent random phases on each track (default).
    #[default]
    Independent,
    /// Both tracks the same.
    Identical,
    /// Partly correlated: coherence gamma^2(n) = exp(-2 n L_c), see `coherence_length_m`.
    Correlated,
}

/// The road under the car. Which keys apply depends on `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadParams {
    /// `iso8608` | `bump` | `profile` | `sine` | `flat`.
    pub kind: RoadKind,
    /// iso8608: road class A-H. Default C.
    pub class: Option<IsoClass>,
    /// iso8608: `independent` (default) | `identical` | `correlated`.
    pub tracks: Option<Tracks>,
    /// iso8608, correlated tracks: coherence length L_c (m) of gamma(n) = exp(-n L_c).
    /// Default: the front track width 2 t_f.
    pub coherence_length_m: Option<f64>,
    /// iso8608: spatial frequency band [low, high] (cycle/m). Default [0.011, 2.83].
    pub band_cycles_per_m: Option<[f64; 2]>,
    /// iso8608: number of harmonics. Default 2000.
    pub harmonics: Option<u32>,
    /// bump: road distance of the bump's start (m); profile: profile distance under the front axle
    /// at t = 0 (default: the profile's first distance plus the wheelbase). Bump default 8.0.
    pub start_m: Option<f64>,
    /// bump: length of the flat top (m). Default 0.2.
    pub top_m: Option<f64>,
    /// bump: length of the base (m). Default 0.4.
    pub base_m: Option<f64>,
    /// bump: height (m). Default 0.03.
    pub height_m: Option<f64>,
    /// profile: CSV file `distance_m,left_m,right_m`, relative to the scenario file.
    pub file: Option<PathBuf>,
    /// sine: amplitude (m).
    pub amplitude_m: Option<f64>,
    /// sine: wavelength (m).
    pub wavelength_m: Option<f64>,
}

impl RoadParams {
    /// Road class, default C.
    pub fn class(&self) -> IsoClass {
        self.class.unwrap_or(IsoClass::C)
    }
    /// Track relation, default independent.
    pub fn tracks(&self) -> Tracks {
        self.tracks.unwrap_or_default()
    }
    /// Band (cycle/m), default [0.011, 2.83].
    pub fn band_cycles_per_m(&self) -> [f64; 2] {
        self.band_cycles_per_m.unwrap_or([0.011, 2.83])
    }
    /// Number of harmonics, default 2000.
    pub fn harmonics(&self) -> u32 {
        self.harmonics.unwrap_or(2000)
    }
    /// Bump start (m), default 8.0.
    pub fn bump_start_m(&self) -> f64 {
        self.start_m.unwrap_or(8.0)
    }
    /// Bump top (m), default 0.2.
    pub fn top_m(&self) -> f64 {
        self.top_m.unwrap_or(0.2)
    }
    /// Bump base (m), default 0.4.
    pub fn base_m(&self) -> f64 {
        self.base_m.unwrap_or(0.4)
    }
    /// Bump height (m), default 0.03.
    pub fn height_m(&self) -> f64 {
        self.height_m.unwrap_or(0.03)
    }

    fn validate(&self, p: &mut Problems) {
        let kind = self.kind.name();
        let iso = self.kind == RoadKind::Iso8608;
        let bump = self.kind == RoadKind::Bump;
        let profile = self.kind == RoadKind::Profile;
        let sine = self.kind == RoadKind::Sine;
        if !iso {
            p.not_for("road.class", &self.class, kind);
            p.not_for("road.tracks", &self.tracks, kind);
            p.not_for("road.band_cycles_per_m", &self.band_cycles_per_m, kind);
            p.not_for("road.harmonics", &self.harmonics, kind);
        }
        if !iso || self.tracks() != Tracks::Correlated {
            p.not_for(
                "road.coherence_length_m",
                &self.coherence_length_m,
                "iso8608 with tracks other than correlated",
            );
        }
        if !bump && !profile {
            p.not_for("road.start_m", &self.start_m, kind);
        }
        if !bump {
            p.not_for("road.top_m", &self.top_m, kind);
            p.not_for("road.base_m", &self.base_m, kind);
            p.not_for("road.height_m", &self.height_m, kind);
        }
        if !profile {
            p.not_for("road.file", &self.file, kind);
        }
        if !sine {
            p.not_for("road.amplitude_m", &self.amplitude_m, kind);
            p.not_for("road.wavelength_m", &self.wavelength_m, kind);
        }
        if let Some(l) = self.coherence_length_m {
            p.non_negative("road.coherence_length_m", l);
        }
        if let Some([lo, hi]) = self.band_cycles_per_m
            && p.finite("road.band_cycles_per_m", lo)
            && p.finite("road.band_cycles_per_m", hi)
        {
            if lo <= 0.0 || hi <= lo {
                p.add(
                    "road.band_cycles_per_m",
                    format!("must be [low, high] with 0 < low < high, got [{lo}, {hi}]"),
                );
            } else if hi > 10.0 {
                p.add(
                    "road.band_cycles_per_m",
                    format!(
                        "high end {hi} cycle/m is past the tyre envelope limit of about 10 cycle/m"
                    ),
                );
            }
        }
        if self.harmonics == Some(0) {
            p.add("road.harmonics", "must be at least 1".into());
        }
        if let Some(s) = self.start_m {
            p.finite("road.start_m", s);
        }
        if bump {
            p.positive("road.base_m", self.base_m());
            p.non_negative("road.top_m", self.top_m());
            p.finite("road.height_m", self.height_m());
            if self.top_m() >= self.base_m() {
                p.add(
                    "road.top_m",
                    format!(
                        "must be shorter than base_m = {} (a trapezoid needs ramps)",
                        self.base_m()
                    ),
                );
            }
        }
        if profile && self.file.is_none() {
            p.add(
                "road.file",
                "is required for kind = \"profile\" (a CSV file distance_m,left_m,right_m)".into(),
            );
        }
        if sine {
            match self.amplitude_m {
                Some(a) => p.non_negative("road.amplitude_m", a),
                None => p.add("road.amplitude_m", "is required for kind = \"sine\"".into()),
            }
            match self.wavelength_m {
                Some(w) => p.positive("road.wavelength_m", w),
                None => p.add(
                    "road.wavelength_m",
                    "is required for kind = \"sine\"".into(),
                ),
            }
        }
    }
}

/// Kind of per-corner controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Fuzzy self-tuning PID (the paper's controller).
    FuzzyPid,
    /// Fixed-gain PID on the corner's body acceleration.
    Pid,
    /// Skyhook damping on the corner's absolute body velocity.
    Skyhook,
    /// Zero current: the passive car.
    #[default]
    Passive,
}

impl ControllerKind {
    /// Every kind.
    pub const ALL: [ControllerKind; 4] = [
        ControllerKind::FuzzyPid,
        ControllerKind::Pid,
        ControllerKind::Skyhook,
        ControllerKind::Passive,
    ];

    /// The name used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::FuzzyPid => "fuzzy-pid",
            ControllerKind::Pid => "pid",
            ControllerKind::Skyhook => "skyhook",
            ControllerKind::Passive => "passive",
        }
    }
}

/// Which rule table drives Delta-Kp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RuleTable {
    /// The paper's Table 8 (C-grade road).
    #[default]
    #[serde(rename = "paper-c")]
    PaperC,
    /// The paper's Table 9 (speed bump).
    #[serde(rename = "paper-bump")]
    PaperBump,
}

/// The per-corner controller. PID-type controllers act on e = 0 - (body acceleration at the corner)
/// and command a current (A); see the controller crate for every choice the paper leaves open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerParams {
    /// `fuzzy-pid` | `pid` | `skyhook` | `passive` (default).
    #[serde(default)]
    pub kind: ControllerKind,
    /// pid, fuzzy-pid: proportional gain (A per m/s^2). Default 1.
    pub kp: Option<f64>,
    /// pid, fuzzy-pid: integral gain (A per m/s). Default 20.
    pub ki: Option<f64>,
    /// pid, fuzzy-pid: derivative gain (A per m/s^3). Default 0.01.
    pub kd: Option<f64>,
    /// fuzzy-pid: rule table for Delta-Kp, `paper-c` (default) | `paper-bump`.
    pub rules: Option<RuleTable>,
    /// fuzzy-pid: scale of the error into the fuzzy universe [-3, 3] (per m/s^2). Default 1.
    pub e_scale: Option<f64>,
    /// fuzzy-pid: scale of the error rate into the fuzzy universe (per m/s^3). Default 0.02.
    pub ec_scale: Option<f64>,
    /// fuzzy-pid: change of [kp, ki, kd] per unit of fuzzy output (K = K0 + w u, u in [-3, 3]).
    /// Default [kp/6, ki/6, kd/6], so each gain moves within +-50 % of its base value.
    pub gain_weights: Option<[f64; 3]>,
    /// pid, fuzzy-pid: time constant of the leak on the integral (s): the integral of acceleration
    /// is a velocity that drifts, so it is high-passed. Default 1.0.
    pub integral_leak_s: Option<f64>,
    /// pid, fuzzy-pid: time constant of the first-order filter on the derivative (s). Default 0.005.
    pub derivative_filter_s: Option<f64>,
    /// skyhook: skyhook damping (N s/m). Default 2500.
    pub skyhook_n_s_per_m: Option<f64>,
}

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Passive,
            kp: None,
            ki: None,
            kd: None,
            rules: None,
            e_scale: None,
            ec_scale: None,
            gain_weights: None,
            integral_leak_s: None,
            derivative_filter_s: None,
            skyhook_n_s_per_m: None,
        }
    }
}

impl ControllerParams {
    /// Proportional gain, default 1.
    pub fn kp(&self) -> f64 {
        self.kp.unwrap_or(1.0)
    }
    /// Integral gain, default 20.
    pub fn ki(&self) -> f64 {
        self.ki.unwrap_or(20.0)
    }
    /// Derivative gain, default 0.01.
    pub fn kd(&self) -> f64 {
        self.kd.unwrap_or(0.01)
    }
    /// Rule table, default `paper-c`.
    pub fn rules(&self) -> RuleTable {
        self.rules.unwrap_or_default()
    }
    /// Error scale, default 1.
    pub fn e_scale(&self) -> f64 {
        self.e_scale.unwrap_or(1.0)
    }
    /// Error-rate scale, default 0.02.
    pub fn ec_scale(&self) -> f64 {
        self.ec_scale.unwrap_or(0.02)
    }
    /// Gain weights, default one sixth of each base gain.
    pub fn gain_weights(&self) -> [f64; 3] {
        self.gain_weights
            .unwrap_or([self.kp() / 6.0, self.ki() / 6.0, self.kd() / 6.0])
    }
    /// Integral leak time constant (s), default 1.
    pub fn integral_leak_s(&self) -> f64 {
        self.integral_leak_s.unwrap_or(1.0)
    }
    /// Derivative filter time constant (s), default 0.005.
    pub fn derivative_filter_s(&self) -> f64 {
        self.derivative_filter_s.unwrap_or(0.005)
    }
    /// Skyhook damping (N s/m), default 2500.
    pub fn skyhook_n_s_per_m(&self) -> f64 {
        self.skyhook_n_s_per_m.unwrap_or(2500.0)
    }

    fn validate(&self, p: &mut Problems) {
        use ControllerKind::*;
        let kind = self.kind.name();
        let pid_like = matches!(self.kind, Pid | FuzzyPid);
        if !pid_like {
            p.not_for("controller.kp", &self.kp, kind);
            p.not_for("controller.ki", &self.ki, kind);
            p.not_for("controller.kd", &self.kd, kind);
            p.not_for("controller.integral_leak_s", &self.integral_leak_s, kind);
            p.not_for(
                "controller.derivative_filter_s",
                &self.derivative_filter_s,
                kind,
            );
        }
        if self.kind != FuzzyPid {
            p.not_for("controller.rules", &self.rules, kind);
            p.not_for("controller.e_scale", &self.e_scale, kind);
            p.not_for("controller.ec_scale", &self.ec_scale, kind);
            p.not_for("controller.gain_weights", &self.gain_weights, kind);
        }
        if self.kind != Skyhook {
            p.not_for(
                "controller.skyhook_n_s_per_m",
                &self.skyhook_n_s_per_m,
                kind,
            );
        }
        p.non_negative("controller.kp", self.kp());
        p.non_negative("controller.ki", self.ki());
        p.non_negative("controller.kd", self.kd());
        p.positive("controller.e_scale", self.e_scale());
        p.positive("controller.ec_scale", self.ec_scale());
        // Only weights the user wrote: the default ones follow kp, ki, kd, already checked.
        for w in self.gain_weights.iter().flatten() {
            p.non_negative("controller.gain_weights", *w);
        }
        p.positive("controller.integral_leak_s", self.integral_leak_s());
        p.non_negative("controller.derivative_filter_s", self.derivative_filter_s());
        p.non_negative("controller.skyhook_n_s_per_m", self.skyhook_n_s_per_m());
    }
}

/// The electromagnetic actuator (first version: force map with displacement attenuation and a
/// first-order current loop). Same parameters at every corner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorParams {
    /// Force constant (N/A) at zero stroke. Default 122.2 (paper: 1 A -> 122.2 N).
    pub force_constant_n_per_a: f64,
    /// Current limit (A), symmetric. Default 1.8.
    pub max_current_a: f64,
    /// Time constant of the closed current loop (s). Default 1/(2 pi 1 kHz) = 0.000159.
    pub current_time_constant_s: f64,
    /// Currents (A) at which the force falls with stroke, increasing. Default [0.5, 1.0, 1.5].
    pub attenuation_current_a: Vec<f64>,
    /// Force lost per mm of stroke at those currents (N/mm). Default [0.187, 0.376, 0.618].
    pub attenuation_n_per_mm: Vec<f64>,
    /// Coil resistance (ohm), for the copper loss in the energy figures. Default 3.0 (assumed).
    pub coil_resistance_ohm: f64,
    /// How the coil current is made: `current-source` (default, the paper's: the current follows
    /// the command with the loop's lag) or `rl` (L di/dt = V - R i - k_e v, a PI current loop
    /// with back-EMF feed-forward and a supply limit; its bandwidth 1 / (2 pi
    /// current_time_constant_s)).
    pub coil: CoilModel,
    /// Coil inductance (H), for `coil = "rl"`. Default 0.003 (assumed: a few mH).
    pub coil_inductance_h: f64,
    /// Supply voltage limit (V), for `coil = "rl"`. Default 48 (assumed).
    pub supply_voltage_v: f64,
    /// Scale the force by the field the coils see as they cross the rings (the ripple of the
    /// magnet model). Default false.
    pub ripple: bool,
}

/// How the actuator's coil current is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CoilModel {
    /// The current follows the command with a first-order lag (the paper's current source).
    #[default]
    CurrentSource,
    /// The coil's circuit: inductance, resistance, back-EMF, a PI current loop, a supply limit.
    Rl,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            force_constant_n_per_a: 122.2,
            max_current_a: 1.8,
            current_time_constant_s: 1.0 / (2.0 * std::f64::consts::PI * 1000.0),
            attenuation_current_a: vec![0.5, 1.0, 1.5],
            attenuation_n_per_mm: vec![0.187, 0.376, 0.618],
            coil_resistance_ohm: 3.0,
            coil: CoilModel::CurrentSource,
            coil_inductance_h: 0.003,
            supply_voltage_v: 48.0,
            ripple: false,
        }
    }
}

impl ActuatorParams {
    fn validate(&self, p: &mut Problems) {
        p.positive(
            "actuator.force_constant_n_per_a",
            self.force_constant_n_per_a,
        );
        p.positive("actuator.max_current_a", self.max_current_a);
        p.non_negative(
            "actuator.current_time_constant_s",
            self.current_time_constant_s,
        );
        p.non_negative("actuator.coil_resistance_ohm", self.coil_resistance_ohm);
        p.positive("actuator.coil_inductance_h", self.coil_inductance_h);
        p.positive("actuator.supply_voltage_v", self.supply_voltage_v);
        if self.coil == CoilModel::Rl {
            for (key, v) in [
                ("actuator.coil_resistance_ohm", self.coil_resistance_ohm),
                (
                    "actuator.current_time_constant_s",
                    self.current_time_constant_s,
                ),
            ] {
                if v.is_finite() && v <= 0.0 {
                    p.add(
                        key,
                        format!("must be greater than 0 with coil = \"rl\", got {v}"),
                    );
                }
            }
        }
        if self.attenuation_current_a.len() != self.attenuation_n_per_mm.len() {
            p.add(
                "actuator.attenuation_n_per_mm",
                format!(
                    "must have as many values as attenuation_current_a ({}), got {}",
                    self.attenuation_current_a.len(),
                    self.attenuation_n_per_mm.len()
                ),
            );
        }
        let mut last = 0.0;
        for &i in &self.attenuation_current_a {
            if !i.is_finite() || i <= last {
                p.add(
                    "actuator.attenuation_current_a",
                    format!("must be finite, greater than 0 and increasing, got {i} after {last}"),
                );
            }
            last = i;
        }
        for &g in &self.attenuation_n_per_mm {
            p.non_negative("actuator.attenuation_n_per_mm", g);
        }
    }
}

/// A scheduled fault as written in the scenario; `crate::faults::schedule` types it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Sim time the fault starts (s), inside the run.
    pub at_s: f64,
    /// Sim time the fault ends (s); absent: until the end of the run.
    pub until_s: Option<f64>,
    /// What it hits: `actuator:FL`, `controller:RR`, `process:plant`, `process:controller:FL`,
    /// `stream:NAME`, ...
    pub target: String,
    /// What happens; which kinds fit which target is checked.
    pub kind: String,
    /// derate: force factor in [0, 1].
    pub factor: Option<f64>,
    /// stuck-current: the current it sticks at (A); default the current at the fault.
    pub current_a: Option<f64>,
    /// stream delay (ms).
    pub delay_ms: Option<f64>,
    /// stream drop: fraction of samples dropped, in [0, 1].
    pub fraction: Option<f64>,
}

/// Processes a `process:` fault may name.
pub const PROCESS_NAMES: [&str; 5] = ["road", "plant", "actuator", "controller", "logger"];
/// The data streams of a run by the names faults use (`stream:NAME`); each is also the label of
/// its topic in [`crate::bus::topics`].
pub mod stream {
    /// Road samples, road -> plant.
    pub const ROAD: &str = "road";
    /// Plant states, plant -> controllers and actuator.
    pub const PLANT_STATE: &str = "plant-state";
    /// Current commands, controller -> actuator.
    pub const CURRENT_COMMAND: &str = "current-command";
    /// Actuator outputs, actuator -> plant.
    pub const ACTUATOR_OUTPUT: &str = "actuator-output";
}

/// Streams a `stream:` fault may name.
pub const STREAM_NAMES: [&str; 4] = [
    stream::ROAD,
    stream::PLANT_STATE,
    stream::CURRENT_COMMAND,
    stream::ACTUATOR_OUTPUT,
];
/// Streams a `drop` may hit: a lost command is a passive step at its corner, a lost state is a
/// step on the controller's last measurement. The others carry the lock-step itself (the road,
/// the force), so losing one of their samples has no meaning the physics could show.
pub const DROPPABLE_STREAMS: [&str; 2] = [stream::PLANT_STATE, stream::CURRENT_COMMAND];

impl FaultSpec {
    /// The fault kinds that fit a target, or an explanation of why the target is unknown.
    pub fn kinds_for_target(target: &str) -> Result<&'static [&'static str], String> {
        let parts: Vec<&str> = target.split(':').collect();
        let corner_ok = |s: &str| s.parse::<Corner>().is_ok();
        match parts.as_slice() {
            ["actuator", c] if corner_ok(c) => {
                Ok(&["open-circuit", "short-circuit", "stuck-current", "derate"])
            }
            ["controller", c] if corner_ok(c) => Ok(&["nan", "out-of-range"]),
            ["process", "controller", c] if corner_ok(c) => Ok(&["kill", "stop"]),
            ["process", name] if PROCESS_NAMES.contains(name) && *name != "controller" => {
                Ok(&["kill", "stop"])
            }
            ["stream", name] if DROPPABLE_STREAMS.contains(name) => Ok(&["delay", "drop"]),
            ["stream", name] if STREAM_NAMES.contains(name) => Ok(&["delay"]),
            _ => Err(format!(
                "unknown target `{target}`; expected actuator:CORNER, controller:CORNER, \
                 process:road|plant|actuator|logger, process:controller:CORNER or \
                 stream:{} (CORNER is FL, FR, RL or RR)",
                STREAM_NAMES.join("|")
            )),
        }
    }

    fn validate(&self, p: &mut Problems, i: usize, duration_s: f64) {
        let key = |k: &str| format!("fault[{i}].{k}");
        if p.finite(&key("at_s"), self.at_s) && !(0.0..duration_s).contains(&self.at_s) {
            p.add(
                &key("at_s"),
                format!(
                    "must be inside the run, 0 <= at_s < duration_s = {duration_s}, got {}",
                    self.at_s
                ),
            );
        }
        if let Some(u) = self.until_s
            && p.finite(&key("until_s"), u)
            && (u <= self.at_s || u > duration_s)
        {
            p.add(
                &key("until_s"),
                format!(
                    "must be after at_s = {} and at most duration_s = {duration_s}, got {u}",
                    self.at_s
                ),
            );
        }
        match Self::kinds_for_target(&self.target) {
            Err(msg) => p.add(&key("target"), msg),
            Ok(kinds) if !kinds.contains(&self.kind.as_str()) => p.add(
                &key("kind"),
                format!(
                    "unknown kind `{}` for target `{}`; expected one of {}",
                    self.kind,
                    self.target,
                    kinds.join(", ")
                ),
            ),
            Ok(_) => {}
        }
        let k = self.kind.as_str();
        let param = |name: &str, v: &Option<f64>, wanted: &str, p: &mut Problems| {
            if k != wanted {
                p.not_for(&key(name), v, k);
            }
        };
        param("factor", &self.factor, "derate", p);
        param("current_a", &self.current_a, "stuck-current", p);
        param("delay_ms", &self.delay_ms, "delay", p);
        param("fraction", &self.fraction, "drop", p);
        match (k, self.factor, self.delay_ms, self.fraction) {
            ("derate", None, _, _) => {
                p.add(&key("factor"), "is required for kind = \"derate\"".into())
            }
            ("delay", _, None, _) => {
                p.add(&key("delay_ms"), "is required for kind = \"delay\"".into())
            }
            ("drop", _, _, None) => {
                p.add(&key("fraction"), "is required for kind = \"drop\"".into())
            }
            _ => {}
        }
        for (name, v) in [("factor", self.factor), ("fraction", self.fraction)] {
            if let Some(v) = v
                && !(0.0..=1.0).contains(&v)
            {
                p.add(&key(name), format!("must be between 0 and 1, got {v}"));
            }
        }
        if let Some(d) = self.delay_ms {
            p.non_negative(&key("delay_ms"), d);
        }
        if let Some(c) = self.current_a {
            p.finite(&key("current_a"), c);
        }
    }
}
