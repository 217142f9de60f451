//! The car in 3D: the body as a box moving with heave, pitch and roll, four wheels with their own
//! travel, the road of each track as a strip ahead of and behind the car, each actuator's force as
//! an arrow at its strut (coloured by sign, scaled to the force at the current limit), and a wheel
//! off the road in another colour.
//!
//! The car stays at the origin (x forward, y left, z up) and the road moves under it, so that the
//! view plays without a camera to follow. Vertical motion is drawn [`CarView::exaggeration`] times
//! its size. Drawn every [`CarView::every_steps`] steps, each pose a little after its step: the
//! strips show the road [`AHEAD_M`] ahead of the front wheels, and the recorder only knows the
//! road once the wheels reach it, so a pose waits until the front wheels are that far on.
//!
//! The strips are most of what the view would cost, so they are not drawn anew with every pose:
//! a strip [`STRIP_REFRESH_M`] longer ahead is drawn once per that much travel, and each pose only
//! moves it back under the car (a translation of the `road` entity).

use std::collections::VecDeque;

use emsus_types::scenario::Scenario;

use crate::series::{Frame, series};

mod emit;
mod sensed;

pub use emit::{log_static, send};

/// Road shown ahead of the front axle (m).
pub const AHEAD_M: f64 = 1.5;
/// Road shown behind the rear axle (m).
pub const BEHIND_M: f64 = 1.5;
/// Spacing of the road strips' points (m).
pub const STRIP_SPACING_M: f64 = 0.1;
/// Travel between two drawings of the road strips (m).
pub const STRIP_REFRESH_M: f64 = 1.0;
/// Wheel radius as drawn (m).
pub const WHEEL_RADIUS_M: f64 = 0.3;
/// Arrow length of a force at the current limit (m).
pub const ARROW_AT_LIMIT_M: f64 = 0.5;
/// Height of the strut tops (body corners) at rest, as drawn (m).
const STRUT_TOP_M: f64 = 0.7;
/// The body box: overhang beyond each axle, height and its centre above the strut tops (m).
const OVERHANG_M: f64 = 0.6;
const BODY_HALF_HEIGHT_M: f64 = 0.2;
const WHEEL_WIDTH_M: f64 = 0.2;
/// Space between two cars side by side (m).
const BETWEEN_CARS_M: f64 = 1.0;

/// Colours: a wheel on the road, a wheel off it, the road, a force up on the body and a
/// force down on it, the body of the active car and of the passive one.
pub const WHEEL_ON_ROAD: [u8; 3] = [60, 60, 60];
/// A wheel whose tyre has left the road.
pub const WHEEL_LIFTED: [u8; 3] = [230, 30, 30];
const ROAD: [u8; 3] = [150, 110, 70];
/// An actuator force pushing the body up.
pub const FORCE_UP: [u8; 3] = [0, 170, 80];
/// An actuator force pulling the body down.
pub const FORCE_DOWN: [u8; 3] = [200, 0, 170];
/// The points a look-ahead sensor saw.
pub const SENSED: [u8; 3] = [0, 150, 230];
/// Slate, unlike any colour that means something in the scene (a lifted wheel is red).
const BODY: [u8; 3] = [95, 115, 150];
const BODY_PASSIVE: [u8; 3] = [170, 170, 170];

/// Entity paths below a run's prefix.
pub const CAR: &str = "car";

/// How the car is drawn: its geometry from the scenario and the view's settings (`[view]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarView {
    /// Centre of gravity to front axle and to rear axle (m).
    pub cg_to_front_m: f64,
    /// Centre of gravity to rear axle (m).
    pub cg_to_rear_m: f64,
    /// Half track, front and rear (m).
    pub half_track_m: [f64; 2],
    /// Forward speed (m/s).
    pub speed_m_per_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// The actuator force at the current limit (N): an arrow of [`ARROW_AT_LIMIT_M`].
    pub force_at_limit_n: f64,
    /// Draw every this many steps.
    pub every_steps: u64,
    /// Vertical motion drawn this many times its size.
    pub exaggeration: f64,
    /// Road shown ahead of the front axle (m): [`AHEAD_M`], or beyond a look-ahead sensor's
    /// range ([`CarView::seeing`]).
    pub ahead_m: f64,
}

impl CarView {
    /// The view of the scenario's car, `None` when `view.car` is off.
    pub fn of(s: &Scenario) -> Option<Self> {
        let v = &s.vehicle;
        s.view.car.then(|| Self {
            cg_to_front_m: v.cg_to_front_m,
            cg_to_rear_m: v.cg_to_rear_m,
            half_track_m: [v.half_track_front_m, v.half_track_rear_m],
            speed_m_per_s: s.speed_m_per_s(),
            dt_s: s.dt_s,
            force_at_limit_n: s.actuator.force_constant_n_per_a * s.actuator.max_current_a,
            every_steps: s.view.every_steps.max(1),
            exaggeration: s.view.exaggeration,
            ahead_m: AHEAD_M,
        })
    }

    /// The view of a car whose look-ahead sensor sees `far_m` ahead of its front wheels: the road
    /// strip shown that far ahead too (and the poses that much later), beside what it sensed.
    pub fn seeing(self, far_m: f64) -> Self {
        Self {
            ahead_m: AHEAD_M.max(far_m + 0.5),
            ..self
        }
    }

    /// The distance between two cars drawn side by side (m).
    pub(super) fn car_spacing_m(&self) -> f64 {
        2.0 * self.half_track_m[0].max(self.half_track_m[1]) + WHEEL_WIDTH_M + BETWEEN_CARS_M
    }

    /// The 3D view's title, with the exaggeration it is drawn with.
    pub fn title(&self) -> String {
        format!("Car in 3D, motion x{}", self.exaggeration)
    }

    /// Road travelled per step (m).
    fn step_m(&self) -> f64 {
        (self.speed_m_per_s * self.dt_s).max(1e-9)
    }

    /// Steps a pose waits for the road ahead of it.
    fn delay_steps(&self) -> u64 {
        ((self.ahead_m + STRIP_REFRESH_M) / self.step_m()).ceil() as u64
    }

    /// Steps of road kept: from the rear strip's end to the front strip's end.
    fn history_steps(&self) -> usize {
        let span = BEHIND_M
            + self.cg_to_rear_m
            + self.cg_to_front_m
            + 2.0 * (self.ahead_m + STRIP_REFRESH_M);
        (span / self.step_m()).ceil() as usize + 1
    }

    /// x of corner `i` (FL FR RL RR) from the centre of gravity (m).
    fn x_m(&self, i: usize) -> f64 {
        if i < 2 {
            self.cg_to_front_m
        } else {
            -self.cg_to_rear_m
        }
    }

    /// y of corner `i` (left positive) (m).
    pub(super) fn y_m(&self, i: usize) -> f64 {
        let t = self.half_track_m[i / 2];
        if i.is_multiple_of(2) { t } else { -t }
    }
}

/// What a pose needs of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Step.
    pub step: u64,
    /// Sim time (s).
    pub t_s: f64,
    /// Heave (m), pitch and roll (rad), signs as the plant's.
    pub heave_m: f64,
    /// Pitch (rad): positive lowers the front.
    pub pitch_rad: f64,
    /// Roll (rad): positive raises the left.
    pub roll_rad: f64,
    /// Deflection per corner (m).
    pub deflection_m: [f64; 4],
    /// Actuator force on the body per corner (N).
    pub force_n: [f64; 4],
    /// Road height under each wheel (m).
    pub road_m: [f64; 4],
    /// Tyre on the road per corner.
    pub contact: [bool; 4],
}

/// Where in [`Frame::values`] a pose's values are.
#[derive(Debug, Clone)]
struct Columns {
    heave: usize,
    pitch: usize,
    roll: usize,
    deflection: [usize; 4],
    force: [usize; 4],
    road: [usize; 4],
}

impl Columns {
    fn new() -> Self {
        let s = series();
        let at = |csv: &str| s.iter().position(|x| x.csv == csv).unwrap_or(0);
        let corners = |q: &str| {
            let c = ["fl", "fr", "rl", "rr"];
            std::array::from_fn(|i| at(&format!("{q}_{}", c[i])))
        };
        Self {
            heave: at("heave"),
            pitch: at("pitch"),
            roll: at("roll"),
            deflection: corners("defl"),
            force: corners("force"),
            road: corners("road"),
        }
    }

    fn pose(&self, f: &Frame) -> Pose {
        let v = &f.values;
        Pose {
            step: f.step,
            t_s: f.t_s,
            heave_m: v[self.heave],
            pitch_rad: v[self.pitch],
            roll_rad: v[self.roll],
            deflection_m: self.deflection.map(|i| v[i]),
            force_n: self.force.map(|i| v[i]),
            road_m: self.road.map(|i| v[i]),
            contact: f.contact,
        }
    }
}

/// The shapes of one pose, in f32 as Rerun takes them.
#[derive(Debug, Clone, PartialEq)]
pub struct Shapes {
    /// Body box: centre.
    pub body_centre: [f32; 3],
    /// Rotation of the body box (x, y, z, w).
    pub body_rotation: [f32; 4],
    /// Wheel centres.
    pub wheels: [[f32; 3]; 4],
    /// Wheel colours.
    pub wheel_colours: [[u8; 3]; 4],
    /// Strut tops (body corners): the arrows' origins.
    pub struts: [[f32; 3]; 4],
    /// Force arrows.
    pub arrows: [[f32; 3]; 4],
    /// Arrow colours.
    pub arrow_colours: [[u8; 3]; 4],
    /// Road strips, left track and right track, when drawn anew with this pose.
    pub road: Option<[Vec<[f32; 3]>; 2]>,
    /// How far back (x) the last strips drawn have moved since (m).
    pub road_shift_m: f32,
}

/// Draws the poses of one run.
#[derive(Debug, Clone)]
pub struct Scene {
    view: CarView,
    columns: Columns,
    /// y of this car (m): cars side by side in a comparison.
    offset_y_m: f64,
    /// Road under the four wheels, by step from `first_step`.
    roads: VecDeque<[f64; 4]>,
    first_step: u64,
    /// Poses waiting for the road ahead.
    waiting: VecDeque<Pose>,
    /// The step the strips were last drawn at.
    strips_at: Option<u64>,
    /// [`CarView::history_steps`] and [`CarView::delay_steps`], computed once.
    history: usize,
    delay: u64,
}

impl Scene {
    /// The scene of car `index` of a recording (side by side in y).
    pub fn new(view: CarView, index: usize) -> Self {
        Self {
            view,
            columns: Columns::new(),
            offset_y_m: index as f64 * view.car_spacing_m(),
            roads: VecDeque::with_capacity(view.history_steps() + 1),
            first_step: 0,
            waiting: VecDeque::new(),
            strips_at: None,
            history: view.history_steps(),
            delay: view.delay_steps(),
        }
    }

    /// The view this scene draws with.
    pub fn view(&self) -> &CarView {
        &self.view
    }

    /// Takes the frame of a step; returns the poses now ready to draw with their shapes.
    pub fn push(&mut self, f: &Frame) -> Vec<(Pose, Shapes)> {
        let pose = self.columns.pose(f);
        // A gap (frames dropped in a real-time run): the road before it is not known.
        if self.first_step + self.roads.len() as u64 != f.step {
            self.roads.clear();
            self.first_step = f.step;
        }
        self.roads.push_back(pose.road_m);
        while self.roads.len() > self.history {
            self.roads.pop_front();
            self.first_step += 1;
        }
        if f.step.is_multiple_of(self.view.every_steps) {
            self.waiting.push_back(pose);
        }
        let delay = self.delay;
        let mut ready = Vec::new();
        while self
            .waiting
            .front()
            .is_some_and(|p| p.step + delay <= f.step)
        {
            if let Some(p) = self.waiting.pop_front() {
                let shapes = self.shapes(&p);
                ready.push((p, shapes));
            }
        }
        ready
    }

    /// The poses still waiting (at the end of the run), drawn with the road known so far.
    pub fn finish(&mut self) -> Vec<(Pose, Shapes)> {
        let waiting: Vec<Pose> = self.waiting.drain(..).collect();
        waiting
            .into_iter()
            .map(|p| {
                let shapes = self.shapes(&p);
                (p, shapes)
            })
            .collect()
    }

    /// The road height of corner `i` at step `k`, if known.
    fn road_at(&self, k: i64, i: usize) -> Option<f64> {
        let at = k - self.first_step as i64;
        usize::try_from(at)
            .ok()
            .and_then(|at| self.roads.get(at))
            .map(|r| r[i])
    }

    /// The road of track `side` (0 left, 1 right) at `x` from the centre of gravity when the car
    /// was at step `k`: under the front wheel at one step, under the rear at another.
    fn road_under(&self, k: u64, side: usize, x: f64) -> Option<f64> {
        let v = &self.view;
        let steps = |from: f64| (from / v.step_m()).round() as i64;
        let front = k as i64 + steps(x - v.cg_to_front_m);
        let rear = k as i64 + steps(x + v.cg_to_rear_m);
        self.road_at(front, side)
            .or_else(|| self.road_at(rear, 2 + side))
    }

    /// The shapes of pose `p`, the poses taken in step order.
    pub fn shapes(&mut self, p: &Pose) -> Shapes {
        let v = &self.view;
        let e = v.exaggeration;
        let y0 = self.offset_y_m;
        // Angles as drawn: the corners' heights are `e` times theirs.
        let pitch = emsus_math::atan(e * emsus_math::tan(p.pitch_rad));
        let roll = emsus_math::atan(e * emsus_math::tan(p.roll_rad));
        // Pitch positive lowers the front: about +y; roll positive raises the left: about +x.
        let q = quat_mul(
            axis_quat([0.0, 1.0, 0.0], pitch),
            axis_quat([1.0, 0.0, 0.0], roll),
        );
        let cg = [0.0, y0, STRUT_TOP_M + e * p.heave_m];
        let offset = [
            (v.cg_to_front_m - v.cg_to_rear_m) / 2.0,
            0.0,
            BODY_HALF_HEIGHT_M,
        ];
        let body = add(cg, rotate(q, offset));
        let mut wheels = [[0.0f32; 3]; 4];
        let mut struts = [[0.0f32; 3]; 4];
        let mut arrows = [[0.0f32; 3]; 4];
        let mut arrow_colours = [FORCE_UP; 4];
        let mut wheel_colours = [WHEEL_ON_ROAD; 4];
        for i in 0..4 {
            let (x, y) = (v.x_m(i), v.y_m(i));
            // The plant's corner height (x_b - a theta + t phi), the wheel below by the deflection.
            let lever = if i < 2 {
                -v.cg_to_front_m
            } else {
                v.cg_to_rear_m
            };
            let corner = p.heave_m + lever * p.pitch_rad + y * p.roll_rad;
            let wheel = corner - p.deflection_m[i];
            struts[i] = f32x3(add(cg, rotate(q, [x, y, 0.0])));
            wheels[i] = f32x3([x, y0 + y, WHEEL_RADIUS_M + e * wheel]);
            let share = if v.force_at_limit_n > 0.0 {
                p.force_n[i] / v.force_at_limit_n
            } else {
                0.0
            };
            arrows[i] = f32x3([0.0, 0.0, ARROW_AT_LIMIT_M * share]);
            if p.force_n[i] < 0.0 {
                arrow_colours[i] = FORCE_DOWN;
            }
            if !p.contact[i] {
                wheel_colours[i] = WHEEL_LIFTED;
            }
        }
        let moved = |since: u64| p.step.saturating_sub(since) as f64 * v.step_m();
        let since = self
            .strips_at
            .filter(|&k| moved(k) < STRIP_REFRESH_M - 1e-9);
        let road = since.is_none().then(|| {
            let from = -v.cg_to_rear_m - BEHIND_M;
            let to = v.cg_to_front_m + v.ahead_m + STRIP_REFRESH_M;
            let points = ((to - from) / STRIP_SPACING_M).round() as usize + 1;
            [0, 1].map(|side| {
                let y = y0 + v.y_m(side);
                (0..points)
                    .filter_map(|j| {
                        let x = from + j as f64 * STRIP_SPACING_M;
                        self.road_under(p.step, side, x)
                            .map(|h| f32x3([x, y, e * h]))
                    })
                    .collect()
            })
        });
        if road.is_some() {
            self.strips_at = Some(p.step);
        }
        let road_shift_m = -since.map_or(0.0, moved) as f32;
        Shapes {
            body_centre: f32x3(body),
            body_rotation: q.map(|c| c as f32),
            wheels,
            wheel_colours,
            struts,
            arrows,
            arrow_colours,
            road,
            road_shift_m,
        }
    }
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    v.map(|c| c as f32)
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// The quaternion (x, y, z, w) of a rotation by `angle` about the unit `axis`.
fn axis_quat(axis: [f64; 3], angle: f64) -> [f64; 4] {
    let (s, c) = emsus_math::sin_cos(angle / 2.0);
    [axis[0] * s, axis[1] * s, axis[2] * s, c]
}

/// The Hamilton product a b of quaternions (x, y, z, w): rotation b first, then a.
fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// `v` rotated by the unit quaternion `q`.
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [x, y, z, w] = q;
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    // v + 2 w (u x v) + 2 u x (u x v)
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [
        v[0] + w * t[0] + ut[0],
        v[1] + w * t[1] + ut[1],
        v[2] + w * t[2] + ut[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> CarView {
        CarView {
            cg_to_front_m: 1.2,
            cg_to_rear_m: 1.4,
            half_track_m: [0.75, 0.75],
            speed_m_per_s: 5.0,
            dt_s: 0.001,
            force_at_limit_n: 900.0,
            ahead_m: AHEAD_M,
            every_steps: 10,
            exaggeration: 1.0,
        }
    }

    fn frame(step: u64, pose: impl Fn(&mut Pose)) -> Frame {
        let c = Columns::new();
        let mut values = [0.0; crate::series::SERIES];
        let mut p = Pose {
            step,
            t_s: step as f64 * 0.001,
            heave_m: 0.0,
            pitch_rad: 0.0,
            roll_rad: 0.0,
            deflection_m: [0.0; 4],
            force_n: [0.0; 4],
            road_m: [0.0; 4],
            contact: [true; 4],
        };
        pose(&mut p);
        values[c.heave] = p.heave_m;
        values[c.pitch] = p.pitch_rad;
        values[c.roll] = p.roll_rad;
        for i in 0..4 {
            values[c.deflection[i]] = p.deflection_m[i];
            values[c.force[i]] = p.force_n[i];
            values[c.road[i]] = p.road_m[i];
        }
        Frame {
            step,
            t_s: p.t_s,
            values,
            contact: p.contact,
        }
    }

    #[test]
    fn the_strut_tops_move_as_the_plants_corner_equations() {
        let mut scene = Scene::new(
            CarView {
                exaggeration: 3.0,
                ..view()
            },
            0,
        );
        let f = frame(0, |p| {
            p.heave_m = 0.01;
            p.pitch_rad = 0.004;
            p.roll_rad = -0.003;
            p.deflection_m = [0.02, -0.01, 0.0, 0.005];
        });
        let p = Columns::new().pose(&f);
        let s = scene.shapes(&p);
        let v = *scene.view();
        let at_rest = Scene::new(
            CarView {
                exaggeration: 3.0,
                ..view()
            },
            0,
        )
        .shapes(&Columns::new().pose(&frame(0, |_| {})));
        for i in 0..4 {
            let lever = if i < 2 {
                -v.cg_to_front_m
            } else {
                v.cg_to_rear_m
            };
            let corner = 0.01 + lever * 0.004 + v.y_m(i) * -0.003;
            let dz = f64::from(s.struts[i][2] - at_rest.struts[i][2]);
            // Drawn e times its size; the small-angle corner equation to 1e-5 of the travel.
            assert!(
                (dz - 3.0 * corner).abs() < 1e-5,
                "corner {i}: {dz} vs {}",
                3.0 * corner
            );
            let wheel = f64::from(s.wheels[i][2] - at_rest.wheels[i][2]);
            let expected = 3.0 * (corner - p.deflection_m[i]);
            assert!(
                (wheel - expected).abs() < 1e-6,
                "wheel {i}: {wheel} vs {expected}"
            );
        }
        // Positive pitch lowers the front; negative roll lowers the left.
        assert!(s.struts[0][2] < s.struts[2][2]);
        assert!(s.struts[0][2] < s.struts[1][2]);
    }

    #[test]
    fn force_arrows_are_scaled_to_the_limit_and_coloured_by_sign_and_a_lifted_wheel_is_red() {
        let mut scene = Scene::new(view(), 0);
        let p = Columns::new().pose(&frame(0, |p| {
            p.force_n = [900.0, -450.0, 0.0, 90.0];
            p.contact = [true, false, true, true];
        }));
        let s = scene.shapes(&p);
        let lengths: Vec<f32> = s.arrows.iter().map(|a| a[2]).collect();
        let want = [0.5f32, -0.25, 0.0, 0.05];
        for (l, w) in lengths.iter().zip(want) {
            assert!((l - w).abs() < 1e-6, "{lengths:?}");
        }
        assert_eq!(s.arrow_colours[0], FORCE_UP);
        assert_eq!(s.arrow_colours[1], FORCE_DOWN);
        assert_eq!(s.wheel_colours[1], WHEEL_LIFTED);
        assert_eq!(s.wheel_colours[0], WHEEL_ON_ROAD);
    }

    #[test]
    fn the_road_strip_holds_the_road_ahead_and_behind_where_the_wheels_met_it() {
        // A ramp under the front wheels: road(s) = 0.01 s at front distance s = v t; the rear
        // wheels see it a wheelbase later.
        let v = view();
        let wheelbase = v.cg_to_front_m + v.cg_to_rear_m;
        let road = |s: f64| if s >= 0.0 { 0.01 * s } else { 0.0 };
        let mut scene = Scene::new(v, 0);
        let mut drawn = Vec::new();
        for k in 0..3000u64 {
            let s = k as f64 * v.speed_m_per_s * v.dt_s;
            let f = frame(k, |p| {
                p.road_m = [road(s), road(s), road(s - wheelbase), road(s - wheelbase)];
            });
            drawn.extend(scene.push(&f));
        }
        let ready = drawn.len();
        drawn.extend(scene.finish());
        // Every 10th step drawn once, in order; those of the last 2.5 m wait for the end.
        assert_eq!(drawn.len(), 300);
        assert!(drawn.windows(2).all(|w| w[0].0.step + 10 == w[1].0.step));
        let wait = (AHEAD_M + STRIP_REFRESH_M) / 0.005;
        assert_eq!(ready, 300 - (wait / 10.0).ceil() as usize);
        // The strips are drawn once per metre (every 20th pose) and moved back with the others.
        let fresh: Vec<u64> = drawn
            .iter()
            .filter(|(_, s)| s.road.is_some())
            .map(|(p, _)| p.step)
            .collect();
        assert_eq!(fresh, (0..3000).step_by(200).collect::<Vec<_>>());
        // From step 1000 (once the car is 5 m on), at every pose the road shown at x (a strip
        // point moved back) is the road at front + x - a, from behind the rear wheels to
        // ahead of the front ones.
        let mut strips = None;
        for (p, s) in &drawn {
            if let Some(r) = &s.road {
                strips = Some(r.clone());
            }
            if p.step < 1000 || p.step > 2600 {
                continue;
            }
            let front = p.step as f64 * 0.005;
            let shift = f64::from(s.road_shift_m);
            let moved = (p.step % 200) as f64 * 0.005;
            assert!((shift + moved).abs() < 1e-6, "step {}: {shift}", p.step);
            for strip in strips.iter().flatten() {
                let first = f64::from(strip[0][0]) + shift;
                let last = f64::from(strip[strip.len() - 1][0]) + shift;
                assert!(first <= -v.cg_to_rear_m - BEHIND_M + 1e-6, "{first}");
                assert!(last >= v.cg_to_front_m + AHEAD_M - 1e-6, "{last}");
                for q in strip {
                    let x = f64::from(q[0]) + shift;
                    let want = road(front + x - v.cg_to_front_m);
                    assert!(
                        (f64::from(q[2]) - want).abs() < 1e-4,
                        "step {} x {x}: {} vs {want}",
                        p.step,
                        q[2]
                    );
                }
            }
        }
        // The left strip at y = +half track, the right at -.
        let r = strips.expect("strips");
        assert!(r[0][0][1] > 0.0 && r[1][0][1] < 0.0);
    }

    #[test]
    fn the_second_car_of_a_comparison_stands_beside_the_first() {
        let p = Columns::new().pose(&frame(0, |_| {}));
        let a = Scene::new(view(), 0).shapes(&p);
        let b = Scene::new(view(), 1).shapes(&p);
        let gap = b.wheels[1][1] - a.wheels[0][1];
        assert!(gap > 0.5, "{gap}");
    }

    #[test]
    fn quaternions_rotate_as_stated() {
        let q = axis_quat([0.0, 1.0, 0.0], 0.1);
        let r = rotate(q, [1.0, 0.0, 0.0]);
        assert!((r[2] + emsus_math::sin(0.1)).abs() < 1e-12, "{r:?}");
        let q = quat_mul(
            axis_quat([0.0, 0.0, 1.0], 0.3),
            axis_quat([0.0, 0.0, 1.0], 0.2),
        );
        let r = rotate(q, [1.0, 0.0, 0.0]);
        assert!((r[1] - emsus_math::sin(0.5)).abs() < 1e-12, "{r:?}");
    }
}
