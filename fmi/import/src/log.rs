//! Where an FMU's log messages go: `tracing` (target `fmu`, at the level of their status), and the
//! last error kept for the error a failed call returns.

use std::ffi::{CStr, c_char, c_int, c_void};
use std::sync::Mutex;

/// What an instance logged (shared with the FMU through its environment pointer).
#[derive(Debug, Default)]
pub struct Messages {
    /// The instance's name.
    pub(crate) name: String,
    last_error: Mutex<Option<String>>,
    count: Mutex<u64>,
}

impl Messages {
    pub(crate) fn new(name: &str) -> Box<Self> {
        Box::new(Self {
            name: name.to_string(),
            ..Self::default()
        })
    }

    /// The last message it logged with status Error or Fatal (or Discard).
    pub fn last_error(&self) -> Option<String> {
        self.last_error.lock().ok().and_then(|m| m.clone())
    }

    /// How many messages it logged.
    pub fn count(&self) -> u64 {
        self.count.lock().map_or(0, |c| *c)
    }

    /// `Ok` for a call that returned OK or Warning, else the error naming the call, its status
    /// and the last error this instance logged.
    pub(crate) fn check(&self, call: &'static str, code: c_int) -> Result<(), crate::Error> {
        match crate::Status::of(code) {
            crate::Status::Ok | crate::Status::Warning => Ok(()),
            status => Err(crate::Error::Status {
                call,
                status,
                message: self.last_error(),
            }),
        }
    }

    /// The error of an instantiation of the FMU `file` by `call` that returned no instance.
    pub(crate) fn no_instance(&self, file: &std::path::Path, call: &str) -> crate::Error {
        crate::Error::Unsupported {
            file: file.display().to_string(),
            what: format!(
                "{call} returned no instance{}",
                crate::last_message(&self.last_error())
            ),
        }
    }

    fn take(&self, status: c_int, category: &str, message: &str) {
        if let Ok(mut c) = self.count.lock() {
            *c += 1;
        }
        let name = &self.name;
        match crate::Status::of(status) {
            crate::Status::Ok => {
                tracing::info!(target: "fmu", instance = %name, %category, "{message}")
            }
            crate::Status::Warning => {
                tracing::warn!(target: "fmu", instance = %name, %category, "{message}")
            }
            s => {
                tracing::error!(target: "fmu", instance = %name, %category, status = %s, "{message}");
                if let Ok(mut last) = self.last_error.lock() {
                    *last = Some(message.to_string());
                }
            }
        }
    }
}

/// A C string as text (`""` for null).
pub(crate) unsafe fn text<'a>(s: *const c_char) -> std::borrow::Cow<'a, str> {
    if s.is_null() {
        return "".into();
    }
    // SAFETY: the FMU hands a NUL-terminated string valid for the call.
    unsafe { CStr::from_ptr(s) }.to_string_lossy()
}

/// The sink of both versions' loggers: `env` is the instance's `Messages`.
pub(crate) extern "C" fn sink(
    env: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    if env.is_null() {
        return;
    }
    // SAFETY: `env` is the `Messages` box the instance owns, alive until after it is freed.
    let m = unsafe { &*(env as *const Messages) };
    // SAFETY: as above, strings of the call.
    let (category, message) = unsafe { (text(category), text(message)) };
    m.take(status, &category, &message);
}

/// The FMI 3 logger (not variadic: called directly).
pub(crate) extern "C" fn fmi3_sink(
    env: *mut c_void,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    sink(env, std::ptr::null(), status, category, message);
}
