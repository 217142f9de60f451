//! `[vehicle]`: the 7-DOF full car.

use serde::{Deserialize, Serialize};

use crate::Corner;
use crate::problems::Problems;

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

    /// Per corner FL FR RL RR, d x_bi / d theta of the corner equation x_bi = x_b - a theta +
    /// t phi: -a front, +b rear (m/rad).
    pub fn pitch_lever_m(&self) -> [f64; 4] {
        let (a, b) = (self.cg_to_front_m, self.cg_to_rear_m);
        [-a, -a, b, b]
    }

    /// Per corner, d x_bi / d phi: +t left, -t right (m/rad).
    pub fn roll_lever_m(&self) -> [f64; 4] {
        let (tf, tr) = (self.half_track_front_m, self.half_track_rear_m);
        [tf, -tf, tr, -tr]
    }

    pub(crate) fn validate(&self, p: &mut Problems, dt_s: f64) {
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
