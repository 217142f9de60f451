//! The in-process runner: the step protocol (`emsus_types::protocol`) in one thread, a loop over the
//! role tasks in protocol order. Rows are reported for k = 0 ..= steps.

use std::sync::atomic::{AtomicBool, Ordering};

use emsus_actuator::ActuatorTask;
use emsus_controller::{ControllerError, ControllerTask, PreviewCounts};
use emsus_plant::PlantTask;
use emsus_road::{Road, RoadTask};
use emsus_types::columns::StepRow;
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, Scenario};

/// The run id stamped into the samples of an in-process run (nothing else reads them).
const IN_PROCESS_RUN: u64 = 0;

/// A controller's failure: the step and why.
pub type Failure = (u64, String);

/// The tasks of a run, built from a validated scenario.
pub struct Simulation<'a> {
    steps: u64,
    dt_s: f64,
    road: RoadTask<'a>,
    plant: PlantTask,
    controllers: [ControllerTask; 4],
    actuator: ActuatorTask,
}

impl<'a> Simulation<'a> {
    /// A car at rest at static equilibrium, with the scenario's controllers, or `kind` at every
    /// corner; an error when a corner's controller is not built in (a Python one).
    pub fn new(
        scenario: &'a Scenario,
        road: &'a Road,
        kind: Option<ControllerKind>,
    ) -> Result<Self, ControllerError> {
        let (steps, dt_s) = (scenario.steps(), scenario.dt_s);
        // The oracle reads the road ahead as well (it is not realisable anyway).
        let [fl, fr, rl, rr] = Corner::ALL.map(|c| {
            ControllerTask::new(c, kind, scenario, IN_PROCESS_RUN)
                .map(|t| t.with_road_ahead(|t| road.heights_m(t), scenario))
        });
        Ok(Self {
            steps,
            dt_s,
            road: RoadTask::new(road, dt_s, IN_PROCESS_RUN),
            plant: PlantTask::new(&scenario.vehicle, steps, dt_s, IN_PROCESS_RUN),
            controllers: [fl?, fr?, rl?, rr?],
            actuator: ActuatorTask::new(scenario, IN_PROCESS_RUN),
        })
    }

    /// Runs every step, handing each row to `on_row`, until the last step or until `stop` is set
    /// (looked at before every step: Ctrl-C). Returns the number of rows handed over, which is
    /// `steps + 1` for a whole run.
    pub fn run(self, stop: &AtomicBool, on_row: impl FnMut(&StepRow)) -> u64 {
        self.run_reporting(stop, on_row).0
    }

    /// [`Self::run`], what each rear corner's preview did (`controller.preview`), and each
    /// corner whose controller failed (an FMU's call): the step and why (it commanded zero from
    /// there, a passive corner).
    pub fn run_reporting(
        mut self,
        stop: &AtomicBool,
        mut on_row: impl FnMut(&StepRow),
    ) -> (u64, [Option<PreviewCounts>; 4], [Option<Failure>; 4]) {
        let mut rows = self.steps + 1;
        let mut failed: [Option<Failure>; 4] = Default::default();
        for k in 0..=self.steps {
            if stop.load(Ordering::Relaxed) {
                rows = k;
                break;
            }
            let road = self.road.step(k);
            let state = self.plant.state(&road);
            let commands = emsus_controller::step_all(&mut self.controllers, &state);
            for (c, f) in self.controllers.iter().zip(&mut failed) {
                if let (None, Some(why)) = (&f, c.failure()) {
                    *f = Some((k, why.to_string()));
                }
            }
            let output = self.actuator.step(k, &commands, &state);
            on_row(&StepRow::new(&state, &output, self.steps, self.dt_s));
            self.plant.integrate(&road, &output);
        }
        (
            rows,
            self.controllers.each_ref().map(|c| c.preview_counts()),
            failed,
        )
    }
}
