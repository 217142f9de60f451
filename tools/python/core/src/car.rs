//! `emsus._core.Car` and `Cars`: the car of a scenario stepped by four current commands, for the
//! Gymnasium environments (`emsus.gym`), one or a vector of them stepped in one call with the GIL
//! released.

use std::path::PathBuf;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use emsus_car::Source;
use emsus_run::input;
use emsus_types::LoadedScenario;
use emsus_types::columns::COLUMNS;

use crate::ScenarioError;
use crate::episode::{Episode, Reads, Refused};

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
fn load(path: &std::path::Path, set: &[String]) -> PyResult<LoadedScenario> {
    let loaded = input::load(path, set, None).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    input::check_road(&loaded).map_err(|e| ScenarioError::new_err(e.to_string()))?;
    Ok(loaded)
}

/// The car of an episode.
#[pyclass(module = "emsus._core", unsendable)]
pub struct Car {
    loaded: LoadedScenario,
    episode: Option<Episode>,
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

    /// The number of steps of an episode.
    #[getter]
    fn steps(&self) -> u64 {
        self.loaded.scenario.steps()
    }

    /// A new episode on the road of `seed`: the car at rest; its first observation.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<Vec<f64>> {
        let (loaded, reads) = (&self.loaded, self.reads);
        let episode = py.detach(|| Episode::new(loaded, reads, seed))?;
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

/// `n` cars of one scenario, each its own episode, stepped together in Rust.
#[pyclass(module = "emsus._core", unsendable)]
pub struct Cars {
    loaded: LoadedScenario,
    episodes: Vec<Option<Episode>>,
    reads: Reads,
    weights: [f64; 5],
    /// How many threads step them.
    threads: usize,
}

#[pymethods]
impl Cars {
    /// `n` cars of `scenario` with `--set` overrides `set`, stepped on `threads` threads.
    #[new]
    #[pyo3(signature = (scenario, n, set=Vec::new(), threads=1))]
    fn new(scenario: PathBuf, n: usize, set: Vec<String>, threads: usize) -> PyResult<Self> {
        if n == 0 {
            return Err(PyValueError::new_err(
                "a vector of cars needs at least one car",
            ));
        }
        Ok(Self {
            loaded: load(&scenario, &set)?,
            episodes: (0..n).map(|_| None).collect(),
            reads: Reads::new(),
            weights: [1.0; 5],
            threads: threads.clamp(1, n),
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

    /// Resets car `i` on the road of `seed`: its first observation.
    fn reset_one(&mut self, py: Python<'_>, i: usize, seed: u64) -> PyResult<Vec<f64>> {
        let (loaded, reads) = (&self.loaded, self.reads);
        let slot = self
            .episodes
            .get_mut(i)
            .ok_or_else(|| PyValueError::new_err(format!("no car {i}")))?;
        let episode = py.detach(|| Episode::new(loaded, reads, seed))?;
        let obs = episode.observation().to_vec();
        *slot = Some(episode);
        Ok(obs)
    }

    /// Steps every car by its action (`actions`: n rows of four currents, row by row) for `steps`
    /// steps, the GIL released: (observations as n x 16 little-endian f64 bytes, rewards, the
    /// cars whose episode ended). A car whose episode has ended is not stepped (its row repeats).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<f64>,
        steps: u64,
    ) -> PyResult<(Bound<'py, PyBytes>, Vec<f64>, Vec<bool>)> {
        let n = self.episodes.len();
        if actions.len() != 4 * n {
            return Err(PyValueError::new_err(format!(
                "the actions must be {n} rows of four currents, got {} values",
                actions.len()
            )));
        }
        let (reads, weights, threads) = (self.reads, self.weights, self.threads);
        let episodes = &mut self.episodes;
        let results = py.detach(|| {
            let chunk = n.div_ceil(threads);
            std::thread::scope(|scope| {
                let handles: Vec<_> = episodes
                    .chunks_mut(chunk)
                    .zip(actions.chunks(4 * chunk))
                    .map(|(cars, acts)| {
                        scope.spawn(move || {
                            cars.iter_mut()
                                .zip(acts.chunks(4))
                                .map(|(e, a)| match e {
                                    None => Err(Refused::State("step before reset".into())),
                                    Some(e) if e.ended() => {
                                        Ok((e.observation(), 0.0, [0.0; 5], true))
                                    }
                                    Some(e) => {
                                        e.step(reads, &weights, [a[0], a[1], a[2], a[3]], steps)
                                    }
                                })
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .flat_map(|h| h.join().unwrap_or_default())
                    .collect::<Vec<_>>()
            })
        });
        let mut obs = Vec::with_capacity(16 * n);
        let (mut rewards, mut done) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for r in results {
            let (o, reward, _, d) = r?;
            obs.extend_from_slice(&o);
            rewards.push(reward);
            done.push(d);
        }
        let bytes = PyBytes::new_with(py, obs.len() * 8, |buf| {
            for (chunk, v) in buf.chunks_exact_mut(8).zip(&obs) {
                chunk.copy_from_slice(&v.to_le_bytes());
            }
            Ok(())
        })?;
        Ok((bytes, rewards, done))
    }
}
