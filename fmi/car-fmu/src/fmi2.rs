//! The FMI 2.0 co-simulation functions of the car FMU (its getters and setters: `values`).

use std::ffi::{c_char, c_int, c_uint, c_void};

use super::{Callbacks, ERROR, Instance, Logger, OK, Status, text, uri_path, with};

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
        let logger = cb.and_then(|c| c.logger).map(Logger::Fmi2);
        let environment = cb.map_or(std::ptr::null_mut(), |c| c.environment);
        let instance = Instance::blank(&text(name), logger, environment, logging != 0);
        if kind != 1 {
            instance.log(
                ERROR,
                "logStatusError",
                "the emsus car is a co-simulation FMU only",
            );
            return std::ptr::null_mut();
        }
        instance.create(&uri_path(&text(resources)), &text(guid))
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
    with(c, Instance::initialise)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    with(c, |i| {
        i.reset();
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
    with(c, |i| i.step(current, h))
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
