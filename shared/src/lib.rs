//! `emsus-bus`: what every part of emsus agrees on — corner naming, units, the scenario schema and
//! its validation, the sample layouts on shared memory, the bus transport, the topic catalogue, the
//! step protocol and the per-step column table, the fault table and its watcher.
//!
//! This crate holds no physics: models live in the process crates and only read the typed
//! parameter sections defined here. Every section documents its keys, units and defaults, and every
//! default is the paper's value where the paper gives one.
//!
//! Layers, bottom up (no module imports one above it): `corner`, `rng`, `samples`, `health`,
//! `problems`; `bus` (the transport); `topics` (the catalogue); `role`, `faults`, `events`,
//! `scenario`, `columns`, `protocol`, `link` (a role's handshake with the supervisor), `load`.

pub mod bus;
pub mod columns;
pub mod corner;
pub mod events;
pub mod faults;
pub mod health;
pub mod layout;
pub mod link;
pub mod load;
pub mod problems;
pub mod protocol;
pub mod rng;
pub mod role;
pub mod samples;
pub mod scenario;
pub mod topics;
pub mod version;

pub use corner::Corner;
pub use health::Health;
pub use load::{Diagnostic, LoadedScenario, ScenarioError, load_scenario, parse_scenario};
pub use role::Role;
pub use samples::RoadWindow;
pub use scenario::Scenario;
