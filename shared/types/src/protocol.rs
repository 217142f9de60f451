//! The step protocol, in one place: both runners follow it, the in-process runner
//! (`emsus_run::runner`) in one thread and the role processes over the bus, through the same task
//! types (`RoadTask`, `PlantTask`, `ControllerTask`, `ActuatorTask` in the process crates), so a
//! multi-process run and an in-process run of the same scenario give bit-identical outputs.
//!
//! Step k covers [t_k, t_k+1), t_k = k dt. For k = 0 ..= steps:
//! 1. **road**: `RoadTask::step(k)` gives `RoadSample{k}`, the heights under each wheel at t_k,
//!    t_k + dt/2 and t_k + dt. It depends on nothing, so over the bus it runs ahead of the plant
//!    by at most the bus's `topics::ROAD_WINDOW` steps.
//! 2. **plant**: `PlantTask::state(&road)` gives `PlantState{k}`: the state and outputs at t_k,
//!    computed with the force held over the previous step (at k = 0 the car is at rest on the
//!    road under its wheels).
//! 3. **controllers**: each corner's `ControllerTask::step(&state)` gives `CurrentCommand{k}`
//!    (its fault schedule applied: a dropped state is held, a faulty output replaced).
//! 4. **actuator**: `ActuatorTask::step(k, &commands, &state)` gives `ActuatorOutput{k}`: force,
//!    current, power and health per corner. A missing command is zero current at its corner.
//! 5. **plant**: `PlantTask::integrate(&road, &output)` integrates [t_k, t_k+1] with that force
//!    held (not after the last step, k = steps).
//! 6. The row of step k is `StepRow::new(PlantState{k}, ActuatorOutput{k})`
//!    ([`crate::columns::StepRow`]); the supervisor and the logger read it off the bus, the
//!    in-process runner hands it on directly.
//!
//! Every sample carries the step index and the run id; over the bus one of another run or step is
//! counted and dropped, never used.
