//! `emsus._core`: the in-process runner for Python. A run of a scenario hands back its metrics
//! (the numbers of `summary.json`) and every row of `timeseries.csv` as 64-bit floats, the same
//! bits; the Python package wraps them (`emsus.run`). The GIL is released while the car runs.

mod car;
mod cars;
mod episode;
mod threads;

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use emsus_run::input;
use emsus_run::metrics::MetricsAccumulator;
use emsus_run::runner::Simulation;
use emsus_types::columns::COLUMNS;
use emsus_types::scenario::ControllerKind;

pyo3::create_exception!(
    _core,
    ScenarioError,
    PyValueError,
    "A scenario that cannot be run: every problem, one a line, with its file, line and key."
);

/// Why a run from Python did not happen.
enum Failure {
    /// Bad input: the command line's messages.
    Scenario(String),
    /// Anything else.
    Other(String),
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> Self {
        match f {
            Failure::Scenario(m) => ScenarioError::new_err(m),
            Failure::Other(m) => PyValueError::new_err(m),
        }
    }
}

/// The names of the columns of `timeseries.csv`, `t` first.
#[pyfunction]
fn columns() -> Vec<String> {
    emsus_types::columns::csv_header()
        .split(',')
        .map(str::to_string)
        .collect()
}

/// Runs `scenario` in process with the `--controller`, `--seed` and `--set` of the command line:
/// `(metrics as JSON, rows, the rows' values as little-endian f64 bytes, row by row)`.
#[pyfunction]
#[pyo3(signature = (scenario, controller=None, seed=None, set=Vec::new()))]
fn run(
    py: Python<'_>,
    scenario: PathBuf,
    controller: Option<String>,
    seed: Option<u64>,
    set: Vec<String>,
) -> PyResult<(String, usize, Py<PyBytes>)> {
    let kind = controller
        .map(|k| k.parse::<ControllerKind>())
        .transpose()
        .map_err(|e| ScenarioError::new_err(format!("error: controller: {e}")))?;
    let (loaded, road) = py.detach(|| prepare(&scenario, kind, seed, &set))?;
    let s = &loaded.scenario;
    let width: usize = 1 + COLUMNS.iter().map(|c| c.width()).sum::<usize>();
    let rows = s.steps() as usize + 1;
    let mut metrics = String::new();
    // The rows go straight into the bytes object, new and nobody else's until returned, with the
    // GIL released: eight bytes a value, row by row.
    let bytes = PyBytes::new_with(py, rows * width * 8, |buf| {
        py.detach(|| {
            let sim = Simulation::new(s, &road, kind)
                .map_err(|e| Failure::Scenario(format!("error: {e}")))?;
            let mut acc = MetricsAccumulator::new(s.dt_s);
            let mut out = buf.chunks_exact_mut(width * 8);
            let done = sim.run(&AtomicBool::new(false), |row| {
                acc.add(row);
                if let Some(line) = out.next() {
                    let values = emsus_types::columns::row_values(row);
                    for (chunk, v) in line.chunks_exact_mut(8).zip(values) {
                        chunk.copy_from_slice(&v.to_le_bytes());
                    }
                }
            });
            if done as usize != rows {
                return Err(Failure::Other(format!(
                    "the run ended after {done} of {rows} rows"
                )));
            }
            metrics =
                serde_json::to_string(&acc.finish()).map_err(|e| Failure::Other(e.to_string()))?;
            Ok(())
        })
        .map_err(PyErr::from)
    })?;
    Ok((metrics, rows, bytes.unbind()))
}

/// `values` as a Python bytes object of little-endian f64, eight bytes a value.
fn f64_bytes<'py>(py: Python<'py>, values: &[f64]) -> PyResult<Bound<'py, PyBytes>> {
    PyBytes::new_with(py, values.len() * 8, |buf| {
        for (chunk, v) in buf.chunks_exact_mut(8).zip(values) {
            chunk.copy_from_slice(&v.to_le_bytes());
        }
        Ok(())
    })
}

/// The scenario of a run from Python, validated, and its road.
fn prepare(
    scenario: &std::path::Path,
    kind: Option<ControllerKind>,
    seed: Option<u64>,
    set: &[String],
) -> Result<(emsus_types::LoadedScenario, emsus_road::Road), Failure> {
    let bad = |e: input::InputError| Failure::Scenario(e.to_string());
    let loaded = input::load_as(scenario, set, seed, kind).map_err(bad)?;
    input::check_road(&loaded).map_err(bad)?;
    let s = &loaded.scenario;
    if let Some(c) = emsus_types::Corner::ALL.into_iter().find(|&c| {
        !matches!(
            s.controller.at(c, kind).kind,
            k if k.is_builtin() && k != ControllerKind::Fmu
        )
    }) {
        return Err(Failure::Scenario(format!(
            "error: the {c} controller is of kind `{}`, which emsus.run does not run yet (built-in \
             kinds only); run it with `emsus run`",
            s.controller.at(c, kind).kind.name()
        )));
    }
    let road = input::road(&loaded).map_err(bad)?;
    Ok((loaded, road))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ScenarioError", m.py().get_type::<ScenarioError>())?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(columns, m)?)?;
    m.add_class::<car::Car>()?;
    m.add_class::<cars::Cars>()?;
    Ok(())
}
