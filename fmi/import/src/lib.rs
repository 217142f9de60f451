//! Importing FMUs: co-simulation FMUs of FMI 2.0 and 3.0, opened with limits
//! ([`archive::Fmu`]), their model description read with an XML parser ([`description`]), their
//! shared library loaded and stepped through the FMI C API ([`Instance`]).
//!
//! emsus's own loader, not the `fmi` crate's: that one unpacks every FMU into a temporary folder
//! of its own with no bound on the size, where emsus unpacks into the run's folder, refuses
//! entries outside it and bounds what it writes.

#![allow(unsafe_code)]

pub mod archive;
pub mod description;
mod fmi2;
mod fmi3;
mod library;
mod log;

use std::path::Path;

pub use archive::Fmu;
pub use description::{Causality, Description, Dimension, Type, Variable, Version};
pub use log::Messages;

/// Why an FMU cannot be used or failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// The file cannot be read or written.
    #[error("{file}: {what}")]
    Io {
        /// The FMU file.
        file: String,
        /// What failed.
        what: String,
    },
    /// The zip is not a usable FMU.
    #[error("{file}: {what}")]
    Archive {
        /// The FMU file.
        file: String,
        /// What is wrong.
        what: String,
    },
    /// `modelDescription.xml` is not a usable FMI model description.
    #[error("{file}: {what}")]
    Description {
        /// The file (the FMU and the entry).
        file: String,
        /// What is wrong.
        what: String,
    },
    /// The FMU is valid but not something emsus can run here.
    #[error("{file}: {what}")]
    Unsupported {
        /// The FMU file.
        file: String,
        /// Why.
        what: String,
    },
    /// Its shared library cannot be loaded or lacks a function.
    #[error("{file}: {what}")]
    Library {
        /// The library.
        file: String,
        /// Why.
        what: String,
    },
    /// A call returned a status other than OK or Warning.
    #[error("{call} returned {status}{}", last_message(.message))]
    Status {
        /// The FMI function.
        call: &'static str,
        /// The status it returned.
        status: Status,
        /// The FMU's last logged error, if it logged one.
        message: Option<String>,
    },
}

fn last_message(m: &Option<String>) -> String {
    m.as_ref()
        .map_or(String::new(), |m| format!(" (its log: {m})"))
}

/// The status an FMI function returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// All well.
    Ok,
    /// Well, with something logged.
    Warning,
    /// The step was not taken.
    Discard,
    /// The instance is unusable.
    Error,
    /// Every instance of the FMU is unusable.
    Fatal,
    /// FMI 2: asynchronous, not finished (emsus does not ask for it).
    Pending,
    /// Not an FMI status.
    Unknown(i32),
}

impl Status {
    fn of(code: i32) -> Self {
        match code {
            0 => Status::Ok,
            1 => Status::Warning,
            2 => Status::Discard,
            3 => Status::Error,
            4 => Status::Fatal,
            5 => Status::Pending,
            c => Status::Unknown(c),
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Ok => f.write_str("OK"),
            Status::Warning => f.write_str("Warning"),
            Status::Discard => f.write_str("Discard"),
            Status::Error => f.write_str("Error"),
            Status::Fatal => f.write_str("Fatal"),
            Status::Pending => f.write_str("Pending"),
            Status::Unknown(c) => write!(f, "{c}, which is not an FMI status"),
        }
    }
}

/// One co-simulation instance of an unpacked FMU, of either version.
pub enum Instance {
    /// FMI 2.0.
    Fmi2(fmi2::Fmi2),
    /// FMI 3.0.
    Fmi3(fmi3::Fmi3),
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Instance::Fmi2(_) => "Instance(FMI 2.0)",
            Instance::Fmi3(_) => "Instance(FMI 3.0)",
        })
    }
}

impl Instance {
    /// Instantiates `fmu`, unpacked in `dir`, as co-simulation instance `name`; its log messages go
    /// to `tracing` (target `fmu`) and are kept in [`Self::messages`].
    pub fn new(fmu: &Fmu, dir: &Path, name: &str) -> Result<Self, Error> {
        let entry = fmu.binary_entry()?;
        let lib = library::load(&dir.join(&entry)).map_err(|e| match e {
            Error::Library { what, .. } => Error::Library {
                file: fmu.path.display().to_string(),
                what: format!("its binary `{entry}` {what}"),
            },
            e => e,
        })?;
        let resources = dir.join("resources");
        Ok(match fmu.description.version {
            Version::Fmi2 => Instance::Fmi2(fmi2::Fmi2::new(lib, fmu, &resources, name)?),
            Version::Fmi3 => Instance::Fmi3(fmi3::Fmi3::new(lib, fmu, &resources, name)?),
        })
    }

    /// The messages it logged so far.
    pub fn messages(&self) -> &Messages {
        match self {
            Instance::Fmi2(i) => i.messages(),
            Instance::Fmi3(i) => i.messages(),
        }
    }

    /// FMI 3: enters configuration mode (to set structural parameters); FMI 2 has none.
    pub fn enter_configuration_mode(&mut self) -> Result<(), Error> {
        match self {
            Instance::Fmi2(_) => Ok(()),
            Instance::Fmi3(i) => i.enter_configuration_mode(),
        }
    }

    /// FMI 3: leaves configuration mode.
    pub fn exit_configuration_mode(&mut self) -> Result<(), Error> {
        match self {
            Instance::Fmi2(_) => Ok(()),
            Instance::Fmi3(i) => i.exit_configuration_mode(),
        }
    }

    /// Enters initialisation mode at `start_s` (FMI 2 sets up the experiment first), with a stop
    /// time if given.
    pub fn enter_initialization_mode(
        &mut self,
        start_s: f64,
        stop_s: Option<f64>,
    ) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.enter_initialization_mode(start_s, stop_s),
            Instance::Fmi3(i) => i.enter_initialization_mode(start_s, stop_s),
        }
    }

    /// Leaves initialisation mode.
    pub fn exit_initialization_mode(&mut self) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.exit_initialization_mode(),
            Instance::Fmi3(i) => i.exit_initialization_mode(),
        }
    }

    /// Sets Float64 (Real) variables: `values` holds every element of each in order (an FMI 3
    /// array has several).
    pub fn set_f64(&mut self, vrs: &[u32], values: &[f64]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.set_real(vrs, values),
            Instance::Fmi3(i) => i.set_f64(vrs, values),
        }
    }

    /// Reads Float64 (Real) variables into `out` (every element of each in order).
    pub fn get_f64(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.get_real(vrs, out),
            Instance::Fmi3(i) => i.get_f64(vrs, out),
        }
    }

    /// Sets Int32 (FMI 2 Integer) variables.
    pub fn set_i32(&mut self, vrs: &[u32], values: &[i32]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.set_integer(vrs, values),
            Instance::Fmi3(i) => i.set_i32(vrs, values),
        }
    }

    /// Reads Int32 (FMI 2 Integer) variables.
    pub fn get_i32(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.get_integer(vrs, out),
            Instance::Fmi3(i) => i.get_i32(vrs, out),
        }
    }

    /// Reads Boolean variables.
    pub fn get_bool(&mut self, vrs: &[u32], out: &mut [bool]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.get_boolean(vrs, out),
            Instance::Fmi3(i) => i.get_bool(vrs, out),
        }
    }

    /// FMI 3: sets UInt64 variables (structural parameters, in configuration mode).
    pub fn set_u64(&mut self, vrs: &[u32], values: &[u64]) -> Result<(), Error> {
        match self {
            Instance::Fmi2(_) => Err(Error::Status {
                call: "fmi2SetUInt64",
                status: Status::Error,
                message: Some("FMI 2.0 has no UInt64".into()),
            }),
            Instance::Fmi3(i) => i.set_u64(vrs, values),
        }
    }

    /// One communication step from `t_s` of `h_s`.
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), Error> {
        match self {
            Instance::Fmi2(i) => i.do_step(t_s, h_s),
            Instance::Fmi3(i) => i.do_step(t_s, h_s),
        }
    }
}

/// A call of `call` with `values` values for `vrs` variables of one value each.
fn one_each(call: &'static str, vrs: usize, values: usize) -> Result<(), Error> {
    if vrs == values {
        return Ok(());
    }
    Err(Error::Status {
        call,
        status: Status::Error,
        message: Some(format!("emsus passed {values} values for {vrs} variables")),
    })
}
