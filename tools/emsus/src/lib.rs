//! The `emsus` tool: the in-process runner, the metrics, the outputs of a run and the analysis
//! commands, the supervisor of the multi-process bus and the entry point of every role process.
//!
//! Physics lives in the process crates; this crate wires them in the step protocol's order and
//! writes what a run produces.

pub mod clean;
pub mod cli;
pub mod compare;
pub mod input;
pub mod lowerexp;
pub mod magnet;
pub mod metrics;
pub mod output;
pub mod picture;
pub mod psd;
pub mod python;
pub mod replay;
pub mod report;
pub mod role;
pub mod runner;
pub mod supervisor;
pub mod sweep;
pub mod wk;
