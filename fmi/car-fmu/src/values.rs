//! The car FMU's values: outputs from the car, the four commands, the seed and the vehicle's
//! parameters before initialisation; the FMI 2.0 getters and setters over them (FMI 3.0's are in
//! `fmi3`).
#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_uint, c_void};

use emsus_car::{Causality, Source};

use super::{Instance, OK, Status, slice, slice_mut, with};

/// The Float64 (Real) values of `refs` into `out` (as long); the FMI 3 `time` too.
pub(crate) fn get_f64(i: &mut Instance, refs: &[u32], out: &mut [f64]) -> Status {
    for (r, o) in refs.iter().zip(out.iter_mut()) {
        if *r as usize == i.vars.len() {
            *o = i.time();
            continue;
        }
        let Some(v) = i.vars.get(*r as usize) else {
            return i.fail(&format!("no variable has value reference {r}"));
        };
        *o = match (v.causality, v.source) {
            (Causality::Parameter, src) => i
                .set
                .get(r)
                .copied()
                .or_else(|| {
                    i.base
                        .as_ref()
                        .and_then(|b| emsus_car::parameter_value(b, src))
                })
                .unwrap_or(f64::NAN),
            (Causality::Input, Source::Command { corner }) => i.commands[corner],
            (_, src) => match &i.car {
                Some(car) => car.output(src),
                None => 0.0,
            },
        };
    }
    OK
}

/// Sets the Float64 (Real) values of `refs`: the commands any time, a vehicle parameter before
/// initialisation ends (`exit`: the function that ends it, for the message).
pub(crate) fn set_f64(i: &mut Instance, refs: &[u32], values: &[f64], exit: &str) -> Status {
    for (r, x) in refs.iter().zip(values) {
        let Some(v) = i.vars.get(*r as usize) else {
            return i.fail(&format!(
                "no variable has value reference {r} (of type Float64)"
            ));
        };
        match (v.causality, v.source) {
            (Causality::Input, Source::Command { corner }) => {
                i.commands[corner] = *x;
                if let Some(car) = i.car.as_mut() {
                    car.set_command(corner, *x);
                }
            }
            (Causality::Parameter, Source::Vehicle { .. }) if i.car.is_none() => {
                i.set.insert(*r, *x);
            }
            (Causality::Parameter, _) => {
                let name = v.name.clone();
                return i.fail(&format!("{name} is a parameter: set it before {exit}"));
            }
            _ => {
                let name = v.name.clone();
                return i.fail(&format!("{name} is an output of the car: it cannot be set"));
            }
        }
    }
    OK
}

/// The seed, for each of `refs` (each must be the seed).
pub(crate) fn get_seed(i: &mut Instance, refs: &[u32], out: &mut [u64]) -> Status {
    for (r, o) in refs.iter().zip(out.iter_mut()) {
        match i.vars.get(*r as usize).map(|v| v.source) {
            Some(Source::Seed) => {
                let base = i.base.as_ref().map_or(0.0, |b| b.seed as f64);
                *o = i.set.get(r).copied().unwrap_or(base) as u64;
            }
            _ => return i.fail(&format!("value reference {r} is not the seed")),
        }
    }
    OK
}

/// Sets the seed before initialisation ends.
pub(crate) fn set_seed(i: &mut Instance, refs: &[u32], values: &[u64]) -> Status {
    for (r, x) in refs.iter().zip(values) {
        match i.vars.get(*r as usize).map(|v| v.source) {
            Some(Source::Seed) if i.car.is_none() => {
                i.set.insert(*r, *x as f64);
            }
            _ => return i.fail(&format!("value reference {r} cannot be set now")),
        }
    }
    OK
}

/// # Safety
/// FMI 2.0's `fmi2GetReal`: `vr` and `value` hold `n` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
) -> Status {
    with(c, |i| {
        // SAFETY: FMI's contract on the arrays.
        let refs = unsafe { slice(vr, n) };
        // SAFETY: `value` holds `n` elements.
        let out = unsafe { slice_mut(value, n) };
        get_f64(i, refs, out)
    })
}

/// # Safety
/// FMI 2.0's `fmi2SetReal`: `vr` and `value` hold `n` elements.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
) -> Status {
    with(c, |i| {
        // SAFETY: FMI's contract on the arrays.
        let (refs, values) = unsafe { (slice(vr, n), slice(value, n)) };
        set_f64(i, refs, values, "fmi2ExitInitializationMode")
    })
}

/// # Safety
/// FMI 2.0's `fmi2GetInteger`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> Status {
    with(c, |i| {
        // SAFETY: FMI's contract on the arrays.
        let refs = unsafe { slice(vr, n) };
        let mut out = vec![0u64; refs.len()];
        let status = get_seed(i, refs, &mut out);
        for (j, x) in out.iter().enumerate() {
            // SAFETY: `value` holds `n` elements.
            unsafe { *value.add(j) = *x as c_int };
        }
        status
    })
}

/// # Safety
/// FMI 2.0's `fmi2SetInteger`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> Status {
    with(c, |i| {
        // SAFETY: FMI's contract on the arrays.
        let (refs, values) = unsafe { (slice(vr, n), slice(value, n)) };
        if let Some(x) = values.iter().find(|x| **x < 0) {
            return i.fail(&format!("seed must be at least 0, not {x}"));
        }
        let values: Vec<u64> = values.iter().map(|x| *x as u64).collect();
        set_seed(i, refs, &values)
    })
}

/// Getters and setters of a type the car has no variable of: nothing to do for no variable, an
/// error for any.
macro_rules! none_of {
    ($($name:ident($value:ty, $what:literal)),* $(,)?) => {
        $(
            #[unsafe(no_mangle)]
            pub extern "C" fn $name(c: *mut c_void, _: *const c_uint, n: usize, _: $value) -> Status {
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
    fmi2GetBoolean(*mut c_int, "Boolean"),
    fmi2SetBoolean(*const c_int, "Boolean"),
    fmi2GetString(*mut *const c_char, "String"),
    fmi2SetString(*const *const c_char, "String"),
);
