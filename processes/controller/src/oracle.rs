//! The oracle: one LQR of the whole car that reads the plant's true state, clipped at the current
//! limit. Not realisable (no corner has its neighbours' states, nor its own tyre's deflection): it
//! is the bound the corner controllers are measured against, and is labelled so.
//!
//! Each corner's controller computes the four currents from the plant state every controller
//! receives, and commands its own; the four agree because they read the same sample.
//!
//! The model is the plant's own 7 degrees of freedom, linear while the tyres touch the road, in
//! 15 states that do not depend on where the car is: the four deflections d_i = x_bi - z_wi, the
//! four tyre deflections t_i = z_wi - z_ri, the body's heave, pitch and roll rates and the four
//! wheels' velocities. The road's velocity under each wheel drives t_i and is not known ahead. The
//! cost per second is q_a (heave acceleration)^2 + q_d sum d_i^2 + q_t sum (k_t t_i)^2 + r sum
//! u_i^2, with the weights of the `lqr` kind.

use emsus_types::samples::PlantState;
use nalgebra::DMatrix;

use crate::design::Weights;
pub use crate::design::{CarModel, STATES};
use crate::riccati::{RiccatiError, dare};

/// The design's discount rate (1/s): cost at time t weighs exp(-2 DISCOUNT_PER_S t).
pub const DISCOUNT_PER_S: f64 = 0.01;

/// The oracle at one corner.
#[derive(Debug, Clone)]
pub struct Oracle {
    car: CarModel,
    /// Its design (the gain, and what the road ahead's feed-forward is made of).
    design: Box<Design>,
    corner: usize,
    max_current_a: f64,
    /// The road ahead, when it is given one (see [`Oracle::set_road_ahead`]).
    ahead: Option<Box<RoadAhead>>,
}

/// What the oracle knows of the road ahead: the road's velocity under each wheel over every
/// step of the run, and its corner's feed-forward gains over them.
#[derive(Debug, Clone)]
struct RoadAhead {
    /// Per step k, the road's mean velocity under each wheel over [t_k, t_k+1] (m/s).
    velocities: Vec<[f64; 4]>,
    /// Its corner's row of K_w[j], j = 0 .. horizon.
    gains: Vec<[f64; 4]>,
}

impl Oracle {
    /// The oracle of `corner` (0..4) for `car`, an actuator of `force_constant_n_per_a` clipped at
    /// `max_current_a`, designed with weights `w` on a step of `dt_s`.
    pub fn new(
        car: &CarModel,
        corner: usize,
        force_constant_n_per_a: f64,
        max_current_a: f64,
        dt_s: f64,
        w: &Weights,
    ) -> Result<Self, RiccatiError> {
        Ok(Self {
            car: *car,
            design: Box::new(gain(car, force_constant_n_per_a, dt_s, w)?),
            corner,
            max_current_a,
            ahead: None,
        })
    }

    /// Makes it read the road ahead as well, over a run of `steps` steps of `dt_s`:
    /// `heights_m(t)` is the road's height under each wheel at time t. It adds the optimal
    /// feed-forward of the road's mean velocity under each wheel over the next
    /// [`crate::lqr::MAX_PREVIEW_STEPS`] steps (see [`crate::lqr::preview_gains`]: the rear
    /// corners' preview, here for every wheel and from the true road), so that no corner
    /// controller with a preview beats it either.
    pub fn set_road_ahead(&mut self, heights_m: impl Fn(f64) -> [f64; 4], steps: u64, dt_s: f64) {
        let horizon = crate::lqr::MAX_PREVIEW_STEPS;
        // Over step k the plant sees the road from t_k to t_k + dt.
        let velocities = (0..steps + 1 + horizon as u64)
            .map(|k| {
                let t = k as f64 * dt_s;
                let (a, b) = (heights_m(t), heights_m(t + dt_s));
                std::array::from_fn(|i| (b[i] - a[i]) / dt_s)
            })
            .collect();
        let gains = feed_forward_gains(&self.design, horizon)
            .iter()
            .map(|k| std::array::from_fn(|i| k[(self.corner, i)]))
            .collect();
        self.ahead = Some(Box::new(RoadAhead { velocities, gains }));
    }

    /// The four currents for the plant's state (A), each clipped.
    pub fn currents(&self, p: &PlantState) -> [f64; 4] {
        let u = -(&self.design.gain * self.car.state_of(p));
        std::array::from_fn(|i| u[i].clamp(-self.max_current_a, self.max_current_a))
    }

    /// This corner's current (A).
    pub fn next_current(&self, p: &PlantState) -> f64 {
        let Some(ahead) = &self.ahead else {
            return self.currents(p)[self.corner];
        };
        let feedback = -(self.design.gain.row(self.corner) * self.car.state_of(p))[0];
        let k = p.step as usize;
        let feed: f64 = ahead
            .gains
            .iter()
            .zip(ahead.velocities.iter().skip(k))
            .map(|(g, v)| g.iter().zip(v).map(|(g, v)| g * v).sum::<f64>())
            .sum();
        (feedback - feed).clamp(-self.max_current_a, self.max_current_a)
    }
}

/// The oracle's design: the discounted model (A~, B~, E~: each held over a step and scaled by
/// the discount's root), the Riccati solution, the gain and S = R + B~'XB~.
#[derive(Debug, Clone)]
pub struct Design {
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    ed: DMatrix<f64>,
    x: DMatrix<f64>,
    s: DMatrix<f64>,
    /// The full car's LQR gain (4 x 15).
    pub gain: DMatrix<f64>,
}

/// K_w[j] = S^-1 B~' (A~ - B~K)'^j X E~, j < `horizon` (4 x 4 each: currents by wheels), the
/// feed-forward of the road velocities j steps ahead (as [`crate::lqr::preview_gains`], for the
/// discounted design: the cost-to-go's linear term carries the discount's root once a step).
fn feed_forward_gains(g: &Design, horizon: usize) -> Vec<DMatrix<f64>> {
    let Some(sinv) = g.s.clone().try_inverse() else {
        return Vec::new();
    };
    let closed = (&g.ad - &g.bd * &g.gain).transpose();
    let left = sinv * g.bd.transpose();
    let mut h = &g.x * &g.ed;
    let mut out = Vec::with_capacity(horizon);
    for _ in 0..horizon {
        out.push(&left * &h);
        h = &closed * h;
    }
    out
}

/// The full car's LQR design on the model held over `dt_s`.
pub fn gain(
    car: &CarModel,
    force_constant_n_per_a: f64,
    dt_s: f64,
    w: &Weights,
) -> Result<Design, RiccatiError> {
    let (a, b, c, d) = car.continuous(force_constant_n_per_a);
    // exp([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]].
    let n = STATES + 4;
    let mut m = DMatrix::<f64>::zeros(n, n);
    m.view_mut((0, 0), (STATES, STATES)).copy_from(&(&a * dt_s));
    m.view_mut((0, STATES), (STATES, 4)).copy_from(&(&b * dt_s));
    let e = m.exp();
    // The same with E, the road's velocity under each wheel (it moves that tyre's deflection
    // by -1), in place of B.
    m.view_mut((0, STATES), (STATES, 4)).fill(0.0);
    for i in 0..4 {
        m[(4 + i, STATES + i)] = -dt_s;
    }
    let e_road = m.exp();
    // Discounted at DISCOUNT_PER_S: the road's warp (the one combination of the corners'
    // deflections and tyre deflections no velocity changes) is a mode at 1 no current can move,
    // so the undiscounted equation has no stabilising solution; over a run's seconds the
    // discount changes nothing else.
    let root = emsus_math::exp(-DISCOUNT_PER_S * dt_s);
    let ad = e.view((0, 0), (STATES, STATES)).into_owned() * root;
    let bd = e.view((0, STATES), (STATES, 4)).into_owned() * root;
    let ed = e_road.view((0, STATES), (STATES, 4)).into_owned() * root;
    // The body's heave acceleration only (the first of its three rows): weighing pitch and roll
    // in rad/s^2 alike would spend the current on roll, the largest, not on the heave.
    let c = c.rows(0, 1).into_owned();
    let d = d.rows(0, 1).into_owned();
    let mut q = c.transpose() * &c * w.body_acc;
    for i in 0..4 {
        q[(i, i)] += w.deflection;
        q[(4 + i, 4 + i)] += w.tyre_load * car.tyre_n_per_m[i].powi(2);
    }
    let nx = c.transpose() * &d * w.body_acc;
    let r = DMatrix::<f64>::identity(4, 4) * w.current + d.transpose() * &d * w.body_acc;
    let r = r * dt_s;
    let (x, k) = dare(&ad, &bd, &(q * dt_s), &r, &(nx * dt_s))?;
    let s = &r + bd.transpose() * &x * &bd;
    Ok(Design {
        ad,
        bd,
        ed,
        x,
        s,
        gain: k,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::samples::PlantCorner;
    use emsus_types::scenario::VehicleParams;
    use nalgebra::DVector;

    fn weights() -> Weights {
        Weights::lqr_defaults()
    }

    #[test]
    fn the_state_is_read_back_from_a_plant_sample_of_it() {
        let car = CarModel::of(&VehicleParams::default());
        // Body rates and wheel velocities give the corners' velocities as the plant computes them.
        let (vz, vt, vp) = (0.1, -0.05, 0.02);
        let mut p = PlantState::default();
        for i in 0..4 {
            let vb = vz + car.pitch_lever_m[i] * vt + car.roll_lever_m[i] * vp;
            let wheel = 0.3 * i as f64;
            p.corners[i] = PlantCorner {
                deflection_m: 0.001 * i as f64,
                deflection_m_per_s: vb - wheel,
                body_m_per_s: vb,
                tyre_load_n: 100.0 * (i as f64 - 1.5),
                ..PlantCorner::default()
            };
        }
        let s = car.state_of(&p);
        for i in 0..4 {
            assert!((s[i] - 0.001 * i as f64).abs() < 1e-15);
            let t = -100.0 * (i as f64 - 1.5) / car.tyre_n_per_m[i];
            assert!((s[4 + i] - t).abs() < 1e-15);
            assert!((s[11 + i] - 0.3 * i as f64).abs() < 1e-12);
        }
        for (j, want) in [vz, vt, vp].iter().enumerate() {
            assert!((s[8 + j] - want).abs() < 1e-12, "{j}: {}", s[8 + j]);
        }
    }

    #[test]
    fn every_corners_oracle_commands_the_same_four_currents() {
        let car = CarModel::of(&VehicleParams::default());
        let oracles: Vec<Oracle> = (0..4)
            .map(|c| Oracle::new(&car, c, 122.2, 1.8, 0.001, &weights()).expect("designs"))
            .collect();
        let mut p = PlantState::default();
        p.corners[0].body_m_per_s = -0.05;
        p.corners[2].deflection_m = 0.004;
        let all = oracles[0].currents(&p);
        for (c, o) in oracles.iter().enumerate() {
            assert_eq!(o.next_current(&p), all[c]);
        }
        assert!(all.iter().any(|u| u.abs() > 1e-6), "{all:?}");
        assert!(all.iter().all(|u| u.abs() <= 1.8));
    }

    #[test]
    fn the_oracle_damps_the_released_full_car_more_than_no_current() {
        // The linear model from a deflected, pitched state on a flat road: the heave
        // acceleration, squared and summed, is smaller with the oracle's currents.
        let car = CarModel::of(&VehicleParams::default());
        let (a, b, c, d) = car.continuous(122.2);
        let k = gain(&car, 122.2, 0.001, &weights()).expect("designs").gain;
        let cost = |active: bool| {
            let mut s = DVector::<f64>::zeros(STATES);
            s[0] = 0.02;
            s[2] = -0.01;
            s[9] = 0.05;
            let mut sum = 0.0;
            for _ in 0..3000 {
                let u = if active {
                    (-(&k * &s)).map(|x| x.clamp(-1.8, 1.8))
                } else {
                    DVector::zeros(4)
                };
                let acc = &c * &s + &d * &u;
                sum += acc[0] * acc[0];
                s += (&a * &s + &b * &u) * 0.001;
            }
            sum
        };
        let (active, passive) = (cost(true), cost(false));
        assert!(active < 0.9 * passive, "{active} vs {passive}");
    }

    #[test]
    fn the_model_is_the_plants_own_equations() {
        // From a state off equilibrium with currents acting, the plant's own step (RK4, 1 us)
        // moves the oracle's state as the model's derivative says.
        use emsus_plant::{BodyState, CarState, FullCar, WheelState};
        let v = VehicleParams::default();
        let car = CarModel::of(&v);
        let plant = FullCar::new(&v);
        let s0 = CarState {
            body: BodyState {
                heave_m: 0.01,
                pitch_rad: -0.004,
                roll_rad: 0.003,
                heave_m_per_s: 0.05,
                pitch_rad_per_s: -0.02,
                roll_rad_per_s: 0.03,
            },
            wheels: std::array::from_fn(|i| WheelState {
                height_m: 0.002 * i as f64 - 0.001,
                height_m_per_s: 0.1 - 0.05 * i as f64,
            }),
        };
        let u = [1.0, -0.5, 0.3, 1.8];
        let force = u.map(|i| 122.2 * i);
        let road = emsus_types::samples::RoadWindow::default();
        let h = 1e-6;
        let sample = |s: &CarState| {
            car.state_of(
                &plant
                    .outputs(s, &[0.0; 4], &force)
                    .to_sample(0, 0, &[0.0; 4]),
            )
        };
        let x0 = sample(&s0);
        // A central difference: one step forward, one back.
        let ahead = sample(&plant.step(&s0, &road, &force, h));
        let behind = sample(&plant.step(&s0, &road, &force, -h));
        let (a, b, _, _) = car.continuous(122.2);
        let slope = &a * &x0 + &b * DVector::from_row_slice(&u);
        let fd = (ahead - behind) / (2.0 * h);
        for i in 0..STATES {
            let scale = slope[i].abs().max(1e-3);
            assert!(
                (fd[i] - slope[i]).abs() < 1e-6 * scale,
                "state {i}: plant {} model {}",
                fd[i],
                slope[i]
            );
        }
    }

    #[test]
    fn reading_the_road_ahead_takes_more_off_the_heave_than_the_state_alone() {
        // The held model driven by a known rough road under each wheel: the oracle's gain with
        // the feed-forward of the next 2000 steps' road against the gain alone.
        let car = CarModel::of(&VehicleParams::default());
        let (_, _, c, d) = car.continuous(122.2);
        let g = gain(&car, 122.2, 0.001, &weights()).expect("designs");
        let ahead = feed_forward_gains(&g, 2000);
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let road: Vec<DVector<f64>> = (0..8000)
            .map(|_| DVector::from_fn(4, |_, _| crate::lqr::uniform(&mut seed) * 0.2))
            .collect();
        let cost = |preview: bool| {
            let mut s = DVector::<f64>::zeros(STATES);
            let mut sum = 0.0;
            for k in 0..6000 {
                let mut u = -(&g.gain * &s);
                if preview {
                    for (j, kw) in ahead.iter().enumerate() {
                        u -= kw * &road[k + j];
                    }
                }
                let u = u.map(|x| x.clamp(-1.8, 1.8));
                let acc = (&c * &s + &d * &u)[0];
                if k >= 1000 {
                    sum += acc * acc;
                }
                s = &g.ad * &s + &g.bd * &u + &g.ed * &road[k];
            }
            sum
        };
        let (with, without) = (cost(true), cost(false));
        assert!(with < 0.8 * without, "{with} vs {without}");
    }
}
