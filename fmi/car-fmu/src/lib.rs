//! The car FMU's shared library: the FMI 2.0 and 3.0 co-simulation C APIs over [`emsus_car::Car`].
//!
//! The FMU holds the scenario it was exported from (`resources/scenario.toml`); its parameters
//! (the seed and the vehicle's) are applied to it as `--set` overrides would be, when the
//! importer leaves initialisation mode. Every function catches a panic and reports `fmi2Fatal`:
//! nothing unwinds into the importer.
// The FMI API is C: raw pointers from the importer, read and written here, behind checks.
#![allow(unsafe_code)]

use std::collections::BTreeMap;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};

use emsus_car::{Car, Source, Variable};

mod fmi2;
mod fmi3;
pub mod values;

type Status = c_int;
const OK: Status = 0;
const WARNING: Status = 1;
const ERROR: Status = 3;
const FATAL: Status = 4;

/// `fmi2CallbackLogger`: variadic, called here with the format `%s` and one string.
type Logger2 =
    unsafe extern "C" fn(*mut c_void, *const c_char, Status, *const c_char, *const c_char, ...);

/// `fmi3LogMessageCallback`.
type Logger3 = unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char);

/// The importer's logger, of either version.
#[derive(Clone, Copy)]
enum Logger {
    Fmi2(Logger2),
    Fmi3(Logger3),
}

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct Callbacks {
    logger: Option<Logger2>,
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
    /// An instance with nothing read yet.
    fn blank(name: &str, logger: Option<Logger>, environment: *mut c_void, logging: bool) -> Self {
        Self {
            name: CString::new(name).unwrap_or_default(),
            logger,
            environment,
            logging,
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
        }
    }

    /// Reads the scenario from the FMU's resources folder `dir` when `token` is the FMU's own
    /// (its guid, its instantiation token): the instance for the importer, else null (said why).
    fn create(mut self, dir: &Path, token: &str) -> *mut c_void {
        let refuse = |instance: &Instance, m: String| {
            instance.log(ERROR, "logStatusError", &m);
            std::ptr::null_mut()
        };
        let path = dir.join("scenario.toml");
        let content = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) => return refuse(&self, format!("cannot read {}: {e}", path.display())),
        };
        let wanted = std::fs::read_to_string(dir.join("guid")).unwrap_or_default();
        if wanted.trim() != token {
            return refuse(
                &self,
                format!(
                    "this FMU's instantiation token (guid) is {}, the importer asked for {token}",
                    wanted.trim()
                ),
            );
        }
        self.text = content;
        self.path = path;
        self.with_controller = dir.join("with-controller").is_file();
        self.vars = emsus_car::variables(self.with_controller);
        match self.scenario() {
            Ok(s) => {
                self.dt_s = s.dt_s;
                self.steps = s.steps();
                self.base = Some(s);
            }
            Err(e) => return refuse(&self, e),
        }
        Box::into_raw(Box::new(self)).cast::<c_void>()
    }

    /// Leaving initialisation mode: the car of the scenario with the parameters set.
    fn initialise(&mut self) -> Status {
        let s = match self.scenario() {
            Ok(s) => s,
            Err(e) => return self.fail(&e),
        };
        let profile = match (&s.road.kind, &s.road.file) {
            (emsus_types::scenario::RoadKind::Profile, Some(file)) => {
                match emsus_types::load::read_text_file(file, emsus_types::load::MAX_PROFILE_BYTES)
                    .map_err(|e| e.to_string())
                    .and_then(|t| emsus_road::Profile::parse(&t).map_err(|e| e.to_string()))
                {
                    Ok(p) => Some(p),
                    Err(e) => return self.fail(&format!("{}: {e}", file.display())),
                }
            }
            _ => None,
        };
        match Car::new(&s, profile, self.with_controller) {
            Ok(mut car) => {
                for (corner, a) in self.commands.iter().enumerate() {
                    car.set_command(corner, *a);
                }
                self.car = Some(car);
                OK
            }
            Err(e) => self.fail(&e.to_string()),
        }
    }

    /// Back to the state after instantiation.
    fn reset(&mut self) {
        self.car = None;
        self.set.clear();
        self.commands = [0.0; 4];
    }

    /// A communication step from `current` of `h`: a whole number of the scenario's steps.
    fn step(&mut self, current: f64, h: f64) -> Status {
        let (dt, steps) = (self.dt_s, self.steps);
        let Some(car) = self.car.as_mut() else {
            return self.fail("a step before initialisation");
        };
        let k = car.step_index();
        let n = (h / dt).round();
        if n < 1.0 || (n * dt - h).abs() > 1e-9 * h.abs().max(dt) {
            return self.fail(&format!(
                "the step must be a whole number of the scenario's dt_s = {dt} s, not {h} s"
            ));
        }
        if (current - k as f64 * dt).abs() > 1e-9 * current.abs().max(dt) {
            return self.fail(&format!(
                "the car is at t = {} s, not at the communication point {current} s",
                k as f64 * dt
            ));
        }
        if k + n as u64 > steps {
            return self.fail(&format!(
                "the scenario's road ends at t = {} s ({steps} steps)",
                steps as f64 * dt
            ));
        }
        for _ in 0..n as u64 {
            car.step();
        }
        OK
    }

    /// The car's time (s).
    fn time(&self) -> f64 {
        self.car
            .as_ref()
            .map_or(0.0, |c| c.step_index() as f64 * self.dt_s)
    }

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
        match logger {
            // SAFETY: the importer's logger, called as FMI 2.0 defines it; `%s` takes the message.
            Logger::Fmi2(log) => unsafe {
                log(
                    self.environment,
                    self.name.as_ptr(),
                    status,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr(),
                );
            },
            // SAFETY: the importer's logger, called as FMI 3.0 defines it.
            Logger::Fmi3(log) => unsafe {
                log(
                    self.environment,
                    status,
                    category.as_ptr(),
                    message.as_ptr(),
                );
            },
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

/// A mutable slice from the importer's pointer and count (empty when the count is zero).
///
/// SAFETY: `p` points at `n` writable values when `n > 0`.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> &'a mut [T] {
    if n == 0 || p.is_null() {
        &mut []
    } else {
        unsafe { std::slice::from_raw_parts_mut(p, n) }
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
