//! The car FMU's shared library: the FMI 2.0 co-simulation C API over [`emsus_car::Car`].
//!
//! The FMU holds the scenario it was exported from (`resources/scenario.toml`); its parameters
//! (the seed and the vehicle's) are applied to it as `--set` overrides would be, when the
//! importer leaves initialisation mode. Every function catches a panic and reports `fmi2Fatal`:
//! nothing unwinds into the importer.
// The FMI API is C: raw pointers from the importer, read and written here, behind checks.
#![allow(unsafe_code)]

use std::collections::BTreeMap;
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::path::PathBuf;

use emsus_car::{Car, Source, Variable};

pub mod values;

type Status = c_int;
const OK: Status = 0;
const WARNING: Status = 1;
const ERROR: Status = 3;
const FATAL: Status = 4;

/// `fmi2CallbackLogger`: variadic, called here with the format `%s` and one string.
type Logger =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Callbacks {
    logger: Option<Logger>,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    environment: *mut c_void,
}

/// One instance of the FMU.
struct Instance {
    name: CString,
    logger: Option<Logger>,
    environment: *mut c_void,
    logging: bool,
    /// The scenario's text and where it lives (relative paths in it are resolved from there).
    text: String,
    path: PathBuf,
    /// The base scenario (parameters' start values), once read.
    base: Option<emsus_types::Scenario>,
    vars: Vec<Variable>,
    /// Parameters set by the importer, by value reference.
    set: BTreeMap<u32, f64>,
    commands: [f64; 4],
    /// The scenario's controllers are baked in (`resources/with-controller`): no inputs.
    with_controller: bool,
    car: Option<Car>,
    dt_s: f64,
    steps: u64,
}

impl Instance {
    fn log(&self, status: Status, category: &str, message: &str) {
        if !self.logging && status < WARNING {
            return;
        }
        let (Some(logger), Ok(category), Ok(message)) = (
            self.logger,
            CString::new(category),
            CString::new(message.replace('\0', " ")),
        ) else {
            return;
        };
        // SAFETY: the importer's logger, called as FMI 2.0 defines it; `%s` takes the message.
        unsafe {
            logger(
                self.environment,
                self.name.as_ptr(),
                status,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            );
        }
    }

    fn fail(&self, message: &str) -> Status {
        self.log(ERROR, "logStatusError", message);
        ERROR
    }

    /// The scenario with the parameters set so far, as `--set` overrides.
    fn scenario(&self) -> Result<emsus_types::Scenario, String> {
        let mut overrides = Vec::new();
        let mut vehicle = self
            .base
            .as_ref()
            .map(|b| b.vehicle.clone())
            .unwrap_or_default();
        let mut touched = std::collections::BTreeSet::new();
        for (vr, value) in &self.set {
            match self.vars[*vr as usize].source {
                Source::Seed => overrides.push(format!("seed={}", *value as i64)),
                Source::Vehicle { param, corner } => {
                    (emsus_car::VEHICLE[param].set)(&mut vehicle, corner, *value);
                    touched.insert(param);
                }
                _ => {}
            }
        }
        for param in touched {
            let p = &emsus_car::VEHICLE[param];
            let value = if p.per_corner {
                let v: Vec<String> = (0..4)
                    .map(|i| format!("{:?}", (p.get)(&vehicle, i)))
                    .collect();
                format!("[{}]", v.join(", "))
            } else {
                format!("{:?}", (p.get)(&vehicle, 0))
            };
            overrides.push(format!("vehicle.{}={value}", p.key));
        }
        emsus_types::parse_scenario(&self.path, &self.text, &overrides)
            .map(|l| l.scenario)
            .map_err(|e| e.to_string())
    }
}

/// Runs `f` on the instance behind `c`; a null instance is an error, a panic fatal.
fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> Status {
    if c.is_null() {
        return ERROR;
    }
    // SAFETY: `c` is an instance made by `fmi2Instantiate` and not yet freed (FMI's contract).
    let instance = unsafe { &mut *c.cast::<Instance>() };
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(instance))).unwrap_or(FATAL)
}

/// A slice from the importer's pointer and count (empty when the count is zero).
///
/// SAFETY: `p` points at `n` values when `n > 0`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> &'a [T] {
    if n == 0 || p.is_null() {
        &[]
    } else {
        unsafe { std::slice::from_raw_parts(p, n) }
    }
}

/// The folder of a `file:` URI.
fn uri_path(uri: &str) -> PathBuf {
    let rest = uri
        .strip_prefix("file://localhost")
        .or_else(|| uri.strip_prefix("file://"))
        .or_else(|| uri.strip_prefix("file:"))
        .unwrap_or(uri);
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        if bytes[i] == b'%'
            && let (Some(a), Some(b)) = (
                bytes.get(i + 1).copied().and_then(hex),
                bytes.get(i + 2).copied().and_then(hex),
            )
        {
            out.push((a * 16 + b) as u8);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    PathBuf::from(String::from_utf8_lossy(&out).into_owned())
}

fn text(p: *const c_char) -> String {
    if p.is_null() {
        return String::new();
    }
    // SAFETY: a NUL-terminated string from the importer.
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// # Safety
/// FMI 2.0's `fmi2Instantiate`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    name: *const c_char,
    kind: c_int,
    guid: *const c_char,
    resources: *const c_char,
    callbacks: *const Callbacks,
    _visible: c_int,
    logging: c_int,
) -> *mut c_void {
    std::panic::catch_unwind(|| {
        // SAFETY: the importer's callbacks, valid for the instance's life.
        let cb = unsafe { callbacks.as_ref() };
        let mut instance = Instance {
            name: CString::new(text(name)).unwrap_or_default(),
            logger: cb.and_then(|c| c.logger),
            environment: cb.map_or(std::ptr::null_mut(), |c| c.environment),
            logging: logging != 0,
            text: String::new(),
            path: PathBuf::new(),
            base: None,
            vars: Vec::new(),
            set: BTreeMap::new(),
            commands: [0.0; 4],
            with_controller: false,
            car: None,
            dt_s: 0.0,
            steps: 0,
        };
        let refuse = |instance: &Instance, m: String| {
            instance.log(ERROR, "logStatusError", &m);
            std::ptr::null_mut()
        };
        if kind != 1 {
            return refuse(
                &instance,
                "the emsus car is a co-simulation FMU only".into(),
            );
        }
        let dir = uri_path(&text(resources));
        let path = dir.join("scenario.toml");
        let content = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => return refuse(&instance, format!("cannot read {}: {e}", path.display())),
        };
        let wanted = std::fs::read_to_string(dir.join("guid")).unwrap_or_default();
        if wanted.trim() != text(guid) {
            return refuse(
                &instance,
                format!(
                    "this FMU's guid is {}, the importer asked for {}",
                    wanted.trim(),
                    text(guid)
                ),
            );
        }
        instance.text = content;
        instance.path = path;
        instance.with_controller = dir.join("with-controller").is_file();
        instance.vars = emsus_car::variables(instance.with_controller);
        match instance.scenario() {
            Ok(s) => {
                instance.dt_s = s.dt_s;
                instance.steps = s.steps();
                instance.base = Some(s);
            }
            Err(e) => return refuse(&instance, e),
        }
        Box::into_raw(Box::new(instance)).cast::<c_void>()
    })
    .unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// FMI 2.0's `fmi2FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: made by `fmi2Instantiate`, freed once.
        drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |i| {
        i.logging = on != 0;
        OK
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start: f64,
    _stop_defined: c_int,
    _stop: f64,
) -> Status {
    with(c, |i| {
        if start != 0.0 {
            return i.fail("the car starts at t = 0 (the scenario's road starts there)");
        }
        OK
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, |i| {
        let s = match i.scenario() {
            Ok(s) => s,
            Err(e) => return i.fail(&e),
        };
        let profile = match (&s.road.kind, &s.road.file) {
            (emsus_types::scenario::RoadKind::Profile, Some(file)) => {
                match emsus_types::load::read_text_file(file, emsus_types::load::MAX_PROFILE_BYTES)
                    .map_err(|e| e.to_string())
                    .and_then(|t| emsus_road::Profile::parse(&t).map_err(|e| e.to_string()))
                {
                    Ok(p) => Some(p),
                    Err(e) => return i.fail(&format!("{}: {e}", file.display())),
                }
            }
            _ => None,
        };
        match Car::new(&s, profile, i.with_controller) {
            Ok(mut car) => {
                for (corner, a) in i.commands.iter().enumerate() {
                    car.set_command(corner, *a);
                }
                i.car = Some(car);
                OK
            }
            Err(e) => i.fail(&e.to_string()),
        }
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |i| {
        i.car = None;
        i.set.clear();
        i.commands = [0.0; 4];
        OK
    })
}

/// # Safety
/// FMI 2.0's `fmi2DoStep`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current: f64,
    h: f64,
    _no_prior_state: c_int,
) -> Status {
    with(c, |i| {
        let (dt, steps) = (i.dt_s, i.steps);
        let Some(car) = i.car.as_mut() else {
            return i.fail("fmi2DoStep before initialisation");
        };
        let k = car.step_index();
        let n = (h / dt).round();
        if n < 1.0 || (n * dt - h).abs() > 1e-9 * h.abs().max(dt) {
            return i.fail(&format!(
                "the step must be a whole number of the scenario's dt_s = {dt} s, not {h} s"
            ));
        }
        if (current - k as f64 * dt).abs() > 1e-9 * current.abs().max(dt) {
            return i.fail(&format!(
                "the car is at t = {} s, not at the communication point {current} s",
                k as f64 * dt
            ));
        }
        if k + n as u64 > steps {
            return i.fail(&format!(
                "the scenario's road ends at t = {} s ({steps} steps)",
                steps as f64 * dt
            ));
        }
        for _ in 0..n as u64 {
            car.step();
        }
        OK
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    with(c, |i| i.fail("fmi2CancelStep: the car steps synchronously"))
}

macro_rules! unsupported {
    ($($name:ident($($arg:ty),*)),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub extern "C" fn $name(c: *mut c_void, $(_: $arg),*) -> Status {
                with(c, |i| i.fail(concat!(stringify!($name), " is not supported by the emsus car")))
            }
        )*
    };
}

unsupported!(
    fmi2GetFMUstate(*mut *mut c_void),
    fmi2SetFMUstate(*mut c_void),
    fmi2FreeFMUstate(*mut *mut c_void),
    fmi2SerializedFMUstateSize(*mut c_void, *mut usize),
    fmi2SerializeFMUstate(*mut c_void, *mut u8, usize),
    fmi2DeSerializeFMUstate(*const u8, usize, *mut *mut c_void),
    fmi2GetDirectionalDerivative(*const c_uint, usize, *const c_uint, usize, *const f64, *mut f64),
    fmi2SetRealInputDerivatives(*const c_uint, usize, *const c_int, *const f64),
    fmi2GetRealOutputDerivatives(*const c_uint, usize, *const c_int, *mut f64),
    fmi2GetStatus(c_int, *mut c_int),
    fmi2GetRealStatus(c_int, *mut f64),
    fmi2GetIntegerStatus(c_int, *mut c_int),
    fmi2GetBooleanStatus(c_int, *mut c_int),
    fmi2GetStringStatus(c_int, *mut *const c_char),
);
