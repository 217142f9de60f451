//! `emsus-bus`: what every part of emsus agrees on — corner naming, units, the scenario schema and its
//! validation (and, with the bus issue, the sample layouts, service names and bus set-up).
//!
//! This crate holds no physics: models live in the process crates and only read the typed
//! parameter sections defined here. Every section documents its keys, units and defaults, and every
//! default is the paper's value where the paper gives one.

pub mod corner;
pub mod load;
pub mod samples;
pub mod scenario;

pub use corner::Corner;
pub use load::{Diagnostic, LoadedScenario, ScenarioError, load_scenario, parse_scenario};
pub use samples::RoadWindow;
pub use scenario::Scenario;
