//! The FMI 3.0 co-simulation functions of the car FMU, over the same instance as FMI 2.0's: the
//! same variables and value references (Float64, the seed UInt64, and the independent `time`).
//! Every function of the FMI 3.0 API is exported; those of features the car does not have
//! (model exchange, clocks, FMU states, derivatives) fail saying so.

use std::ffi::{c_char, c_int, c_void};

use super::{ERROR, Instance, Logger, Logger3, OK, Status, slice, slice_mut, text, with};
use crate::values::{get_f64, get_seed, set_f64, set_seed};

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(c, |i| {
        i.logging = on;
        OK
    })
}

/// # Safety
/// FMI 3.0's `fmi3InstantiateCoSimulation`.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    resources: *const c_char,
    _visible: bool,
    logging: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const u32,
    _n_required: usize,
    environment: *mut c_void,
    logger: Option<Logger3>,
    _intermediate_update: *const c_void,
) -> *mut c_void {
    std::panic::catch_unwind(|| {
        let instance = Instance::blank(&text(name), logger.map(Logger::Fmi3), environment, logging);
        if event_mode_used {
            instance.log(ERROR, "logStatusError", "the emsus car has no event mode");
            return std::ptr::null_mut();
        }
        // FMI 3: a path (ending in a separator), not a URI.
        let dir = std::path::PathBuf::from(text(resources));
        instance.create(&dir, &text(token))
    })
    .unwrap_or(std::ptr::null_mut())
}

/// Model exchange and scheduled execution: the car is a co-simulation FMU only.
macro_rules! not_instantiated {
    ($($name:ident($($arg:ty),* $(,)?)),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub extern "C" fn $name($(_: $arg),*) -> *mut c_void {
                std::ptr::null_mut()
            }
        )*
    };
}

not_instantiated!(
    fmi3InstantiateModelExchange(
        *const c_char,
        *const c_char,
        *const c_char,
        bool,
        bool,
        *mut c_void,
        *const c_void,
    ),
    fmi3InstantiateScheduledExecution(
        *const c_char,
        *const c_char,
        *const c_char,
        bool,
        bool,
        *mut c_void,
        *const c_void,
        *const c_void,
        *const c_void,
        *const c_void,
    ),
);

/// # Safety
/// FMI 3.0's `fmi3FreeInstance`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        // SAFETY: made by `fmi3InstantiateCoSimulation`, freed once.
        drop(unsafe { Box::from_raw(c.cast::<Instance>()) });
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start: f64,
    _stop_defined: bool,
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
pub extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
    with(c, Instance::initialise)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterStepMode(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
    with(c, |_| OK)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
    with(c, |i| {
        i.reset();
        OK
    })
}

/// # Safety
/// FMI 3.0's `fmi3DoStep`: the out-pointers are valid.
#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    current: f64,
    h: f64,
    _no_prior_state: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(c, |i| {
        let status = i.step(current, h);
        let done = i.time();
        // SAFETY: FMI's contract on the out-pointers (each checked for null).
        unsafe {
            for flag in [event_handling_needed, terminate_simulation, early_return] {
                if !flag.is_null() {
                    *flag = false;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = done;
            }
        }
        status
    })
}

/// An FMI 3 getter over scalars: `n` value references, as many values, read by `get`.
///
/// SAFETY: `vr` holds `n` references and `value` `n_values` elements (FMI's contract).
unsafe fn get_scalars<T>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut T,
    n_values: usize,
    get: fn(&mut Instance, &[u32], &mut [T]) -> Status,
) -> Status {
    with(c, |i| {
        if n_values != n {
            return i.fail(&format!("{n_values} values for {n} scalar variables"));
        }
        // SAFETY: the caller's contract.
        let (refs, out) = unsafe { (slice(vr, n), slice_mut(value, n)) };
        get(i, refs, out)
    })
}

/// An FMI 3 setter over scalars: `n` value references, as many values, written by `set`.
///
/// SAFETY: `vr` holds `n` references and `value` `n_values` elements (FMI's contract).
unsafe fn set_scalars<T>(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const T,
    n_values: usize,
    set: fn(&mut Instance, &[u32], &[T]) -> Status,
) -> Status {
    with(c, |i| {
        if n_values != n {
            return i.fail(&format!("{n_values} values for {n} scalar variables"));
        }
        // SAFETY: the caller's contract.
        let (refs, values) = unsafe { (slice(vr, n), slice(value, n)) };
        set(i, refs, values)
    })
}

/// # Safety
/// FMI 3.0's `fmi3GetFloat64`: one value per variable (the car has no arrays).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetFloat64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut f64,
    n_values: usize,
) -> Status {
    // SAFETY: FMI's contract on the arrays.
    unsafe { get_scalars(c, vr, n, value, n_values, get_f64) }
}

/// # Safety
/// FMI 3.0's `fmi3SetFloat64`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetFloat64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const f64,
    n_values: usize,
) -> Status {
    // SAFETY: FMI's contract on the arrays.
    unsafe {
        set_scalars(c, vr, n, value, n_values, |i, r, v| {
            set_f64(i, r, v, "fmi3ExitInitializationMode")
        })
    }
}

/// # Safety
/// FMI 3.0's `fmi3GetUInt64` (the seed).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3GetUInt64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *mut u64,
    n_values: usize,
) -> Status {
    // SAFETY: FMI's contract on the arrays.
    unsafe { get_scalars(c, vr, n, value, n_values, get_seed) }
}

/// # Safety
/// FMI 3.0's `fmi3SetUInt64` (the seed).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi3SetUInt64(
    c: *mut c_void,
    vr: *const u32,
    n: usize,
    value: *const u64,
    n_values: usize,
) -> Status {
    // SAFETY: FMI's contract on the arrays.
    unsafe { set_scalars(c, vr, n, value, n_values, set_seed) }
}

/// Getters and setters of a type the car has no variable of: nothing to do for no variable, an
/// error for any.
macro_rules! none_of {
    ($($name:ident($value:ty, $what:literal)),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub extern "C" fn $name(c: *mut c_void, _: *const u32, n: usize, _: $value, _: usize) -> Status {
                with(c, |i| {
                    if n == 0 {
                        OK
                    } else {
                        i.fail(concat!("the car has no ", $what, " variable"))
                    }
                })
            }
        )*
    };
}

none_of!(
    fmi3GetFloat32(*mut f32, "Float32"),
    fmi3SetFloat32(*const f32, "Float32"),
    fmi3GetInt8(*mut i8, "Int8"),
    fmi3SetInt8(*const i8, "Int8"),
    fmi3GetUInt8(*mut u8, "UInt8"),
    fmi3SetUInt8(*const u8, "UInt8"),
    fmi3GetInt16(*mut i16, "Int16"),
    fmi3SetInt16(*const i16, "Int16"),
    fmi3GetUInt16(*mut u16, "UInt16"),
    fmi3SetUInt16(*const u16, "UInt16"),
    fmi3GetInt32(*mut i32, "Int32"),
    fmi3SetInt32(*const i32, "Int32"),
    fmi3GetUInt32(*mut u32, "UInt32"),
    fmi3SetUInt32(*const u32, "UInt32"),
    fmi3GetInt64(*mut i64, "Int64"),
    fmi3SetInt64(*const i64, "Int64"),
    fmi3GetBoolean(*mut bool, "Boolean"),
    fmi3SetBoolean(*const bool, "Boolean"),
    fmi3GetString(*mut *const c_char, "String"),
    fmi3SetString(*const *const c_char, "String"),
);

/// Functions of features the car does not have: each fails saying so.
macro_rules! unsupported {
    ($($name:ident($($arg:ty),* $(,)?)),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub extern "C" fn $name(c: *mut c_void, $(_: $arg),*) -> Status {
                with(c, |i| i.fail(concat!(stringify!($name), " is not supported by the emsus car")))
            }
        )*
    };
}

unsupported!(
    fmi3GetBinary(*const u32, usize, *mut usize, *mut *const u8, usize),
    fmi3SetBinary(*const u32, usize, *const usize, *const *const u8, usize),
    fmi3GetClock(*const u32, usize, *mut bool),
    fmi3SetClock(*const u32, usize, *const bool),
    fmi3GetNumberOfVariableDependencies(u32, *mut usize),
    fmi3GetVariableDependencies(u32, *mut usize, *mut u32, *mut usize, *mut c_int, usize),
    fmi3GetFMUState(*mut *mut c_void),
    fmi3SetFMUState(*mut c_void),
    fmi3FreeFMUState(*mut *mut c_void),
    fmi3SerializedFMUStateSize(*mut c_void, *mut usize),
    fmi3SerializeFMUState(*mut c_void, *mut u8, usize),
    fmi3DeserializeFMUState(*const u8, usize, *mut *mut c_void),
    fmi3GetDirectionalDerivative(
        *const u32,
        usize,
        *const u32,
        usize,
        *const f64,
        usize,
        *mut f64,
        usize,
    ),
    fmi3GetAdjointDerivative(
        *const u32,
        usize,
        *const u32,
        usize,
        *const f64,
        usize,
        *mut f64,
        usize,
    ),
    fmi3EnterConfigurationMode(),
    fmi3ExitConfigurationMode(),
    fmi3GetIntervalDecimal(*const u32, usize, *mut f64, *mut c_int),
    fmi3GetIntervalFraction(*const u32, usize, *mut u64, *mut u64, *mut c_int),
    fmi3GetShiftDecimal(*const u32, usize, *mut f64),
    fmi3GetShiftFraction(*const u32, usize, *mut u64, *mut u64),
    fmi3SetIntervalDecimal(*const u32, usize, *const f64),
    fmi3SetIntervalFraction(*const u32, usize, *const u64, *const u64),
    fmi3SetShiftDecimal(*const u32, usize, *const f64),
    fmi3SetShiftFraction(*const u32, usize, *const u64, *const u64),
    fmi3EvaluateDiscreteStates(),
    fmi3UpdateDiscreteStates(*mut bool, *mut bool, *mut bool, *mut bool, *mut bool, *mut f64),
    fmi3EnterEventMode(),
    fmi3EnterContinuousTimeMode(),
    fmi3CompletedIntegratorStep(bool, *mut bool, *mut bool),
    fmi3SetTime(f64),
    fmi3SetContinuousStates(*const f64, usize),
    fmi3GetContinuousStateDerivatives(*mut f64, usize),
    fmi3GetEventIndicators(*mut f64, usize),
    fmi3GetContinuousStates(*mut f64, usize),
    fmi3GetNominalsOfContinuousStates(*mut f64, usize),
    fmi3GetNumberOfEventIndicators(*mut usize),
    fmi3GetNumberOfContinuousStates(*mut usize),
    fmi3GetOutputDerivatives(*const u32, usize, *const i32, *mut f64, usize),
    fmi3ActivateModelPartition(u32, f64),
);
