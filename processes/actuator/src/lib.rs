//! The electromagnetic actuator of all four corners: a force map F(I, stroke) through the paper's
//! points with a first-order closed current loop (the default current source) or the coil as an
//! RL circuit, the field ripple, and the hardware faults.
//!
//! - Force at zero stroke: k_f I with k_f = 122.2 N/A, |I| <= 1.8 A (paper: 1 A -> 122.2 N,
//!   1.8 A -> 220 N).
//! - Force falls with stroke (the coil leaves the centre of the magnet array): by g(|I|) N per mm of
//!   |stroke|, with g through (0.5 A, 0.187), (1.0 A, 0.376), (1.5 A, 0.618), interpolated linearly
//!   and extended along the last segment; the force never changes sign. Stroke is the suspension
//!   deflection, so the coil is centred at static equilibrium (a project choice).
//! - Current: i' = (i_cmd - i) / tau with tau = 1 / (2 pi 1 kHz), solved exactly over the step. The
//!   force held over a step uses the step's mean current, so the impulse delivered is right.
//! - Power drawn: R i^2 + F v (copper loss plus mechanical power; back-EMF constant = k_f), with
//!   v the stroke velocity. Negative power is regenerated.
//!
//! - Faults (scheduled, so both runners apply them at the same step): open circuit (no current,
//!   no force), short circuit (the terminals shorted: the back-EMF drives i' = (-k_f v / R - i) /
//!   tau, a passive damper of k_f^2 / R at steady state, nothing drawn from the supply), stuck
//!   current (the coil current held, the command ignored), derate (the force scaled).
//! - Commands are checked as a driver would: one that is not finite or beyond the current limit,
//!   or that did not come, is replaced by zero current for that corner at that step (the passive
//!   fallback) and flagged in the corner's health.
//!
//! Pure model: no bus, no clock.

mod faulty;
pub mod magnet;
pub mod orthogonal;
mod task;

pub use task::{ActuatorTask, stroke, to_sample};

use emsus_types::Health;
use emsus_types::faults::Fault;
use emsus_types::scenario::{ActuatorParams, CoilModel};

/// What one corner's actuator did over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CornerOutput {
    /// Force held over the step, +F on the body corner, -F on the wheel (N).
    pub force_n: f64,
    /// Mean actual coil current over the step (A).
    pub current_a: f64,
    /// Coil voltage (V), mean over the step: R i + k_e v (+ L di/dt with the RL coil).
    pub voltage_v: f64,
    /// Electrical power drawn (W), mean over the step; negative is regenerated.
    pub power_w: f64,
    /// Copper loss R i^2 (W), mean over the step.
    pub copper_w: f64,
    /// Mechanical power (W), mean over the step: F v with the current source, k_e v i at the
    /// coil's terminals with the RL coil.
    pub mechanical_w: f64,
    /// True when the command was at the current limit.
    pub saturated: bool,
    /// The corner's health.
    pub health: Health,
}

/// Four corners of actuators with the same parameters.
#[derive(Debug, Clone)]
pub struct Actuator {
    force_constant_n_per_a: f64,
    max_current_a: f64,
    current_time_constant_s: f64,
    /// Attenuation segments (from current A, value N/mm, slope N/mm per A), from 0 A up.
    attenuation: Vec<(f64, f64, f64)>,
    coil_resistance_ohm: f64,
    coil: CoilModel,
    inductance_h: f64,
    supply_v: f64,
    /// The field ripple's force factor over stroke, when it is on.
    ripple: Option<Ripple>,
    /// The PI current loop's integral (V), per corner (RL coil).
    integral_v: [f64; 4],
    current_a: [f64; 4],
    /// The scheduled faults of the actuator hardware.
    faults: Vec<Fault>,
    /// The current a stuck-current fault holds, per corner, once it has started.
    stuck_a: [Option<f64>; 4],
    /// The coil currents at the start of the last step.
    before_step: [f64; 4],
    /// The current source's factors over a step, for the step length they were made for.
    lag: Option<Lag>,
}

/// A current source's first-order lag over one step of `dt_s`: the current's decay towards its
/// target, and the mean of that decay over the step.
#[derive(Debug, Clone, Copy)]
struct Lag {
    dt_s: f64,
    decay: f64,
    mean: f64,
}

impl Actuator {
    /// Actuators at rest (zero current) with validated parameters.
    pub fn new(p: &ActuatorParams) -> Self {
        let mut points = vec![(0.0, 0.0)];
        points.extend(
            p.attenuation_current_a
                .iter()
                .copied()
                .zip(p.attenuation_n_per_mm.iter().copied()),
        );
        // Each segment runs from its point to the next; the last one extends the last slope.
        let mut attenuation: Vec<(f64, f64, f64)> = points
            .windows(2)
            .map(|w| (w[0].0, w[0].1, (w[1].1 - w[0].1) / (w[1].0 - w[0].0)))
            .collect();
        if attenuation.is_empty() {
            // No attenuation points given: the force does not fall with stroke.
            attenuation.push((0.0, 0.0, 0.0));
        }
        Self {
            force_constant_n_per_a: p.force_constant_n_per_a,
            max_current_a: p.max_current_a,
            current_time_constant_s: p.current_time_constant_s,
            attenuation,
            coil_resistance_ohm: p.coil_resistance_ohm,
            coil: p.coil,
            inductance_h: p.coil_inductance_h,
            supply_v: p.supply_voltage_v,
            ripple: p
                .ripple
                .then(|| Ripple::new(&magnet::MagnetArray::default())),
            integral_v: [0.0; 4],
            current_a: [0.0; 4],
            faults: Vec::new(),
            stuck_a: [None; 4],
            before_step: [0.0; 4],
            lag: None,
        }
    }

    /// The current source's decay over a step of `dt_s`, e^(-dt/tau), and its mean over the
    /// step relative to the start, tau / dt (1 - e^(-dt/tau)) (both 0 for tau = 0: the current
    /// follows at once). Made once per step length: the same values every step of a run.
    fn lag(&mut self, dt_s: f64) -> (f64, f64) {
        match self.lag {
            Some(l) if l.dt_s == dt_s => (l.decay, l.mean),
            _ => {
                let tau = self.current_time_constant_s;
                let decay = if tau > 0.0 {
                    emsus_math::exp(-dt_s / tau)
                } else {
                    0.0
                };
                // Mean of (i0 - c) e^(-t/tau) over the step, relative to (i0 - c).
                let mean = if tau > 0.0 {
                    tau / dt_s * (1.0 - decay)
                } else {
                    0.0
                };
                self.lag = Some(Lag { dt_s, decay, mean });
                (decay, mean)
            }
        }
    }

    /// A command as the driver takes it: `None` (missing), not finite or beyond the limit gives
    /// zero current and the health code saying why.
    pub fn checked_command(&self, command: Option<f64>) -> (f64, Health) {
        match command {
            None => (0.0, Health::CommandMissing),
            Some(c) if !c.is_finite() || c.abs() > self.max_current_a => {
                (0.0, Health::CommandInvalid)
            }
            Some(c) => (c, Health::Healthy),
        }
    }

    /// Force lost per mm of stroke at current magnitude `i` (N/mm).
    fn attenuation_n_per_mm(&self, i: f64) -> f64 {
        let seg = self
            .attenuation
            .iter()
            .rev()
            .find(|&&(from, _, _)| from <= i)
            .unwrap_or(&self.attenuation[0]);
        seg.1 + seg.2 * (i - seg.0)
    }

    /// Force (N) at current `i` (A) and stroke `stroke_m` (m): the force map, times the field
    /// ripple when it is on.
    pub fn force_n(&self, i: f64, stroke_m: f64) -> f64 {
        let magnitude = self.force_constant_n_per_a * i.abs()
            - self.attenuation_n_per_mm(i.abs()) * (stroke_m * 1000.0).abs();
        magnitude.max(0.0).copysign(i) * self.ripple_at(stroke_m)
    }

    fn ripple_at(&self, stroke_m: f64) -> f64 {
        self.ripple.as_ref().map_or(1.0, |r| r.at(stroke_m))
    }

    /// Back-EMF constant at a stroke (V s/m): the force constant, times the field ripple.
    pub fn back_emf_constant(&self, stroke_m: f64) -> f64 {
        self.force_constant_n_per_a * self.ripple_at(stroke_m)
    }

    /// Magnetic energy stored in corner `i`'s coil (J), RL coil: L i^2 / 2.
    pub fn stored_j(&self, i: usize) -> f64 {
        0.5 * self.inductance_h * self.current_a[i].powi(2)
    }

    /// The coil current of corner `i` now (A).
    pub fn current_now_a(&self, i: usize) -> f64 {
        self.current_a[i]
    }

    /// One step of corner `i`'s RL coil: driven by the PI current loop towards `command` (or
    /// shorted, V = 0, for `None`) at stroke `stroke_m` and stroke velocity `v`; its output with
    /// the step's means (healthy, not saturated: the caller says otherwise).
    ///
    /// The loop is PI with K_p = L w and K_i = R w (w = 1 / current_time_constant_s), which
    /// cancels the coil's pole: with the back-EMF fed forward the closed loop is first order with
    /// time constant 1 / w, until the supply limit clips the voltage (the integral then holds:
    /// anti-windup). Substeps of a hundredth of the fastest time constant, each by the implicit
    /// midpoint rule, for which L (i1^2 - i0^2) / 2 = h V i_m - h R i_m^2 - h k_e v i_m holds
    /// exactly: the energy balance closes to round-off.
    fn rl_step(
        &mut self,
        i: usize,
        command: Option<f64>,
        stroke_m: f64,
        v: f64,
        dt_s: f64,
    ) -> CornerOutput {
        let ke = self.back_emf_constant(stroke_m);
        let (l, r) = (self.inductance_h, self.coil_resistance_ohm);
        let w = 1.0 / self.current_time_constant_s;
        let fastest = self.current_time_constant_s.min(l / r);
        let n = ((dt_s / (fastest / 100.0)).ceil() as usize).clamp(1, 100_000);
        let h = dt_s / n as f64;
        let mut e = CornerOutput::default();
        let mut current = self.current_a[i];
        for _ in 0..n {
            let volts = match command {
                None => {
                    self.integral_v[i] = 0.0;
                    0.0
                }
                Some(c) => {
                    let err = c - current;
                    let integral = self.integral_v[i] + r * w * err * h;
                    let want = l * w * err + integral + ke * v;
                    let volts = want.clamp(-self.supply_v, self.supply_v);
                    if volts == want {
                        self.integral_v[i] = integral;
                    }
                    volts
                }
            };
            let next = ((l - h * r / 2.0) * current + h * (volts - ke * v)) / (l + h * r / 2.0);
            let mid = 0.5 * (current + next);
            e.current_a += mid / n as f64;
            e.voltage_v += volts / n as f64;
            e.power_w += volts * mid / n as f64;
            e.copper_w += r * mid * mid / n as f64;
            e.mechanical_w += ke * v * mid / n as f64;
            current = next;
        }
        self.current_a[i] = current;
        e.force_n = self.force_n(e.current_a, stroke_m);
        e
    }

    /// Advances every corner over one step of `dt_s` with the commands (A) and the stroke and
    /// stroke velocity (m, m/s) at the step's start.
    pub fn step(
        &mut self,
        command_a: &[f64; 4],
        stroke_m: &[f64; 4],
        stroke_m_per_s: &[f64; 4],
        dt_s: f64,
    ) -> [CornerOutput; 4] {
        let (decay, mean_factor) = self.lag(dt_s);
        let limit = self.max_current_a;
        let mut out = [CornerOutput::default(); 4];
        self.before_step = self.current_a;
        let r = self.coil_resistance_ohm;
        for (i, o) in out.iter_mut().enumerate() {
            let command = command_a[i].clamp(-limit, limit);
            let v = stroke_m_per_s[i];
            let saturated = command_a[i].abs() >= limit;
            *o = match self.coil {
                CoilModel::CurrentSource => {
                    let start = self.current_a[i];
                    self.current_a[i] = command + (start - command) * decay;
                    let current_a = command + (start - command) * mean_factor;
                    let force_n = self.force_n(current_a, stroke_m[i]);
                    let copper_w = r * current_a * current_a;
                    let mechanical_w = force_n * v;
                    CornerOutput {
                        force_n,
                        current_a,
                        voltage_v: r * current_a + self.back_emf_constant(stroke_m[i]) * v,
                        power_w: copper_w + mechanical_w,
                        copper_w,
                        mechanical_w,
                        saturated,
                        health: Health::Healthy,
                    }
                }
                CoilModel::Rl => CornerOutput {
                    saturated,
                    ..self.rl_step(i, Some(command), stroke_m[i], v, dt_s)
                },
            };
        }
        out
    }
}

/// The field ripple's force factor, tabulated over stroke (linear between points).
#[derive(Debug, Clone)]
struct Ripple {
    factors: Vec<f64>,
}

impl Ripple {
    /// Tabulated stroke range (m), either way; beyond it the end value holds.
    const RANGE_M: f64 = 0.06;
    /// Table spacing (m).
    const STEP_M: f64 = 0.25e-3;
    /// Axial length of a coil (Table 4, `H_c`).
    const COIL_M: f64 = 9.5e-3;

    fn new(m: &magnet::MagnetArray) -> Self {
        let n = (2.0 * Self::RANGE_M / Self::STEP_M).round() as usize;
        Self {
            factors: (0..=n)
                .map(|j| m.ripple_factor(-Self::RANGE_M + j as f64 * Self::STEP_M, Self::COIL_M))
                .collect(),
        }
    }

    fn at(&self, stroke_m: f64) -> f64 {
        let u =
            ((stroke_m + Self::RANGE_M) / Self::STEP_M).clamp(0.0, (self.factors.len() - 1) as f64);
        let j = (u.floor() as usize).min(self.factors.len() - 2);
        let f = u - j as f64;
        self.factors[j] * (1.0 - f) + self.factors[j + 1] * f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::faults::{Kind, Target};

    #[test]
    fn force_map_passes_the_papers_points() {
        let a = Actuator::new(&ActuatorParams::default());
        let close = |x: f64, want: f64| ((x - want) / want).abs() < 0.01;
        assert!(close(a.force_n(1.0, 0.0), 122.2));
        assert!(close(a.force_n(-1.0, 0.0), -122.0));
        assert!(close(a.force_n(1.8, 0.0), 220.9));
        assert!(close(a.force_n(-1.8, 0.0), -219.8));
        for (i, g) in [(0.5, 0.187), (1.0, 0.376), (1.5, 0.618)] {
            let drop = a.force_n(i, 0.0) - a.force_n(i, 0.010);
            assert!(close(drop, 10.0 * g), "{i} A: {drop} N over 10 mm");
            // Symmetric in stroke direction and current sign.
            assert_eq!(a.force_n(-i, -0.010), -a.force_n(i, 0.010));
        }
        assert_eq!(a.force_n(0.0, 0.05), 0.0);
    }

    #[test]
    fn no_attenuation_points_means_no_attenuation() {
        let p = ActuatorParams {
            attenuation_current_a: vec![],
            attenuation_n_per_mm: vec![],
            ..ActuatorParams::default()
        };
        let a = Actuator::new(&p);
        assert_eq!(a.force_n(1.0, 0.02), 122.2);
    }

    fn fault(kind: Kind, start_step: u64) -> Fault {
        Fault {
            index: 0,
            target_name: "actuator:FL".into(),
            kind_name: "test",
            target: Target::Actuator(emsus_types::Corner::FrontLeft),
            kind,
            start_step,
            end_step: None,
        }
    }

    /// Ten steps of 1 ms at 1 A everywhere with FL's stroke rate `v`; the outputs of the last.
    fn ten_steps(a: &mut Actuator, v: f64) -> [CornerOutput; 4] {
        let mut out = [CornerOutput::default(); 4];
        for k in 0..10 {
            out = a.step_at(k, &[Some(1.0); 4], &[0.0; 4], &[v, 0.0, 0.0, 0.0], 0.001);
        }
        out
    }

    #[test]
    fn an_open_circuit_gives_no_current_and_no_force_from_its_step_on() {
        let p = ActuatorParams::default();
        let mut a = Actuator::new(&p).with_faults(&[fault(Kind::OpenCircuit, 5)]);
        let before = a.step_at(4, &[Some(1.0); 4], &[0.0; 4], &[0.1; 4], 0.001);
        assert!(before[0].force_n > 0.0 && before[0].health == Health::Healthy);
        let out = a.step_at(5, &[Some(1.0); 4], &[0.0; 4], &[0.1; 4], 0.001);
        assert_eq!((out[0].force_n, out[0].current_a), (0.0, 0.0));
        assert_eq!(out[0].health, Health::OpenCircuit);
        assert!(out[1].force_n > 0.0, "the other corners are untouched");
    }

    #[test]
    fn a_short_circuit_is_a_passive_damper_of_kf_squared_over_r() {
        let p = ActuatorParams::default();
        let mut a = Actuator::new(&p).with_faults(&[fault(Kind::ShortCircuit, 0)]);
        let v = 0.2;
        let out = ten_steps(&mut a, v);
        let c = p.force_constant_n_per_a.powi(2) / p.coil_resistance_ohm;
        // Steady state after ten loop time constants; attenuation is zero at zero stroke.
        assert!(((out[0].force_n + c * v) / (c * v)).abs() < 1e-6, "{out:?}");
        assert_eq!(out[0].health, Health::ShortCircuit);
        assert_eq!(out[0].power_w, 0.0, "nothing drawn from the supply");
        let back = ten_steps(&mut a, -v);
        assert!(back[0].force_n > 0.0, "it opposes the motion either way");
    }

    #[test]
    fn stuck_current_ignores_the_command_and_derate_scales_the_force() {
        let p = ActuatorParams::default();
        let mut a = Actuator::new(&p).with_faults(&[fault(Kind::StuckCurrent(Some(0.5)), 0)]);
        let out = a.step_at(0, &[Some(-1.8); 4], &[0.0; 4], &[0.0; 4], 0.001);
        assert_eq!(out[0].current_a, 0.5);
        assert_eq!(out[0].force_n, a.force_n(0.5, 0.0));
        let mut healthy = Actuator::new(&p);
        let mut derated = Actuator::new(&p).with_faults(&[fault(Kind::Derate(0.25), 0)]);
        let h = ten_steps(&mut healthy, 0.0);
        let d = ten_steps(&mut derated, 0.0);
        assert_eq!(d[0].force_n, 0.25 * h[0].force_n);
        assert_eq!(d[0].current_a, h[0].current_a);
    }

    #[test]
    fn invalid_or_missing_commands_give_zero_current() {
        let p = ActuatorParams::default();
        let mut a = Actuator::new(&p);
        let commands = [Some(f64::NAN), Some(1e6), None, Some(f64::INFINITY)];
        for k in 0..5 {
            let out = a.step_at(k, &commands, &[0.0; 4], &[0.0; 4], 0.001);
            assert!(out.iter().all(|o| o.current_a == 0.0 && o.force_n == 0.0));
        }
        let out = a.step_at(5, &commands, &[0.0; 4], &[0.0; 4], 0.001);
        let codes = out.map(|o| o.health);
        assert_eq!(
            codes,
            [
                Health::CommandInvalid,
                Health::CommandInvalid,
                Health::CommandMissing,
                Health::CommandInvalid
            ]
        );
    }

    #[test]
    fn current_follows_the_command_with_the_loop_lag() {
        let p = ActuatorParams::default();
        let mut a = Actuator::new(&p);
        let out = a.step(&[1.0; 4], &[0.0; 4], &[0.0; 4], 0.001);
        // Mean over the first ms of 1 - e^(-t/tau) with tau = 0.159 ms.
        let tau = p.current_time_constant_s;
        let want = 1.0 - tau / 0.001 * (1.0 - emsus_math::exp(-0.001 / tau));
        assert!((out[0].current_a - want).abs() < 1e-12);
        let out = a.step(&[1.0; 4], &[0.0; 4], &[0.0; 4], 0.001);
        assert!((out[0].current_a - 1.0).abs() < 0.01);
        // Commands beyond the limit are clamped and flagged.
        let out = a.step(&[5.0, 0.0, 0.0, 0.0], &[0.0; 4], &[0.0; 4], 0.001);
        assert!(out[0].saturated && !out[1].saturated);
        assert!(out[0].current_a <= 1.8);
    }

    fn rl() -> ActuatorParams {
        ActuatorParams {
            coil: CoilModel::Rl,
            ..ActuatorParams::default()
        }
    }

    #[test]
    fn an_rl_current_step_settles_with_the_loop_bandwidth() {
        let p = rl();
        let tau = p.current_time_constant_s;
        let mut a = Actuator::new(&p);
        // Steps of tau / 20 so that the current can be followed in time (five substeps each).
        let dt = tau / 20.0;
        let at = |t: f64, a: &mut Actuator| {
            let n = (t / dt).round() as usize;
            for _ in 0..n {
                a.step(&[1.0; 4], &[0.0; 4], &[0.0; 4], dt);
            }
            a.current_now_a(0)
        };
        let one = at(tau, &mut a);
        assert!((one - (1.0 - emsus_math::exp(-1.0))).abs() < 0.01, "{one}");
        let five = at(4.0 * tau, &mut a);
        assert!((five - 1.0).abs() < 0.01, "{five}");
        // The 1 A step asks L w = 18.8 V at first: below the supply, so no clipping.
        assert!(p.coil_inductance_h / tau < p.supply_voltage_v);
    }

    #[test]
    fn the_rl_energy_balance_closes() {
        let p = rl();
        let mut a = Actuator::new(&p);
        let dt = 0.001;
        let (mut drawn, mut lost, mut work, mut moved) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..3000 {
            let t = k as f64 * dt;
            let command = 1.7 * emsus_math::sin(7.0 * t) * (0.9 + 0.1 * emsus_math::cos(31.0 * t));
            let v = 0.3 * emsus_math::cos(11.0 * t);
            let out = a.step(&[command; 4], &[0.0; 4], &[v; 4], dt);
            drawn += out[0].power_w * dt;
            lost += out[0].copper_w * dt;
            work += out[0].mechanical_w * dt;
            moved += out[0].power_w.abs() * dt;
        }
        let stored = a.stored_j(0);
        let imbalance = drawn - lost - work - stored;
        assert!(imbalance.abs() < 1e-6 * moved, "{imbalance} J of {moved} J");
        assert!(lost > 0.0 && work.abs() > 0.0 && stored > 0.0);
    }

    #[test]
    fn the_supply_limits_the_rl_coil() {
        let p = rl();
        let mut a = Actuator::new(&p);
        // 1 m/s makes 122 V of back-EMF, far beyond 48 V: the current cannot be held.
        let mut out = [CornerOutput::default(); 4];
        for _ in 0..20 {
            out = a.step(&[1.8; 4], &[0.0; 4], &[1.0; 4], 0.001);
        }
        assert!(out[0].voltage_v <= p.supply_voltage_v + 1e-9);
        assert!(
            out[0].current_a < 0.0,
            "the back-EMF wins: {}",
            out[0].current_a
        );
    }

    #[test]
    fn a_shorted_rl_coil_is_the_same_damper() {
        let p = rl();
        let mut a = Actuator::new(&p).with_faults(&[fault(Kind::ShortCircuit, 0)]);
        let v = 0.2;
        let out = ten_steps(&mut a, v);
        let c = p.force_constant_n_per_a.powi(2) / p.coil_resistance_ohm;
        // L / R = 1 ms: ten of them settle it.
        assert!(((out[0].force_n + c * v) / (c * v)).abs() < 1e-3, "{out:?}");
        assert_eq!(out[0].power_w, 0.0);
    }

    #[test]
    fn the_ripple_scales_the_force_with_the_field_the_coils_see() {
        let p = ActuatorParams {
            ripple: true,
            attenuation_current_a: vec![],
            attenuation_n_per_mm: vec![],
            ..ActuatorParams::default()
        };
        let a = Actuator::new(&p);
        assert!((a.force_n(1.0, 0.0) - 122.2).abs() < 1e-9);
        let m = magnet::MagnetArray::default();
        let half = m.pitch_m() / 2.0;
        let want = 122.2 * m.ripple_factor(half, 9.5e-3);
        assert!((a.force_n(1.0, half) - want).abs() < 0.01 * want.abs());
        assert!(a.force_n(1.0, half) < 0.9 * 122.2);
    }
}
