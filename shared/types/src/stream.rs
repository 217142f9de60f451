//! The data streams of a run by the names faults use (`stream:NAME`); each is also the label of
//! its topic in the bus's catalogue.

/// Road samples, road -> plant.
pub const ROAD: &str = "road";
/// Plant states, plant -> controllers and actuator.
pub const PLANT_STATE: &str = "plant-state";
/// Current commands, controller -> actuator.
pub const CURRENT_COMMAND: &str = "current-command";
/// Actuator outputs, actuator -> plant.
pub const ACTUATOR_OUTPUT: &str = "actuator-output";

/// A front corner's road estimate, front controller -> the rear controller behind it (with
/// `controller.preview`). Not a fault target: losing its publisher is the fault it is
/// built for (the rear's preview turns off).
pub const ROAD_PREVIEW: &str = "road-preview";

/// The look-ahead sensor's frames, sensor -> the controllers that read it
/// (`controller.preview_source = "sensor"`). Its faults target the sensor (`sensor`).
pub const LOOK_AHEAD: &str = "look-ahead";

/// Every stream faults may target.
pub const ALL: [&str; 4] = [ROAD, PLANT_STATE, CURRENT_COMMAND, ACTUATOR_OUTPUT];
