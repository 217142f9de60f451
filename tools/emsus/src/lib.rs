//! The `emsus` tool: the in-process runner, the metrics, the outputs of a run and the analysis
//! commands. (The supervisor of the multi-process bus joins with the bus issue.)
//!
//! Physics lives in the process crates; this crate wires them in the step protocol's order and
//! writes what a run produces.

pub mod cli;
pub mod compare;
pub mod input;
pub mod metrics;
pub mod output;
pub mod runner;
pub mod wk;
