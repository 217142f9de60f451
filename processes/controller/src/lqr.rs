//! A per-corner LQR with a Kalman filter, designed on the quarter-car model of its corner.
//!
//! The model: body share `m_s` over spring `k_s`, damper `c_s` and the actuator (current `u`, force
//! `k_f u` up on the body, down on the wheel) on a wheel `m_u` on a tyre `k_t`, the road's vertical
//! velocity the disturbance. State x = [deflection z_s - z_u, body velocity, tyre deflection
//! z_u - z_r, wheel velocity], all from static equilibrium:
//!
//! ```text
//! x1' = x2 - x4
//! x2' = (-k_s x1 - c_s (x2 - x4) + k_f u) / m_s          (the body acceleration a)
//! x3' = x4 - z_r'
//! x4' = ( k_s x1 + c_s (x2 - x4) - k_t x3 - k_f u) / m_u
//! ```
//!
//! The cost per second is q_a a^2 + q_d x1^2 + q_t (k_t x3)^2 + r u^2 (the body acceleration holds
//! u, so the cost has a cross term). Both the regulator and the filter are solved when the
//! controller is built, as discrete algebraic Riccati equations of the model held over one step
//! (zero-order hold, `nalgebra`'s matrix exponential), by the structure-preserving doubling
//! algorithm. The filter's road model is the ISO 8608 one: a displacement PSD falling as n^-2 is a
//! road velocity of white noise, G_v = (2 pi n0)^2 G_d(n0) v (one-sided, (m/s)^2/Hz) at speed v.
//! It estimates the state from what the corner's sensors read (deflection, its rate, the body's
//! velocity and acceleration); the tyre deflection, which none reads, is what it is for.

use nalgebra::{DMatrix, Matrix4, Matrix4x1, SMatrix};

pub use crate::design::{CornerModel, MODEL_NOISE_PSD, SENSOR_NOISE, Weights};
pub use crate::riccati::{RiccatiError, dare};

/// The measurement y = C x + D u: deflection, body velocity, deflection rate, body acceleration.
fn measurement(m: &CornerModel) -> (Matrix4<f64>, Matrix4x1<f64>) {
    let (ca, da) = m.body_acceleration();
    #[rustfmt::skip]
    let mut c = Matrix4::new(
        1.0, 0.0, 0.0, 0.0,
        0.0, 1.0, 0.0, 0.0,
        0.0, 1.0, 0.0, -1.0,
        0.0, 0.0, 0.0, 0.0,
    );
    c.set_row(3, &ca);
    (c, Matrix4x1::new(0.0, 0.0, 0.0, da))
}

/// The regulator's gain K (u = -K x) for model `m` and weights `w`.
pub fn regulator_gain(m: &CornerModel, w: &Weights) -> Result<[f64; 4], RiccatiError> {
    Ok(regulator(m, w)?.gain)
}

/// The regulator's Riccati solution, what it weighs the current with, and its gain.
struct Regulator {
    /// The solution X of the regulator's equation.
    x: Matrix4<f64>,
    /// r dt: the current's weight over a step (with the body acceleration's share).
    r: f64,
    gain: [f64; 4],
}

fn regulator(m: &CornerModel, w: &Weights) -> Result<Regulator, RiccatiError> {
    let (ad, bd) = m.discrete();
    let (ca, da) = m.body_acceleration();
    let dt = m.dt_s;
    let kt = m.tyre_n_per_m;
    let mut q = ca.transpose() * ca * w.body_acc;
    q[(0, 0)] += w.deflection;
    q[(2, 2)] += w.tyre_load * kt * kt;
    let n = ca.transpose() * (w.body_acc * da);
    let r = w.current + w.body_acc * da * da;
    let (x, k) = dare(
        &to_dynamic(&ad),
        &to_dynamic(&bd),
        &to_dynamic(&(q * dt)),
        &DMatrix::from_element(1, 1, r * dt),
        &to_dynamic(&(n * dt)),
    )?;
    Ok(Regulator {
        x: Matrix4::from_iterator(x.iter().copied()),
        r: r * dt,
        gain: [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(0, 3)]],
    })
}

/// The longest road preview used (steps): the feed-forward gains fall as the closed loop's modes
/// decay, the full car's (the oracle's) to about 1e-4 of the first by 2000 steps.
pub const MAX_PREVIEW_STEPS: usize = 2000;

/// The optimal feed-forward of known road velocities w_k, w_k+1, ... (each over one step) for
/// the LQR of `m` and `w`: u_k = -K x_k - sum_j K_w[j] w_k+j with K_w[j] = (R + B'XB)^-1 B'
/// (A - BK)'^j X E_d, the standard preview result (the cost-to-go's linear term is the closed
/// loop's adjoint run back over the road ahead; road beyond the preview is taken as zero).
/// Returns the `horizon` gains and E_d, how a step's road velocity moves the state.
pub fn preview_gains(
    m: &CornerModel,
    w: &Weights,
    horizon: usize,
) -> Result<(Vec<f64>, Matrix4x1<f64>), RiccatiError> {
    let (ad, bd) = m.discrete();
    let ed = m.road_input();
    let reg = regulator(m, w)?;
    let k = SMatrix::<f64, 1, 4>::from_row_slice(&reg.gain);
    let closed = ad - bd * k;
    let s = reg.r + (bd.transpose() * reg.x * bd)[0];
    let mut h = reg.x * ed;
    let mut gains = Vec::with_capacity(horizon);
    for _ in 0..horizon {
        gains.push((bd.transpose() * h)[0] / s);
        h = closed.transpose() * h;
    }
    Ok((gains, ed))
}

/// The steady-state Kalman gain L of the filter x = x- + L (y - C x- - D u).
pub fn filter_gain(m: &CornerModel) -> Result<Matrix4<f64>, RiccatiError> {
    let (ad, _) = m.discrete();
    let (c, _) = measurement(m);
    let dt = m.dt_s;
    // White noise of one-sided PSD G over a step: variance G / 2 * dt per unit of its input.
    let mut qw = Matrix4::<f64>::zeros();
    qw[(2, 2)] = m.road_velocity_psd / 2.0 * dt;
    qw[(1, 1)] = MODEL_NOISE_PSD[0] / 2.0 * dt;
    qw[(3, 3)] = MODEL_NOISE_PSD[1] / 2.0 * dt;
    let rm = Matrix4::from_diagonal(&nalgebra::Vector4::from(SENSOR_NOISE.map(|s| s * s)));
    // The filter's prior covariance solves the dual equation.
    let (p, _) = dare(
        &to_dynamic(&ad.transpose()),
        &to_dynamic(&c.transpose()),
        &to_dynamic(&qw),
        &to_dynamic(&rm),
        &DMatrix::zeros(4, 4),
    )?;
    let p = Matrix4::from_iterator(p.iter().copied());
    let s = c * p * c.transpose() + rm;
    let sinv = s.try_inverse().ok_or(RiccatiError::Singular)?;
    Ok(p * c.transpose() * sinv)
}

fn to_dynamic<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_iterator(R, C, m.iter().copied())
}

/// The LQR of one corner: its filter's estimate and the current it commanded last.
#[derive(Debug, Clone)]
pub struct Lqr {
    ad: Matrix4<f64>,
    bd: Matrix4x1<f64>,
    c: Matrix4<f64>,
    d: Matrix4x1<f64>,
    k: SMatrix<f64, 1, 4>,
    l: Matrix4<f64>,
    estimate: Matrix4x1<f64>,
    last_u: f64,
    max_current_a: f64,
    dt_s: f64,
    /// The road velocity under the wheel over the last step, from the last two estimates (m/s).
    road_m_per_s: f64,
    /// A rear corner's preview of the road the front corner on its track reported.
    preview: Option<Box<Preview>>,
    /// The preview of the look-ahead sensor (`preview_source = "sensor"`).
    look: Option<Box<crate::lookahead::SensorPreview>>,
}

/// Why a rear corner cannot have a preview.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreviewError {
    /// The front wheel is too few steps ahead for a sample to arrive before the rear needs it.
    #[error(
        "the front wheel is only {0:.1} steps ahead of the rear (wheelbase / (v dt)): a preview \
         needs at least 3"
    )]
    TooShort(f64),
    /// The design failed.
    #[error(transparent)]
    Riccati(#[from] RiccatiError),
}

/// A rear corner's road preview: the road velocities the front corner on its track reported
/// (f(m): over [t_m-1, t_m], sent at step m), met a wheelbase / v = `whole` + `frac` steps later.
/// At step k the rear holds f up to f(k-1); the road under it over [t_k+j, t_k+j+1] is
/// f(k + j + 1 - D) = frac f(k + j - whole) + (1 - frac) f(k + j + 1 - whole), known for
/// j <= whole - 2.
#[derive(Debug, Clone)]
pub struct Preview {
    /// The feed-forward gains on f(k - whole + i), i = 0 ..= horizon (the optimal gains on the
    /// rear's road, spread over the two front samples each one interpolates).
    gains: Vec<f64>,
    /// How a step's road velocity moves the state.
    ed: Matrix4x1<f64>,
    whole: u64,
    frac: f64,
    /// f(m) at `m % ring.len()`.
    ring: Vec<f64>,
    /// The newest sample's step and how many contiguous samples end there.
    newest: Option<u64>,
    held: usize,
    /// Steps commanded with the preview, and without it (its start, and while samples are
    /// missing).
    with: u64,
    without: u64,
    /// Whether the last step had it (for the log: it turns on and off).
    on: bool,
}

impl Preview {
    /// The preview of model `m` for the LQR of weights `w`.
    pub fn new(m: &CornerModel, w: &Weights) -> Result<Self, PreviewError> {
        let d = m.wheelbase_steps;
        if d.is_nan() || d < 3.0 || d.is_infinite() {
            return Err(PreviewError::TooShort(d));
        }
        let whole = d.floor();
        let frac = d - whole;
        let whole = whole as u64;
        let horizon = (whole as usize - 1).min(MAX_PREVIEW_STEPS);
        let (k, ed) = preview_gains(m, w, horizon)?;
        // G[i] = frac K[i] + (1 - frac) K[i - 1], i = 0 ..= horizon.
        let gains = (0..=horizon)
            .map(|i| {
                let this = k.get(i).map_or(0.0, |g| frac * g);
                let before = if i > 0 { (1.0 - frac) * k[i - 1] } else { 0.0 };
                this + before
            })
            .collect();
        Ok(Self {
            gains,
            ed,
            whole,
            frac,
            ring: vec![0.0; whole as usize + 1],
            newest: None,
            held: 0,
            with: 0,
            without: 0,
            on: false,
        })
    }

    /// Takes the front's sample of step `m`, or notes that none came for it: a gap empties the
    /// preview, which is back once it holds a wheelbase of samples again.
    pub fn receive(&mut self, m: u64, road_m_per_s: Option<f64>) {
        match road_m_per_s {
            Some(v) => {
                let contiguous = self.newest.is_some_and(|n| n + 1 == m);
                self.held = if contiguous { self.held + 1 } else { 1 };
                let len = self.ring.len();
                self.ring[(m % len as u64) as usize] = v;
                self.newest = Some(m);
            }
            None => {
                self.held = 0;
                self.newest = None;
            }
        }
    }

    /// f(m), which must be held.
    fn f(&self, m: u64) -> f64 {
        self.ring[(m % self.ring.len() as u64) as usize]
    }

    /// Whether step `k` has the whole preview: f(k - 1 - whole) ..= f(k - 1).
    fn ready(&self, k: u64) -> bool {
        k > self.whole && self.newest == Some(k - 1) && self.held >= self.ring.len()
    }

    /// The road velocity under the rear wheel over [t_k-1, t_k] (for the filter) and the
    /// feed-forward current of step k, when the preview is whole.
    fn at(&mut self, k: u64) -> Option<(f64, f64)> {
        let ready = self.ready(k);
        if ready {
            self.with += 1;
        } else {
            self.without += 1;
        }
        if ready != self.on {
            self.on = ready;
            match ready {
                true => tracing::info!(step = k, "rear preview on"),
                false => tracing::warn!(
                    step = k,
                    "rear preview off: no road preview of step {}",
                    k.saturating_sub(1)
                ),
            }
        }
        if !ready {
            return None;
        }
        let lo = k - self.whole;
        let last = self.frac * self.f(lo - 1) + (1.0 - self.frac) * self.f(lo);
        let feed = self
            .gains
            .iter()
            .enumerate()
            .map(|(i, g)| g * self.f(lo + i as u64))
            .sum::<f64>();
        Some((last, feed))
    }

    /// Steps commanded with the preview and without it.
    pub fn counts(&self) -> (u64, u64) {
        (self.with, self.without)
    }
}

impl Lqr {
    /// The controller of model `m` with weights `w`, clamped at `max_current_a`.
    pub fn new(m: &CornerModel, w: &Weights, max_current_a: f64) -> Result<Self, RiccatiError> {
        let (ad, bd) = m.discrete();
        let (c, d) = measurement(m);
        let k = regulator_gain(m, w)?;
        Ok(Self {
            ad,
            bd,
            c,
            d,
            k: SMatrix::<f64, 1, 4>::from_row_slice(&k),
            l: filter_gain(m)?,
            estimate: Matrix4x1::zeros(),
            last_u: 0.0,
            max_current_a,
            dt_s: m.dt_s,
            road_m_per_s: 0.0,
            preview: None,
            look: None,
        })
    }

    /// The same LQR with the rear-axle preview of model `m` (a rear corner's).
    pub fn with_preview(mut self, m: &CornerModel, w: &Weights) -> Result<Self, PreviewError> {
        self.preview = Some(Box::new(Preview::new(m, w)?));
        Ok(self)
    }

    /// Gives it the look-ahead sensor's preview `look`.
    pub fn set_look_ahead(&mut self, look: crate::lookahead::SensorPreview) {
        self.look = Some(Box::new(look));
    }

    /// Its look-ahead preview, if it has one.
    pub fn look_ahead(&self) -> Option<&crate::lookahead::SensorPreview> {
        self.look.as_deref()
    }

    /// Takes the look-ahead sensor's sample of step `k` (see
    /// [`crate::lookahead::SensorPreview::receive`]).
    pub fn receive_look_ahead(&mut self, k: u64, sample: Option<&emsus_types::samples::LookAhead>) {
        if let Some(l) = &mut self.look {
            l.receive(k, sample);
        }
    }

    /// The rear's preview, if it has one.
    pub fn preview(&self) -> Option<&Preview> {
        self.preview.as_deref()
    }

    /// Takes the front corner's road velocity of step `m` (see [`Preview::receive`]).
    pub fn receive_preview(&mut self, m: u64, road_m_per_s: Option<f64>) {
        if let Some(p) = &mut self.preview {
            p.receive(m, road_m_per_s);
        }
    }

    /// Its estimate of the road's vertical velocity under the wheel over the last step (m/s):
    /// the wheel's travel less the tyre's, from the last two estimates (what a front corner
    /// publishes as preview).
    pub fn road_velocity_estimate(&self) -> f64 {
        self.road_m_per_s
    }

    /// The filter's estimate of the state.
    pub fn estimate(&self) -> [f64; 4] {
        [
            self.estimate[0],
            self.estimate[1],
            self.estimate[2],
            self.estimate[3],
        ]
    }

    /// The current (A) for this step's measurement y = [deflection, body velocity, deflection
    /// rate, body acceleration] (taken with the last current held); `dt_s` must be the model's.
    pub fn next_current(&mut self, y: [f64; 4]) -> f64 {
        self.next_current_at(y, 0)
    }

    /// [`Self::next_current`] of step `k` (the preview's clock).
    pub fn next_current_at(&mut self, y: [f64; 4], k: u64) -> f64 {
        let y = Matrix4x1::new(y[0], y[1], y[2], y[3]);
        let previewed = match (&mut self.preview, &mut self.look) {
            (Some(p), _) => p.at(k).map(|a| (a, p.ed)),
            (None, Some(l)) => l.at(k).map(|a| (a, l.ed())),
            (None, None) => None,
        };
        let mut prior = self.ad * self.estimate + self.bd * self.last_u;
        if let Some(((road, _), ed)) = previewed {
            prior += ed * road;
        }
        let innovation = y - self.c * prior - self.d * self.last_u;
        let last = self.estimate;
        self.estimate = prior + self.l * innovation;
        // The wheel moved by the mean of its velocities, the tyre by the change of its deflection.
        self.road_m_per_s =
            0.5 * (last[3] + self.estimate[3]) - (self.estimate[2] - last[2]) / self.dt_s;
        let feed = previewed.map_or(0.0, |((_, f), _)| f);
        let u = -(self.k * self.estimate)[0] - feed;
        let u = u.clamp(-self.max_current_a, self.max_current_a);
        self.last_u = u;
        u
    }
}

/// A quarter car for tests: 380 kg on 40 kg, class C at 20 km/h.
#[cfg(test)]
pub(crate) fn test_model() -> CornerModel {
    CornerModel {
        body_mass_kg: 380.0,
        wheel_mass_kg: 40.0,
        spring_n_per_m: 20_000.0,
        damping_n_s_per_m: 1_500.0,
        tyre_n_per_m: 200_000.0,
        force_constant_n_per_a: 122.2,
        dt_s: 0.001,
        road_velocity_psd: (2.0 * std::f64::consts::PI * 0.1f64).powi(2) * 256e-6 * 5.56,
        car: crate::design::CarModel::of(&emsus_types::scenario::VehicleParams::default()),
        corner: 0,
        wheelbase_steps: 2.5 / (5.56 * 0.001),
    }
}

/// A fixed sequence for tests: xorshift64, uniform in [-0.5, 0.5).
#[cfg(test)]
pub(crate) fn uniform(state: &mut u64) -> f64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> CornerModel {
        test_model()
    }

    #[test]
    fn the_riccati_solution_of_a_scalar_system_is_the_closed_form() {
        // x+ = a x + b u, cost q x^2 + r u^2: b^2 X^2 + (r (1 - a^2) - q b^2) X - q r = 0.
        let (a, b, q, r) = (1.2, 0.5, 2.0, 0.3);
        let (x, k) = dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
            &DMatrix::zeros(1, 1),
        )
        .expect("solves");
        let (qa, qb, qc) = (b * b, r * (1.0 - a * a) - q * b * b, -q * r);
        let want = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        assert!(
            (x[(0, 0)] - want).abs() < 1e-9 * want,
            "{} vs {want}",
            x[(0, 0)]
        );
        let want_k = a * b * want / (r + b * b * want);
        assert!(
            (k[(0, 0)] - want_k).abs() < 1e-9,
            "{} vs {want_k}",
            k[(0, 0)]
        );
    }

    #[test]
    fn the_riccati_solution_with_a_cross_term_matches_the_iterated_equation() {
        // A 2-state system with a cross term: the doubling solution against a plain fixed-point
        // iteration of the same equation run to convergence.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.1, -0.2, 0.95]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 0.1]);
        let q = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.2, 0.5]);
        let r = DMatrix::from_element(1, 1, 0.1);
        let n = DMatrix::from_row_slice(2, 1, &[0.05, -0.02]);
        let (x, k) = dare(&a, &b, &q, &r, &n).expect("solves");
        let mut p = q.clone();
        for _ in 0..100_000 {
            let g = (&r + b.transpose() * &p * &b)
                .try_inverse()
                .expect("inverse")
                * (b.transpose() * &p * &a + n.transpose());
            p = a.transpose() * &p * &a - (a.transpose() * &p * &b + &n) * g + &q;
        }
        assert!((&x - &p).norm() < 1e-9 * p.norm(), "{x} vs {p}");
        let kp = (&r + b.transpose() * &p * &b)
            .try_inverse()
            .expect("inverse")
            * (b.transpose() * &p * &a + n.transpose());
        assert!((&k - &kp).norm() < 1e-9, "{k} vs {kp}");
    }

    #[test]
    fn the_held_model_matches_a_fine_integration_of_the_continuous_one() {
        let m = model();
        let (ad, bd) = m.discrete();
        let (a, b, _) = m.continuous();
        let x0 = Matrix4x1::new(0.01, -0.1, 0.002, 0.3);
        let u = 1.0;
        // Runge-Kutta 4 at a hundredth of the step.
        let f = |x: Matrix4x1<f64>| a * x + b * u;
        let mut x = x0;
        let h = m.dt_s / 100.0;
        for _ in 0..100 {
            let k1 = f(x);
            let k2 = f(x + k1 * (h / 2.0));
            let k3 = f(x + k2 * (h / 2.0));
            let k4 = f(x + k3 * h);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        let held = ad * x0 + bd * u;
        assert!((held - x).norm() < 1e-9 * x.norm(), "{held} vs {x}");
    }

    #[test]
    fn the_filter_converges_on_a_noise_free_sine_road() {
        // The model itself as the plant, a 2 Hz road, the LQR's own currents: the estimate of the
        // tyre deflection (which no sensor reads) follows the truth once the start is forgotten.
        let m = model();
        let w = Weights::lqr_defaults();
        let mut lqr = Lqr::new(&m, &w, 1.8).expect("designs");
        let (a, b, e) = m.continuous();
        let (c, d) = measurement(&m);
        let mut x = Matrix4x1::new(0.005, 0.0, -0.003, 0.0);
        let mut u = 0.0;
        let (amplitude, f) = (0.01, 2.0);
        let tau = 2.0 * std::f64::consts::PI * f;
        let sub = 20;
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        let first = (lqr.estimate()[2] - x[2]).abs();
        for k in 0..4000 {
            let t = k as f64 * m.dt_s;
            // The plant over the step with u held, at a fine step.
            for j in 0..sub {
                let tt = t + j as f64 * m.dt_s / sub as f64;
                let road_rate = amplitude * tau * emsus_math::cos(tau * tt);
                x += (a * x + b * u + e * road_rate) * (m.dt_s / sub as f64);
            }
            let y = c * x + d * u;
            u = lqr.next_current([y[0], y[1], y[2], y[3]]);
            if k >= 2000 {
                worst = worst.max((lqr.estimate()[2] - x[2]).abs());
                scale = scale.max(x[2].abs());
            }
        }
        assert!(scale > 1e-5, "the road moves the tyre: {scale}");
        // A filter designed for white road velocity lags a sine a little: within 15 % of the
        // tyre's travel, a tenth of where it started.
        assert!(worst < 0.15 * scale, "estimate off by {worst} of {scale}");
        assert!(
            worst < 0.1 * first,
            "off by {worst} after {first} at the start"
        );
    }

    #[test]
    fn the_regulator_damps_the_body_more_than_the_passive_quarter_car() {
        // Released from a deflected state on a flat road: with the LQR the body's acceleration
        // (integrated squared) is smaller than with no current.
        let m = model();
        let w = Weights::lqr_defaults();
        let (ad, bd) = m.discrete();
        let (ca, da) = m.body_acceleration();
        let k = SMatrix::<f64, 1, 4>::from_row_slice(&regulator_gain(&m, &w).expect("designs"));
        let cost = |active: bool| {
            let mut x = Matrix4x1::new(0.02, 0.0, 0.0, 0.0);
            let mut sum = 0.0;
            for _ in 0..3000 {
                let u = if active { -(k * x)[0] } else { 0.0 };
                let acc = (ca * x)[0] + da * u;
                sum += acc * acc;
                x = ad * x + bd * u;
            }
            sum
        };
        let (active, passive) = (cost(true), cost(false));
        assert!(active < 0.8 * passive, "{active} vs {passive}");
    }

    /// The test model for a rear corner `wheelbase_steps` behind its front.
    fn behind(wheelbase_steps: f64) -> CornerModel {
        CornerModel {
            wheelbase_steps,
            ..model()
        }
    }

    /// Road velocities over steps: white noise of the test model's ISO PSD (a fixed sequence).
    fn white_road(m: &CornerModel, n: usize) -> Vec<f64> {
        let sd = (m.road_velocity_psd / 2.0 / m.dt_s).sqrt();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        (0..n)
            .map(|_| {
                // Sum of four uniforms: near enough to Gaussian, unit variance.
                (0..4).map(|_| uniform(&mut state)).sum::<f64>() * 3.0f64.sqrt() * sd
            })
            .collect()
    }

    /// Body acceleration RMS of the held model driven by `road`, the LQR taking its preview
    /// from `front` (`front(m)`: the road velocity the front corner reports for step m), from
    /// step `from` on.
    fn quarter_car_rms(
        lqr: &mut Lqr,
        m: &CornerModel,
        road: &[f64],
        front: impl Fn(u64) -> Option<f64>,
        from: usize,
    ) -> f64 {
        let (ad, bd) = m.discrete();
        let ed = m.road_input();
        let (c, d) = measurement(m);
        let (mut x, mut u, mut sum) = (Matrix4x1::zeros(), 0.0, 0.0);
        for (k, w) in road.iter().enumerate() {
            let k = k as u64;
            if k > 0 {
                lqr.receive_preview(k - 1, front(k - 1));
            }
            let y = c * x + d * u;
            let acc = y[3];
            if k as usize >= from {
                sum += acc * acc;
            }
            u = lqr.next_current_at([y[0], y[1], y[2], y[3]], k);
            x = ad * x + bd * u + ed * *w;
        }
        (sum / (road.len() - from) as f64).sqrt()
    }

    #[test]
    fn a_perfect_preview_reduces_the_rear_body_acceleration() {
        // The rear corner 400 steps behind the front: the front's report of step m is the
        // road the rear meets over [t_(m+399), t_(m+400)].
        let m = behind(400.0);
        let w = Weights::lqr_defaults();
        let road = white_road(&m, 20_000);
        let ahead = |step: u64| road.get(step as usize + 399).copied().or(Some(0.0));
        let mut plain = Lqr::new(&m, &w, 1.8).expect("designs");
        let mut previewed = Lqr::new(&m, &w, 1.8)
            .expect("designs")
            .with_preview(&m, &w)
            .expect("previews");
        let without = quarter_car_rms(&mut plain, &m, &road, |_| None, 2000);
        let with = quarter_car_rms(&mut previewed, &m, &road, ahead, 2000);
        let (on, off) = previewed.preview().expect("has one").counts();
        assert_eq!(off, 401, "off until a wheelbase of road is in: {on} on");
        assert!(with < 0.85 * without, "{with} vs {without} m/s^2 RMS");
    }

    #[test]
    fn the_preview_turns_off_at_a_gap_and_on_again_a_wheelbase_later() {
        let m = behind(10.5);
        let w = Weights::lqr_defaults();
        let mut p = Preview::new(&m, &w).expect("previews");
        assert_eq!(
            p.gains.len(),
            10,
            "horizon whole - 1 = 9 gains spread over 10 samples"
        );
        let mut on = Vec::new();
        for k in 1..60u64 {
            // No sample of step 29.
            p.receive(k - 1, (k - 1 != 29).then_some(0.01));
            on.push(p.at(k).is_some());
        }
        // On from step 11 (samples 0 ..= 10: the ring's 11), off at 30 (no sample 29), on again
        // at 41 (samples 30 ..= 40).
        let first_on = on.iter().position(|&o| o).map(|i| i + 1);
        assert_eq!(first_on, Some(11));
        assert!(
            on[29 - 1] && !on[30 - 1] && !on[40 - 1] && on[41 - 1],
            "{on:?}"
        );
        assert_eq!(p.counts(), (59 - 10 - 11, 10 + 11));
        assert!(matches!(
            Preview::new(&behind(2.0), &w),
            Err(PreviewError::TooShort(_))
        ));
    }

    #[test]
    fn the_front_estimate_of_the_road_follows_the_road() {
        // The held model on the white road with the LQR's own currents: the front's estimate
        // of the road velocity per step, summed to a height, stays near the true road's height
        // (it cannot know where the road started, nor its slowest drift).
        let m = model();
        let w = Weights::lqr_defaults();
        let road = white_road(&m, 20_000);
        let mut lqr = Lqr::new(&m, &w, 1.8).expect("designs");
        let (ad, bd) = m.discrete();
        let ed = m.road_input();
        let (c, d) = measurement(&m);
        let (mut x, mut u) = (Matrix4x1::zeros(), 0.0);
        // Means over blocks of 20 steps (the band below 25 Hz, where the body and the wheel
        // answer the road): white road velocity above it is what no wheel shows.
        let block = 20;
        let (mut err2, mut true2, mut prev) = (0.0, 0.0, 0.0);
        let (mut est_sum, mut true_sum) = (0.0, 0.0);
        for (k, w) in road.iter().enumerate() {
            let y = c * x + d * u;
            u = lqr.next_current([y[0], y[1], y[2], y[3]]);
            if k > 1000 {
                // The estimate of step k is the road over [k-1, k]: `prev`.
                est_sum += lqr.road_velocity_estimate();
                true_sum += prev;
                if k % block == 0 {
                    err2 += (est_sum - true_sum) * (est_sum - true_sum);
                    true2 += true_sum * true_sum;
                    (est_sum, true_sum) = (0.0, 0.0);
                }
            }
            prev = *w;
            x = ad * x + bd * u + ed * *w;
        }
        let ratio = (err2 / true2).sqrt();
        println!("road velocity error {ratio} of its RMS over {block} steps");
        assert!(
            ratio < 0.35,
            "road velocity error {ratio} of its RMS over {block} steps"
        );
    }
}
