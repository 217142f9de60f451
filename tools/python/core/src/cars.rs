//! `emsus._core.Cars`: `n` cars of one scenario, each its own episode, stepped together in one
//! call with the GIL released, on the caller's thread and workers of their own ([`Shares`]).

use std::path::PathBuf;
use std::sync::Arc;

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use emsus_types::LoadedScenario;

use crate::car::load as load_scenario;
use crate::episode::{Episode, Outcome, Prepared, Reads, Refused, Roads};
use crate::threads::{Lost, Shares};

/// The values of a car's row of `Cars.step`: the observation's 16, the reward, whether it ended.
const ROW: usize = 18;

impl From<Lost> for PyErr {
    fn from(_: Lost) -> Self {
        PyRuntimeError::new_err("a thread stepping the cars has stopped; make a new vector")
    }
}

#[pyclass(module = "emsus._core", unsendable)]
pub struct Cars {
    loaded: Arc<LoadedScenario>,
    cars: Shares<Option<Episode>>,
    roads: Roads,
    reads: Reads,
    weights: [f64; 5],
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
        let loaded = Arc::new(load_scenario(&scenario, &set)?);
        let cars = Shares::new((0..n).map(|_| None).collect(), threads.clamp(1, n))
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start threads: {e}")))?;
        Ok(Self {
            loaded,
            cars,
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

    /// Resets the cars `cars` on the roads of `seeds` (one each), on the vector's threads with
    /// the GIL released: their first observations, 16 little-endian f64 a car.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        cars: Vec<usize>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let n = self.cars.len();
        if cars.len() != seeds.len() {
            return Err(PyValueError::new_err(format!(
                "{} cars to reset but {} seeds",
                cars.len(),
                seeds.len()
            )));
        }
        if let Some(i) = cars.iter().find(|&&i| i >= n) {
            return Err(PyValueError::new_err(format!("no car {i} of {n}")));
        }
        let (loaded, reads) = (self.loaded.clone(), self.reads);
        // The roads not kept, each built once, spread over the threads.
        let mut missing: Vec<u64> = Vec::new();
        for &seed in &seeds {
            if self.roads.kept(seed).is_none() && !missing.contains(&seed) {
                missing.push(seed);
            }
        }
        let mut jobs: Vec<Option<u64>> = vec![None; n];
        let mut free = self.cars.spread().into_iter();
        for &seed in &missing {
            if let Some(at) = free.next() {
                jobs[at] = Some(seed);
            }
        }
        let mut built: Vec<(u64, Arc<Prepared>)> = Vec::new();
        for (job, p) in jobs.iter().zip(py.detach(|| {
            self.cars
                .each(jobs.clone(), move |_: &mut Option<Episode>, seed| {
                    seed.map(|s| Prepared::new(&loaded, reads, s).map(Arc::new))
                        .transpose()
                })
        })?) {
            if let (Some(seed), Some(p)) = (job, p?) {
                built.push((*seed, p));
            }
        }
        // More seeds than the threads' cars (never, for a reset of the vector's own cars).
        for &seed in missing.iter().skip(n) {
            built.push((seed, Arc::new(Prepared::new(&self.loaded, reads, seed)?)));
        }
        let mut starts: Vec<Option<Arc<Prepared>>> = vec![None; n];
        for (&i, &seed) in cars.iter().zip(&seeds) {
            starts[i] = Some(match built.iter().find(|(s, _)| *s == seed) {
                Some((_, p)) => p.clone(),
                None => self.roads.kept(seed).ok_or_else(|| {
                    PyRuntimeError::new_err(format!("the road of seed {seed} was not built"))
                })?,
            });
        }
        for (seed, p) in built {
            self.roads.keep(seed, p);
        }
        let cars_ = &mut self.cars;
        let started = py.detach(move || {
            cars_.each(starts, move |e: &mut Option<Episode>, start| {
                let Some(p) = start else { return Ok(None) };
                let episode = Episode::new(&p)?;
                let obs = episode.observation();
                *e = Some(episode);
                Ok::<_, Refused>(Some(obs))
            })
        })?;
        let mut obs = vec![[0.0; 16]; n];
        for (i, s) in started.into_iter().enumerate() {
            if let Some(o) = s? {
                obs[i] = o;
            }
        }
        let rows: Vec<f64> = cars.iter().flat_map(|&i| obs[i]).collect();
        crate::f64_bytes(py, &rows)
    }

    /// Steps every car by its action (`actions`: n rows of four currents as little-endian f64
    /// bytes, row by row) for `steps` steps, the GIL released: n rows of 18 little-endian f64
    /// (the observation's 16, the reward, 1 when the episode has ended, else 0). A car whose
    /// episode has ended is not stepped (its row repeats, reward 0).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &[u8],
        steps: u64,
    ) -> PyResult<Bound<'py, PyBytes>> {
        let n = self.cars.len();
        if actions.len() != 4 * 8 * n {
            return Err(PyValueError::new_err(format!(
                "the actions must be {n} rows of four currents, got {} values",
                actions.len() / 8
            )));
        }
        let actions: Vec<[f64; 4]> = actions
            .chunks_exact(32)
            .map(|a| {
                std::array::from_fn(|i| {
                    f64::from_le_bytes(a[8 * i..8 * i + 8].try_into().unwrap_or_default())
                })
            })
            .collect();
        let (reads, weights, cars) = (self.reads, self.weights, &mut self.cars);
        let outcomes = py.detach(move || {
            cars.each(
                actions,
                move |e: &mut Option<Episode>, a| -> Result<Outcome, Refused> {
                    match e {
                        None => Err(Refused::State("step before reset".into())),
                        Some(e) if e.ended() => Ok((e.observation(), 0.0, [0.0; 5], true)),
                        Some(e) => e.step(reads, &weights, a, steps),
                    }
                },
            )
        })?;
        let mut rows = Vec::with_capacity(n * ROW);
        for o in outcomes {
            let (obs, reward, _, done) = o?;
            rows.extend_from_slice(&obs);
            rows.extend([reward, f64::from(u8::from(done))]);
        }
        crate::f64_bytes(py, &rows)
    }
}
