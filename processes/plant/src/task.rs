//! The plant role's step (see `emsus_types::protocol`): the car with its state, in two halves of
//! the step, `PlantState{k}` from `RoadSample{k}` and the integration with `ActuatorOutput{k}`.

use emsus_types::Health;
use emsus_types::RunId;
use emsus_types::samples::{ActuatorCorner, ActuatorOutput, PlantState, RoadSample};
use emsus_types::scenario::VehicleParams;

use crate::Plant;

/// The plant as a task.
#[derive(Debug, Clone)]
pub struct PlantTask {
    params: VehicleParams,
    /// The car, from the first road sample on (at rest on the road under its wheels).
    plant: Option<Plant>,
    steps: u64,
    dt_s: f64,
    run_id: RunId,
}

impl PlantTask {
    /// The car of `params` for `steps` steps of `dt_s`, stamping `run_id`.
    pub fn new(params: &VehicleParams, steps: u64, dt_s: f64, run_id: RunId) -> Self {
        Self {
            params: params.clone(),
            plant: None,
            steps,
            dt_s,
            run_id,
        }
    }

    /// `PlantState{k}` (step 2): the outputs at t_k with the force held over the previous step;
    /// the first one puts the car at rest on the road under its wheels.
    pub fn state(&mut self, road: &RoadSample) -> PlantState {
        let plant = self
            .plant
            .get_or_insert_with(|| Plant::on_road(&self.params, &road.start_m));
        plant
            .outputs(&road.start_m)
            .to_sample(self.run_id, road.step, &road.start_m)
    }

    /// Integrates [t_k, t_k+1] with the force of `output` held (step 5); nothing after the last
    /// step.
    pub fn integrate(&mut self, road: &RoadSample, output: &ActuatorOutput) {
        if let Some(plant) = self.plant.as_mut()
            && road.step < self.steps
        {
            plant.advance(
                &road.window(),
                &output.corners.map(|c| c.force_n),
                self.dt_s,
            );
        }
    }

    /// The step (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The output of a lost actuator at `step`: no command taken, no current, no force.
    pub fn lost_actuator(&self, step: u64) -> ActuatorOutput {
        ActuatorOutput {
            run_id: self.run_id,
            step,
            corners: [ActuatorCorner {
                command_a: f64::NAN,
                health: Health::ActuatorLost.code(),
                ..ActuatorCorner::default()
            }; 4],
        }
    }
}
