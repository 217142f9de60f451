//! FMI 2.0 co-simulation through the C API.

use std::ffi::{CString, c_char, c_int, c_void};
use std::path::Path;

use libloading::os::unix::Library;

use crate::log::{Messages, sink};
use crate::{Error, Fmu};

type Component = *mut c_void;
type Vr = u32;

#[repr(C)]
struct Callbacks {
    logger: *const c_void,
    allocate_memory: *const c_void,
    free_memory: *const c_void,
    step_finished: *const c_void,
    component_environment: *mut c_void,
}

unsafe extern "C" {
    fn emsus_fmi_set_sink(
        s: extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char),
    );
    fn emsus_fmi2_fill_callbacks(cb: *mut Callbacks, env: *mut c_void);
}

type Instantiate = unsafe extern "C" fn(
    *const c_char,
    c_int,
    *const c_char,
    *const c_char,
    *const Callbacks,
    c_int,
    c_int,
) -> Component;
type SetupExperiment = unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> c_int;
type Plain = unsafe extern "C" fn(Component) -> c_int;
type SetReal = unsafe extern "C" fn(Component, *const Vr, usize, *const f64) -> c_int;
type GetReal = unsafe extern "C" fn(Component, *const Vr, usize, *mut f64) -> c_int;
type SetInteger = unsafe extern "C" fn(Component, *const Vr, usize, *const c_int) -> c_int;
type GetInteger = unsafe extern "C" fn(Component, *const Vr, usize, *mut c_int) -> c_int;
type DoStep = unsafe extern "C" fn(Component, f64, f64, c_int) -> c_int;
type Free = unsafe extern "C" fn(Component);

/// An FMI 2.0 co-simulation instance.
pub struct Fmi2 {
    component: Component,
    setup_experiment: SetupExperiment,
    enter_initialization_mode: Plain,
    exit_initialization_mode: Plain,
    set_real: SetReal,
    get_real: GetReal,
    set_integer: SetInteger,
    get_integer: GetInteger,
    get_boolean: GetInteger,
    do_step: DoStep,
    terminate: Plain,
    free_instance: Free,
    initialized: bool,
    /// Alive while the instance is: the FMU holds pointers into both.
    _callbacks: Box<Callbacks>,
    messages: Box<Messages>,
    _lib: Library,
}

// SAFETY: the instance is used from one thread at a time (`&mut self`); FMI 2 allows an instance
// to move between threads as long as its calls do not overlap.
unsafe impl Send for Fmi2 {}

/// The function `name` of the library, of type `T` (its FMI 2.0 signature).
fn symbol<T: Copy>(lib: &Library, name: &str, file: &Path) -> Result<T, Error> {
    // SAFETY: every caller names `T` as FMI 2.0's signature of `name`.
    unsafe { crate::library::symbol(lib, name, file, "2.0") }
}

fn c_string(s: &str, what: &str, file: &Path) -> Result<CString, Error> {
    CString::new(s).map_err(|_| Error::Unsupported {
        file: file.display().to_string(),
        what: format!("its {what} holds a NUL character"),
    })
}

impl Fmi2 {
    pub(crate) fn new(
        lib: Library,
        fmu: &Fmu,
        resources: &Path,
        name: &str,
    ) -> Result<Self, Error> {
        let file = &fmu.path;
        let instantiate: Instantiate = symbol(&lib, "fmi2Instantiate", file)?;
        let messages = Messages::new(name);
        let mut callbacks = Box::new(Callbacks {
            logger: std::ptr::null(),
            allocate_memory: std::ptr::null(),
            free_memory: std::ptr::null(),
            step_finished: std::ptr::null(),
            component_environment: std::ptr::null_mut(),
        });
        let env = &*messages as *const Messages as *mut c_void;
        // SAFETY: fills the struct with the C callbacks; the sink is a plain function.
        unsafe {
            emsus_fmi_set_sink(sink);
            emsus_fmi2_fill_callbacks(&mut *callbacks, env);
        }
        let d = &fmu.description;
        let uri = format!("file://{}", resources.display());
        let (c_name, c_guid, c_uri) = (
            c_string(name, "instance name", file)?,
            c_string(&d.token, "guid", file)?,
            c_string(&uri, "resource path", file)?,
        );
        let mut me = Self {
            component: std::ptr::null_mut(),
            setup_experiment: symbol(&lib, "fmi2SetupExperiment", file)?,
            enter_initialization_mode: symbol(&lib, "fmi2EnterInitializationMode", file)?,
            exit_initialization_mode: symbol(&lib, "fmi2ExitInitializationMode", file)?,
            set_real: symbol(&lib, "fmi2SetReal", file)?,
            get_real: symbol(&lib, "fmi2GetReal", file)?,
            set_integer: symbol(&lib, "fmi2SetInteger", file)?,
            get_integer: symbol(&lib, "fmi2GetInteger", file)?,
            get_boolean: symbol(&lib, "fmi2GetBoolean", file)?,
            do_step: symbol(&lib, "fmi2DoStep", file)?,
            terminate: symbol(&lib, "fmi2Terminate", file)?,
            free_instance: symbol(&lib, "fmi2FreeInstance", file)?,
            initialized: false,
            _callbacks: callbacks,
            messages,
            _lib: lib,
        };
        // SAFETY: every pointer is valid for the call; the callbacks outlive the instance.
        me.component = unsafe {
            instantiate(
                c_name.as_ptr(),
                1, // fmi2CoSimulation
                c_guid.as_ptr(),
                c_uri.as_ptr(),
                &*me._callbacks,
                0,
                1,
            )
        };
        if me.component.is_null() {
            return Err(me.messages.no_instance(file, "fmi2Instantiate"));
        }
        Ok(me)
    }

    pub(crate) fn messages(&self) -> &Messages {
        &self.messages
    }

    fn check(&self, call: &'static str, code: c_int) -> Result<(), Error> {
        self.messages.check(call, code)
    }

    pub(crate) fn enter_initialization_mode(
        &mut self,
        start_s: f64,
        stop_s: Option<f64>,
    ) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe {
            (self.setup_experiment)(
                self.component,
                0,
                0.0,
                start_s,
                stop_s.is_some() as c_int,
                stop_s.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", code)?;
        // SAFETY: as above.
        let code = unsafe { (self.enter_initialization_mode)(self.component) };
        self.check("fmi2EnterInitializationMode", code)
    }

    pub(crate) fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        // SAFETY: a live instance.
        let code = unsafe { (self.exit_initialization_mode)(self.component) };
        self.initialized = true;
        self.check("fmi2ExitInitializationMode", code)
    }

    pub(crate) fn set_real(&mut self, vrs: &[Vr], values: &[f64]) -> Result<(), Error> {
        crate::one_each("fmi2SetReal", vrs.len(), values.len())?;
        // SAFETY: both slices hold vrs.len() elements.
        let code =
            unsafe { (self.set_real)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetReal", code)
    }

    pub(crate) fn get_real(&mut self, vrs: &[Vr], out: &mut [f64]) -> Result<(), Error> {
        crate::one_each("fmi2GetReal", vrs.len(), out.len())?;
        // SAFETY: both slices hold vrs.len() elements.
        let code =
            unsafe { (self.get_real)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        self.check("fmi2GetReal", code)
    }

    pub(crate) fn set_integer(&mut self, vrs: &[Vr], values: &[i32]) -> Result<(), Error> {
        crate::one_each("fmi2SetInteger", vrs.len(), values.len())?;
        // SAFETY: both slices hold vrs.len() elements.
        let code =
            unsafe { (self.set_integer)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr()) };
        self.check("fmi2SetInteger", code)
    }

    pub(crate) fn get_integer(&mut self, vrs: &[Vr], out: &mut [i32]) -> Result<(), Error> {
        crate::one_each("fmi2GetInteger", vrs.len(), out.len())?;
        // SAFETY: both slices hold vrs.len() elements.
        let code = unsafe {
            (self.get_integer)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", code)
    }

    pub(crate) fn get_boolean(&mut self, vrs: &[Vr], out: &mut [bool]) -> Result<(), Error> {
        crate::one_each("fmi2GetBoolean", vrs.len(), out.len())?;
        let mut ints = vec![0 as c_int; vrs.len()];
        // SAFETY: both slices hold vrs.len() elements (fmi2Boolean is an int).
        let code = unsafe {
            (self.get_boolean)(self.component, vrs.as_ptr(), vrs.len(), ints.as_mut_ptr())
        };
        self.check("fmi2GetBoolean", code)?;
        for (o, i) in out.iter_mut().zip(ints) {
            *o = i != 0;
        }
        Ok(())
    }

    pub(crate) fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error> {
        // SAFETY: a live, initialised instance.
        let code = unsafe { (self.do_step)(self.component, t_s, h_s, 1) };
        self.check("fmi2DoStep", code)
    }
}

impl Drop for Fmi2 {
    fn drop(&mut self) {
        // SAFETY: a live instance, freed once; the library outlives it (fields drop after).
        unsafe {
            if self.initialized {
                (self.terminate)(self.component);
            }
            (self.free_instance)(self.component);
        }
    }
}
