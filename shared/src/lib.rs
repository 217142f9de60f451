//! `emsus-bus`: what every part of emsus agrees on — corner naming, units, the scenario schema and its
//! validation the sample layouts on shared memory, the service names and settings, and the bus set-up.
//!
//! This crate holds no physics: models live in the process crates and only read the typed
//! parameter sections defined here. Every section documents its keys, units and defaults, and every
//! default is the paper's value where the paper gives one.

pub mod bus;
pub mod corner;
pub mod faults;
pub mod load;
pub mod role;
pub mod samples;
pub mod scenario;

pub use corner::Corner;
pub use load::{Diagnostic, LoadedScenario, ScenarioError, load_scenario, parse_scenario};
pub use role::Role;
pub use samples::RoadWindow;
pub use scenario::Scenario;
