//! `[controller]`: the per-corner controller.

use serde::{Deserialize, Serialize};

use crate::problems::Problems;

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

    pub(crate) fn validate(&self, p: &mut Problems) {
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
