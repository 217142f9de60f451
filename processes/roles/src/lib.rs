//! `emsus-roles`: the role adapters, one module per role process. Each opens its role's ports
//! through its link to the supervisor, then loops: take the step's samples, hand them to its
//! process crate's step type (`RoadTask`, `PlantTask`, `ControllerTask`, `ActuatorTask`, `SensorTask`) or to the
//! logger's writer, publish the result. No physics and no fault logic live here; the model crates
//! and the logger below never see the bus, which is why the adapters are a crate of their own.

pub mod actuator;
pub mod controller;
mod links;
pub mod logger;
mod look;
mod pacer;
pub mod plant;
pub mod road;
pub mod sensor;
