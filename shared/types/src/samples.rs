//! Samples exchanged between the parts of a run: plain data in corner order with a fixed
//! `#[repr(C)]` layout on shared memory. The bottom of the crate: it depends on nothing else in it.

/// The road heights under the four wheels (FL, FR, RL, RR) for one step [t_k, t_k+1) (m):
/// the step protocol's `RoadSample{k}`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RoadWindow {
    /// At t_k.
    pub start_m: [f64; 4],
    /// At t_k + dt / 2.
    pub mid_m: [f64; 4],
    /// At t_k + dt.
    pub end_m: [f64; 4],
}

// The fixed layouts on shared memory. iceoryx2 checks each payload's type name, size and alignment
// when a port opens a service, so every change of a layout bumps the version in its type name.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use std::fmt::Debug;

/// Run identifier stamped into every sample.
pub type RunId = u64;

/// A sample that carries its run and step.
pub trait Stamped: Copy + Debug + ZeroCopySend + 'static {
    /// Run id.
    fn run_id(&self) -> RunId;
    /// Step index.
    fn step(&self) -> u64;
    /// Every physical value is finite (a sample that is not is rejected like one of another
    /// run). Commands are exempt: the actuator checks them itself, as a driver would.
    fn finite(&self) -> bool {
        true
    }
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn run_id(&self) -> RunId {
                self.run_id
            }
            fn step(&self) -> u64 {
                self.step
            }
        }
    )*};
}

/// `RoadSample{k}`: road heights under the wheels (FL FR RL RR) over step k.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.RoadSample.v1")]
pub struct RoadSample {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// Heights at t_k (m).
    pub start_m: [f64; 4],
    /// Heights at t_k + dt/2 (m).
    pub mid_m: [f64; 4],
    /// Heights at t_k + dt (m).
    pub end_m: [f64; 4],
}

impl RoadSample {
    /// The heights as the plant uses them.
    pub fn window(&self) -> RoadWindow {
        RoadWindow {
            start_m: self.start_m,
            mid_m: self.mid_m,
            end_m: self.end_m,
        }
    }
}

/// One corner of [`PlantState`].
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.PlantCorner.v1")]
pub struct PlantCorner {
    /// Suspension deflection, body corner minus wheel (m).
    pub deflection_m: f64,
    /// Deflection rate (m/s).
    pub deflection_m_per_s: f64,
    /// Body vertical acceleration at the corner (m/s^2).
    pub body_acc_m_per_s2: f64,
    /// Body vertical velocity at the corner (m/s).
    pub body_m_per_s: f64,
    /// Dynamic tyre load (N).
    pub tyre_load_n: f64,
    /// 1 while the tyre touches the road, else 0.
    pub in_contact: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// `PlantState{k}`: the plant's outputs at t_k (with the force of step k - 1 held).
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.PlantState.v2")]
pub struct PlantState {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// Heave acceleration (m/s^2).
    pub heave_acc_m_per_s2: f64,
    /// Pitch acceleration (rad/s^2).
    pub pitch_acc_rad_per_s2: f64,
    /// Roll acceleration (rad/s^2).
    pub roll_acc_rad_per_s2: f64,
    /// Heave of the centre of gravity from static equilibrium (m).
    pub heave_m: f64,
    /// Pitch angle (rad).
    pub pitch_rad: f64,
    /// Roll angle (rad).
    pub roll_rad: f64,
    /// Per corner, FL FR RL RR.
    pub corners: [PlantCorner; 4],
    /// Road height under each wheel at t_k (m).
    pub road_m: [f64; 4],
}

/// `CurrentCommand{k, corner}`: one controller's current command for step k.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.CurrentCommand.v1")]
pub struct CurrentCommand {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// Corner index (FL 0, FR 1, RL 2, RR 3).
    pub corner: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Commanded current (A).
    pub current_a: f64,
}

/// `RoadPreview{k, corner}`: a front corner's estimate of the road under its wheel over the step
/// [t_k-1, t_k], published at step k for the rear corner behind it (the one cross-corner stream,
/// `controller.preview`). The rear meets the same road a wheelbase / v later.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.RoadPreview.v1")]
pub struct RoadPreview {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// The front corner's index (FL 0, FR 1).
    pub corner: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// The road's mean vertical velocity under the wheel over [t_k-1, t_k] (m/s).
    pub road_m_per_s: f64,
    /// The road's height under the wheel at t_k from where it was at the first step (m): the
    /// velocity summed.
    pub road_m: f64,
}

/// The most points a [`LookAhead`] frame holds per wheel track.
pub const LOOK_AHEAD_POINTS: usize = 256;

/// `LookAhead{k}`: what the look-ahead sensor hands the controllers at step k: the newest frame,
/// if one arrives at step k (`frame` 1), the road's heights it saw ahead of each front wheel at
/// the frame's capture (`frame_step`), at `near_m + i spacing_m`, i < `points`. A frame lost has
/// `frame` 0. Before its sample of step 0 the sensor sends the frames it took before the run (the
/// car was driving; `frame` 2, stamped step 0).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.LookAhead.v1")]
pub struct LookAhead {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// The step at which the frame was captured (or would have been, when it was lost); before
    /// 0 for a frame of the stretch before the run ([`LookAhead::frame`] 2).
    pub frame_step: i64,
    /// 1 when the sample holds a frame, 2 a frame from before the run, 0 none (lost).
    pub frame: u32,
    /// Points per track.
    pub points: u32,
    /// Distance of the first point ahead of the front wheel (m).
    pub near_m: f64,
    /// Distance between points (m).
    pub spacing_m: f64,
    /// Heights (m) of the left track's points (FL's), then the right's (FR's).
    pub heights_m: [[f64; LOOK_AHEAD_POINTS]; 2],
}

impl Default for LookAhead {
    fn default() -> Self {
        Self {
            run_id: 0,
            step: 0,
            frame_step: 0,
            frame: 0,
            points: 0,
            near_m: 0.0,
            spacing_m: 0.0,
            heights_m: [[0.0; LOOK_AHEAD_POINTS]; 2],
        }
    }
}

impl LookAhead {
    /// [`Self::frame`]: no frame (lost).
    pub const NONE: u32 = 0;
    /// [`Self::frame`]: a frame.
    pub const FRAME: u32 = 1;
    /// [`Self::frame`]: a frame taken before the run.
    pub const BEFORE: u32 = 2;

    /// Whether it holds a frame.
    pub fn has_frame(&self) -> bool {
        self.frame != Self::NONE
    }

    /// The heights of the track of front corner `track` (0 left, 1 right).
    pub fn track_m(&self, track: usize) -> &[f64] {
        &self.heights_m[track][..(self.points as usize).min(LOOK_AHEAD_POINTS)]
    }
}

/// A role's progress on its blackboard entry (see the bus's `Progress`): how many steps of
/// the run it has done (a controller answered, the actuator put out).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.StepsDone.v1")]
pub struct StepsDone {
    /// Run id (0 before the role's first step).
    pub run_id: RunId,
    /// Steps done: the last step done + 1.
    pub steps: u64,
}

/// One corner of [`ActuatorOutput`].
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.ActuatorCorner.v2")]
pub struct ActuatorCorner {
    /// The command it acted on (A).
    pub command_a: f64,
    /// Force held over the step, on the body (N).
    pub force_n: f64,
    /// Mean actual current (A).
    pub current_a: f64,
    /// Coil voltage (V).
    pub voltage_v: f64,
    /// Electrical power drawn (W).
    pub power_w: f64,
    /// Copper loss (W).
    pub copper_w: f64,
    /// Mechanical power (W).
    pub mechanical_w: f64,
    /// 1 when the command was at the current limit.
    pub saturated: u32,
    /// Health code, of a [`crate::Health`] (0 healthy).
    pub health: u32,
}

/// `ActuatorOutput{k}`: what the four actuators do over step k.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.ActuatorOutput.v2")]
pub struct ActuatorOutput {
    /// Run id.
    pub run_id: RunId,
    /// Step k.
    pub step: u64,
    /// Per corner, FL FR RL RR.
    pub corners: [ActuatorCorner; 4],
}

/// What a role reports to the supervisor.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.RoleStatus.v4")]
pub struct RoleStatus {
    /// Run id.
    pub run_id: RunId,
    /// Last step handled.
    pub step: u64,
    /// [`crate::Role::code`] of the sender.
    pub role: u32,
    /// A [`RoleState`] as u32.
    pub state: u32,
    /// Samples rejected for a wrong run id or step.
    pub rejected: u64,
    /// Steps that missed their real-time deadline (plant, `--realtime`).
    pub deadline_misses: u64,
    /// 99th percentile of the step latency (ns, plant, `--realtime`).
    pub latency_p99_ns: u64,
    /// Largest step latency (ns, plant, `--realtime`).
    pub latency_max_ns: u64,
    /// Samples the role could not keep (logger, `--realtime`, when its writer fell behind).
    pub dropped: u64,
    /// Steps the role handled (the logger: frames it recorded).
    pub handled: u64,
    /// From the start to the role's last step, by its own clock (ns; the plant).
    pub stepping_ns: u64,
    /// [`crate::Scenario::fingerprint`] of the scenario the role steps.
    pub scenario_hash: u64,
    /// [`crate::version::CODE`] of the role's emsus.
    pub version: u64,
}

/// States in [`RoleStatus::state`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RoleState {
    /// Ports open, waiting for the start.
    Ready = 1,
    /// Finished every step.
    Done = 2,
    /// Still making what it needs before it can be ready (the road synthesising a long random
    /// road); `handled` is the part done, in thousandths.
    Preparing = 3,
}

/// Supervisor commands.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("emsus.Control.v2")]
pub struct Control {
    /// Run id.
    pub run_id: RunId,
    /// Unused, 0.
    pub step: u64,
    /// A [`ControlCommand`] as u32.
    pub command: u32,
    /// Reserved, 0.
    pub reserved: u32,
    /// Wall-clock start of step 0 for `--realtime`, as nanoseconds after the Unix epoch; 0 for
    /// as fast as possible.
    pub realtime_start_ns: u64,
    /// [`crate::Scenario::fingerprint`] of the run's scenario.
    pub scenario_hash: u64,
    /// [`crate::version::CODE`] of the supervisor's emsus.
    pub version: u64,
}

/// Commands in [`Control::command`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlCommand {
    /// Every role is ready: start stepping.
    Start = 1,
    /// Every sample of the run has been consumed: exit.
    Finish = 2,
    /// A role steps another scenario or is another emsus version: the run does not start.
    Refuse = 3,
}

macro_rules! stamped_finite {
    ($($t:ty => $values:expr),* $(,)?) => {$(
        impl Stamped for $t {
            fn run_id(&self) -> RunId {
                self.run_id
            }
            fn step(&self) -> u64 {
                self.step
            }
            fn finite(&self) -> bool {
                let values: &dyn Fn(&$t) -> bool = &$values;
                values(self)
            }
        }
    )*};
}

fn all_finite<'a>(xs: impl IntoIterator<Item = &'a f64>) -> bool {
    xs.into_iter().all(|x| x.is_finite())
}

stamped!(CurrentCommand, RoleStatus, Control);

stamped_finite!(
    RoadSample => |s: &RoadSample| all_finite(s.start_m.iter().chain(&s.mid_m).chain(&s.end_m)),
    PlantState => |s: &PlantState| {
        all_finite(&[
            s.heave_acc_m_per_s2,
            s.pitch_acc_rad_per_s2,
            s.roll_acc_rad_per_s2,
            s.heave_m,
            s.pitch_rad,
            s.roll_rad,
        ]) && all_finite(&s.road_m)
            && s.corners.iter().all(|c| {
                all_finite(&[
                    c.deflection_m,
                    c.deflection_m_per_s,
                    c.body_acc_m_per_s2,
                    c.body_m_per_s,
                    c.tyre_load_n,
                ])
            })
    },
    RoadPreview => |s: &RoadPreview| all_finite(&[s.road_m_per_s, s.road_m]),
    LookAhead => |s: &LookAhead| s.frame == LookAhead::NONE
        || (all_finite(&[s.near_m, s.spacing_m]) && all_finite(s.track_m(0).iter().chain(s.track_m(1)))),
    // The command it acted on may be NaN (none came); what it did must be finite.
    ActuatorOutput => |s: &ActuatorOutput| s
        .corners
        .iter()
        .all(|c| all_finite(&[c.force_n, c.current_a, c.voltage_v, c.power_w])),
);
