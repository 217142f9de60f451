//! `[controller]`: the per-corner controller.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Corner;

use super::params::Param;
#[cfg(test)]
use crate::problems::Problems;

/// Kind of per-corner controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(test, derive(strum::EnumIter))]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Fuzzy self-tuning PID (the paper's controller).
    FuzzyPid,
    /// Fixed-gain PID on the corner's body acceleration.
    Pid,
    /// Skyhook damping on the corner's absolute body velocity.
    Skyhook,
    /// Skyhook on the body's velocity plus groundhook on the wheel's.
    SkyhookGroundhook,
    /// LQR on the corner's quarter-car model, with a Kalman filter of its state.
    Lqr,
    /// `lqr` with the rear-axle preview (`preview = true`): a kind of its own, so that
    /// `--controller` and a sweep's `controller.kind` axis can name it.
    LqrPreview,
    /// Not realisable, the bound: the whole car's LQR on the plant's true state, clipped.
    Oracle,
    /// Zero current: the passive car.
    #[default]
    Passive,
    /// The user's own controller, a Python script on the bus (`script`, `class`, `params`).
    Python,
    /// A co-simulation FMU (FMI 2.0 or 3.0) exported by Simulink, a Modelica tool or any other
    /// (`fmu`, `variables`, `parameters`).
    Fmu,
}

impl ControllerKind {
    /// Every kind.
    pub const ALL: [ControllerKind; 10] = [
        ControllerKind::FuzzyPid,
        ControllerKind::Pid,
        ControllerKind::Skyhook,
        ControllerKind::SkyhookGroundhook,
        ControllerKind::Lqr,
        ControllerKind::LqrPreview,
        ControllerKind::Oracle,
        ControllerKind::Passive,
        ControllerKind::Python,
        ControllerKind::Fmu,
    ];

    /// The name used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::FuzzyPid => "fuzzy-pid",
            ControllerKind::Pid => "pid",
            ControllerKind::Skyhook => "skyhook",
            ControllerKind::SkyhookGroundhook => "skyhook-groundhook",
            ControllerKind::Lqr => "lqr",
            ControllerKind::LqrPreview => "lqr-preview",
            ControllerKind::Oracle => "oracle",
            ControllerKind::Passive => "passive",
            ControllerKind::Python => "python",
            ControllerKind::Fmu => "fmu",
        }
    }

    /// Whether emsus runs it itself, in process or as a controller role of its own binary (every
    /// kind but `python`, which runs in a Python process).
    pub fn is_builtin(self) -> bool {
        self != ControllerKind::Python
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;

    /// A kind by its name in scenario files and on the command line.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|k| k.name()).collect();
                format!(
                    "unknown controller `{s}`; expected one of {}",
                    names.join(", ")
                )
            })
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

/// What the front corners publish as the rear's preview.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PreviewSource {
    /// Their filter's estimate (realisable).
    #[default]
    Estimate,
    /// The true road under the front wheel, read from the plant's state (not realisable).
    Road,
    /// The look-ahead sensor (`[sensor]`): the front corners see the road ahead of them, and
    /// with `preview` the rear corners too (the same points, a wheelbase further ahead).
    Sensor,
}

impl PreviewSource {
    /// The name in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            PreviewSource::Estimate => "estimate",
            PreviewSource::Road => "road",
            PreviewSource::Sensor => "sensor",
        }
    }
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
    /// skyhook, skyhook-groundhook: skyhook damping (N s/m). Default 2500.
    pub skyhook_n_s_per_m: Option<f64>,
    /// skyhook-groundhook: groundhook damping of the wheel's absolute velocity (N s/m). Default
    /// 250 (a tenth of the skyhook's).
    pub groundhook_n_s_per_m: Option<f64>,
    /// lqr, lqr-preview, oracle: weight on the body acceleration (per (m/s^2)^2: the corner's,
    /// the oracle's heave). Default 1.
    pub q_body_acc: Option<f64>,
    /// lqr, lqr-preview, oracle: weight on the deflection (per m^2). Default 1000.
    pub q_deflection: Option<f64>,
    /// lqr, lqr-preview, oracle: weight on the dynamic tyre load (per N^2). Default 1e-7.
    pub q_tyre_load: Option<f64>,
    /// lqr, lqr-preview, oracle: weight on the current (per A^2). Default 0.05, the oracle's
    /// 0.005.
    pub r_current: Option<f64>,
    /// lqr: rear-axle preview. The front corners publish their estimate of the road under them
    /// (`emsus/road-preview/FL`, `/FR`); each rear corner meets that road a wheelbase / v later
    /// and uses it as a feed-forward (the optimal one for its LQR's cost) and in its filter.
    /// A rear corner's preview needs the front corner on its track to have it too. Default false.
    pub preview: Option<bool>,
    /// lqr with preview: what the front corners publish, `estimate` (default: from their filter's
    /// wheel and tyre states, realisable) | `road` (the true road under the front wheel, from the
    /// plant's state: not realisable, the preview's bound) | `sensor` (lqr: the look-ahead
    /// sensor of `[sensor]` for the front corners; with preview, for the rear corners too).
    pub preview_source: Option<PreviewSource>,
    /// python: the controller's script (relative to the scenario file).
    pub script: Option<PathBuf>,
    /// python: the class in the script (else the script's own `step` function).
    pub class: Option<String>,
    /// python: the table handed to the controller's `reset(params)`.
    pub params: Option<toml::Table>,
    /// fmu: the controller's FMU file (relative to the scenario file).
    pub fmu: Option<PathBuf>,
    /// fmu: which FMU variable is which of emsus's quantities, where the names differ
    /// (`body_acc_m_per_s2 = "acc"`, `current_a = "y[1]"`).
    pub variables: Option<std::collections::BTreeMap<String, String>>,
    /// fmu: start values of the FMU's parameters, by the FMU's names.
    pub parameters: Option<toml::Table>,
    /// The controller of one corner, in place of this table's at that corner (a whole
    /// controller: kind and parameters).
    #[serde(rename = "FL", skip_serializing_if = "Option::is_none")]
    pub fl: Option<Box<ControllerParams>>,
    /// As `FL`, for the front right corner.
    #[serde(rename = "FR", skip_serializing_if = "Option::is_none")]
    pub fr: Option<Box<ControllerParams>>,
    /// As `FL`, for the rear left corner.
    #[serde(rename = "RL", skip_serializing_if = "Option::is_none")]
    pub rl: Option<Box<ControllerParams>>,
    /// As `FL`, for the rear right corner.
    #[serde(rename = "RR", skip_serializing_if = "Option::is_none")]
    pub rr: Option<Box<ControllerParams>>,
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
            groundhook_n_s_per_m: None,
            q_body_acc: None,
            q_deflection: None,
            q_tyre_load: None,
            r_current: None,
            preview: None,
            preview_source: None,
            script: None,
            class: None,
            params: None,
            fmu: None,
            variables: None,
            parameters: None,
            fl: None,
            fr: None,
            rl: None,
            rr: None,
        }
    }
}

impl ControllerParams {
    /// A table with every key set (for tests of the parameter table).
    #[cfg(test)]
    pub(crate) fn every_key_set() -> Self {
        Self {
            kp: Some(1.0),
            ki: Some(1.0),
            kd: Some(1.0),
            rules: Some(RuleTable::PaperC),
            e_scale: Some(1.0),
            ec_scale: Some(1.0),
            gain_weights: Some([1.0; 3]),
            integral_leak_s: Some(1.0),
            derivative_filter_s: Some(1.0),
            skyhook_n_s_per_m: Some(1.0),
            groundhook_n_s_per_m: Some(1.0),
            q_body_acc: Some(1.0),
            q_deflection: Some(1.0),
            q_tyre_load: Some(1.0),
            r_current: Some(1.0),
            preview: Some(true),
            preview_source: Some(PreviewSource::Road),
            script: Some(PathBuf::from("x.py")),
            class: Some("X".into()),
            params: Some(toml::Table::new()),
            fmu: Some(PathBuf::from("x.fmu")),
            variables: Some(Default::default()),
            parameters: Some(toml::Table::new()),
            ..Self::default()
        }
    }

    /// The value of the number `key` of [`PARAMS`] in effect: given, else its default.
    fn number(&self, key: &str) -> f64 {
        Param::find(key)
            .and_then(|p| p.number(self))
            .unwrap_or(f64::NAN)
    }
    /// Proportional gain (A per m/s^2).
    pub fn kp(&self) -> f64 {
        self.number("kp")
    }
    /// Integral gain (A per m/s).
    pub fn ki(&self) -> f64 {
        self.number("ki")
    }
    /// Derivative gain (A per m/s^3).
    pub fn kd(&self) -> f64 {
        self.number("kd")
    }
    /// Rule table, default `paper-c`.
    pub fn rules(&self) -> RuleTable {
        self.rules.unwrap_or_default()
    }
    /// Error scale (per m/s^2).
    pub fn e_scale(&self) -> f64 {
        self.number("e_scale")
    }
    /// Error-rate scale (per m/s^3).
    pub fn ec_scale(&self) -> f64 {
        self.number("ec_scale")
    }
    /// Gain weights, default one sixth of each base gain.
    pub fn gain_weights(&self) -> [f64; 3] {
        self.gain_weights
            .unwrap_or([self.kp() / 6.0, self.ki() / 6.0, self.kd() / 6.0])
    }
    /// Integral leak time constant (s).
    pub fn integral_leak_s(&self) -> f64 {
        self.number("integral_leak_s")
    }
    /// Derivative filter time constant (s).
    pub fn derivative_filter_s(&self) -> f64 {
        self.number("derivative_filter_s")
    }
    /// Skyhook damping (N s/m).
    pub fn skyhook_n_s_per_m(&self) -> f64 {
        self.number("skyhook_n_s_per_m")
    }
    /// Groundhook damping (N s/m).
    pub fn groundhook_n_s_per_m(&self) -> f64 {
        self.number("groundhook_n_s_per_m")
    }
    /// LQR weights [body acceleration, deflection, tyre load, current].
    pub fn lqr_weights(&self) -> [f64; 4] {
        ["q_body_acc", "q_deflection", "q_tyre_load", "r_current"].map(|k| self.number(k))
    }

    /// Whether this corner's controller takes part in the rear-axle preview: an LQR with
    /// `preview = true`, or of kind `lqr-preview`.
    pub fn preview(&self) -> bool {
        self.preview_as(self.kind)
    }

    /// [`Self::preview`] of this table run as `kind`.
    pub fn preview_as(&self, kind: ControllerKind) -> bool {
        match kind {
            ControllerKind::LqrPreview => true,
            ControllerKind::Lqr => self.preview == Some(true),
            ControllerKind::FuzzyPid
            | ControllerKind::Pid
            | ControllerKind::Skyhook
            | ControllerKind::SkyhookGroundhook
            | ControllerKind::Oracle
            | ControllerKind::Passive
            | ControllerKind::Python
            | ControllerKind::Fmu => false,
        }
    }

    /// Whether `corner` takes the road of the front corner on its track (a rear corner whose
    /// controller has the preview, not from the sensor), with `kind` at every corner if given.
    pub fn rear_previews(&self, corner: Corner, kind: Option<ControllerKind>) -> bool {
        let own = self.at(corner, kind);
        !corner.is_front() && own.preview() && !own.reads_sensor_at(corner)
    }

    /// What the front corners publish as preview, default `estimate`.
    pub fn preview_source(&self) -> PreviewSource {
        self.preview_source.unwrap_or_default()
    }

    /// Whether this corner's controller reads the look-ahead sensor at `corner`: an LQR with
    /// `preview_source = "sensor"` at a front corner, or with the preview too at a rear one.
    pub fn reads_sensor_at(&self, corner: Corner) -> bool {
        matches!(self.kind, ControllerKind::Lqr | ControllerKind::LqrPreview)
            && self.preview_source() == PreviewSource::Sensor
            && (corner.is_front() || self.preview())
    }

    /// Whether any corner reads the look-ahead sensor, with `kind` at every corner if given
    /// (then the run has a sensor role).
    pub fn reads_sensor(&self, kind: Option<ControllerKind>) -> bool {
        Corner::ALL
            .iter()
            .any(|&c| self.at(c, kind).reads_sensor_at(c))
    }

    /// The controller's own table for `corner`, if it has one.
    pub fn corner_table(&self, corner: Corner) -> Option<&ControllerParams> {
        match corner {
            Corner::FrontLeft => self.fl.as_deref(),
            Corner::FrontRight => self.fr.as_deref(),
            Corner::RearLeft => self.rl.as_deref(),
            Corner::RearRight => self.rr.as_deref(),
        }
    }

    fn corner_tables_mut(&mut self) -> [&mut Option<Box<ControllerParams>>; 4] {
        [&mut self.fl, &mut self.fr, &mut self.rl, &mut self.rr]
    }

    /// The controller at `corner`: its own table, else this one. With `kind` (`--controller`)
    /// every corner runs that kind with this table's parameters.
    pub fn at(&self, corner: Corner, kind: Option<ControllerKind>) -> ControllerParams {
        let mut c = match (kind, self.corner_table(corner)) {
            (None, Some(own)) => own.clone(),
            _ => self.clone(),
        };
        if let Some(k) = kind {
            c.kind = k;
        }
        for t in c.corner_tables_mut() {
            *t = None;
        }
        c
    }

    /// The kinds at the four corners (see [`Self::at`]).
    pub fn kinds(&self, kind: Option<ControllerKind>) -> [ControllerKind; 4] {
        Corner::ALL.map(|c| self.at(c, kind).kind)
    }

    /// A name for the controllers of a run: the kind when every corner has it, else each
    /// corner's (`FL python, FR fuzzy-pid, ...`).
    pub fn label(&self, kind: Option<ControllerKind>) -> String {
        let kinds = self.kinds(kind);
        if kinds.iter().all(|&k| k == kinds[0]) {
            return kinds[0].name().to_string();
        }
        Corner::ALL
            .iter()
            .zip(kinds)
            .map(|(c, k)| format!("{c} {}", k.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Resolves every script and FMU path against `base` (the scenario file's folder).
    pub(crate) fn resolve_paths(&mut self, base: &Path) {
        for path in [&mut self.script, &mut self.fmu].into_iter().flatten() {
            if path.is_relative() {
                let joined = base.join(&*path);
                *path = std::fs::canonicalize(&joined).unwrap_or(joined);
            }
        }
        for t in self.corner_tables_mut().into_iter().flatten() {
            t.resolve_paths(base);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_holds_every_kind_once() {
        use strum::IntoEnumIterator as _;
        let every: Vec<ControllerKind> = ControllerKind::iter().collect();
        assert_eq!(
            every,
            ControllerKind::ALL,
            "ControllerKind::ALL must list every variant"
        );
    }

    #[test]
    fn every_kind_parses_from_its_own_name() {
        for k in ControllerKind::ALL {
            assert_eq!(k.name().parse::<ControllerKind>(), Ok(k));
        }
        assert!("fuzzy".parse::<ControllerKind>().is_err());
    }

    #[test]
    fn a_key_of_another_kind_is_refused_naming_the_kind() {
        let c = ControllerParams {
            kind: ControllerKind::Skyhook,
            kp: Some(2.0),
            ..ControllerParams::default()
        };
        let mut p = Problems::default();
        c.validate(&mut p);
        assert_eq!(p.0.len(), 1, "{:?}", p.0);
        assert_eq!(p.0[0].key, "controller.kp");
        assert!(
            p.0[0].message.contains("kind = \"skyhook\""),
            "{}",
            p.0[0].message
        );
    }

    #[test]
    fn defaults_come_from_the_parameter_table() {
        let c = ControllerParams::default();
        assert_eq!([c.kp(), c.ki(), c.kd()], [1.0, 20.0, 0.01]);
        assert_eq!(c.lqr_weights(), [1.0, 1000.0, 1e-7, 0.05]);
        let oracle = ControllerParams {
            kind: ControllerKind::Oracle,
            ..ControllerParams::default()
        };
        assert_eq!(oracle.lqr_weights()[3], 0.005);
    }
}
