//! `emsus._core.Car` and `Cars`: the car of a scenario stepped by four current commands, for the
//! Gymnasium environments (`emsus.gym`), one or a vector of them stepped in one call with the GIL
//! released.

use std::path::PathBuf;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use emsus_car::Source;
use emsus_run::input;
use emsus_types::LoadedScenario;
use emsus_types::columns::COLUMNS;

use crate::ScenarioError;
use crate::episode::{Episode, Prepared, Reads, Refused, Roads};

impl From<Refused> for PyErr {
    fn from(r: Refused) -> Self {
        match r {
            Refused::Scenario(m) => ScenarioError::new_err(m),
            Refused::State(m) => PyRuntimeError::new_err(m),
            Refused::Action(m) => PyValueError::new_err(m),
        }
    }
}

/// The scenario of `path` with `--set` overrides `set`, validated.
pub(crate) fn load(path: &std::path::Path, set: &[String]) -> PyResult<LoadedScenario> {
    let loaded = input::load(path, set, None).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    input::check_road(&loaded).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    Ok(loaded)
}

/// The car of an episode.
#[pyclass(module = "emsus._core", unsendable)]
pub struct Car {
    loaded: LoadedScenario,
    episode: Option<Episode>,
    roads: Roads,
    reads: Reads,
    /// The reward's weights of its five terms.
    weights: [f64; 5],
}

#[pymethods]
impl Car {
    /// The car of `scenario` with `--set` overrides `set`; its controller is the caller's.
    #[new]
    #[pyo3(signature = (scenario, set=Vec::new()))]
    fn new(scenario: PathBuf, set: Vec<String>) -> PyResult<Self> {
        Ok(Self {
            loaded: load(&scenario, &set)?,
            episode: None,
            roads: Roads::default(),
            reads: Reads::new(),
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

    /// How many faults the scenario schedules.
    #[getter]
    fn fault_count(&self) -> usize {
        self.loaded.scenario.fault_schedule().len()
    }

    /// The number of steps of an episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.loaded.scenario.steps()
    }

    /// A new episode on the road of `seed`: the car at rest; its first observation.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<Vec<f64>> {
        let (loaded, reads) = (&self.loaded, self.reads);
        let kept = self.roads.kept(seed);
        let (p, episode) = py.detach(|| {
            let p = match kept {
                Some(p) => p,
                None => std::sync::Arc::new(Prepared::new(loaded, reads, seed)?),
            };
            let e = Episode::new(&p)?;
            Ok::<_, Refused>((p, e))
        })?;
        self.roads.keep(seed, p);
        let obs = episode.observation().to_vec();
        self.episode = Some(episode);
        Ok(obs)
    }

    /// Holds `action` (four currents, A) for `steps` steps: the observation after, the reward
    /// (minus the weighted terms), the terms (mean squared heave, pitch and roll acceleration,
    /// mean squared excess of tyre load and deflection over the passive car's RMS), and whether
    /// the episode has ended.
    fn step(&mut self, action: [f64; 4], steps: u64) -> PyResult<(Vec<f64>, f64, [f64; 5], bool)> {
        let Some(e) = self.episode.as_mut() else {
            return Err(PyRuntimeError::new_err("step before reset"));
        };
        let (obs, reward, terms, done) = e.step(self.reads, &self.weights, action, steps)?;
        Ok((obs.to_vec(), reward, terms, done))
    }

    /// The scenario's faults active at the step just taken (`target kind`, as `[[fault]]` names
    /// them: `actuator:FL open-circuit`): a failed actuator ignores its current.
    fn faults(&self) -> PyResult<Vec<String>> {
        let Some(e) = self.episode.as_ref() else {
            return Err(PyRuntimeError::new_err("faults before reset"));
        };
        let k = e.car.step_index().saturating_sub(1);
        Ok(self
            .loaded
            .scenario
            .fault_schedule()
            .iter()
            .filter(|f| f.active(k))
            .map(|f| format!("{} {}", f.target_name, f.kind_name))
            .collect())
    }

    /// Every column of `timeseries.csv` (less `t`) as the car has it now: the plant's of the
    /// step it is at, the actuator's of the step just taken.
    fn values(&self) -> PyResult<Vec<f64>> {
        let Some(e) = self.episode.as_ref() else {
            return Err(PyRuntimeError::new_err("values before reset"));
        };
        let car = &e.car;
        Ok(COLUMNS
            .iter()
            .enumerate()
            .flat_map(|(column, c)| {
                (0..c.width()).map(move |corner| car.output(Source::Column { column, corner }))
            })
            .collect())
    }
}
