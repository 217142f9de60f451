//! The in-process runner: the step protocol (`emsus_types::protocol`) in one thread, a loop over the
//! role tasks in protocol order. Rows are reported for k = 0 ..= steps.

use std::sync::atomic::{AtomicBool, Ordering};

use emsus_actuator::ActuatorTask;
use emsus_controller::lookahead::LookAheadReport;
use emsus_controller::{ControllerError, ControllerTask, PreviewCounts};
use emsus_plant::PlantTask;
use emsus_road::{Road, RoadTask};
use emsus_sensor::SensorTask;
use emsus_types::columns::StepRow;
use emsus_types::samples::{LookAhead, PlantState};
use emsus_types::scenario::ControllerKind;
use emsus_types::{Corner, Scenario};

/// No error.
pub enum Never {}

/// The run id stamped into the samples of an in-process run (nothing else reads them).
const IN_PROCESS_RUN: u64 = 0;

/// A controller's failure: the step and why.
pub type Failure = (u64, String);

/// What a whole run reports.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// The rows handed over.
    pub rows: u64,
    /// What each rear corner's preview did (`controller.preview`).
    pub preview: [Option<PreviewCounts>; 4],
    /// Each corner whose controller failed (an FMU's call): the step and why.
    pub failed: [Option<Failure>; 4],
    /// What each corner's look-ahead did (`preview_source = "sensor"`).
    pub look_ahead: [Option<LookAheadReport>; 4],
}

/// What is told every look-ahead sample (see [`Simulation::on_look_ahead`]).
type OnLookAhead<'a> = Box<dyn FnMut(&LookAhead) + 'a>;

/// The tasks of a run, built from a validated scenario.
pub struct Simulation<'a> {
    steps: u64,
    dt_s: f64,
    road: RoadTask<'a>,
    plant: PlantTask,
    controllers: [ControllerTask; 4],
    actuator: ActuatorTask,
    /// The look-ahead sensor, when a controller reads it.
    sensor: Option<SensorTask<'a>>,
    /// Told every sample the sensor hands the controllers (the recording draws them).
    on_look_ahead: Option<OnLookAhead<'a>>,
}

impl<'a> Simulation<'a> {
    /// A car at rest at static equilibrium, with the scenario's controllers, or `kind` at every
    /// corner; an error when a corner's controller is not built in (a Python one).
    pub fn new(
        scenario: &'a Scenario,
        road: &'a Road,
        kind: Option<ControllerKind>,
    ) -> Result<Self, ControllerError> {
        Self::with_external(scenario, road, kind, [false; 4])
    }

    /// [`Self::new`] with the corners of `external` commanded from outside ([`Self::run_with`]):
    /// a passive controller stands in for theirs.
    pub fn with_external(
        scenario: &'a Scenario,
        road: &'a Road,
        kind: Option<ControllerKind>,
        external: [bool; 4],
    ) -> Result<Self, ControllerError> {
        let (steps, dt_s) = (scenario.steps(), scenario.dt_s);
        // The oracle reads the road ahead as well (it is not realisable anyway).
        let [fl, fr, rl, rr] = Corner::ALL.map(|c| {
            let kind = match external[c.index()] {
                true => Some(ControllerKind::Passive),
                false => kind,
            };
            ControllerTask::new(c, kind, scenario, IN_PROCESS_RUN)
                .map(|t| t.with_road_ahead(|t| road.heights_m(t), scenario))
        });
        let controllers = [fl?, fr?, rl?, rr?];
        let sensor = controllers
            .iter()
            .any(ControllerTask::reads_sensor)
            .then(|| SensorTask::new(scenario, road, IN_PROCESS_RUN));
        Ok(Self {
            steps,
            dt_s,
            road: RoadTask::new(road, dt_s, IN_PROCESS_RUN),
            plant: PlantTask::new(&scenario.vehicle, steps, dt_s, IN_PROCESS_RUN),
            controllers,
            actuator: ActuatorTask::new(scenario, IN_PROCESS_RUN),
            sensor,
            on_look_ahead: None,
        })
    }

    /// The same run telling `f` every sample the look-ahead sensor hands the controllers.
    pub fn on_look_ahead(self, f: impl FnMut(&LookAhead) + 'a) -> Self {
        Self {
            on_look_ahead: Some(Box::new(f)),
            ..self
        }
    }

    /// Hands the look-ahead sample `look` of step `k` to the controllers that read it.
    fn hand_look_ahead(&mut self, k: u64, look: &LookAhead) {
        for c in self.controllers.iter_mut().filter(|c| c.reads_sensor()) {
            c.take_look_ahead(k, Some(look));
        }
        if let Some(f) = &mut self.on_look_ahead {
            f(look);
        }
    }

    /// Runs every step, handing each row to `on_row`, until the last step or until `stop` is set
    /// (looked at before every step: Ctrl-C). Returns the number of rows handed over, which is
    /// `steps + 1` for a whole run.
    pub fn run(self, stop: &AtomicBool, on_row: impl FnMut(&StepRow)) -> u64 {
        self.run_reporting(stop, on_row).rows
    }

    /// [`Self::run`], what each rear corner's preview did (`controller.preview`), and each
    /// corner whose controller failed (an FMU's call): the step and why (it commanded zero from
    /// there, a passive corner).
    pub fn run_reporting(self, stop: &AtomicBool, on_row: impl FnMut(&StepRow)) -> Report {
        let none = |_: u64, _: &PlantState, _: &mut [Option<f64>; 4]| Ok::<(), Never>(());
        match self.run_with(stop, none, on_row) {
            Ok(done) => done,
        }
    }

    /// [`Self::run_reporting`] with `external` giving the commands of some corners each step,
    /// after the built-in controllers have given theirs (a controller outside Rust: the Python
    /// package's in-process runs); its error ends the run at that step.
    pub fn run_with<E>(
        mut self,
        stop: &AtomicBool,
        mut external: impl FnMut(u64, &PlantState, &mut [Option<f64>; 4]) -> Result<(), E>,
        mut on_row: impl FnMut(&StepRow),
    ) -> Result<Report, E> {
        let mut rows = self.steps + 1;
        let mut failed: [Option<Failure>; 4] = Default::default();
        // What the sensor saw before the run (the car was driving), before its step-0 sample.
        if let Some(sensor) = &mut self.sensor {
            for look in sensor.before_run() {
                self.hand_look_ahead(0, &look);
            }
        }
        for k in 0..=self.steps {
            if stop.load(Ordering::Relaxed) {
                rows = k;
                break;
            }
            let road = self.road.step(k);
            let state = self.plant.state(&road);
            if let Some(look) = self.sensor.as_mut().and_then(|s| s.step(k)) {
                self.hand_look_ahead(k, &look);
            }
            let mut commands = emsus_controller::step_all(&mut self.controllers, &state);
            external(k, &state, &mut commands)?;
            for (c, f) in self.controllers.iter().zip(&mut failed) {
                if let (None, Some(why)) = (&f, c.failure()) {
                    *f = Some((k, why.to_string()));
                }
            }
            let output = self.actuator.step(k, &commands, &state);
            on_row(&StepRow::new(&state, &output, self.steps, self.dt_s));
            self.plant.integrate(&road, &output);
        }
        Ok(Report {
            rows,
            preview: self.controllers.each_ref().map(|c| c.preview_counts()),
            failed,
            look_ahead: self.controllers.each_ref().map(|c| c.look_ahead_report()),
        })
    }
}
