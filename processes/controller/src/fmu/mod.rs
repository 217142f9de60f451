//! A controller FMU (`kind = "fmu"`): which FMU variable is which of emsus's quantities, checked
//! against its model description ([`bind`]), and its instance stepped once per step
//! ([`FmuController`]): the corner's measurement set as inputs at t_k, `doStep(t_k, dt)`, the
//! output `current_a` read as the command of step k.

mod binding;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use emsus_fmi_import::{Fmu, Instance};

use emsus_types::scenario::ControllerParams;

use crate::CornerMeasurement;

use binding::Value;
pub use binding::{Binding, Problem, bind};

/// The quantities an FMU controller gets at each step: name, unit, what it is (in order: the
/// fields of [`CornerMeasurement`]; the names of the controller's inputs on the bus).
pub const MEASUREMENTS: [(&str, &str, &str); 4] = [
    (
        "body_acc_m_per_s2",
        "m/s2",
        "body vertical acceleration at the corner, up positive",
    ),
    (
        "body_m_per_s",
        "m/s",
        "body vertical velocity at the corner, up positive",
    ),
    (
        "deflection_m",
        "m",
        "suspension deflection, body corner minus wheel",
    ),
    ("deflection_m_per_s", "m/s", "suspension deflection rate"),
];

/// The quantity an FMU controller gives: name, unit, what it is.
pub const COMMAND: (&str, &str, &str) = (
    "current_a",
    "A",
    "the actuator's current command, positive pushes the body up",
);

/// A scalar Float64 parameter `name` of the FMU of `p` that `emsus tune` can search: its `min`
/// and `max` in the model description, and its value (the scenario's, else its start), or why it
/// cannot be searched.
pub fn tunable(p: &ControllerParams, name: &str) -> Result<(f64, f64, f64), String> {
    let path = p.fmu.clone().unwrap_or_default();
    let fmu = Fmu::open(&path).map_err(|e| e.to_string())?;
    let shown = path.display();
    let v = fmu
        .description
        .variable(name)
        .ok_or_else(|| format!("{shown} has no variable `{name}`"))?;
    if v.causality != emsus_fmi_import::Causality::Parameter
        || v.ty != emsus_fmi_import::Type::Float64
        || !v.dimensions.is_empty()
    {
        return Err(format!(
            "`{name}` in {shown} is not a scalar Float64 (Real) parameter"
        ));
    }
    let (Some(lo), Some(hi)) = (v.min, v.max) else {
        return Err(format!(
            "`{name}` in {shown} has no min and max: tune searches within them"
        ));
    };
    let given = p
        .parameters
        .as_ref()
        .and_then(|t| t.get(name))
        .and_then(|x| x.as_float().or_else(|| x.as_integer().map(|i| i as f64)));
    let start = given.or_else(|| v.start.first().copied()).unwrap_or(lo);
    Ok((lo, hi, start))
}

/// The folder FMUs are unpacked into in this process (the run's `fmu/`), and those unpacked.
static UNPACKED: Mutex<Option<(PathBuf, HashMap<PathBuf, PathBuf>)>> = Mutex::new(None);

/// Unpacks the FMUs of this process's runs below `dir` (the run directory's `fmu/`): set before
/// an FMU controller is made.
pub fn unpack_into(dir: &Path) {
    if let Ok(mut u) = UNPACKED.lock() {
        *u = Some((dir.to_path_buf(), HashMap::new()));
    }
}

/// The folder `fmu` is unpacked in (once per process and folder).
fn unpacked(fmu: &Fmu) -> Result<PathBuf, String> {
    let mut guard = UNPACKED
        .lock()
        .map_err(|_| "an FMU unpacking failed".to_string())?;
    let Some((root, done)) = guard.as_mut() else {
        return Err("no folder was given to unpack the FMU into".into());
    };
    if let Some(dir) = done.get(&fmu.path) {
        return Ok(dir.clone());
    }
    let stem = fmu
        .path
        .file_stem()
        .map_or("fmu".into(), |s| s.to_string_lossy().into_owned());
    let dir = root.join(format!("{stem}-{}", done.len() + 1));
    let _ = std::fs::remove_dir_all(&dir);
    fmu.unpack(&dir).map_err(|e| e.to_string())?;
    done.insert(fmu.path.clone(), dir.clone());
    Ok(dir)
}

/// Live instances per FMU file in this process (for `canBeInstantiatedOnlyOncePerProcess`).
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// A controller FMU's instance at one corner.
pub struct FmuController {
    binding: Arc<Binding>,
    instance: Instance,
    values: Vec<Vec<f64>>,
    output: Vec<f64>,
    /// Steps taken: the next `doStep` starts at `taken * dt`.
    taken: u64,
    failed: Option<String>,
}

impl std::fmt::Debug for FmuController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "FmuController({})", self.binding.fmu.path.display())
    }
}

impl FmuController {
    /// Instantiates the FMU of `binding` as instance `name` and initialises it at t = 0 with the
    /// scenario's parameters.
    pub fn new(binding: Arc<Binding>, name: &str) -> Result<Self, String> {
        let fmu = &binding.fmu;
        let once = fmu
            .description
            .co_simulation
            .as_ref()
            .is_some_and(|c| c.only_once_per_process);
        if let Ok(mut live) = LIVE.lock() {
            if once && live.contains(&fmu.path) {
                return Err(format!(
                    "{}: it can be instantiated only once per process; run it over the bus (one \
                     process per corner), not in process",
                    fmu.path.display()
                ));
            }
            live.push(fmu.path.clone());
        }
        let dir = unpacked(fmu)?;
        let mut instance = Instance::new(fmu, &dir, name).map_err(|e| e.to_string())?;
        let init = |i: &mut Instance| -> Result<(), emsus_fmi_import::Error> {
            if !binding.structural.is_empty() {
                i.enter_configuration_mode()?;
                for (vr, n) in &binding.structural {
                    i.set_u64(&[*vr], &[*n])?;
                }
                i.exit_configuration_mode()?;
            }
            i.enter_initialization_mode(0.0, None)?;
            for (vr, v) in &binding.parameters {
                match v {
                    Value::Float64(xs) => i.set_f64(&[*vr], xs)?,
                    Value::Int32(n) => i.set_i32(&[*vr], &[*n])?,
                    Value::UInt64(n) => i.set_u64(&[*vr], &[*n])?,
                }
            }
            i.exit_initialization_mode()
        };
        init(&mut instance).map_err(|e| format!("{}: {e}", fmu.path.display()))?;
        Ok(Self {
            values: binding.inputs.iter().map(|(_, s, _)| s.clone()).collect(),
            output: vec![0.0; binding.output.len],
            binding,
            instance,
            taken: 0,
            failed: None,
        })
    }

    /// The command for measurement `m` over the next `steps` steps of `dt_s`: 0 once the FMU
    /// failed ([`Self::failure`] says why).
    pub fn command(&mut self, m: &CornerMeasurement, steps: u64, dt_s: f64) -> f64 {
        if self.failed.is_some() {
            return 0.0;
        }
        let measured = [
            m.body_acc_m_per_s2,
            m.body_m_per_s,
            m.deflection_m,
            m.deflection_m_per_s,
        ];
        let t_s = self.taken as f64 * dt_s;
        let b = &self.binding;
        let step = |i: &mut Instance, values: &mut [Vec<f64>], out: &mut [f64]| {
            for ((vr, _, fed), v) in b.inputs.iter().zip(values.iter_mut()) {
                for (q, e) in fed {
                    v[*e] = measured[*q];
                }
                i.set_f64(&[*vr], v)?;
            }
            i.do_step(t_s, steps as f64 * dt_s)?;
            i.get_f64(&[b.output.vr], out)
        };
        match step(&mut self.instance, &mut self.values, &mut self.output) {
            Ok(()) => {
                self.taken += steps;
                self.output[b.output.element]
            }
            Err(e) => {
                self.failed = Some(format!("{}: {e}", b.fmu.path.display()));
                0.0
            }
        }
    }

    /// Why the FMU failed, once it has (a call returned Error, Discard or Fatal).
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }
}

impl Drop for FmuController {
    fn drop(&mut self) {
        if let Ok(mut live) = LIVE.lock()
            && let Some(i) = live.iter().position(|p| *p == self.binding.fmu.path)
        {
            live.remove(i);
        }
    }
}
