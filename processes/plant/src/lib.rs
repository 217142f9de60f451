//! The 7-DOF full car of the paper (Section 5.1) with the project's corrections: Newton's third law
//! for the actuator (+F on the body corner, -F on the wheel), the symmetric form of Eq. (11), and a
//! unilateral tyre (contact force = max(0, static load + k_t (road - wheel)), never pulling the road).
//!
//! States are deviations from static equilibrium: gravity and the spring preload cancel there, and
//! the static tyre loads come from the weight distribution (front corner m_s g b / 2(a+b) + m_w g).
//! Integration is classic RK4 with the road evaluated at t, t + dt/2, t + dt and the actuator force
//! held over the step, as the step protocol (`emsus_types::protocol`) says.
//!
//! This crate must not do I/O, read a clock or know about the bus: it is a pure model.

use emsus_types::RunId;
use emsus_types::samples::{PlantCorner, PlantState};
use emsus_types::scenario::VehicleParams;
use emsus_types::{Corner, RoadWindow};

mod modal;
mod task;
pub use modal::{Mode, ModeShape, natural_modes};
pub use task::PlantTask;

/// Body (sprung mass) state, deviations from static equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyState {
    /// Heave of the centre of gravity, up positive (m).
    pub heave_m: f64,
    /// Pitch angle (rad); positive lowers the front corners (x_bA = x_b - a theta + t_f phi).
    pub pitch_rad: f64,
    /// Roll angle (rad); positive raises the left corners.
    pub roll_rad: f64,
    /// Heave velocity (m/s).
    pub heave_m_per_s: f64,
    /// Pitch rate (rad/s).
    pub pitch_rad_per_s: f64,
    /// Roll rate (rad/s).
    pub roll_rad_per_s: f64,
}

/// One wheel (unsprung mass), deviation from static equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    /// Wheel height, up positive (m).
    pub height_m: f64,
    /// Wheel vertical velocity (m/s).
    pub height_m_per_s: f64,
}

/// The whole car: body and the four wheels (FL, FR, RL, RR).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CarState {
    /// The body.
    pub body: BodyState,
    /// The wheels in corner order.
    pub wheels: [WheelState; 4],
}

impl CarState {
    /// `self + h * d`, the RK4 stage update.
    fn plus(&self, h: f64, d: &CarState) -> CarState {
        let b = &self.body;
        let db = &d.body;
        CarState {
            body: BodyState {
                heave_m: b.heave_m + h * db.heave_m,
                pitch_rad: b.pitch_rad + h * db.pitch_rad,
                roll_rad: b.roll_rad + h * db.roll_rad,
                heave_m_per_s: b.heave_m_per_s + h * db.heave_m_per_s,
                pitch_rad_per_s: b.pitch_rad_per_s + h * db.pitch_rad_per_s,
                roll_rad_per_s: b.roll_rad_per_s + h * db.roll_rad_per_s,
            },
            wheels: std::array::from_fn(|i| WheelState {
                height_m: self.wheels[i].height_m + h * d.wheels[i].height_m,
                height_m_per_s: self.wheels[i].height_m_per_s + h * d.wheels[i].height_m_per_s,
            }),
        }
    }

    /// `(k1 + 2 k2 + 2 k3 + k4) / 6`, the RK4 slope.
    fn rk4_slope(k1: &CarState, k2: &CarState, k3: &CarState, k4: &CarState) -> CarState {
        let w = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) / 6.0;
        let (b1, b2, b3, b4) = (&k1.body, &k2.body, &k3.body, &k4.body);
        CarState {
            body: BodyState {
                heave_m: w(b1.heave_m, b2.heave_m, b3.heave_m, b4.heave_m),
                pitch_rad: w(b1.pitch_rad, b2.pitch_rad, b3.pitch_rad, b4.pitch_rad),
                roll_rad: w(b1.roll_rad, b2.roll_rad, b3.roll_rad, b4.roll_rad),
                heave_m_per_s: w(
                    b1.heave_m_per_s,
                    b2.heave_m_per_s,
                    b3.heave_m_per_s,
                    b4.heave_m_per_s,
                ),
                pitch_rad_per_s: w(
                    b1.pitch_rad_per_s,
                    b2.pitch_rad_per_s,
                    b3.pitch_rad_per_s,
                    b4.pitch_rad_per_s,
                ),
                roll_rad_per_s: w(
                    b1.roll_rad_per_s,
                    b2.roll_rad_per_s,
                    b3.roll_rad_per_s,
                    b4.roll_rad_per_s,
                ),
            },
            wheels: std::array::from_fn(|i| {
                let (w1, w2, w3, w4) = (&k1.wheels[i], &k2.wheels[i], &k3.wheels[i], &k4.wheels[i]);
                WheelState {
                    height_m: w(w1.height_m, w2.height_m, w3.height_m, w4.height_m),
                    height_m_per_s: w(
                        w1.height_m_per_s,
                        w2.height_m_per_s,
                        w3.height_m_per_s,
                        w4.height_m_per_s,
                    ),
                }
            }),
        }
    }
}

/// What a corner's sensors and the metrics see at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CornerOutputs {
    /// Body corner height minus wheel height (m); positive is extension.
    pub deflection_m: f64,
    /// Rate of the deflection (m/s); this is the actuator's stroke velocity.
    pub deflection_m_per_s: f64,
    /// Vertical acceleration of the body at the corner (m/s^2), what a strut-top accelerometer reads.
    pub body_acc_m_per_s2: f64,
    /// Absolute vertical velocity of the body at the corner (m/s).
    pub body_m_per_s: f64,
    /// Dynamic tyre load: contact force minus static load (N); never below minus the static load.
    pub tyre_load_n: f64,
    /// True while the tyre touches the road (contact force > 0).
    pub in_contact: bool,
}

/// Outputs of the car at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantOutputs {
    /// Heave acceleration of the centre of gravity (m/s^2).
    pub heave_acc_m_per_s2: f64,
    /// Pitch acceleration (rad/s^2).
    pub pitch_acc_rad_per_s2: f64,
    /// Roll acceleration (rad/s^2).
    pub roll_acc_rad_per_s2: f64,
    /// Heave of the centre of gravity from static equilibrium, up positive (m).
    pub heave_m: f64,
    /// Pitch angle (rad), signs as in [`BodyState`].
    pub pitch_rad: f64,
    /// Roll angle (rad), signs as in [`BodyState`].
    pub roll_rad: f64,
    /// Per-corner outputs, FL FR RL RR.
    pub corners: [CornerOutputs; 4],
}

impl PlantOutputs {
    /// The `PlantState{k}` sample of these outputs, with the road under the wheels at t_k.
    pub fn to_sample(&self, run_id: RunId, step: u64, road_m: &[f64; 4]) -> PlantState {
        PlantState {
            run_id,
            step,
            heave_acc_m_per_s2: self.heave_acc_m_per_s2,
            pitch_acc_rad_per_s2: self.pitch_acc_rad_per_s2,
            roll_acc_rad_per_s2: self.roll_acc_rad_per_s2,
            heave_m: self.heave_m,
            pitch_rad: self.pitch_rad,
            roll_rad: self.roll_rad,
            corners: self.corners.map(|c| PlantCorner {
                deflection_m: c.deflection_m,
                deflection_m_per_s: c.deflection_m_per_s,
                body_acc_m_per_s2: c.body_acc_m_per_s2,
                body_m_per_s: c.body_m_per_s,
                tyre_load_n: c.tyre_load_n,
                in_contact: u32::from(c.in_contact),
                reserved: 0,
            }),
            road_m: *road_m,
        }
    }
}

/// The car's parameters in the form the equations use.
#[derive(Debug, Clone)]
pub struct FullCar {
    body_mass_kg: f64,
    pitch_inertia_kg_m2: f64,
    roll_inertia_kg_m2: f64,
    wheel_mass_kg: [f64; 4],
    spring_n_per_m: [f64; 4],
    damping_n_s_per_m: [f64; 4],
    tyre_n_per_m: [f64; 4],
    /// d x_bi / d theta: -a front, +b rear (m/rad).
    pitch_lever_m: [f64; 4],
    /// d x_bi / d phi: +t left, -t right (m/rad).
    roll_lever_m: [f64; 4],
    static_load_n: [f64; 4],
}

/// Everything `derivative` computes on the way, so outputs and integration share one formula.
struct Evaluation {
    slope: CarState,
    outputs: PlantOutputs,
}

impl FullCar {
    /// Builds the car from validated scenario parameters.
    pub fn new(p: &VehicleParams) -> Self {
        let a = p.cg_to_front_m;
        let b = p.cg_to_rear_m;
        let g = p.gravity_m_per_s2;
        let static_load_n = std::array::from_fn(|i| {
            let share = if Corner::ALL[i].is_front() { b } else { a } / (a + b);
            p.body_mass_kg * g * share / 2.0 + p.wheel_mass_kg[i] * g
        });
        Self {
            body_mass_kg: p.body_mass_kg,
            pitch_inertia_kg_m2: p.pitch_inertia_kg_m2,
            roll_inertia_kg_m2: p.roll_inertia_kg_m2,
            wheel_mass_kg: p.wheel_mass_kg,
            spring_n_per_m: p.spring_n_per_m,
            damping_n_s_per_m: p.damping_n_s_per_m,
            tyre_n_per_m: p.tyre_n_per_m,
            pitch_lever_m: p.pitch_lever_m(),
            roll_lever_m: p.roll_lever_m(),
            static_load_n,
        }
    }

    /// Static tyre load per corner (N).
    pub fn static_load_n(&self) -> [f64; 4] {
        self.static_load_n
    }

    /// Body corner height and velocity (m, m/s) of corner `i`.
    /// The car at rest on a road whose heights under the wheels are `road_m`: the static
    /// equilibrium, in which each wheel sits where its tyre and spring balance and the body where
    /// the four struts' forces and moments cancel (on an uneven road some warp load remains).
    /// On a flat road it is the zero state.
    pub fn at_rest_on(&self, road_m: &[f64; 4]) -> CarState {
        // Tyre and spring in series per corner; the body rests where sum k_e (z_r - x_b) g = 0
        // for g = (1, pitch lever, roll lever).
        let k_e: [f64; 4] = std::array::from_fn(|i| {
            let (ks, kt) = (self.spring_n_per_m[i], self.tyre_n_per_m[i]);
            ks * kt / (ks + kt)
        });
        let g = |i: usize| nalgebra::Vector3::new(1.0, self.pitch_lever_m[i], self.roll_lever_m[i]);
        let mut a = nalgebra::Matrix3::<f64>::zeros();
        let mut b = nalgebra::Vector3::<f64>::zeros();
        for i in 0..4 {
            a += k_e[i] * g(i) * g(i).transpose();
            b += k_e[i] * road_m[i] * g(i);
        }
        let Some(x) = a.lu().solve(&b) else {
            return CarState::default();
        };
        let body = BodyState {
            heave_m: x[0],
            pitch_rad: x[1],
            roll_rad: x[2],
            ..BodyState::default()
        };
        let mut s = CarState {
            body,
            wheels: [WheelState::default(); 4],
        };
        for (i, road) in road_m.iter().enumerate() {
            let (xb, _) = self.body_corner(&s, i);
            let (ks, kt) = (self.spring_n_per_m[i], self.tyre_n_per_m[i]);
            s.wheels[i].height_m = (kt * road + ks * xb) / (kt + ks);
        }
        s
    }

    fn body_corner(&self, s: &CarState, i: usize) -> (f64, f64) {
        let b = &s.body;
        let (lp, lr) = (self.pitch_lever_m[i], self.roll_lever_m[i]);
        (
            b.heave_m + lp * b.pitch_rad + lr * b.roll_rad,
            b.heave_m_per_s + lp * b.pitch_rad_per_s + lr * b.roll_rad_per_s,
        )
    }

    #[inline(always)]
    fn evaluate(&self, s: &CarState, road_m: &[f64; 4], force_n: &[f64; 4]) -> Evaluation {
        let mut on_body = [0.0; 4];
        let mut corners = [CornerOutputs::default(); 4];
        let mut wheel_acc = [0.0; 4];
        for i in 0..4 {
            let (xb, vb) = self.body_corner(s, i);
            let w = &s.wheels[i];
            // Spring, damper and actuator act between body corner and wheel: +F on the body.
            let strut = self.spring_n_per_m[i] * (w.height_m - xb)
                + self.damping_n_s_per_m[i] * (w.height_m_per_s - vb);
            on_body[i] = strut + force_n[i];
            let contact =
                (self.static_load_n[i] + self.tyre_n_per_m[i] * (road_m[i] - w.height_m)).max(0.0);
            let tyre_load = contact - self.static_load_n[i];
            wheel_acc[i] = (tyre_load - on_body[i]) / self.wheel_mass_kg[i];
            corners[i] = CornerOutputs {
                deflection_m: xb - w.height_m,
                deflection_m_per_s: vb - w.height_m_per_s,
                body_acc_m_per_s2: 0.0,
                body_m_per_s: vb,
                tyre_load_n: tyre_load,
                in_contact: contact > 0.0,
            };
        }
        let heave_acc = on_body.iter().sum::<f64>() / self.body_mass_kg;
        let pitch_acc = (0..4)
            .map(|i| self.pitch_lever_m[i] * on_body[i])
            .sum::<f64>()
            / self.pitch_inertia_kg_m2;
        let roll_acc = (0..4)
            .map(|i| self.roll_lever_m[i] * on_body[i])
            .sum::<f64>()
            / self.roll_inertia_kg_m2;
        for (i, c) in corners.iter_mut().enumerate() {
            c.body_acc_m_per_s2 =
                heave_acc + self.pitch_lever_m[i] * pitch_acc + self.roll_lever_m[i] * roll_acc;
        }
        let b = &s.body;
        Evaluation {
            slope: CarState {
                body: BodyState {
                    heave_m: b.heave_m_per_s,
                    pitch_rad: b.pitch_rad_per_s,
                    roll_rad: b.roll_rad_per_s,
                    heave_m_per_s: heave_acc,
                    pitch_rad_per_s: pitch_acc,
                    roll_rad_per_s: roll_acc,
                },
                wheels: std::array::from_fn(|i| WheelState {
                    height_m: s.wheels[i].height_m_per_s,
                    height_m_per_s: wheel_acc[i],
                }),
            },
            outputs: PlantOutputs {
                heave_acc_m_per_s2: heave_acc,
                pitch_acc_rad_per_s2: pitch_acc,
                roll_acc_rad_per_s2: roll_acc,
                heave_m: b.heave_m,
                pitch_rad: b.pitch_rad,
                roll_rad: b.roll_rad,
                corners,
            },
        }
    }

    /// Outputs at an instant: the state, the road under the wheels then, and the force acting then.
    pub fn outputs(&self, s: &CarState, road_m: &[f64; 4], force_n: &[f64; 4]) -> PlantOutputs {
        self.evaluate(s, road_m, force_n).outputs
    }

    /// One RK4 step of length `dt_s` with the force held and the road sampled at t, t + dt/2, t + dt.
    pub fn step(&self, s: &CarState, road: &RoadWindow, force_n: &[f64; 4], dt_s: f64) -> CarState {
        let k1 = self.evaluate(s, &road.start_m, force_n).slope;
        let k2 = self
            .evaluate(&s.plus(dt_s / 2.0, &k1), &road.mid_m, force_n)
            .slope;
        let k3 = self
            .evaluate(&s.plus(dt_s / 2.0, &k2), &road.mid_m, force_n)
            .slope;
        let k4 = self
            .evaluate(&s.plus(dt_s, &k3), &road.end_m, force_n)
            .slope;
        s.plus(dt_s, &CarState::rk4_slope(&k1, &k2, &k3, &k4))
    }

    /// Mechanical energy of the car relative to static equilibrium (J): kinetic, spring and tyre
    /// (the tyre only while in contact). A passive car on a flat road can only lose it.
    pub fn energy_j(&self, s: &CarState, road_m: &[f64; 4]) -> f64 {
        let b = &s.body;
        let mut e = 0.5 * self.body_mass_kg * b.heave_m_per_s.powi(2)
            + 0.5 * self.pitch_inertia_kg_m2 * b.pitch_rad_per_s.powi(2)
            + 0.5 * self.roll_inertia_kg_m2 * b.roll_rad_per_s.powi(2);
        for (i, road) in road_m.iter().enumerate() {
            let (xb, _) = self.body_corner(s, i);
            let w = &s.wheels[i];
            e += 0.5 * self.wheel_mass_kg[i] * w.height_m_per_s.powi(2);
            e += 0.5 * self.spring_n_per_m[i] * (w.height_m - xb).powi(2);
            // Unilateral tyre: potential of max(0, N + k dz) relative to N, continuous at lift-off.
            let dz = road - w.height_m;
            let n = self.static_load_n[i];
            let k = self.tyre_n_per_m[i];
            e += if n + k * dz > 0.0 {
                0.5 * k * dz * dz
            } else {
                // Past lift-off the wheel works against the static load alone: -N dz - N^2 / 2k.
                -n * dz - n * n / (2.0 * k)
            };
        }
        e
    }
}

/// The plant as the step protocol uses it: the car, its state, and the force of the last step.
#[derive(Debug, Clone)]
pub struct Plant {
    car: FullCar,
    state: CarState,
    held_force_n: [f64; 4],
}

impl Plant {
    /// A car at rest in static equilibrium on a flat road.
    pub fn new(params: &VehicleParams) -> Self {
        Self::on_road(params, &[0.0; 4])
    }

    /// A car at rest in static equilibrium on the road under its wheels at t = 0, so that a run
    /// does not begin with the wheels dropping onto (or being pushed up by) the road.
    pub fn on_road(params: &VehicleParams, road_m: &[f64; 4]) -> Self {
        let car = FullCar::new(params);
        let state = car.at_rest_on(road_m);
        Self {
            car,
            state,
            held_force_n: [0.0; 4],
        }
    }

    /// The car model.
    pub fn car(&self) -> &FullCar {
        &self.car
    }

    /// The current state.
    pub fn state(&self) -> &CarState {
        &self.state
    }

    /// Outputs at t_k: the state at t_k with the force held over the previous step (step 2 of the
    /// protocol).
    pub fn outputs(&self, road_now_m: &[f64; 4]) -> PlantOutputs {
        self.car
            .outputs(&self.state, road_now_m, &self.held_force_n)
    }

    /// Integrates [t_k, t_k+1] with `force_n` held (step 5 of the protocol).
    pub fn advance(&mut self, road: &RoadWindow, force_n: &[f64; 4], dt_s: f64) {
        self.state = self.car.step(&self.state, road, force_n, dt_s);
        self.held_force_n = *force_n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_car_at_rest_on_an_uneven_road_stays_at_rest() {
        let car = FullCar::new(&VehicleParams::default());
        let road = [0.012, -0.028, -0.004, 0.019];
        let s = car.at_rest_on(&road);
        let o = car.outputs(&s, &road, &[0.0; 4]);
        assert!(o.heave_acc_m_per_s2.abs() < 1e-9, "{o:?}");
        assert!(o.pitch_acc_rad_per_s2.abs() < 1e-9 && o.roll_acc_rad_per_s2.abs() < 1e-9);
        let window = RoadWindow {
            start_m: road,
            mid_m: road,
            end_m: road,
        };
        let next = car.step(&s, &window, &[0.0; 4], 0.001);
        for i in 0..4 {
            assert!((next.wheels[i].height_m - s.wheels[i].height_m).abs() < 1e-12);
            assert!(
                next.wheels[i].height_m_per_s.abs() < 1e-9,
                "wheel {i} moves"
            );
            // Every tyre still carries load.
            assert!(o.corners[i].in_contact);
        }
        assert_eq!(car.at_rest_on(&[0.0; 4]), CarState::default());
    }

    fn flat() -> RoadWindow {
        RoadWindow::default()
    }

    #[test]
    fn static_loads_follow_the_weight_distribution() {
        let car = FullCar::new(&VehicleParams::default());
        let n = car.static_load_n();
        assert!((n[0] - 5082.77).abs() < 0.01, "{n:?}");
        assert!((n[2] - 4903.81).abs() < 0.01, "{n:?}");
        assert_eq!(n[0], n[1]);
        assert_eq!(n[2], n[3]);
    }

    #[test]
    fn a_car_at_rest_on_a_flat_road_stays_at_rest() {
        let mut plant = Plant::new(&VehicleParams::default());
        for _ in 0..5000 {
            plant.advance(&flat(), &[0.0; 4], 0.001);
        }
        assert_eq!(*plant.state(), CarState::default());
        let out = plant.outputs(&[0.0; 4]);
        assert_eq!(out.heave_acc_m_per_s2, 0.0);
    }

    #[test]
    fn free_decay_loses_energy_every_step() {
        let mut plant = Plant::new(&VehicleParams::default());
        plant.state.body.heave_m = 0.03;
        plant.state.body.pitch_rad = 0.01;
        plant.state.body.roll_rad = -0.01;
        plant.state.wheels[0].height_m_per_s = 0.5;
        let e0 = plant.car.energy_j(&plant.state, &[0.0; 4]);
        let mut last = e0;
        for _ in 0..3000 {
            plant.advance(&flat(), &[0.0; 4], 0.001);
            let e = plant.car.energy_j(&plant.state, &[0.0; 4]);
            assert!(e <= last * (1.0 + 1e-9), "energy grew from {last} to {e}");
            last = e;
        }
        assert!(last < 0.01 * e0, "after 3 s {last} J of {e0} J remain");
    }

    /// Newton's third law: the actuator force is internal. A constant force between body and
    /// wheel, with the wheels held by the tyres, moves the body up but leaves the total vertical
    /// momentum change equal to the tyre impulse; with the paper's sign (+F on both) the car would
    /// be lifted by an external 2F and the tyres would unload by F each.
    #[test]
    fn actuator_force_pushes_body_up_and_wheel_down() {
        let mut plant = Plant::new(&VehicleParams::default());
        let f = [200.0; 4];
        for _ in 0..20_000 {
            plant.advance(&flat(), &f, 0.001);
        }
        let out = plant.outputs(&[0.0; 4]);
        // Settled: the strut extends, the body rises, and the tyre load is unchanged (the force is
        // internal, the weight on the road is still the weight of the car).
        assert!(plant.state().body.heave_m > 0.0);
        assert!(
            plant.state().wheels[0].height_m < 0.0,
            "wheel must be pushed down"
        );
        for c in &out.corners {
            assert!(c.deflection_m > 0.0);
            assert!(c.tyre_load_n.abs() < 1e-6, "tyre load {}", c.tyre_load_n);
        }
        // Instantaneous response: body accelerates up by 4 F / m_s.
        let fresh = FullCar::new(&VehicleParams::default());
        let o = fresh.outputs(&CarState::default(), &[0.0; 4], &f);
        assert!((o.heave_acc_m_per_s2 - 800.0 / 1836.0).abs() < 1e-12);
    }

    #[test]
    fn lifted_wheel_has_no_negative_contact_force() {
        let car = FullCar::new(&VehicleParams::default());
        let mut s = CarState::default();
        s.wheels[2].height_m = 0.05; // far above the road: 0.05 m > static deflection of ~21 mm
        let out = car.outputs(&s, &[0.0; 4], &[0.0; 4]);
        assert!(!out.corners[2].in_contact);
        assert_eq!(out.corners[2].tyre_load_n, -car.static_load_n()[2]);
        assert!(out.corners[0].in_contact);
    }
}
