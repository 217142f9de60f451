//! What a recording holds: one scalar series per recorded quantity of the column table
//! ([`emsus_types::columns::COLUMNS`], its `entity`), grouped by entity, for the writer, the
//! blueprint, the reader and the tests.

use std::sync::OnceLock;

use emsus_types::columns::{self, RECORDED, Recorded, StepRow};

/// Number of scalar series of one run.
pub const SERIES: usize = RECORDED;

/// Entity path of the text log of events (run start and end, role states, faults).
pub const EVENTS: &str = "events";

/// One scalar series: one of the scalars of an entity's rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Series {
    /// Entity path below the run's prefix, e.g. `deflection`.
    pub entity: String,
    /// Its place among the entity's scalars, e.g. 0 for FL.
    pub index: usize,
    /// Its name in the viewer, with the unit, e.g. `FL deflection (m)`.
    pub name: String,
    /// The `timeseries.csv` column with the same values, e.g. `defl_fl`.
    pub csv: String,
}

/// An entity of a recording and its series: several scalars of one kind per row, so that the
/// time columns are stored once for all of them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Entity {
    /// Entity path below the run's prefix.
    pub path: String,
    /// Its series, in the order of its scalars.
    pub series: Vec<Series>,
}

/// The recorded scalars in frame order, computed once.
fn order() -> &'static [Recorded] {
    static ORDER: OnceLock<Vec<Recorded>> = OnceLock::new();
    ORDER.get_or_init(columns::recorded)
}

/// Every entity of a run, in the order of [`Frame::values`].
pub fn entities() -> Vec<Entity> {
    let mut out: Vec<Entity> = Vec::new();
    for r in order() {
        let series = Series {
            entity: r.entity.to_string(),
            index: r.index,
            name: r.column.series_name(r.value),
            csv: r.column.csv(r.value),
        };
        match out.last_mut() {
            Some(e) if e.path == r.entity => e.series.push(series),
            _ => out.push(Entity {
                path: r.entity.to_string(),
                series: vec![series],
            }),
        }
    }
    out
}

/// Every series of a run, in the order of [`Frame::values`].
pub fn series() -> Vec<Series> {
    entities().into_iter().flat_map(|e| e.series).collect()
}

/// Each corner's colour, the same in every panel, in `run` and `compare` alike (FL blue, FR orange,
/// RL green, RR purple).
pub const CORNER_COLOURS: [[u8; 3]; 4] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [148, 103, 189],
];

/// The names of [`CORNER_COLOURS`], for the recording's colour key.
pub const CORNER_COLOUR_NAMES: [&str; 4] = ["blue", "orange", "green", "purple"];

/// Colours of the body's series (heave, pitch, roll and their kin), by their place in the entity.
const BODY_COLOURS: [[u8; 3]; 3] = [[214, 39, 40], [23, 190, 207], [140, 86, 75]];

/// The names of the body's colours (heave, pitch, roll).
pub const BODY_COLOUR_NAMES: [&str; 3] = ["red", "cyan", "brown"];

/// The recording prefix of the passive car of a comparison, drawn muted.
pub const PASSIVE: &str = "passive";

/// The colour of a series of the run under `prefix`: a corner's series in the corner's colour (a
/// command lighter than the current it asks for), a body series in its own; the passive car of a
/// comparison in grey, the command lighter, so the active car stands out in every panel.
pub fn colour(prefix: &str, s: &Series) -> [u8; 3] {
    let corner = ["FL", "FR", "RL", "RR"]
        .iter()
        .position(|c| s.name.starts_with(&format!("{c} ")));
    let base = match corner {
        Some(c) => CORNER_COLOURS[c],
        // By the quantity, not the place in the entity: the pitch angle in pitch's colour.
        None => ["heave", "pitch", "roll"]
            .iter()
            .position(|q| s.name.contains(q))
            .map_or(BODY_COLOURS[s.index % BODY_COLOURS.len()], |q| {
                BODY_COLOURS[q]
            }),
    };
    let toward = |c: [u8; 3], to: [u8; 3], f: f64| {
        std::array::from_fn(|i| (c[i] as f64 + (to[i] as f64 - c[i] as f64) * f).round() as u8)
    };
    let base = if prefix == PASSIVE {
        toward(base, [150, 150, 150], 0.8)
    } else {
        base
    };
    if s.name.contains("command") {
        toward(base, [255, 255, 255], 0.45)
    } else {
        base
    }
}

/// A panel of the default layout: a title and the entity subtrees it shows.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title: short, so that it is read whole in a small panel.
    pub title: &'static str,
    /// Subtrees below a run's prefix.
    pub paths: &'static [&'static str],
    /// Per-corner series in one panel for the front corners and one for the rear: in a
    /// comparison (eight series of two cars), or always (eight series of one car).
    pub split: Split,
    /// In a comparison, only the active car's: the passive car's is zero (current, force) or the
    /// same (road).
    pub active_only: bool,
}

/// When a per-corner panel is split into front and rear.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Never: four series.
    Never,
    /// In a comparison: four series of each car.
    Comparing,
    /// Always: two series per corner (the current and its command).
    Always,
}

impl Panel {
    /// Whether the panel is split front and rear.
    pub fn is_split(&self, comparing: bool) -> bool {
        match self.split {
            Split::Never => false,
            Split::Comparing => comparing,
            Split::Always => true,
        }
    }

    /// The time-series views of the panel: two when split.
    pub fn views(&self, comparing: bool) -> usize {
        1 + usize::from(self.is_split(comparing))
    }
}

const fn panel(title: &'static str, paths: &'static [&'static str]) -> Panel {
    Panel {
        title,
        paths,
        split: Split::Never,
        active_only: false,
    }
}

/// The time-series panels of the default blueprint.
pub const PANELS: [Panel; 7] = [
    panel("Body acceleration", &["body/acceleration"]),
    panel("Heave, pitch, roll", &["body/heave", "body/angle"]),
    Panel {
        split: Split::Comparing,
        ..panel("Deflection", &["deflection"])
    },
    Panel {
        split: Split::Comparing,
        ..panel("Tyre load", &["tyre_load"])
    },
    Panel {
        split: Split::Always,
        active_only: true,
        ..panel("Current", &["current"])
    },
    Panel {
        active_only: true,
        ..panel("Force", &["force"])
    },
    Panel {
        active_only: true,
        ..panel("Road", &["road"])
    },
];

/// Everything recorded of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Step k.
    pub step: u64,
    /// t_k (s).
    pub t_s: f64,
    /// The value of every series, in the order of [`series`].
    pub values: [f64; SERIES],
    /// Per corner, whether the tyre touches the road (the 3D view draws a lifted wheel red).
    pub contact: [bool; 4],
}

impl Frame {
    /// The frame of a row: the same values `timeseries.csv` holds, read through the column table.
    pub fn of(row: &StepRow) -> Self {
        let mut values = [0.0; SERIES];
        for (v, r) in values.iter_mut().zip(order()) {
            *v = r.column.value(row, r.value);
        }
        Self {
            step: row.k,
            t_s: row.t_s,
            values,
            contact: row.state.corners.map(|c| c.in_contact != 0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::samples::{ActuatorOutput, PlantState};

    #[test]
    fn every_series_has_a_distinct_name_and_csv_column_and_a_unit() {
        let s = series();
        assert_eq!(s.len(), SERIES);
        let names: std::collections::BTreeSet<_> = s.iter().map(|x| &x.name).collect();
        let csv: std::collections::BTreeSet<_> = s.iter().map(|x| &x.csv).collect();
        assert_eq!((names.len(), csv.len()), (SERIES, SERIES));
        assert!(s.iter().all(|x| x.name.ends_with(')')), "{s:?}");
        // Every entity is shown by a panel.
        for e in entities() {
            assert!(
                PANELS
                    .iter()
                    .any(|p| p.paths.iter().any(|q| e.path.starts_with(q))),
                "{} is in no panel",
                e.path
            );
        }
    }

    #[test]
    fn a_corner_has_one_colour_in_every_panel_and_the_passive_car_is_grey() {
        let s = series();
        let of = |csv: &str| s.iter().find(|x| x.csv == csv).expect(csv);
        for (c, corner) in ["fl", "fr", "rl", "rr"].iter().enumerate() {
            for q in ["defl", "tyre", "force", "road", "current"] {
                assert_eq!(
                    colour("", of(&format!("{q}_{corner}"))),
                    CORNER_COLOURS[c],
                    "{q}_{corner}"
                );
            }
            assert_eq!(
                colour("active", of(&format!("defl_{corner}"))),
                CORNER_COLOURS[c]
            );
            // Passive: muted, a grey with a fifth of the corner's saturation left.
            let spread = |p: [u8; 3]| p.iter().max().unwrap_or(&0) - p.iter().min().unwrap_or(&0);
            let p = colour(PASSIVE, of(&format!("defl_{corner}")));
            assert!(4 * spread(p) <= spread(CORNER_COLOURS[c]), "{p:?}");
        }
        // A command is lighter than its current.
        let (cmd, cur) = (colour("", of("command_fl")), colour("", of("current_fl")));
        assert!(cmd.iter().zip(cur).all(|(a, b)| *a >= b) && cmd != cur);
        // The body's three accelerations are told apart.
        let body: std::collections::BTreeSet<_> = ["heave_acc", "pitch_acc", "roll_acc"]
            .iter()
            .map(|q| colour("", of(q)))
            .collect();
        assert_eq!(body.len(), 3);
        // An angle in its acceleration's colour.
        assert_eq!(colour("", of("pitch")), colour("", of("pitch_acc")));
        assert_eq!(colour("", of("roll")), colour("", of("roll_acc")));
        assert_eq!(colour("", of("heave")), colour("", of("heave_acc")));
    }

    #[test]
    fn values_follow_the_series_order() {
        let mut state = PlantState {
            heave_acc_m_per_s2: 1.0,
            roll_rad: 6.0,
            road_m: [31.0, 32.0, 33.0, 34.0],
            ..PlantState::default()
        };
        state.corners[0].deflection_m = 7.0;
        state.corners[3].deflection_m = 10.0;
        let output = ActuatorOutput::default();
        let row = StepRow::new(&state, &output, 1, 0.001);
        let v = Frame::of(&row).values;
        let s = series();
        let at = |csv: &str| v[s.iter().position(|x| x.csv == csv).expect(csv)];
        assert_eq!(at("heave_acc"), 1.0);
        assert_eq!(at("roll"), 6.0);
        assert_eq!(at("defl_fl"), 7.0);
        assert_eq!(at("defl_rr"), 10.0);
        assert_eq!(at("road_rl"), 33.0);
    }
}
