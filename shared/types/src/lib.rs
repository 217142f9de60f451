//! `emsus-types`: what every part of emsus agrees on: corner naming and units, the sample layouts
//! on shared memory (`#[repr(C)]`, with the type names iceoryx2 checks), the run identity, the
//! per-step column table, the scenario schema and its validation, the faults table and the watcher
//! of the actuator's health, the step protocol.
//!
//! It must not bring the transport: the model crates depend on it, and nothing here opens a port
//! (the samples derive iceoryx2's `ZeroCopySend` trait, which is all they take of it). It holds no
//! physics either: models live in the process crates and only read the typed parameter sections
//! defined here. Every section documents its keys, units and defaults, and every default is the
//! paper's value where the paper gives one.
//!
//! Layers, bottom up (no module imports one above it): `corner`, `rng`, `samples`, `health`,
//! `problems`, `stream`; `role`, `faults`, `events`, `scenario`, `columns`, `protocol`, `load`,
//! `layout`.

pub mod columns;
pub mod corner;
pub mod events;
pub mod faults;
pub mod health;
pub mod layout;
pub mod load;
pub mod problems;
pub mod protocol;
pub mod rng;
pub mod role;
pub mod samples;
pub mod scenario;
pub mod stream;
pub mod version;

pub use corner::Corner;
pub use health::Health;
pub use load::{
    Diagnostic, LoadedScenario, ScenarioError, load_scenario, load_scenario_as, parse_scenario,
    parse_scenario_as,
};
pub use role::Role;
pub use samples::{RoadWindow, RunId, Stamped};
pub use scenario::Scenario;
