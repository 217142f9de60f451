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
use emsus_run::python_corner;
use emsus_run::runner::Simulation;
use emsus_types::columns::COLUMNS;
use emsus_types::samples::PlantState;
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
}

impl From<Failure> for PyErr {
    fn from(f: Failure) -> Self {
        match f {
            Failure::Scenario(m) => ScenarioError::new_err(m),
        }
    }
}

/// Where the command line built beside this package may be: the target folders of the checkout
/// it was built from (`CARGO_TARGET_DIR` then, and the checkout's own `target`).
#[pyfunction]
fn target_dirs() -> Vec<String> {
    let checkout = concat!(env!("CARGO_MANIFEST_DIR"), "/../../..");
    option_env!("CARGO_TARGET_DIR")
        .map(str::to_string)
        .into_iter()
        .chain([format!("{checkout}/target")])
        .collect()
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
/// `(metrics as JSON, rows, the rows' values as little-endian f64 bytes, row by row)`. The corners
/// of `external` (FL FR RL RR) are commanded by `commands(k, measurements)` each step: the 16
/// measurements of the four corners as the bus carries them, answered by four currents (`None`
/// at a corner it does not command, NaN for an invalid one); what it raises ends the run.
#[pyfunction]
#[pyo3(signature = (scenario, controller=None, seed=None, set=Vec::new(), commands=None, external=[false; 4]))]
fn run(
    py: Python<'_>,
    scenario: PathBuf,
    controller: Option<String>,
    seed: Option<u64>,
    set: Vec<String>,
    commands: Option<Py<PyAny>>,
    external: [bool; 4],
) -> PyResult<(String, usize, Py<PyBytes>, Py<PyBytes>)> {
    let kind = controller
        .map(|k| k.parse::<ControllerKind>())
        .transpose()
        .map_err(|e| ScenarioError::new_err(format!("error: controller: {e}")))?;
    let external = match commands {
        Some(_) => external,
        None => [false; 4],
    };
    let (loaded, road) = py.detach(|| prepare(&scenario, kind, seed, &set, external))?;
    let s = &loaded.scenario;
    let width: usize = 1 + COLUMNS.iter().map(|c| c.width()).sum::<usize>();
    let rows = s.steps() as usize + 1;
    let mut metrics = String::new();
    let mut psd = Vec::new();
    // The Python controllers' commands: the GIL taken for each step's call.
    let from_python = |k: u64, state: &PlantState, out: &mut [Option<f64>; 4]| -> PyResult<()> {
        let Some(f) = &commands else { return Ok(()) };
        let measured = emsus_run::replay::measured(state);
        Python::attach(|py| {
            let got: Vec<Option<f64>> = f.call1(py, (k, measured.as_flattened()))?.extract(py)?;
            if got.len() != 4 {
                return Err(PyValueError::new_err(format!(
                    "the commands must be four currents (or None), got {}",
                    got.len()
                )));
            }
            for ((o, g), e) in out.iter_mut().zip(got).zip(external) {
                if e {
                    *o = Some(g.unwrap_or(f64::NAN));
                }
            }
            Ok(())
        })
    };
    // The rows go straight into the bytes object, new and nobody else's until returned, with the
    // GIL released: eight bytes a value, row by row.
    let bytes = PyBytes::new_with(py, rows * width * 8, |buf| {
        py.detach(|| {
            let sim = Simulation::with_external(s, &road, kind, external)
                .map_err(|e| ScenarioError::new_err(format!("error: {e}")))?;
            let mut acc = MetricsAccumulator::new(s.dt_s);
            let mut series = emsus_run::psd::Series::new(s.dt_s, rows);
            let mut out = buf.chunks_exact_mut(width * 8);
            let done = sim
                .run_with(&AtomicBool::new(false), from_python, |row| {
                    acc.add(row);
                    series.add(row);
                    if let Some(line) = out.next() {
                        let values = emsus_types::columns::row_values(row);
                        for (chunk, v) in line.chunks_exact_mut(8).zip(values) {
                            chunk.copy_from_slice(&v.to_le_bytes());
                        }
                    }
                })?
                .rows;
            if done as usize != rows {
                return Err(PyValueError::new_err(format!(
                    "the run ended after {done} of {rows} rows"
                )));
            }
            metrics = serde_json::to_string(&acc.finish())
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            psd = emsus_run::psd::psd_csv(&series.spectra(), None);
            Ok(())
        })
    })?;
    Ok((
        metrics,
        rows,
        bytes.unbind(),
        PyBytes::new(py, &psd).unbind(),
    ))
}

/// What the Python controllers of a run of `scenario` (with the command line's `--controller`,
/// `--seed` and `--set`) are given, as JSON: the time step, the drop faults' hash, and per corner
/// (FL FR RL RR) its controller's kind and the document of a Python controller's role file (its
/// script, class, params, faults and the actuator's limits).
#[pyfunction]
#[pyo3(signature = (scenario, controller=None, seed=None, set=Vec::new()))]
fn corners(
    scenario: PathBuf,
    controller: Option<String>,
    seed: Option<u64>,
    set: Vec<String>,
) -> PyResult<String> {
    let kind = controller
        .map(|k| k.parse::<ControllerKind>())
        .transpose()
        .map_err(|e| ScenarioError::new_err(format!("error: controller: {e}")))?;
    let loaded = input::load_as(&scenario, &set, seed, kind)
        .map_err(|e| ScenarioError::new_err(e.to_string()))?;
    Ok(python_corner::run_doc(&loaded.scenario, kind).to_string())
}

/// A CSV table of numbers (a run's `timeseries.csv` or `psd.csv`, as `text`): its header's names,
/// its rows, and their values as little-endian f64 bytes, row by row, each parsed to the nearest
/// double (the bits the file was written from). `what` names it in an error.
#[pyfunction]
fn table<'py>(
    py: Python<'py>,
    text: &[u8],
    what: &str,
) -> PyResult<(Vec<String>, usize, Bound<'py, PyBytes>)> {
    let bad = |line: usize, m: String| PyValueError::new_err(format!("{what}: line {line}: {m}"));
    let text = std::str::from_utf8(text).map_err(|e| bad(1, format!("not UTF-8: {e}")))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| bad(1, "empty: no header".into()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut values = Vec::new();
    let mut rows = 0;
    for (i, line) in lines.enumerate() {
        let before = values.len();
        for field in line.split(',') {
            values.push(
                field
                    .trim()
                    .parse::<f64>()
                    .map_err(|e| bad(i + 2, format!("`{field}` is not a number: {e}")))?,
            );
        }
        if values.len() - before != header.len() {
            return Err(bad(
                i + 2,
                format!(
                    "{} values for {} columns",
                    values.len() - before,
                    header.len()
                ),
            ));
        }
        rows += 1;
    }
    Ok((header, rows, f64_bytes(py, &values)?))
}

/// The records of a run directory's `controller_inputs.bin`, checked whole and of the run's
/// `scenario.toml`: (steps, then per step the 16 measured values and the four commands, as
/// little-endian f64 bytes).
#[pyfunction]
fn inputs<'py>(py: Python<'py>, dir: PathBuf) -> PyResult<(usize, Bound<'py, PyBytes>)> {
    let records = py
        .detach(|| emsus_run::replay::read(&dir))
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    let mut values = Vec::with_capacity(records.len() * 21);
    for r in &records {
        values.push(r.step as f64);
        values.extend(r.measured.iter().flatten());
        values.extend(r.command_a);
    }
    Ok((records.len(), f64_bytes(py, &values)?))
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
    external: [bool; 4],
) -> Result<(emsus_types::LoadedScenario, emsus_road::Road), Failure> {
    let bad = |e: input::InputError| Failure::Scenario(e.to_string());
    let loaded = input::load_as(scenario, set, seed, kind).map_err(bad)?;
    input::check_road(&loaded).map_err(bad)?;
    let s = &loaded.scenario;
    if let Some(c) = emsus_types::Corner::ALL.into_iter().find(|&c| {
        !external[c.index()]
            && !matches!(
                s.controller.at(c, kind).kind,
                k if k.is_builtin() && k != ControllerKind::Fmu
            )
    }) {
        return Err(Failure::Scenario(format!(
            "error: the {c} controller is of kind `{}`, which emsus.run does not run (built-in \
             kinds and Python controllers); run it with `emsus run`",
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
    m.add_function(wrap_pyfunction!(corners, m)?)?;
    m.add_function(wrap_pyfunction!(table, m)?)?;
    m.add_function(wrap_pyfunction!(inputs, m)?)?;
    m.add_function(wrap_pyfunction!(target_dirs, m)?)?;
    m.add_class::<car::Car>()?;
    m.add_class::<cars::Cars>()?;
    Ok(())
}
