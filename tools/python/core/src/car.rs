//! `emsus._core.Car`: the car of a scenario stepped by four current commands, for the Gymnasium
//! environment (`emsus.gym`): the road of a seed, the plant and the actuators with the scenario's
//! faults (emsus-car's model, as the car FMU), the passive car's tyre load and deflection RMS on
//! the same road for the reward's penalties.

use std::path::PathBuf;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use emsus_car::Source;
use emsus_run::input;
use emsus_types::LoadedScenario;
use emsus_types::columns::COLUMNS;

use crate::ScenarioError;

/// The index in [`COLUMNS`] of the column named `name`.
fn column(name: &str) -> usize {
    COLUMNS.iter().position(|c| c.name == name).unwrap_or(0)
}

/// What the reward reads each step: heave, pitch and roll acceleration, each corner's tyre load
/// and deflection.
#[derive(Clone, Copy)]
struct Reads {
    heave: usize,
    pitch: usize,
    roll: usize,
    tyre: usize,
    deflection: usize,
}

impl Reads {
    fn new() -> Self {
        Self {
            heave: column("heave_acc"),
            pitch: column("pitch_acc"),
            roll: column("roll_acc"),
            tyre: column("tyre"),
            deflection: column("defl"),
        }
    }
}

/// The car of an episode.
#[pyclass(module = "emsus._core", unsendable)]
pub struct Car {
    loaded: LoadedScenario,
    car: Option<emsus_car::Car>,
    reads: Reads,
    /// The passive car's tyre load and deflection RMS per corner on this episode's road.
    passive: [[f64; 4]; 2],
    /// The reward's weights of its five terms.
    weights: [f64; 5],
}

fn build(loaded: &LoadedScenario, seed: u64) -> PyResult<emsus_car::Car> {
    let mut l = loaded.clone();
    l.scenario.seed = seed;
    let profile = input::profile(&l).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    emsus_car::Car::new(&l.scenario, profile, false)
        .map_err(|e| ScenarioError::new_err(format!("error: {e}")))
}

#[pymethods]
impl Car {
    /// The car of `scenario` with `--set` overrides `set`; its controller is the caller's.
    #[new]
    #[pyo3(signature = (scenario, set=Vec::new()))]
    fn new(scenario: PathBuf, set: Vec<String>) -> PyResult<Self> {
        let loaded = input::load(&scenario, &set, None)
            .map_err(|e| ScenarioError::new_err(e.to_string()))?;
        input::check_road(&loaded).map_err(|e| ScenarioError::new_err(e.to_string()))?;
        Ok(Self {
            loaded,
            car: None,
            reads: Reads::new(),
            passive: [[1.0; 4]; 2],
            weights: [1.0; 5],
        })
    }

    /// Sets the reward's weights: heave, pitch, roll, tyre load, deflection.
    fn set_weights(&mut self, weights: [f64; 5]) {
        self.weights = weights;
    }

    /// The actuator's current limit (A).
    #[getter]
    fn max_current_a(&self) -> f64 {
        self.loaded.scenario.actuator.max_current_a
    }

    /// The number of steps of an episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.loaded.scenario.steps()
    }

    /// The step (s).
    #[getter]
    fn dt_s(&self) -> f64 {
        self.loaded.scenario.dt_s
    }

    /// The scenario's own seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.loaded.scenario.seed
    }

    /// A new episode on the road of `seed`: the car at rest; its first observation.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<Vec<f64>> {
        let loaded = &self.loaded;
        let reads = self.reads;
        let (car, passive) = py.detach(|| -> PyResult<_> {
            // The passive car on the same road, for the penalties' scale.
            let mut passive = build(loaded, seed)?;
            let (mut sums, mut n) = ([[0.0f64; 4]; 2], 0.0f64);
            for _ in 0..passive.steps() {
                passive.step();
                let [tyre, deflection] = &mut sums;
                for (c, (t2, d2)) in tyre.iter_mut().zip(deflection.iter_mut()).enumerate() {
                    let at = |column| passive.output(Source::Column { column, corner: c });
                    *t2 += at(reads.tyre).powi(2);
                    *d2 += at(reads.deflection).powi(2);
                }
                n += 1.0;
            }
            let rms = sums.map(|q| q.map(|s| (s / n.max(1.0)).sqrt().max(1e-12)));
            Ok((build(loaded, seed)?, rms))
        })?;
        self.passive = passive;
        self.car = Some(car);
        Ok(self.observation())
    }

    /// Holds `action` (four currents, A) for `steps` steps: the observation after, the reward
    /// (minus the weighted terms), the terms (mean squared heave, pitch and roll acceleration,
    /// mean squared excess of tyre load and deflection over the passive car's RMS), and whether
    /// the episode has ended.
    fn step(&mut self, action: [f64; 4], steps: u64) -> PyResult<(Vec<f64>, f64, [f64; 5], bool)> {
        let (reads, passive) = (self.reads, self.passive);
        let Some(car) = self.car.as_mut() else {
            return Err(PyRuntimeError::new_err("step before reset"));
        };
        if car.step_index() >= car.steps() {
            return Err(PyRuntimeError::new_err(
                "the episode has ended: call reset() before stepping again",
            ));
        }
        if let Some(a) = action.iter().find(|a| !a.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "the action must be four finite currents (A), got {a}"
            )));
        }
        for (corner, a) in action.iter().enumerate() {
            car.set_command(corner, *a);
        }
        let mut terms = [0.0; 5];
        let mut n = 0.0;
        for _ in 0..steps.max(1) {
            if car.step_index() >= car.steps() {
                break;
            }
            car.step();
            n += 1.0;
            let at = |column| car.output(Source::Column { column, corner: 0 });
            terms[0] += at(reads.heave).powi(2);
            terms[1] += at(reads.pitch).powi(2);
            terms[2] += at(reads.roll).powi(2);
            for (c, (t_rms, d_rms)) in passive[0].iter().zip(&passive[1]).enumerate() {
                let at = |column| car.output(Source::Column { column, corner: c });
                let (t, d) = (at(reads.tyre) / t_rms, at(reads.deflection) / d_rms);
                terms[3] += (t * t - 1.0).max(0.0) / 4.0;
                terms[4] += (d * d - 1.0).max(0.0) / 4.0;
            }
        }
        let terms = terms.map(|t| t / f64::max(n, 1.0));
        let done = car.step_index() >= car.steps();
        let reward = -terms
            .iter()
            .zip(&self.weights)
            .map(|(t, w)| t * w)
            .sum::<f64>();
        Ok((self.observation(), reward, terms, done))
    }

    /// Every column of `timeseries.csv` (less `t`) as the car has it now: the plant's of the
    /// step it is at, the actuator's of the step just taken.
    fn values(&self) -> PyResult<Vec<f64>> {
        let Some(car) = self.car.as_ref() else {
            return Err(PyRuntimeError::new_err("values before reset"));
        };
        Ok(COLUMNS
            .iter()
            .enumerate()
            .flat_map(|(column, c)| {
                (0..c.width()).map(move |corner| car.output(Source::Column { column, corner }))
            })
            .collect())
    }
}

impl Car {
    /// The measurements a corner controller gets, for each corner (FL FR RL RR): body
    /// acceleration, body velocity, deflection, deflection rate.
    fn observation(&self) -> Vec<f64> {
        let Some(car) = self.car.as_ref() else {
            return vec![0.0; 16];
        };
        (0..4)
            .flat_map(|corner| {
                (0..4).map(move |quantity| car.output(Source::Measurement { quantity, corner }))
            })
            .collect()
    }
}
