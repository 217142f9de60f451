//! FMI 3.0 co-simulation through the C API.

use std::ffi::{CString, c_char, c_int, c_void};
use std::path::Path;

use libloading::os::unix::Library;

use crate::log::{Messages, fmi3_sink};
use crate::{Error, Fmu, Status};

type Instance = *mut c_void;
type Vr = u32;
type LogMessage = extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);

type Instantiate = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    bool,
    bool,
    *const Vr,
    usize,
    *mut c_void,
    Option<LogMessage>,
    *const c_void,
) -> Instance;
type EnterInit = unsafe extern "C" fn(Instance, bool, f64, f64, bool, f64) -> c_int;
type Plain = unsafe extern "C" fn(Instance) -> c_int;
type Set<T> = unsafe extern "C" fn(Instance, *const Vr, usize, *const T, usize) -> c_int;
type Get<T> = unsafe extern "C" fn(Instance, *const Vr, usize, *mut T, usize) -> c_int;
type DoStep = unsafe extern "C" fn(
    Instance,
    f64,
    f64,
    bool,
    *mut bool,
    *mut bool,
    *mut bool,
    *mut f64,
) -> c_int;
type Free = unsafe extern "C" fn(Instance);

/// An FMI 3.0 co-simulation instance.
pub struct Fmi3 {
    instance: Instance,
    enter_configuration_mode: Plain,
    exit_configuration_mode: Plain,
    enter_initialization_mode: EnterInit,
    exit_initialization_mode: Plain,
    set_f64: Set<f64>,
    get_f64: Get<f64>,
    set_i32: Set<i32>,
    get_i32: Get<i32>,
    set_u64: Set<u64>,
    get_bool: Get<bool>,
    do_step: DoStep,
    terminate: Plain,
    free_instance: Free,
    initialized: bool,
    /// Alive while the instance is: the FMU holds a pointer to it.
    messages: Box<Messages>,
    _lib: Library,
}

// SAFETY: as FMI 2's: one thread at a time (`&mut self`).
unsafe impl Send for Fmi3 {}

/// The function `name` of the library, of type `T` (its FMI 3.0 signature).
fn symbol<T: Copy>(lib: &Library, name: &str, file: &Path) -> Result<T, Error> {
    // SAFETY: every caller names `T` as FMI 3.0's signature of `name`.
    unsafe { crate::library::symbol(lib, name, file, "3.0") }
}

impl Fmi3 {
    pub(crate) fn new(
        lib: Library,
        fmu: &Fmu,
        resources: &Path,
        name: &str,
    ) -> Result<Self, Error> {
        let file = &fmu.path;
        let instantiate: Instantiate = symbol(&lib, "fmi3InstantiateCoSimulation", file)?;
        let messages = Messages::new(name);
        let c = |s: &str, what: &str| {
            CString::new(s).map_err(|_| Error::Unsupported {
                file: file.display().to_string(),
                what: format!("its {what} holds a NUL character"),
            })
        };
        // FMI 3: a path ending in a separator (not a URI).
        let (c_name, c_token, c_resources) = (
            c(name, "instance name")?,
            c(&fmu.description.token, "instantiationToken")?,
            c(&format!("{}/", resources.display()), "resource path")?,
        );
        let mut me = Self {
            instance: std::ptr::null_mut(),
            enter_configuration_mode: symbol(&lib, "fmi3EnterConfigurationMode", file)?,
            exit_configuration_mode: symbol(&lib, "fmi3ExitConfigurationMode", file)?,
            enter_initialization_mode: symbol(&lib, "fmi3EnterInitializationMode", file)?,
            exit_initialization_mode: symbol(&lib, "fmi3ExitInitializationMode", file)?,
            set_f64: symbol(&lib, "fmi3SetFloat64", file)?,
            get_f64: symbol(&lib, "fmi3GetFloat64", file)?,
            set_i32: symbol(&lib, "fmi3SetInt32", file)?,
            get_i32: symbol(&lib, "fmi3GetInt32", file)?,
            set_u64: symbol(&lib, "fmi3SetUInt64", file)?,
            get_bool: symbol(&lib, "fmi3GetBoolean", file)?,
            do_step: symbol(&lib, "fmi3DoStep", file)?,
            terminate: symbol(&lib, "fmi3Terminate", file)?,
            free_instance: symbol(&lib, "fmi3FreeInstance", file)?,
            initialized: false,
            messages,
            _lib: lib,
        };
        let env = &*me.messages as *const Messages as *mut c_void;
        // SAFETY: every pointer is valid for the call; `messages` outlives the instance.
        me.instance = unsafe {
            instantiate(
                c_name.as_ptr(),
                c_token.as_ptr(),
                c_resources.as_ptr(),
                false,
                true,
                false,
                false,
                std::ptr::null(),
                0,
                env,
                Some(fmi3_sink),
                std::ptr::null(),
            )
        };
        if me.instance.is_null() {
            return Err(me.messages.no_instance(file, "fmi3InstantiateCoSimulation"));
        }
        Ok(me)
    }

    pub(crate) fn messages(&self) -> &Messages {
        &self.messages
    }

    fn check(&self, call: &'static str, code: c_int) -> Result<(), Error> {
        self.messages.check(call, code)
    }

    pub(crate) fn enter_configuration_mode(&mut self) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe { (self.enter_configuration_mode)(self.instance) };
        self.check("fmi3EnterConfigurationMode", code)
    }

    pub(crate) fn exit_configuration_mode(&mut self) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe { (self.exit_configuration_mode)(self.instance) };
        self.check("fmi3ExitConfigurationMode", code)
    }

    pub(crate) fn enter_initialization_mode(
        &mut self,
        start_s: f64,
        stop_s: Option<f64>,
    ) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe {
            (self.enter_initialization_mode)(
                self.instance,
                false,
                0.0,
                start_s,
                stop_s.is_some(),
                stop_s.unwrap_or(0.0),
            )
        };
        self.check("fmi3EnterInitializationMode", code)
    }

    pub(crate) fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe { (self.exit_initialization_mode)(self.instance) };
        self.initialized = true;
        self.check("fmi3ExitInitializationMode", code)
    }

    pub(crate) fn set_f64(&mut self, vrs: &[Vr], values: &[f64]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them.
        let code = unsafe {
            (self.set_f64)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        };
        self.check("fmi3SetFloat64", code)
    }

    pub(crate) fn get_f64(&mut self, vrs: &[Vr], out: &mut [f64]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them.
        let code = unsafe {
            (self.get_f64)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                out.len(),
            )
        };
        self.check("fmi3GetFloat64", code)
    }

    pub(crate) fn set_i32(&mut self, vrs: &[Vr], values: &[i32]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them.
        let code = unsafe {
            (self.set_i32)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        };
        self.check("fmi3SetInt32", code)
    }

    pub(crate) fn get_i32(&mut self, vrs: &[Vr], out: &mut [i32]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them.
        let code = unsafe {
            (self.get_i32)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                out.len(),
            )
        };
        self.check("fmi3GetInt32", code)
    }

    pub(crate) fn set_u64(&mut self, vrs: &[Vr], values: &[u64]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them.
        let code = unsafe {
            (self.set_u64)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        };
        self.check("fmi3SetUInt64", code)
    }

    pub(crate) fn get_bool(&mut self, vrs: &[Vr], out: &mut [bool]) -> Result<(), Error> {
        // SAFETY: the slices' lengths are passed with them (fmi3Boolean is C's bool).
        let code = unsafe {
            (self.get_bool)(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                out.as_mut_ptr(),
                out.len(),
            )
        };
        self.check("fmi3GetBoolean", code)
    }

    pub(crate) fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error> {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: a live, initialised instance; the out-pointers are valid.
        let code = unsafe {
            (self.do_step)(
                self.instance,
                t_s,
                h_s,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        self.check("fmi3DoStep", code)?;
        if terminate {
            return Err(Error::Status {
                call: "fmi3DoStep",
                status: Status::Discard,
                message: Some(format!(
                    "the FMU asked to terminate the simulation at {t_s} s"
                )),
            });
        }
        Ok(())
    }
}

impl Drop for Fmi3 {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once; the library outlives it (fields drop after).
        unsafe {
            if self.initialized {
                (self.terminate)(self.instance);
            }
            (self.free_instance)(self.instance);
        }
    }
}
