//! The catalogue of a run's topics: every service name and setting, typed, so that no role
//! spells one (`topics::current_command(Corner::FrontLeft)`).

use emsus_types::Corner;
use emsus_types::samples::*;
pub use emsus_types::stream;

use crate::{ServiceInfo, Topic};

/// The buffer of a subscriber on the critical path (plant, controllers, actuator): the lock-step
/// needs one sample; a few more let a publisher run a little ahead (steps).
pub const STEP_BUFFER: usize = 4;

/// The buffer of the supervisor's and the logger's status subscriptions (status samples): every
/// role's ready and done with room to spare.
pub const STATUS_BUFFER: usize = 256;

/// The buffer of a role's control subscription: the start and the finish, with room to spare.
pub const CONTROL_BUFFER: usize = 16;

/// The subscribers the plant state may have: four controllers, the actuator, the supervisor, the
/// logger, and room for roles started by hand.
pub const PLANT_STATE_SUBSCRIBERS: usize = 10;

/// How far the road may run ahead of the plant (steps): more than it can fall behind in
/// one poll interval at any speed the bus reaches.
pub const ROAD_WINDOW: u64 = 1024;

/// Buffer of the supervisor's and the logger's subscriptions: their slack before they would
/// hold the plant back (steps).
pub const COLLECTOR_BUFFER: usize = 2048;

/// Road samples, road -> plant (and collectors).
pub fn road() -> Topic<RoadSample> {
    Topic::new("emsus/road".into(), stream::ROAD, COLLECTOR_BUFFER, 1, 4)
}

/// Plant state, plant -> controllers, actuator, collectors.
pub fn plant_state() -> Topic<PlantState> {
    Topic::new(
        "emsus/plant-state".into(),
        stream::PLANT_STATE,
        COLLECTOR_BUFFER,
        1,
        10,
    )
}

/// The current command of one corner, controller -> actuator.
pub fn current_command(corner: Corner) -> Topic<CurrentCommand> {
    Topic::new(
        format!("emsus/current-command/{}", corner.name()),
        stream::CURRENT_COMMAND,
        COLLECTOR_BUFFER,
        1,
        4,
    )
}

/// How many road previews the rear's subscription holds: it takes them every step, and a
/// stalled rear is skipped by the front's sparing publisher.
pub const PREVIEW_BUFFER: usize = 16;

/// The road preview of front corner `front`, front controller -> the rear controller behind it.
pub fn road_preview(front: Corner) -> Topic<RoadPreview> {
    Topic::new(
        format!("emsus/road-preview/{}", front.name()),
        stream::ROAD_PREVIEW,
        PREVIEW_BUFFER,
        1,
        2,
    )
}

/// How many look-ahead samples a subscription holds: the frames from before the run (at most
/// `emsus_types::scenario::sensor::MAX_BEFORE_RUN`), then the sensor runs at most
/// [`look_ahead_window`] steps ahead of the run's progress, a sample every frame.
pub const LOOK_AHEAD_BUFFER: usize = 128;

/// The subscribers the look-ahead may have: four controllers, the logger, room for more.
pub const LOOK_AHEAD_SUBSCRIBERS: usize = 8;

/// How far the sensor may run ahead of the actuator's output (steps) with a sample every
/// `sample_steps`: the road's window, less where the samples would not fit its subscribers'
/// buffers.
pub fn look_ahead_window(sample_steps: u64) -> u64 {
    let before = emsus_types::scenario::sensor::MAX_BEFORE_RUN;
    ROAD_WINDOW.min(sample_steps * (LOOK_AHEAD_BUFFER as u64 - before - 4))
}

/// The look-ahead sensor's samples, sensor -> the controllers that read it, the logger.
pub fn look_ahead() -> Topic<LookAhead> {
    Topic::new(
        "emsus/look-ahead".into(),
        stream::LOOK_AHEAD,
        LOOK_AHEAD_BUFFER,
        1,
        LOOK_AHEAD_SUBSCRIBERS,
    )
}

/// Actuator output, actuator -> plant, road and sensor (their progress), collectors. The plant has a
/// second publisher: it speaks for a dead actuator (no force) so that the run goes on.
pub fn actuator_output() -> Topic<ActuatorOutput> {
    Topic::new(
        "emsus/actuator-output".into(),
        stream::ACTUATOR_OUTPUT,
        COLLECTOR_BUFFER,
        2,
        5,
    )
}

/// Role status, roles -> supervisor.
pub fn status() -> Topic<RoleStatus> {
    Topic::new("emsus/status".into(), "status", STATUS_BUFFER, 16, 2)
}

/// Run control, supervisor -> roles.
pub fn control() -> Topic<Control> {
    Topic::new("emsus/control".into(), "control", CONTROL_BUFFER, 1, 16)
}

/// Every topic of a run's catalogue with its settings, a corner's topics once with `{corner}` in
/// their name (`emsus layout --json` prints them for roles in other languages).
pub fn catalogue() -> Vec<(&'static str, ServiceInfo)> {
    use emsus_types::Corner::FrontLeft;
    let per_corner = |mut info: ServiceInfo| {
        info.name = info.name.replace(FrontLeft.name(), "{corner}");
        info
    };
    vec![
        ("road", road().info()),
        ("plant_state", plant_state().info()),
        (
            "current_command",
            per_corner(current_command(FrontLeft).info()),
        ),
        ("road_preview", per_corner(road_preview(FrontLeft).info())),
        ("look_ahead", look_ahead().info()),
        ("actuator_output", actuator_output().info()),
        ("status", status().info()),
        ("control", control().info()),
    ]
}
