//! Everything of one step that leaves a run ([`StepRow`]: the plant state and the actuator output
//! of the step, as both runners produce them), and the one table of per-step quantities
//! ([`COLUMNS`]) that `timeseries.csv`, the recording's series and its frames are all made from.
//! A new recorded quantity is one row of the table.

use std::fmt::Write as _;

use crate::Corner;
use crate::samples::{ActuatorOutput, PlantState};

/// Everything of one step that leaves the runner: `PlantState{k}` and `ActuatorOutput{k}`, read
/// where they are (a step's two samples, or a sample received on the bus), not copied.
#[derive(Debug, Clone, Copy)]
pub struct StepRow<'a> {
    /// Step index.
    pub k: u64,
    /// t_k = k dt (s).
    pub t_s: f64,
    /// The plant state at t_k (outputs with the force held over the previous step).
    pub state: &'a PlantState,
    /// The actuator output held over step k (with the commands it acted on).
    pub output: &'a ActuatorOutput,
    /// False for the last row, which no step follows.
    pub held_over_step: bool,
}

impl<'a> StepRow<'a> {
    /// The row of the step the two samples describe, of a run of `steps` steps of `dt_s`.
    pub fn new(state: &'a PlantState, output: &'a ActuatorOutput, steps: u64, dt_s: f64) -> Self {
        Self {
            k: state.step,
            t_s: state.step as f64 * dt_s,
            state,
            output,
            held_over_step: state.step < steps,
        }
    }
}

/// How a column reads its value from a row.
#[derive(Clone, Copy)]
pub enum Read {
    /// One value per row.
    Body(fn(&StepRow) -> f64),
    /// One value per corner (FL, FR, RL, RR by index).
    Corner(fn(&StepRow, usize) -> f64),
}

/// One per-step quantity.
#[derive(Clone, Copy)]
pub struct Column {
    /// Its `timeseries.csv` column, or the prefix of its four (`defl` gives `defl_fl` ...).
    pub name: &'static str,
    /// Its name in the viewer, without corner or unit.
    pub label: &'static str,
    /// Its unit.
    pub unit: &'static str,
    /// The recording's entity it is logged under; `None`: not recorded (CSV only).
    pub entity: Option<&'static str>,
    /// How to read it.
    pub read: Read,
    /// The name (the prefix, for a corner quantity) of its spectrum in `psd.csv`; `None`: a run
    /// writes no spectrum of it.
    pub spectrum: Option<&'static str>,
}

impl Column {
    /// The values it has per row: 1, or 4 for a corner quantity.
    pub const fn width(&self) -> usize {
        match self.read {
            Read::Body(_) => 1,
            Read::Corner(_) => 4,
        }
    }

    /// Its value in `row` (`corner` is ignored for a body quantity).
    pub fn value(&self, row: &StepRow, corner: usize) -> f64 {
        match self.read {
            Read::Body(f) => f(row),
            Read::Corner(f) => f(row, corner),
        }
    }

    /// The CSV column of its `i`-th value.
    pub fn csv(&self, i: usize) -> String {
        match self.read {
            Read::Body(_) => self.name.to_string(),
            Read::Corner(_) => format!("{}_{}", self.name, Corner::ALL[i].suffix()),
        }
    }

    /// The viewer's name of its `i`-th value, with the unit: `FL deflection (m)`.
    pub fn series_name(&self, i: usize) -> String {
        match self.read {
            Read::Body(_) => format!("{} ({})", self.label, self.unit),
            Read::Corner(_) => format!("{} {} ({})", Corner::ALL[i].name(), self.label, self.unit),
        }
    }
}

/// A body quantity (one value per row).
const fn body(
    name: &'static str,
    label: &'static str,
    unit: &'static str,
    entity: Option<&'static str>,
    read: fn(&StepRow) -> f64,
) -> Column {
    column(name, label, unit, entity, Read::Body(read))
}

/// A corner quantity (four values per row).
const fn corner(
    name: &'static str,
    label: &'static str,
    unit: &'static str,
    entity: Option<&'static str>,
    read: fn(&StepRow, usize) -> f64,
) -> Column {
    column(name, label, unit, entity, Read::Corner(read))
}

const fn column(
    name: &'static str,
    label: &'static str,
    unit: &'static str,
    entity: Option<&'static str>,
    read: Read,
) -> Column {
    Column {
        name,
        label,
        unit,
        entity,
        read,
        spectrum: None,
    }
}

impl Column {
    /// The column with a spectrum named `name` in `psd.csv`.
    const fn with_spectrum(self, name: &'static str) -> Column {
        Column {
            spectrum: Some(name),
            ..self
        }
    }
}

/// Every per-step quantity, in `timeseries.csv` order after `t`: those of
/// `golden/passive_bump.csv` first, then the actuator and the road per corner, then the body
/// heave, pitch and roll, then the coils' voltage, electrical power drawn, copper loss and
/// mechanical power per corner.
pub const COLUMNS: [Column; 16] = [
    body(
        "heave_acc",
        "heave acceleration",
        "m/s²",
        Some("body/acceleration"),
        |r| r.state.heave_acc_m_per_s2,
    )
    .with_spectrum("heave_acc"),
    body(
        "pitch_acc",
        "pitch acceleration",
        "rad/s²",
        Some("body/acceleration"),
        |r| r.state.pitch_acc_rad_per_s2,
    )
    .with_spectrum("pitch_acc"),
    body(
        "roll_acc",
        "roll acceleration",
        "rad/s²",
        Some("body/acceleration"),
        |r| r.state.roll_acc_rad_per_s2,
    )
    .with_spectrum("roll_acc"),
    corner("defl", "deflection", "m", Some("deflection"), |r, i| {
        r.state.corners[i].deflection_m
    }),
    corner(
        "tyre",
        "dynamic tyre load",
        "N",
        Some("tyre_load"),
        |r, i| r.state.corners[i].tyre_load_n,
    )
    .with_spectrum("tyre_load"),
    corner(
        "current",
        "actual current",
        "A",
        Some("current/actual"),
        |r, i| r.output.corners[i].current_a,
    ),
    corner(
        "command",
        "current command",
        "A",
        Some("current/command"),
        |r, i| r.output.corners[i].command_a,
    ),
    corner("force", "actuator force", "N", Some("force"), |r, i| {
        r.output.corners[i].force_n
    }),
    corner("road", "road height", "m", Some("road"), |r, i| {
        r.state.road_m[i]
    })
    .with_spectrum("road"),
    body("heave", "heave", "m", Some("body/heave"), |r| {
        r.state.heave_m
    }),
    body("pitch", "pitch angle", "rad", Some("body/angle"), |r| {
        r.state.pitch_rad
    }),
    body("roll", "roll angle", "rad", Some("body/angle"), |r| {
        r.state.roll_rad
    }),
    corner("voltage", "coil voltage", "V", None, |r, i| {
        r.output.corners[i].voltage_v
    }),
    corner("power", "electrical power drawn", "W", None, |r, i| {
        r.output.corners[i].power_w
    }),
    corner("copper", "copper loss", "W", None, |r, i| {
        r.output.corners[i].copper_w
    }),
    corner("mechanical", "mechanical power", "W", None, |r, i| {
        r.output.corners[i].mechanical_w
    }),
];

/// The first quantity of `row` that is not a finite number (a plant that diverged), as its CSV
/// column and value. A command is not one: a missing command is NaN by design.
pub fn first_non_finite(row: &StepRow) -> Option<(String, f64)> {
    let quantities = || COLUMNS.iter().filter(|c| c.name != "command");
    // One sum first: NaN and infinities carry through it, so a finite row is looked at once.
    let sum: f64 = quantities()
        .map(|c| (0..c.width()).map(|i| c.value(row, i)).sum::<f64>())
        .sum();
    if sum.is_finite() {
        return None;
    }
    quantities().find_map(|c| {
        (0..c.width()).find_map(|i| {
            let v = c.value(row, i);
            (!v.is_finite()).then(|| (c.csv(i), v))
        })
    })
}

/// What `row` shows of a plant that diverged: a message naming its first quantity that is not a
/// finite number, and the step.
pub fn divergence(row: &StepRow) -> Option<String> {
    first_non_finite(row).map(|(name, v)| {
        format!(
            "the plant diverged: `{name}` is {v} at step {} (t = {} s)",
            row.k, row.t_s
        )
    })
}

/// The number of recorded scalars per step.
pub const RECORDED: usize = {
    let mut n = 0;
    let mut i = 0;
    while i < COLUMNS.len() {
        if COLUMNS[i].entity.is_some() {
            n += COLUMNS[i].width();
        }
        i += 1;
    }
    n
};

/// One recorded scalar: its column, the value's index in it (the corner), its entity and its
/// place among the entity's scalars.
#[derive(Clone, Copy)]
pub struct Recorded {
    /// The column.
    pub column: &'static Column,
    /// The value's index in the column (the corner of a corner quantity).
    pub value: usize,
    /// The recording's entity.
    pub entity: &'static str,
    /// Its place among the entity's scalars.
    pub index: usize,
}

/// Every recorded scalar, grouped by entity (entities in the order the table first names them,
/// scalars in table order), so that an entity's scalars are one contiguous run.
pub fn recorded() -> Vec<Recorded> {
    let mut entities: Vec<&'static str> = Vec::new();
    for c in &COLUMNS {
        if let Some(e) = c.entity
            && !entities.contains(&e)
        {
            entities.push(e);
        }
    }
    let mut out = Vec::with_capacity(RECORDED);
    for e in entities {
        let mut index = 0;
        for c in COLUMNS.iter().filter(|c| c.entity == Some(e)) {
            for value in 0..c.width() {
                out.push(Recorded {
                    column: c,
                    value,
                    entity: e,
                    index,
                });
                index += 1;
            }
        }
    }
    out
}

/// The header of `timeseries.csv`.
pub fn csv_header() -> String {
    let mut cols = vec!["t".to_string()];
    for c in &COLUMNS {
        cols.extend((0..c.width()).map(|i| c.csv(i)));
    }
    cols.join(",")
}

/// The values of a row in the order of `timeseries.csv`'s columns, `t` first.
pub fn row_values<'r>(row: &'r StepRow<'r>) -> impl Iterator<Item = f64> + 'r {
    std::iter::once(row.t_s).chain(
        COLUMNS
            .iter()
            .flat_map(move |c| (0..c.width()).map(move |i| c.value(row, i))),
    )
}

/// One CSV line for a row, with its newline (shortest round-trip formatting, so the file is
/// exact and stable).
pub fn csv_line(row: &StepRow, line: &mut String) {
    line.clear();
    for (i, v) in row_values(row).enumerate() {
        let _ = match i {
            0 => write!(line, "{v}"),
            _ => write!(line, ",{v}"),
        };
    }
    line.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_starts_with_the_golden_columns_and_names_are_distinct() {
        let header = csv_header();
        assert!(header.starts_with(
            "t,heave_acc,pitch_acc,roll_acc,defl_fl,defl_fr,defl_rl,defl_rr,tyre_fl,tyre_fr,\
             tyre_rl,tyre_rr,"
        ));
        let names: Vec<&str> = header.split(',').collect();
        let distinct: std::collections::BTreeSet<_> = names.iter().collect();
        assert_eq!(distinct.len(), names.len());
        // t, six body quantities, ten corner quantities.
        assert_eq!(names.len(), 1 + 6 + 10 * 4);
    }

    #[test]
    fn a_line_has_a_value_per_header_column_read_from_its_sample_field() {
        let mut state = PlantState {
            step: 7,
            heave_acc_m_per_s2: 1.5,
            roll_rad: -2.0,
            ..PlantState::default()
        };
        state.corners[2].deflection_m = 0.25;
        let mut output = ActuatorOutput {
            step: 7,
            ..ActuatorOutput::default()
        };
        output.corners[3].mechanical_w = 9.0;
        let row = StepRow::new(&state, &output, 10, 0.5);
        let mut line = String::new();
        csv_line(&row, &mut line);
        let values: Vec<&str> = line.trim_end().split(',').collect();
        let header = csv_header();
        let at = |name: &str| values[header.split(',').position(|h| h == name).expect(name)];
        assert_eq!(values.len(), header.split(',').count());
        assert_eq!(at("t"), "3.5");
        assert_eq!(at("heave_acc"), "1.5");
        assert_eq!(at("defl_rl"), "0.25");
        assert_eq!(at("roll"), "-2");
        assert_eq!(at("mechanical_rr"), "9");
        assert!(row.held_over_step);
    }

    #[test]
    fn the_first_non_finite_quantity_is_named_and_a_missing_command_is_not_one() {
        let mut state = PlantState::default();
        let mut output = ActuatorOutput::default();
        output.corners[0].command_a = f64::NAN;
        assert_eq!(
            first_non_finite(&StepRow::new(&state, &output, 10, 0.5)),
            None
        );
        state.corners[1].tyre_load_n = f64::INFINITY;
        state.roll_rad = f64::NAN;
        let found = first_non_finite(&StepRow::new(&state, &output, 10, 0.5));
        assert_eq!(found, Some(("tyre_fr".to_string(), f64::INFINITY)));
    }

    #[test]
    fn recorded_scalars_are_grouped_by_entity() {
        let r = recorded();
        assert_eq!(r.len(), RECORDED);
        assert_eq!(RECORDED, 6 + 4 * 6);
        for w in r.windows(2) {
            if w[0].entity == w[1].entity {
                assert_eq!(w[1].index, w[0].index + 1);
            } else {
                assert!(
                    r.iter().filter(|x| x.entity == w[0].entity).count() == w[0].index + 1,
                    "{} is not contiguous",
                    w[0].entity
                );
            }
        }
    }
}
