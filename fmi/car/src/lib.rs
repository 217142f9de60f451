//! `emsus-car`: the car of a scenario as a co-simulation model, for the car FMU (`fmi/car-fmu`)
//! and `emsus fmu export`. The road of the scenario (its seed and class), the plant and the four
//! actuators, stepped by the four current commands: the in-process runner's step without its
//! controllers, so that commands recorded from a run give that run's rows to the bit.
//!
//! Variables, in value-reference order: the quantities of `timeseries.csv` (outputs), the
//! measurements a controller gets (outputs), the four current commands (inputs), the seed and the
//! vehicle's parameters (parameters). After a step from t_k to t_{k+1}, the plant's quantities
//! are those of t_{k+1}, the actuator's (current, force, power, ...) those of the step just taken
//! (row k of `timeseries.csv`): the outputs never depend on the inputs of the same instant.

use std::sync::Arc;

use emsus_actuator::ActuatorTask;
use emsus_controller::ControllerTask;
use emsus_plant::PlantTask;
use emsus_road::Road;
use emsus_types::columns::{COLUMNS, Read, StepRow};
use emsus_types::samples::{ActuatorOutput, PlantState, RoadSample};
use emsus_types::{Corner, Scenario};

/// The model identifier: the name of the FMU's shared library.
pub const MODEL_IDENTIFIER: &str = "emsus_car";

mod description;
pub use description::{model_description, model_description3, time_reference};

/// What a variable is to the importer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Computed by the car.
    Output,
    /// Set by the importer before each step.
    Input,
    /// Set before initialisation.
    Parameter,
}

/// Where a variable's value comes from or goes to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// Column `column` of [`COLUMNS`], its `corner`-th value.
    Column { column: usize, corner: usize },
    /// A controller's measurement `quantity` (0 body acceleration, 1 body velocity, 2 deflection,
    /// 3 deflection rate) at `corner`.
    Measurement { quantity: usize, corner: usize },
    /// The current command of `corner`.
    Command { corner: usize },
    /// The scenario's seed.
    Seed,
    /// Vehicle parameter `param` of [`VEHICLE`], its `corner`-th value for a per-corner one.
    Vehicle { param: usize, corner: usize },
}

/// One variable of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value reference (its index in [`variables`]).
    pub vr: u32,
    /// Output, input or parameter.
    pub causality: Causality,
    /// Its unit, as FMI writes it.
    pub unit: &'static str,
    /// What it is.
    pub description: String,
    /// Its value's source.
    pub source: Source,
}

/// The controller's measurements: name, unit, what.
const MEASUREMENTS: [(&str, &str, &str); 4] = [
    (
        "body_acc_m_per_s2",
        "m/s2",
        "vertical body acceleration above the strut",
    ),
    (
        "body_m_per_s",
        "m/s",
        "vertical body velocity above the strut",
    ),
    ("deflection_m", "m", "suspension deflection"),
    ("deflection_m_per_s", "m/s", "suspension deflection rate"),
];

/// A vehicle parameter: its scenario key, unit, whether per corner, and how to read and set it.
pub struct VehicleParam {
    /// `vehicle.<key>` in a scenario.
    pub key: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Four values (FL FR RL RR) rather than one.
    pub per_corner: bool,
    /// Its value at a corner (the corner is ignored for a single value).
    pub get: fn(&emsus_types::scenario::VehicleParams, usize) -> f64,
    /// Sets it at a corner.
    pub set: fn(&mut emsus_types::scenario::VehicleParams, usize, f64),
}

macro_rules! scalar {
    ($key:ident, $unit:expr) => {
        VehicleParam {
            key: stringify!($key),
            unit: $unit,
            per_corner: false,
            get: |v, _| v.$key,
            set: |v, _, x| v.$key = x,
        }
    };
}

macro_rules! per_corner {
    ($key:ident, $unit:expr) => {
        VehicleParam {
            key: stringify!($key),
            unit: $unit,
            per_corner: true,
            get: |v, i| v.$key[i],
            set: |v, i, x| v.$key[i] = x,
        }
    };
}

/// The vehicle's parameters (the paper's Table 7) the model takes before initialisation.
pub const VEHICLE: [VehicleParam; 12] = [
    scalar!(body_mass_kg, "kg"),
    per_corner!(wheel_mass_kg, "kg"),
    scalar!(pitch_inertia_kg_m2, "kg.m2"),
    scalar!(roll_inertia_kg_m2, "kg.m2"),
    per_corner!(spring_n_per_m, "N/m"),
    per_corner!(damping_n_s_per_m, "N.s/m"),
    per_corner!(tyre_n_per_m, "N/m"),
    scalar!(cg_to_front_m, "m"),
    scalar!(cg_to_rear_m, "m"),
    scalar!(half_track_front_m, "m"),
    scalar!(half_track_rear_m, "m"),
    scalar!(gravity_m_per_s2, "m/s2"),
];

/// A unit of `timeseries.csv` as FMI writes it (ASCII).
fn fmi_unit(unit: &'static str) -> &'static str {
    match unit {
        "m/s²" => "m/s2",
        "rad/s²" => "rad/s2",
        u => u,
    }
}

/// Every variable of the model, in value-reference order; with the scenario's controllers
/// baked in (`with_controller`) it has no inputs.
pub fn variables(with_controller: bool) -> Vec<Variable> {
    let mut out: Vec<Variable> = Vec::new();
    let mut push = |name: String, causality, unit, description: String, source| {
        let vr = out.len() as u32;
        out.push(Variable {
            name,
            vr,
            causality,
            unit,
            description,
            source,
        });
    };
    let actuator = [
        "current",
        "command",
        "force",
        "voltage",
        "power",
        "copper",
        "mechanical",
    ];
    for (column, c) in COLUMNS.iter().enumerate() {
        let held = if actuator.contains(&c.name) {
            ", over the step that ended at this time (timeseries.csv's row before)"
        } else {
            ""
        };
        for corner in 0..c.width() {
            let at = match c.read {
                Read::Body(_) => String::new(),
                Read::Corner(_) => format!(" {}", Corner::ALL[corner].name()),
            };
            push(
                c.csv(corner),
                Causality::Output,
                fmi_unit(c.unit),
                format!("{}{at}{held}", c.label),
                Source::Column { column, corner },
            );
        }
    }
    for (quantity, (name, unit, what)) in MEASUREMENTS.iter().enumerate() {
        for corner in Corner::ALL {
            push(
                format!("{name}_{}", corner.suffix()),
                Causality::Output,
                unit,
                format!("{what} {}, as a controller measures it", corner.name()),
                Source::Measurement {
                    quantity,
                    corner: corner.index(),
                },
            );
        }
    }
    for corner in Corner::ALL.into_iter().filter(|_| !with_controller) {
        push(
            format!("current_command_{}", corner.suffix()),
            Causality::Input,
            "A",
            format!(
                "the current command of the {} actuator (positive: force up on the body), held \
                 over the step",
                corner.name()
            ),
            Source::Command {
                corner: corner.index(),
            },
        );
    }
    push(
        "seed".into(),
        Causality::Parameter,
        "",
        "the seed of the road's random profile".into(),
        Source::Seed,
    );
    for (param, p) in VEHICLE.iter().enumerate() {
        let corners = if p.per_corner { 4 } else { 1 };
        for corner in 0..corners {
            let name = if p.per_corner {
                format!("vehicle.{}[{}]", p.key, corner + 1)
            } else {
                format!("vehicle.{}", p.key)
            };
            let at = if p.per_corner {
                format!(" ({})", Corner::ALL[corner].name())
            } else {
                String::new()
            };
            push(
                name,
                Causality::Parameter,
                p.unit,
                format!("vehicle.{}{at} of the scenario", p.key),
                Source::Vehicle { param, corner },
            );
        }
    }
    out
}

/// The start value of a parameter in `s`.
pub fn parameter_value(s: &Scenario, source: Source) -> Option<f64> {
    match source {
        Source::Seed => Some(s.seed as f64),
        Source::Vehicle { param, corner } => Some((VEHICLE[param].get)(&s.vehicle, corner)),
        _ => None,
    }
}

/// The scenario's own controllers as the car runs them baked in (`with_controller`): built-in
/// kinds, the oracle reading `road` ahead; not those that read the look-ahead sensor, a role of
/// its own that the car does not carry (they would run on feedback only).
pub fn baked_controllers(s: &Scenario, road: &Road) -> Result<[ControllerTask; 4], CarError> {
    if s.controller.reads_sensor(None) {
        return Err(CarError(
            "the car's own controllers read the look-ahead sensor \
             (controller.preview_source = \"sensor\"), which the car FMU does not carry"
                .into(),
        ));
    }
    let [fl, fr, rl, rr] = Corner::ALL.map(|c| {
        ControllerTask::new(c, None, s, 0)
            .map(|t| t.with_road_ahead(|t| road.heights_m(t), s))
            .map_err(|e| CarError(format!("the {} controller: {e}", c.name())))
    });
    Ok([fl?, fr?, rl?, rr?])
}

/// Why the car cannot be built or stepped.
#[derive(Debug)]
pub struct CarError(pub String);

impl std::fmt::Display for CarError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CarError {}

/// The car of a scenario, stepped by current commands.
pub struct Car {
    /// Shared by the cars on one road (a long one is megabytes).
    road: Arc<Road>,
    plant: PlantTask,
    actuator: ActuatorTask,
    steps: u64,
    dt_s: f64,
    /// The step the plant's state is of.
    k: u64,
    road_k: RoadSample,
    state: PlantState,
    /// The actuator's output over the last step taken (at rest before the first).
    output: ActuatorOutput,
    commands: [f64; 4],
    /// The scenario's controllers, when baked in: they give the commands.
    controllers: Option<[ControllerTask; 4]>,
}

impl Car {
    /// The car of `s` at rest at static equilibrium at t = 0, stepped by the commands it is given,
    /// or by the scenario's own controllers (`with_controller`; built-in kinds only).
    pub fn new(
        s: &Scenario,
        profile: Option<emsus_road::Profile>,
        with_controller: bool,
    ) -> Result<Self, CarError> {
        Self::on_road(s, Arc::new(Self::road(s, profile)?), with_controller)
    }

    /// The road of `s` (its seed's), as [`Car::new`] builds it: built once, it makes several cars
    /// on the same road with [`Car::on_road`].
    pub fn road(s: &Scenario, profile: Option<emsus_road::Profile>) -> Result<Road, CarError> {
        Road::of_scenario(s, profile, &mut |_| {}).map_err(|e| CarError(e.to_string()))
    }

    /// The car of `s` on `road` (of [`Car::road`] for `s`), as [`Car::new`].
    pub fn on_road(s: &Scenario, road: Arc<Road>, with_controller: bool) -> Result<Self, CarError> {
        let steps = s.steps();
        let mut plant = PlantTask::new(&s.vehicle, steps, s.dt_s, 0);
        let road_k = road_sample(&road, 0, s.dt_s);
        let state = plant.state(&road_k);
        let controllers = match with_controller {
            true => Some(baked_controllers(s, &road)?),
            false => None,
        };
        Ok(Self {
            road,
            plant,
            actuator: ActuatorTask::new(s, 0),
            steps,
            dt_s: s.dt_s,
            k: 0,
            road_k,
            state,
            output: ActuatorOutput::default(),
            commands: [0.0; 4],
            controllers,
        })
    }

    /// Sets the current command of `corner` for the next step (A).
    pub fn set_command(&mut self, corner: usize, current_a: f64) {
        self.commands[corner] = current_a;
    }

    /// The steps of the scenario: the road ends there.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The step the state is of.
    pub fn step_index(&self) -> u64 {
        self.k
    }

    /// One step, t_k to t_{k+1}: the actuators act on the commands, the plant integrates.
    pub fn step(&mut self) {
        let commands = match self.controllers.as_mut() {
            Some(controllers) => emsus_controller::step_all(controllers, &self.state),
            None => self.commands.map(Some),
        };
        self.output = self.actuator.step(self.k, &commands, &self.state);
        self.plant.integrate(&self.road_k, &self.output);
        self.k += 1;
        self.road_k = road_sample(&self.road, self.k, self.dt_s);
        self.state = self.plant.state(&self.road_k);
    }

    /// The value of output `source`.
    pub fn output(&self, source: Source) -> f64 {
        match source {
            Source::Column { column, corner } => {
                let row = StepRow::new(&self.state, &self.output, self.steps, self.dt_s);
                COLUMNS[column].value(&row, corner)
            }
            Source::Measurement { quantity, corner } => {
                let c = &self.state.corners[corner];
                [
                    c.body_acc_m_per_s2,
                    c.body_m_per_s,
                    c.deflection_m,
                    c.deflection_m_per_s,
                ][quantity]
            }
            Source::Command { corner } => self.commands[corner],
            Source::Seed | Source::Vehicle { .. } => f64::NAN,
        }
    }
}

fn road_sample(road: &Road, k: u64, dt_s: f64) -> RoadSample {
    let w = road.window(k, dt_s);
    RoadSample {
        run_id: 0,
        step: k,
        start_m: w.start_m,
        mid_m: w.mid_m,
        end_m: w.end_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_indices_and_names_distinct() {
        let vars = variables(false);
        assert_eq!(variables(true).len(), vars.len() - 4);
        for (i, v) in vars.iter().enumerate() {
            assert_eq!(v.vr as usize, i);
        }
        let names: std::collections::BTreeSet<&str> =
            vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names.len(), vars.len());
        assert_eq!(
            vars.iter()
                .filter(|v| v.causality == Causality::Input)
                .count(),
            4
        );
    }
}
