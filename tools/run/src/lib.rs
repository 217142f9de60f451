//! `emsus-run`: one run and its outputs, in process. Loading a scenario with its road
//! ([`input`]), the in-process runner that steps the tasks in the protocol's order ([`runner`]),
//! the metrics and the ISO 2631-1 weighting ([`metrics`], [`wk`]), the run directory and its
//! files ([`output`], [`replay`]'s records, the spectra of [`psd`] and their [`picture`]s).
//!
//! It knows nothing of the bus or the command line: the supervisor and the studies build on it.

pub mod input;
pub mod logging;
pub mod lowerexp;
pub mod metrics;
pub mod output;
pub mod picture;
pub mod psd;
pub mod python_corner;
pub mod replay;
pub mod runner;
pub mod simulate;
pub mod whole;
pub mod wk;

pub use logging::Interrupted;
