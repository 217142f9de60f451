//! `[controller]`: the per-corner controller.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::Corner;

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
}

impl ControllerKind {
    /// Every kind.
    pub const ALL: [ControllerKind; 9] = [
        ControllerKind::FuzzyPid,
        ControllerKind::Pid,
        ControllerKind::Skyhook,
        ControllerKind::SkyhookGroundhook,
        ControllerKind::Lqr,
        ControllerKind::LqrPreview,
        ControllerKind::Oracle,
        ControllerKind::Passive,
        ControllerKind::Python,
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
        }
    }

    /// Whether emsus has it built in (every kind but `python`).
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
}

impl PreviewSource {
    /// The name in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            PreviewSource::Estimate => "estimate",
            PreviewSource::Road => "road",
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
    /// plant's state: not realisable, the preview's bound).
    pub preview_source: Option<PreviewSource>,
    /// python: the controller's script (relative to the scenario file).
    pub script: Option<PathBuf>,
    /// python: the class in the script (else the script's own `step` function).
    pub class: Option<String>,
    /// python: the table handed to the controller's `reset(params)`.
    pub params: Option<toml::Table>,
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
            fl: None,
            fr: None,
            rl: None,
            rr: None,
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
    /// Groundhook damping (N s/m), default 250.
    pub fn groundhook_n_s_per_m(&self) -> f64 {
        self.groundhook_n_s_per_m.unwrap_or(250.0)
    }
    /// LQR weights [body acceleration, deflection, tyre load, current], defaults
    /// [1, 1000, 1e-7, 0.05], the oracle's current 0.005 (its four actuators share the heave).
    pub fn lqr_weights(&self) -> [f64; 4] {
        let current = if self.kind == ControllerKind::Oracle {
            0.005
        } else {
            0.05
        };
        [
            self.q_body_acc.unwrap_or(1.0),
            self.q_deflection.unwrap_or(1000.0),
            self.q_tyre_load.unwrap_or(1e-7),
            self.r_current.unwrap_or(current),
        ]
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
            _ => false,
        }
    }

    /// Whether `corner` takes the road of the front corner on its track (a rear corner whose
    /// controller has the preview), with `kind` at every corner if given.
    pub fn rear_previews(&self, corner: Corner, kind: Option<ControllerKind>) -> bool {
        !corner.is_front() && self.at(corner, kind).preview()
    }

    /// What the front corners publish as preview, default `estimate`.
    pub fn preview_source(&self) -> PreviewSource {
        self.preview_source.unwrap_or_default()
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

    /// Resolves every script path against `base` (the scenario file's folder).
    pub(crate) fn resolve_paths(&mut self, base: &Path) {
        if let Some(script) = &self.script
            && script.is_relative()
        {
            let joined = base.join(script);
            self.script = Some(std::fs::canonicalize(&joined).unwrap_or(joined));
        }
        for t in self.corner_tables_mut().into_iter().flatten() {
            t.resolve_paths(base);
        }
    }

    pub(crate) fn validate(&self, p: &mut Problems) {
        self.validate_at(p, "controller");
        for rear in [Corner::RearLeft, Corner::RearRight] {
            let front = rear.same_track();
            if self.rear_previews(rear, None) && !self.at(front, None).preview() {
                let at = match self.corner_table(rear) {
                    Some(_) => format!("controller.{rear}.preview"),
                    None => "controller.preview".into(),
                };
                p.add(
                    &at,
                    format!(
                        "needs the front corner on its track ({front}) to have the preview too \
                         (an lqr with preview = true, or lqr-preview): that corner publishes the \
                         road {rear} previews"
                    ),
                );
            }
        }
        for (c, t) in Corner::ALL.iter().map(|&c| (c, self.corner_table(c))) {
            let Some(t) = t else { continue };
            let prefix = format!("controller.{c}");
            t.validate_at(p, &prefix);
            for inner in Corner::ALL {
                if t.corner_table(inner).is_some() {
                    p.add(
                        &format!("{prefix}.{inner}"),
                        "a corner's controller cannot have corner tables of its own".into(),
                    );
                }
            }
        }
    }

    fn validate_at(&self, p: &mut Problems, at: &str) {
        use ControllerKind::*;
        let key = |k: &str| format!("{at}.{k}");
        let kind = self.kind.name();
        let pid_like = matches!(self.kind, Pid | FuzzyPid);
        if !pid_like {
            p.not_for(&key("kp"), &self.kp, kind);
            p.not_for(&key("ki"), &self.ki, kind);
            p.not_for(&key("kd"), &self.kd, kind);
            p.not_for(&key("integral_leak_s"), &self.integral_leak_s, kind);
            p.not_for(&key("derivative_filter_s"), &self.derivative_filter_s, kind);
        }
        if self.kind != FuzzyPid {
            p.not_for(&key("rules"), &self.rules, kind);
            p.not_for(&key("e_scale"), &self.e_scale, kind);
            p.not_for(&key("ec_scale"), &self.ec_scale, kind);
            p.not_for(&key("gain_weights"), &self.gain_weights, kind);
        }
        if !matches!(self.kind, Skyhook | SkyhookGroundhook) {
            p.not_for(&key("skyhook_n_s_per_m"), &self.skyhook_n_s_per_m, kind);
        }
        if self.kind != SkyhookGroundhook {
            p.not_for(
                &key("groundhook_n_s_per_m"),
                &self.groundhook_n_s_per_m,
                kind,
            );
        }
        if !matches!(self.kind, Lqr | LqrPreview | Oracle) {
            p.not_for(&key("q_body_acc"), &self.q_body_acc, kind);
            p.not_for(&key("q_deflection"), &self.q_deflection, kind);
            p.not_for(&key("q_tyre_load"), &self.q_tyre_load, kind);
            p.not_for(&key("r_current"), &self.r_current, kind);
        }
        match (self.kind, self.preview) {
            (Lqr, _) | (LqrPreview, None | Some(true)) => {}
            (LqrPreview, Some(false)) => p.add(
                &key("preview"),
                "kind = \"lqr-preview\" is lqr with preview = true; use kind = \"lqr\" for none"
                    .into(),
            ),
            _ => p.not_for(&key("preview"), &self.preview, kind),
        }
        if !self.preview() && self.preview_source.is_some() {
            p.add(
                &key("preview_source"),
                "applies only to a preview (kind = \"lqr\" with preview = true, or \"lqr-preview\"); \
                 remove it"
                    .into(),
            );
        }
        p.non_negative(&key("groundhook_n_s_per_m"), self.groundhook_n_s_per_m());
        let [qa, qd, qt, r] = self.lqr_weights();
        p.non_negative(&key("q_body_acc"), qa);
        p.non_negative(&key("q_deflection"), qd);
        p.non_negative(&key("q_tyre_load"), qt);
        p.positive(&key("r_current"), r);
        if self.kind == Python {
            if self.script.is_none() {
                p.add(
                    &key("script"),
                    "is required with kind = \"python\": the controller's Python file, relative to the scenario".into(),
                );
            }
            if let Some(c) = &self.class
                && (c.is_empty() || !c.chars().all(|ch| ch.is_alphanumeric() || ch == '_'))
            {
                p.add(
                    &key("class"),
                    format!("must be a Python class name, got `{c}`"),
                );
            }
        } else {
            p.not_for(&key("script"), &self.script, kind);
            p.not_for(&key("class"), &self.class, kind);
            p.not_for(&key("params"), &self.params, kind);
        }
        p.non_negative(&key("kp"), self.kp());
        p.non_negative(&key("ki"), self.ki());
        p.non_negative(&key("kd"), self.kd());
        p.positive(&key("e_scale"), self.e_scale());
        p.positive(&key("ec_scale"), self.ec_scale());
        // Only weights the user wrote: the default ones follow kp, ki, kd, already checked.
        for w in self.gain_weights.iter().flatten() {
            p.non_negative(&key("gain_weights"), *w);
        }
        p.positive(&key("integral_leak_s"), self.integral_leak_s());
        p.non_negative(&key("derivative_filter_s"), self.derivative_filter_s());
        p.non_negative(&key("skyhook_n_s_per_m"), self.skyhook_n_s_per_m());
    }
}
