//! Per-corner suspension controllers: fuzzy self-tuning PID (the paper's), PID, skyhook,
//! skyhook-groundhook, LQR with a Kalman filter ([`lqr`]), passive, and the oracle ([`oracle`]:
//! not realisable, the bound).
//! Each turns what a sensor at its corner measures into a current command (A), clamped to the
//! actuator's range.
//!
//! Choices the paper leaves open (its Section 5.2), all settable in `[controller]`:
//! - Set point 0 for the body acceleration; each corner's controller sees the body acceleration at
//!   its own corner (a strut-top accelerometer), not the centroid's, since it runs on its own.
//! - e = 0 - a_corner, so a positive error commands a positive current, which pushes the body up.
//!   The integral of e is minus the corner's velocity: K_i acts like skyhook damping of about
//!   K_i * 122.2 N s/m. It is leaky (high-passed, `integral_leak_s`) because the integral of a
//!   measured acceleration drifts, and it stops while the output saturates (anti-windup).
//! - The derivative is taken on the filtered error (`derivative_filter_s`); the plant outputs of step
//!   k use the force of step k - 1, so there is no algebraic loop, only a one-step delay.
//! - Fuzzy tuning: K = max(0, K0 + w u) with u in [-3, 3] from Mamdani inference on
//!   E = e_scale * e and EC = ec_scale * de/dt; the paper's Table 8 or 9 for Delta-Kp, the classic
//!   Delta-Ki / Delta-Kd tables for the others.
//!
//! Pure models: no bus, no clock. Time enters as `dt_s`.

pub mod design;
pub mod fmu;
pub mod fuzzy;
pub mod lookahead;
pub mod lqr;
pub mod oracle;
pub mod riccati;
mod task;

pub use task::{ControllerTask, PreviewCounts, step_all};

use emsus_types::samples::PlantCorner;
use emsus_types::scenario::{ControllerKind, ControllerParams, RuleTable as RuleChoice};

use fuzzy::{
    CLASSIC_DELTA_KD, CLASSIC_DELTA_KI, PAPER_TABLE_8, PAPER_TABLE_9, RuleTable, infer_all,
};

/// What the sensors at one corner measure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CornerMeasurement {
    /// Body vertical acceleration at the corner (m/s^2).
    pub body_acc_m_per_s2: f64,
    /// Body absolute vertical velocity at the corner (m/s), from an integrated accelerometer.
    pub body_m_per_s: f64,
    /// Suspension deflection (m).
    pub deflection_m: f64,
    /// Suspension deflection rate (m/s).
    pub deflection_m_per_s: f64,
}

/// What the sensors at a corner read, from that corner of a `PlantState` sample.
pub fn measurement(c: &PlantCorner) -> CornerMeasurement {
    CornerMeasurement {
        body_acc_m_per_s2: c.body_acc_m_per_s2,
        body_m_per_s: c.body_m_per_s,
        deflection_m: c.deflection_m,
        deflection_m_per_s: c.deflection_m_per_s,
    }
}

/// PID gains (A per m/s^2, A per m/s, A per m/s^3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Proportional.
    pub kp: f64,
    /// Integral.
    pub ki: f64,
    /// Derivative.
    pub kd: f64,
}

/// The PID core shared by PID and fuzzy PID: leaky integral with anti-windup, filtered derivative.
#[derive(Debug, Clone)]
pub struct PidCore {
    integral_leak_s: f64,
    derivative_filter_s: f64,
    max_current_a: f64,
    integral: f64,
    derivative: f64,
    last_error: Option<f64>,
}

impl PidCore {
    fn new(p: &ControllerParams, max_current_a: f64) -> Self {
        Self {
            integral_leak_s: p.integral_leak_s(),
            derivative_filter_s: p.derivative_filter_s(),
            max_current_a,
            integral: 0.0,
            derivative: 0.0,
            last_error: None,
        }
    }

    /// Updates the filtered derivative of the error and returns it.
    fn update_derivative(&mut self, error: f64, dt_s: f64) -> f64 {
        let raw = self.last_error.map_or(0.0, |last| (error - last) / dt_s);
        self.last_error = Some(error);
        self.derivative += dt_s / (self.derivative_filter_s + dt_s) * (raw - self.derivative);
        self.derivative
    }

    /// The clamped output for `gains`, integrating unless that would deepen saturation.
    fn output(&mut self, error: f64, gains: Gains, dt_s: f64) -> f64 {
        let held = self.integral;
        self.integral += dt_s * (error - self.integral / self.integral_leak_s);
        let u = gains.kp * error + gains.ki * self.integral + gains.kd * self.derivative;
        if u.abs() > self.max_current_a && u.signum() == error.signum() {
            self.integral = held;
        }
        let u = gains.kp * error + gains.ki * self.integral + gains.kd * self.derivative;
        u.clamp(-self.max_current_a, self.max_current_a)
    }
}

/// Fuzzy self-tuning PID.
#[derive(Debug, Clone)]
pub struct FuzzyPid {
    base: Gains,
    weights: [f64; 3],
    e_scale: f64,
    ec_scale: f64,
    kp_rules: &'static RuleTable,
    core: PidCore,
    gains: Gains,
}

impl FuzzyPid {
    /// The gains used at the last step.
    pub fn gains(&self) -> Gains {
        self.gains
    }
}

/// One corner's controller.
#[derive(Debug)]
pub enum Controller {
    /// Zero current.
    Passive,
    /// Fixed-gain PID on e = -a_corner.
    Pid { gains: Gains, core: Box<PidCore> },
    /// Fuzzy self-tuning PID.
    FuzzyPid(Box<FuzzyPid>),
    /// Skyhook: F = -c v_body, I = F / k_f.
    Skyhook {
        /// Current per unit of body velocity (A s/m).
        a_s_per_m: f64,
        /// Current limit (A).
        max_current_a: f64,
    },
    /// Skyhook-groundhook: F = -c_sky v_body + c_ground v_wheel (the actuator pushes the wheel
    /// with -F, so the second term damps the wheel's absolute velocity), I = F / k_f.
    SkyhookGroundhook {
        /// Current per unit of body velocity (A s/m).
        sky_a_s_per_m: f64,
        /// Current per unit of wheel velocity (A s/m).
        ground_a_s_per_m: f64,
        /// Current limit (A).
        max_current_a: f64,
    },
    /// LQR on the corner's quarter car with a Kalman filter.
    Lqr(Box<lqr::Lqr>),
    /// The whole car's LQR on the plant's true state (not realisable).
    Oracle(Box<oracle::Oracle>),
    /// A co-simulation FMU.
    Fmu(Box<fmu::FmuController>),
}

/// Why a controller cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerError {
    /// A kind that runs as a process of its own.
    #[error(transparent)]
    NotBuiltin(#[from] NotBuiltin),
    /// The LQR's design failed.
    // The reason is in the message, not an error source: a chain would print it twice.
    #[error("the {corner} LQR cannot be designed: {reason}")]
    Design {
        /// The corner.
        corner: emsus_types::Corner,
        /// Why.
        reason: lqr::RiccatiError,
    },
    /// The controller FMU cannot be used.
    #[error("the {corner} controller FMU: {reason}")]
    Fmu {
        /// The corner.
        corner: emsus_types::Corner,
        /// Why.
        reason: String,
    },
    /// A rear corner's preview cannot be had.
    #[error("the {corner} LQR cannot have controller.preview: {reason}")]
    Preview {
        /// The corner.
        corner: emsus_types::Corner,
        /// Why.
        reason: lqr::PreviewError,
    },
}

/// A controller kind emsus does not have built in (`python`): it runs as a process of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the {corner} controller is of kind `{}`, which runs as a process of its own on the bus, \
     not in emsus (drop --in-process; `emsus compare` runs only built-in kinds)",
    kind.name()
)]
pub struct NotBuiltin {
    /// The corner.
    pub corner: emsus_types::Corner,
    /// Its kind.
    pub kind: ControllerKind,
}

impl Controller {
    /// A controller of `kind` with parameters `p` for the corner of `model` (the LQR is designed
    /// on it), for an actuator of current limit `max_current_a`; an error for a kind that is not
    /// built in, or an LQR that cannot be designed.
    pub fn new(
        kind: ControllerKind,
        p: &ControllerParams,
        model: &lqr::CornerModel,
        max_current_a: f64,
    ) -> Result<Self, ControllerError> {
        let force_constant_n_per_a = model.force_constant_n_per_a;
        let corner = emsus_types::Corner::ALL[model.corner];
        let design = |reason| ControllerError::Design { corner, reason };
        let base = Gains {
            kp: p.kp(),
            ki: p.ki(),
            kd: p.kd(),
        };
        Ok(match kind {
            ControllerKind::Python => {
                return Err(NotBuiltin { corner, kind }.into());
            }
            ControllerKind::Fmu => {
                let fail = |reason| ControllerError::Fmu { corner, reason };
                let binding = fmu::bind(p, "controller").map_err(|problems| {
                    fail(
                        problems
                            .into_iter()
                            .map(|(k, m)| format!("{k}: {m}"))
                            .collect::<Vec<_>>()
                            .join("; "),
                    )
                })?;
                let c = fmu::FmuController::new(std::sync::Arc::new(binding), &corner.to_string())
                    .map_err(fail)?;
                Controller::Fmu(Box::new(c))
            }
            ControllerKind::Passive => Controller::Passive,
            ControllerKind::Pid => Controller::Pid {
                gains: base,
                core: Box::new(PidCore::new(p, max_current_a)),
            },
            ControllerKind::FuzzyPid => Controller::FuzzyPid(Box::new(FuzzyPid {
                base,
                weights: p.gain_weights(),
                e_scale: p.e_scale(),
                ec_scale: p.ec_scale(),
                kp_rules: match p.rules() {
                    RuleChoice::PaperC => &PAPER_TABLE_8,
                    RuleChoice::PaperBump => &PAPER_TABLE_9,
                },
                core: PidCore::new(p, max_current_a),
                gains: base,
            })),
            ControllerKind::Skyhook => Controller::Skyhook {
                a_s_per_m: p.skyhook_n_s_per_m() / force_constant_n_per_a,
                max_current_a,
            },
            ControllerKind::SkyhookGroundhook => Controller::SkyhookGroundhook {
                sky_a_s_per_m: p.skyhook_n_s_per_m() / force_constant_n_per_a,
                ground_a_s_per_m: p.groundhook_n_s_per_m() / force_constant_n_per_a,
                max_current_a,
            },
            ControllerKind::Lqr | ControllerKind::LqrPreview => {
                let weights = lqr::Weights::of(p);
                let mut lqr = lqr::Lqr::new(model, &weights, max_current_a).map_err(design)?;
                // With the sensor a rear corner previews from the sensor (see the task), not from
                // its front's stream.
                let sensor = p.preview_source() == emsus_types::scenario::PreviewSource::Sensor;
                if p.preview_as(kind) && !corner.is_front() && !sensor {
                    lqr = lqr
                        .with_preview(model, &weights)
                        .map_err(|reason| ControllerError::Preview { corner, reason })?;
                }
                Controller::Lqr(Box::new(lqr))
            }
            ControllerKind::Oracle => {
                let o = oracle::Oracle::new(
                    &model.car,
                    model.corner,
                    force_constant_n_per_a,
                    max_current_a,
                    model.dt_s,
                    &lqr::Weights::of(p),
                )
                .map_err(design)?;
                Controller::Oracle(Box::new(o))
            }
        })
    }

    /// The current command (A) for this step's measurement (the oracle, which needs the whole
    /// plant state, commands nothing without it: see [`Self::command`]).
    pub fn next_current(&mut self, m: &CornerMeasurement, dt_s: f64) -> f64 {
        self.command(m, None, dt_s)
    }

    /// The current command (A) for this step's measurement at the corner, and, for the oracle,
    /// the plant's whole state.
    pub fn command(
        &mut self,
        m: &CornerMeasurement,
        state: Option<&emsus_types::samples::PlantState>,
        dt_s: f64,
    ) -> f64 {
        let error = -m.body_acc_m_per_s2;
        match self {
            Controller::Oracle(o) => state.map_or(0.0, |s| o.next_current(s)),
            // One step of the run's step (the task steps it with its gap: see ControllerTask).
            Controller::Fmu(f) => f.command(m, 1, dt_s),
            Controller::Passive => 0.0,
            Controller::Pid { gains, core } => {
                core.update_derivative(error, dt_s);
                core.output(error, *gains, dt_s)
            }
            Controller::FuzzyPid(f) => {
                let rate = f.core.update_derivative(error, dt_s);
                let (e, ec) = (f.e_scale * error, f.ec_scale * rate);
                let du = infer_all([f.kp_rules, &CLASSIC_DELTA_KI, &CLASSIC_DELTA_KD], e, ec);
                f.gains = Gains {
                    kp: (f.base.kp + f.weights[0] * du[0]).max(0.0),
                    ki: (f.base.ki + f.weights[1] * du[1]).max(0.0),
                    kd: (f.base.kd + f.weights[2] * du[2]).max(0.0),
                };
                f.core.output(error, f.gains, dt_s)
            }
            Controller::Skyhook {
                a_s_per_m,
                max_current_a,
            } => (-*a_s_per_m * m.body_m_per_s).clamp(-*max_current_a, *max_current_a),
            Controller::SkyhookGroundhook {
                sky_a_s_per_m,
                ground_a_s_per_m,
                max_current_a,
            } => {
                let wheel_m_per_s = m.body_m_per_s - m.deflection_m_per_s;
                (-*sky_a_s_per_m * m.body_m_per_s + *ground_a_s_per_m * wheel_m_per_s)
                    .clamp(-*max_current_a, *max_current_a)
            }
            Controller::Lqr(l) => l.next_current_at(
                [
                    m.deflection_m,
                    m.body_m_per_s,
                    m.deflection_m_per_s,
                    m.body_acc_m_per_s2,
                ],
                state.map_or(0, |s| s.step),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kind: ControllerKind) -> ControllerParams {
        ControllerParams {
            kind,
            ..ControllerParams::default()
        }
    }

    fn model() -> lqr::CornerModel {
        lqr::test_model()
    }

    fn falling(acc: f64) -> CornerMeasurement {
        CornerMeasurement {
            body_acc_m_per_s2: acc,
            body_m_per_s: -0.1,
            ..Default::default()
        }
    }

    #[test]
    fn every_active_controller_pushes_a_falling_body_up() {
        for kind in [
            ControllerKind::Pid,
            ControllerKind::FuzzyPid,
            ControllerKind::Skyhook,
            ControllerKind::SkyhookGroundhook,
            ControllerKind::Lqr,
        ] {
            let mut c = Controller::new(kind, &params(kind), &model(), 1.8).expect("built in");
            let mut i = 0.0;
            for _ in 0..50 {
                i = c.next_current(&falling(-1.0), 0.001);
            }
            assert!(i > 0.0, "{kind:?} commanded {i} A");
        }
        let mut passive = Controller::new(
            ControllerKind::Passive,
            &params(ControllerKind::Passive),
            &model(),
            1.8,
        )
        .expect("built in");
        assert_eq!(passive.next_current(&falling(-1.0), 0.001), 0.0);
    }

    #[test]
    fn output_is_clamped_and_the_integral_does_not_wind_up() {
        let p = params(ControllerKind::Pid);
        let mut c = Controller::new(ControllerKind::Pid, &p, &model(), 1.8).expect("built in");
        for _ in 0..5000 {
            assert_eq!(c.next_current(&falling(-10.0), 0.001), 1.8);
        }
        // After a long saturation the output leaves the limit as soon as the error reverses.
        let back = c.next_current(&falling(10.0), 0.001);
        assert!(back < 0.0, "wound up: {back} A");
    }

    #[test]
    fn fuzzy_tuning_moves_gains_within_their_weights() {
        let p = params(ControllerKind::FuzzyPid);
        let mut c = Controller::new(ControllerKind::FuzzyPid, &p, &model(), 1.8).expect("built in");
        c.next_current(&falling(-3.0), 0.001);
        let Controller::FuzzyPid(f) = &c else {
            panic!("not fuzzy")
        };
        let g = f.gains();
        // E = +3 saturates: Delta-Kp row PB, EC = 0 column Z -> NM; centroid of NM is -2.
        assert!((g.kp - (1.0 - 2.0 / 6.0)).abs() < 1e-9, "{g:?}");
        assert!(g.ki >= 20.0 * 0.5 - 1e-9 && g.ki <= 20.0 * 1.5 + 1e-9);
    }

    #[test]
    fn skyhook_is_proportional_to_body_velocity() {
        let mut c = Controller::new(
            ControllerKind::Skyhook,
            &params(ControllerKind::Skyhook),
            &model(),
            1.8,
        )
        .expect("built in");
        let m = CornerMeasurement {
            body_m_per_s: -0.05,
            ..Default::default()
        };
        let i = c.next_current(&m, 0.001);
        assert!((i - 2500.0 * 0.05 / 122.2).abs() < 1e-12, "{i}");
        // Faster than the current limit allows: clamped.
        assert_eq!(c.next_current(&falling(0.0), 0.001), 1.8);
    }

    #[test]
    fn groundhook_damps_the_wheel_and_skyhook_the_body() {
        let p = ControllerParams {
            skyhook_n_s_per_m: Some(2000.0),
            groundhook_n_s_per_m: Some(1000.0),
            ..params(ControllerKind::SkyhookGroundhook)
        };
        let mut c = Controller::new(ControllerKind::SkyhookGroundhook, &p, &model(), 1.8)
            .expect("built in");
        // Body still, wheel rising at 0.1 m/s (deflection closing): the wheel is pushed down,
        // that is the body up: F = +1000 * 0.1.
        let m = CornerMeasurement {
            body_m_per_s: 0.0,
            deflection_m_per_s: -0.1,
            ..Default::default()
        };
        let i = c.next_current(&m, 0.001);
        assert!((i - 100.0 / 122.2).abs() < 1e-12, "{i}");
        // Body falling, wheel with it: both terms.
        let m = CornerMeasurement {
            body_m_per_s: -0.05,
            deflection_m_per_s: 0.0,
            ..Default::default()
        };
        let i = c.next_current(&m, 0.001);
        assert!(
            (i - (2000.0 * 0.05 - 1000.0 * 0.05) / 122.2).abs() < 1e-12,
            "{i}"
        );
    }
}
