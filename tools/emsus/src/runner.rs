//! The in-process runner: the step protocol of DESIGN.md executed in one thread, in order.
//! For step k: (1) road sample of [t_k, t_k+1]; (2) plant outputs at t_k with the force held over
//! the previous step; (3) each corner's controller; (4) the actuator; (5) the plant integrates
//! [t_k, t_k+1] with that force held. Rows are reported for k = 0 ..= steps.

use emsus_actuator::{Actuator, CornerOutput};
use emsus_bus::Scenario;
use emsus_bus::samples::{ActuatorOutput, PlantState};
use emsus_bus::scenario::ControllerKind;
use emsus_controller::{Controller, CornerMeasurement};
use emsus_plant::{Plant, PlantOutputs};
use emsus_road::Road;

/// Everything of one step that leaves the runner.
#[derive(Debug, Clone, Copy)]
pub struct StepRow {
    /// Step index.
    pub k: u64,
    /// t_k = k dt (s).
    pub t_s: f64,
    /// Plant outputs at t_k.
    pub outputs: PlantOutputs,
    /// Current commands of step k (A).
    pub command_a: [f64; 4],
    /// Actuator output held over step k.
    pub actuator: [CornerOutput; 4],
    /// Road height under each wheel at t_k (m).
    pub road_m: [f64; 4],
    /// False for the last row, which no step follows.
    pub held_over_step: bool,
}

impl StepRow {
    /// The row of step k from the two samples that describe it, as both runners build it:
    /// `PlantState{k}` and `ActuatorOutput{k}` of a run of `steps` steps of `dt_s`.
    pub fn from_samples(
        state: &PlantState,
        output: &ActuatorOutput,
        steps: u64,
        dt_s: f64,
    ) -> Self {
        let (command_a, actuator) = emsus_actuator::from_sample(output);
        Self {
            k: state.step,
            t_s: state.step as f64 * dt_s,
            outputs: PlantOutputs::from_sample(state),
            command_a,
            actuator,
            road_m: state.road_m,
            held_over_step: state.step < steps,
        }
    }
}

impl StepRow {
    /// The recorded frame of this row (the same values the logger takes from the bus).
    pub fn frame(&self) -> emsus_logger::Frame {
        let o = &self.outputs;
        emsus_logger::Frame {
            step: self.k,
            t_s: self.t_s,
            acceleration: [
                o.heave_acc_m_per_s2,
                o.pitch_acc_rad_per_s2,
                o.roll_acc_rad_per_s2,
            ],
            position: [o.heave_m, o.pitch_rad, o.roll_rad],
            deflection_m: o.corners.map(|c| c.deflection_m),
            tyre_load_n: o.corners.map(|c| c.tyre_load_n),
            command_a: self.command_a,
            current_a: self.actuator.map(|a| a.current_a),
            force_n: self.actuator.map(|a| a.force_n),
            road_m: self.road_m,
        }
    }
}

/// The parts of a run, built from a validated scenario.
pub struct Simulation<'a> {
    scenario: &'a Scenario,
    road: &'a Road,
    plant: Plant,
    controllers: [Controller; 4],
    actuator: Actuator,
    faults: Vec<emsus_bus::faults::Fault>,
}

impl<'a> Simulation<'a> {
    /// A car at rest at static equilibrium, with `kind` controllers at every corner.
    pub fn new(scenario: &'a Scenario, road: &'a Road, kind: ControllerKind) -> Self {
        let a = &scenario.actuator;
        let controller = Controller::new(
            kind,
            &scenario.controller,
            a.force_constant_n_per_a,
            a.max_current_a,
        );
        Self {
            scenario,
            road,
            // At rest on the road under the wheels at t = 0, not on a flat reference.
            plant: Plant::on_road(&scenario.vehicle, &road.window(0, scenario.dt_s).start_m),
            controllers: std::array::from_fn(|_| controller.clone()),
            actuator: Actuator::new(a).with_faults(&emsus_bus::faults::schedule(scenario)),
            faults: emsus_bus::faults::schedule(scenario),
        }
    }

    /// Runs every step, handing each row to `on_row`. Returns the number of steps integrated.
    pub fn run(mut self, mut on_row: impl FnMut(&StepRow)) -> u64 {
        let steps = self.scenario.steps();
        let dt = self.scenario.dt_s;
        // The last measurement each controller got (held over a dropped state).
        let mut measured = [None; 4];
        for k in 0..=steps {
            let window = self.road.window(k, dt);
            let outputs = self.plant.outputs(&window.start_m);
            // The same values the bus carries (its conversions are plain copies; the
            // multi-process test checks that both runners write byte-identical rows).
            let mut command_a = [0.0; 4];
            for (i, (command, c)) in command_a.iter_mut().zip(&outputs.corners).enumerate() {
                let fresh = CornerMeasurement {
                    body_acc_m_per_s2: c.body_acc_m_per_s2,
                    body_m_per_s: c.body_m_per_s,
                    deflection_m: c.deflection_m,
                    deflection_m_per_s: c.deflection_m_per_s,
                };
                let corner = emsus_bus::Corner::ALL[i];
                let m = emsus_bus::faults::held(
                    &self.faults,
                    (emsus_bus::scenario::stream::PLANT_STATE, k, corner),
                    fresh,
                    &mut measured[i],
                );
                let sent = self.controllers[i].next_current(&m, dt);
                *command = emsus_bus::faults::controller_output(
                    &self.faults,
                    corner,
                    k,
                    sent,
                    self.scenario.actuator.max_current_a,
                );
            }
            let stroke = outputs.corners.map(|c| c.deflection_m);
            let stroke_rate = outputs.corners.map(|c| c.deflection_m_per_s);
            let actuator =
                self.actuator
                    .step_at(k, &command_a.map(Some), &stroke, &stroke_rate, dt);
            let held_over_step = k < steps;
            on_row(&StepRow {
                k,
                t_s: k as f64 * dt,
                outputs,
                command_a,
                actuator,
                road_m: window.start_m,
                held_over_step,
            });
            if held_over_step {
                self.plant
                    .advance(&window, &actuator.map(|a| a.force_n), dt);
            }
        }
        steps
    }
}
