//! What the LQR, the preview and the oracle are designed from: one corner as a quarter car
//! ([`CornerModel`]), the whole car as the oracle sees it ([`CarModel`]), the cost's weights
//! ([`Weights`]) and the filter's noise model. Plain data and its matrices; no solving here.

use emsus_types::samples::PlantState;
use emsus_types::scenario::VehicleParams;
use nalgebra::{DMatrix, DVector, Matrix4, Matrix4x1, SMatrix};

/// One corner as a quarter car, and what its controller is designed for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerModel {
    /// The body's share carried by this corner (kg).
    pub body_mass_kg: f64,
    /// Wheel (unsprung) mass (kg).
    pub wheel_mass_kg: f64,
    /// Spring (N/m).
    pub spring_n_per_m: f64,
    /// Damper (N s/m).
    pub damping_n_s_per_m: f64,
    /// Tyre (N/m).
    pub tyre_n_per_m: f64,
    /// Actuator force constant (N/A).
    pub force_constant_n_per_a: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// One-sided PSD of the road's vertical velocity under the wheel ((m/s)^2/Hz).
    pub road_velocity_psd: f64,
    /// The whole car (for the oracle) and the corner's index in it (FL 0 .. RR 3).
    pub car: CarModel,
    /// The corner's index (FL 0, FR 1, RL 2, RR 3).
    pub corner: usize,
    /// Steps from the front wheel to the rear one on a track: wheelbase / (v dt) (infinite at
    /// rest).
    pub wheelbase_steps: f64,
}

impl CornerModel {
    /// The model of `corner` of scenario `s`: the body's share from the static weight split
    /// (rear share a / (a + b) of the mass, half per side), the filter's road of the scenario's
    /// ISO class (class C for a road of another kind) at the scenario's speed.
    pub fn of(s: &emsus_types::Scenario, corner: emsus_types::Corner) -> Self {
        use emsus_types::scenario::{IsoClass, RoadKind};
        let v = &s.vehicle;
        let i = corner.index();
        let (a, b) = (v.cg_to_front_m, v.cg_to_rear_m);
        let share = if i < 2 { b / (a + b) } else { a / (a + b) };
        let class = match s.road.kind {
            RoadKind::Iso8608 => s.road.class.unwrap_or(IsoClass::C),
            RoadKind::Bump | RoadKind::Profile | RoadKind::Sine | RoadKind::Flat => IsoClass::C,
        };
        let n0 = 0.1;
        Self {
            body_mass_kg: v.body_mass_kg * share / 2.0,
            wheel_mass_kg: v.wheel_mass_kg[i],
            spring_n_per_m: v.spring_n_per_m[i],
            damping_n_s_per_m: v.damping_n_s_per_m[i],
            tyre_n_per_m: v.tyre_n_per_m[i],
            force_constant_n_per_a: s.actuator.force_constant_n_per_a,
            dt_s: s.dt_s,
            road_velocity_psd: (2.0 * std::f64::consts::PI * n0).powi(2)
                * class.gd_n0_m3()
                * s.speed_m_per_s(),
            car: CarModel::of(v),
            corner: i,
            wheelbase_steps: v.wheelbase_m() / (s.speed_m_per_s() * s.dt_s),
        }
    }

    /// The continuous model: x' = A x + B u + E z_r'.
    pub(crate) fn continuous(&self) -> (Matrix4<f64>, Matrix4x1<f64>, Matrix4x1<f64>) {
        let (ms, mu) = (self.body_mass_kg, self.wheel_mass_kg);
        let (ks, cs, kt, kf) = (
            self.spring_n_per_m,
            self.damping_n_s_per_m,
            self.tyre_n_per_m,
            self.force_constant_n_per_a,
        );
        #[rustfmt::skip]
        let a = Matrix4::new(
            0.0,      1.0,      0.0,      -1.0,
            -ks / ms, -cs / ms, 0.0,      cs / ms,
            0.0,      0.0,      0.0,      1.0,
            ks / mu,  cs / mu,  -kt / mu, -cs / mu,
        );
        let b = Matrix4x1::new(0.0, kf / ms, 0.0, -kf / mu);
        let e = Matrix4x1::new(0.0, 0.0, -1.0, 0.0);
        (a, b, e)
    }

    /// The body acceleration as C_a x + D_a u.
    pub(crate) fn body_acceleration(&self) -> (SMatrix<f64, 1, 4>, f64) {
        let (a, b, _) = self.continuous();
        (a.row(1).into_owned(), b[1])
    }

    /// E_d of x_k+1 = A_d x_k + B_d u_k + E_d w: how a road velocity w held over the step moves
    /// the state.
    pub fn road_input(&self) -> Matrix4x1<f64> {
        let (a, _, e) = self.continuous();
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * self.dt_s));
        m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(e * self.dt_s));
        m.exp().fixed_view::<4, 1>(0, 4).into_owned()
    }

    /// The model held over one step: x_k+1 = A_d x_k + B_d u_k (+ the road over the step).
    pub fn discrete(&self) -> (Matrix4<f64>, Matrix4x1<f64>) {
        let (a, b, _) = self.continuous();
        // exp([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, 1]].
        let mut m = SMatrix::<f64, 5, 5>::zeros();
        m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(a * self.dt_s));
        m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(b * self.dt_s));
        let e = m.exp();
        (
            e.fixed_view::<4, 4>(0, 0).into_owned(),
            e.fixed_view::<4, 1>(0, 4).into_owned(),
        )
    }
}

/// The LQR's weights (per second of the run).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// On body acceleration (per (m/s^2)^2).
    pub body_acc: f64,
    /// On deflection (per m^2).
    pub deflection: f64,
    /// On dynamic tyre load (per N^2).
    pub tyre_load: f64,
    /// On current (per A^2).
    pub current: f64,
}

impl Weights {
    /// The weights of a controller's table (`q_body_acc`, `q_deflection`, `q_tyre_load`,
    /// `r_current`, with their defaults for its kind).
    pub fn of(p: &emsus_types::scenario::ControllerParams) -> Self {
        let [body_acc, deflection, tyre_load, current] = p.lqr_weights();
        Self {
            body_acc,
            deflection,
            tyre_load,
            current,
        }
    }

    /// The `lqr` kind's defaults.
    pub fn lqr_defaults() -> Self {
        Self::of(&emsus_types::scenario::ControllerParams {
            kind: emsus_types::scenario::ControllerKind::Lqr,
            ..Default::default()
        })
    }
}

/// Standard deviations of the corner's sensors, for the filter: deflection (m), body velocity
/// (m/s), deflection rate (m/s), body acceleration (m/s^2).
pub const SENSOR_NOISE: [f64; 4] = [1e-4, 1e-3, 1e-3, 0.05];

/// Process noise the filter allows for on the body's acceleration (one-sided PSD,
/// (m/s^2)^2/Hz): the quarter car is not the full car (pitch, roll and the other corners move the
/// body too). The wheel's equation is the full car's (its strut and tyre only), so its own
/// allowance is small.
pub const MODEL_NOISE_PSD: [f64; 2] = [0.5, 1e-4];

/// Number of states.
pub const STATES: usize = 15;

/// The car as the oracle sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarModel {
    /// Body mass (kg), pitch and roll inertia (kg m^2).
    pub body_mass_kg: f64,
    /// Pitch inertia (kg m^2).
    pub pitch_inertia_kg_m2: f64,
    /// Roll inertia (kg m^2).
    pub roll_inertia_kg_m2: f64,
    /// Per corner FL FR RL RR: wheel mass (kg).
    pub wheel_mass_kg: [f64; 4],
    /// Spring (N/m).
    pub spring_n_per_m: [f64; 4],
    /// Damper (N s/m).
    pub damping_n_s_per_m: [f64; 4],
    /// Tyre (N/m).
    pub tyre_n_per_m: [f64; 4],
    /// d x_bi / d theta: -a front, +b rear (m/rad), as the plant's.
    pub pitch_lever_m: [f64; 4],
    /// d x_bi / d phi: +t left, -t right (m/rad).
    pub roll_lever_m: [f64; 4],
}

impl CarModel {
    /// The car of vehicle parameters `v`, with the plant's levers.
    pub fn of(v: &VehicleParams) -> Self {
        Self {
            body_mass_kg: v.body_mass_kg,
            pitch_inertia_kg_m2: v.pitch_inertia_kg_m2,
            roll_inertia_kg_m2: v.roll_inertia_kg_m2,
            wheel_mass_kg: v.wheel_mass_kg,
            spring_n_per_m: v.spring_n_per_m,
            damping_n_s_per_m: v.damping_n_s_per_m,
            tyre_n_per_m: v.tyre_n_per_m,
            pitch_lever_m: v.pitch_lever_m(),
            roll_lever_m: v.roll_lever_m(),
        }
    }

    /// The continuous model s' = A s + B u (u the four currents) for an actuator of
    /// `force_constant_n_per_a`, and the rows of the body's three accelerations as C s + D u.
    pub(crate) fn continuous(
        &self,
        force_constant_n_per_a: f64,
    ) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (d, t, v, w) = (0, 4, 8, 11);
        let mut a = DMatrix::<f64>::zeros(STATES, STATES);
        let mut b = DMatrix::<f64>::zeros(STATES, 4);
        // The strut force on the body at corner i, as a row over the states and the inputs:
        // F_i = -k_s d_i - c_s d_i' + k_f u_i, d_i' = v_z + l_p v_theta + l_r v_phi - w_i.
        let rate = |i: usize| {
            let mut r = DVector::<f64>::zeros(STATES);
            r[v] = 1.0;
            r[v + 1] = self.pitch_lever_m[i];
            r[v + 2] = self.roll_lever_m[i];
            r[w + i] = -1.0;
            r
        };
        let strut = |i: usize| {
            let mut r = rate(i) * -self.damping_n_s_per_m[i];
            r[d + i] -= self.spring_n_per_m[i];
            r
        };
        let mut body = DMatrix::<f64>::zeros(3, STATES);
        let mut body_u = DMatrix::<f64>::zeros(3, 4);
        let inertia = [
            self.body_mass_kg,
            self.pitch_inertia_kg_m2,
            self.roll_inertia_kg_m2,
        ];
        for i in 0..4 {
            a.set_row(d + i, &rate(i).transpose());
            a[(t + i, w + i)] = 1.0;
            let f = strut(i);
            let lever = [1.0, self.pitch_lever_m[i], self.roll_lever_m[i]];
            for (j, l) in lever.iter().enumerate() {
                let row = f.transpose() * (*l / inertia[j]);
                let sum = body.row(j) + row;
                body.set_row(j, &sum);
                body_u[(j, i)] += l * force_constant_n_per_a / inertia[j];
            }
            // Wheel: (tyre load - F_i) / m_w, tyre load = -k_t t_i.
            let mut wheel = f.transpose() * (-1.0 / self.wheel_mass_kg[i]);
            wheel[t + i] -= self.tyre_n_per_m[i] / self.wheel_mass_kg[i];
            a.set_row(w + i, &wheel);
            b[(w + i, i)] = -force_constant_n_per_a / self.wheel_mass_kg[i];
        }
        for j in 0..3 {
            a.set_row(v + j, &body.row(j));
            for i in 0..4 {
                b[(v + j, i)] = body_u[(j, i)];
            }
        }
        (a, b, body, body_u)
    }

    /// The oracle's state from a plant sample: deflections and their rates and the body corners'
    /// velocities as the sample gives them, the tyre deflections from the tyre loads, the body's
    /// rates from its corners' velocities (least squares over the four), the wheels' velocities
    /// as the corners' less the deflection rates.
    pub fn state_of(&self, p: &PlantState) -> DVector<f64> {
        let mut s = DVector::<f64>::zeros(STATES);
        let mut g = DMatrix::<f64>::zeros(4, 3);
        let mut vb = DVector::<f64>::zeros(4);
        for (i, c) in p.corners.iter().enumerate() {
            s[i] = c.deflection_m;
            s[4 + i] = -c.tyre_load_n / self.tyre_n_per_m[i];
            s[11 + i] = c.body_m_per_s - c.deflection_m_per_s;
            g[(i, 0)] = 1.0;
            g[(i, 1)] = self.pitch_lever_m[i];
            g[(i, 2)] = self.roll_lever_m[i];
            vb[i] = c.body_m_per_s;
        }
        let gt = g.transpose();
        if let Some(inv) = (&gt * &g).try_inverse() {
            let rates = inv * gt * vb;
            for j in 0..3 {
                s[8 + j] = rates[j];
            }
        }
        s
    }
}
