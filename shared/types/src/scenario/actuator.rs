//! `[actuator]`: the electromagnetic actuator.

use serde::{Deserialize, Serialize};

use crate::problems::Problems;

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
    pub(crate) fn validate(&self, p: &mut Problems) {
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
