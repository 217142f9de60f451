//! The actuator role's step (see `emsus_types::protocol`): the four corners' actuators with their
//! fault schedule, from the commands and `PlantState{k}` to `ActuatorOutput{k}`; and the
//! conversions between the model's outputs and the sample.

use emsus_types::RunId;
use emsus_types::Scenario;
use emsus_types::samples::{ActuatorCorner, ActuatorOutput, PlantState};

use crate::{Actuator, CornerOutput};

/// The four corners' actuators as a task.
#[derive(Debug, Clone)]
pub struct ActuatorTask {
    actuator: Actuator,
    dt_s: f64,
    run_id: RunId,
}

impl ActuatorTask {
    /// The actuators of a validated scenario with its hardware faults, stamping `run_id`.
    pub fn new(s: &Scenario, run_id: RunId) -> Self {
        Self {
            actuator: Actuator::new(&s.actuator).with_faults(&s.fault_schedule()),
            dt_s: s.dt_s,
            run_id,
        }
    }

    /// `ActuatorOutput{k}` from the commands of step `k` (`None`: none came, zero current) and
    /// the stroke of `state`. A missing command is recorded as NaN.
    pub fn step(
        &mut self,
        k: u64,
        command_a: &[Option<f64>; 4],
        state: &PlantState,
    ) -> ActuatorOutput {
        let (s, v) = stroke(state);
        let output = self.actuator.step_at(k, command_a, &s, &v, self.dt_s);
        to_sample(
            self.run_id,
            k,
            &command_a.map(|c| c.unwrap_or(f64::NAN)),
            &output,
        )
    }
}

/// Stroke and stroke velocity of each corner (m, m/s): the suspension deflection and its rate.
pub fn stroke(state: &PlantState) -> ([f64; 4], [f64; 4]) {
    (
        state.corners.map(|c| c.deflection_m),
        state.corners.map(|c| c.deflection_m_per_s),
    )
}

/// The `ActuatorOutput{k}` sample of a step.
pub fn to_sample(
    run_id: RunId,
    step: u64,
    command_a: &[f64; 4],
    out: &[CornerOutput; 4],
) -> ActuatorOutput {
    ActuatorOutput {
        run_id,
        step,
        corners: std::array::from_fn(|i| ActuatorCorner {
            command_a: command_a[i],
            force_n: out[i].force_n,
            current_a: out[i].current_a,
            voltage_v: out[i].voltage_v,
            power_w: out[i].power_w,
            copper_w: out[i].copper_w,
            mechanical_w: out[i].mechanical_w,
            saturated: u32::from(out[i].saturated),
            health: out[i].health.code(),
        }),
    }
}
