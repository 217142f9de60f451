//! What a recording holds: one scalar series per quantity, named once here for the writer, the
//! blueprint, the reader and the tests.

use emsus_bus::Corner;
use emsus_bus::samples::{ActuatorOutput, CurrentCommand, PlantState, RoadSample};

/// One member of a group: label, unit, `timeseries.csv` column.
struct Member {
    label: &'static str,
    unit: &'static str,
    csv: &'static str,
}

/// Quantities of the body, logged together per entity (one scalar each per row).
const BODY: [(&str, &[Member]); 3] = [
    (
        "body/acceleration",
        &[
            Member {
                label: "heave acceleration",
                unit: "m/s²",
                csv: "heave_acc",
            },
            Member {
                label: "pitch acceleration",
                unit: "rad/s²",
                csv: "pitch_acc",
            },
            Member {
                label: "roll acceleration",
                unit: "rad/s²",
                csv: "roll_acc",
            },
        ],
    ),
    (
        "body/heave",
        &[Member {
            label: "heave",
            unit: "m",
            csv: "heave",
        }],
    ),
    (
        "body/angle",
        &[
            Member {
                label: "pitch angle",
                unit: "rad",
                csv: "pitch",
            },
            Member {
                label: "roll angle",
                unit: "rad",
                csv: "roll",
            },
        ],
    ),
];

/// Quantities of each corner: one entity each, with the corners FL FR RL RR as its four series.
const CORNER: [(&str, Member); 6] = [
    (
        "deflection",
        Member {
            label: "deflection",
            unit: "m",
            csv: "defl",
        },
    ),
    (
        "tyre_load",
        Member {
            label: "dynamic tyre load",
            unit: "N",
            csv: "tyre",
        },
    ),
    (
        "current/command",
        Member {
            label: "current command",
            unit: "A",
            csv: "command",
        },
    ),
    (
        "current/actual",
        Member {
            label: "actual current",
            unit: "A",
            csv: "current",
        },
    ),
    (
        "force",
        Member {
            label: "actuator force",
            unit: "N",
            csv: "force",
        },
    ),
    (
        "road",
        Member {
            label: "road height",
            unit: "m",
            csv: "road",
        },
    ),
];

/// Number of scalar series of one run.
pub const SERIES: usize = 6 + 4 * CORNER.len();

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

/// Every entity of a run, in the order of [`Frame::values`].
pub fn entities() -> Vec<Entity> {
    let member = |path: &str, index: usize, name: String, csv: String| Series {
        entity: path.to_string(),
        index,
        name,
        csv,
    };
    let body = BODY.iter().map(|(path, members)| Entity {
        path: path.to_string(),
        series: members
            .iter()
            .enumerate()
            .map(|(i, m)| {
                member(
                    path,
                    i,
                    format!("{} ({})", m.label, m.unit),
                    m.csv.to_string(),
                )
            })
            .collect(),
    });
    let corners = CORNER.iter().map(|(path, m)| Entity {
        path: path.to_string(),
        series: Corner::ALL
            .iter()
            .map(|c| {
                member(
                    path,
                    c.index(),
                    format!("{} {} ({})", c.name(), m.label, m.unit),
                    format!("{}_{}", m.csv, c.suffix()),
                )
            })
            .collect(),
    });
    body.chain(corners).collect()
}

/// Every series of a run, in the order of [`Frame::values`].
pub fn series() -> Vec<Series> {
    entities().into_iter().flat_map(|e| e.series).collect()
}

/// A panel of the default layout: a title and the entity subtrees it shows.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Title.
    pub title: &'static str,
    /// Subtrees below a run's prefix.
    pub paths: &'static [&'static str],
}

/// The time-series panels of the default blueprint.
pub const PANELS: [Panel; 7] = [
    Panel {
        title: "Body accelerations",
        paths: &["body/acceleration"],
    },
    Panel {
        title: "Body heave, pitch and roll",
        paths: &["body/heave", "body/angle"],
    },
    Panel {
        title: "Suspension deflection",
        paths: &["deflection"],
    },
    Panel {
        title: "Dynamic tyre load",
        paths: &["tyre_load"],
    },
    Panel {
        title: "Actuator current: command and actual",
        paths: &["current"],
    },
    Panel {
        title: "Actuator force",
        paths: &["force"],
    },
    Panel {
        title: "Road under the wheels",
        paths: &["road"],
    },
];

/// Everything recorded of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frame {
    /// Step k.
    pub step: u64,
    /// t_k (s).
    pub t_s: f64,
    /// Heave, pitch and roll acceleration (m/s², rad/s²).
    pub acceleration: [f64; 3],
    /// Heave (m), pitch and roll angle (rad).
    pub position: [f64; 3],
    /// Suspension deflection per corner (m).
    pub deflection_m: [f64; 4],
    /// Dynamic tyre load per corner (N).
    pub tyre_load_n: [f64; 4],
    /// Current command per corner (A).
    pub command_a: [f64; 4],
    /// Actual (mean) current per corner (A).
    pub current_a: [f64; 4],
    /// Actuator force on the body per corner (N).
    pub force_n: [f64; 4],
    /// Road height under each wheel at t_k (m).
    pub road_m: [f64; 4],
}

impl Frame {
    /// The frame of step k from the samples of every stream that describe it.
    pub fn from_samples(
        dt_s: f64,
        state: &PlantState,
        commands: &[CurrentCommand; 4],
        output: &ActuatorOutput,
        road: &RoadSample,
    ) -> Self {
        Self {
            step: state.step,
            t_s: state.step as f64 * dt_s,
            acceleration: [
                state.heave_acc_m_per_s2,
                state.pitch_acc_rad_per_s2,
                state.roll_acc_rad_per_s2,
            ],
            position: [state.heave_m, state.pitch_rad, state.roll_rad],
            deflection_m: state.corners.map(|c| c.deflection_m),
            tyre_load_n: state.corners.map(|c| c.tyre_load_n),
            command_a: commands.map(|c| c.current_a),
            current_a: output.corners.map(|c| c.current_a),
            force_n: output.corners.map(|c| c.force_n),
            road_m: road.start_m,
        }
    }

    /// The value of every series, in the order of [`series`].
    pub fn values(&self) -> [f64; SERIES] {
        let mut v = [0.0; SERIES];
        let corners = [
            self.deflection_m,
            self.tyre_load_n,
            self.command_a,
            self.current_a,
            self.force_n,
            self.road_m,
        ];
        let all = self
            .acceleration
            .iter()
            .chain(&self.position)
            .chain(corners.iter().flatten());
        for (slot, x) in v.iter_mut().zip(all) {
            *slot = *x;
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn values_follow_the_series_order() {
        let f = Frame {
            acceleration: [1.0, 2.0, 3.0],
            position: [4.0, 5.0, 6.0],
            deflection_m: [7.0, 8.0, 9.0, 10.0],
            road_m: [31.0, 32.0, 33.0, 34.0],
            ..Frame::default()
        };
        let v = f.values();
        let s = series();
        let at = |csv: &str| v[s.iter().position(|x| x.csv == csv).expect(csv)];
        assert_eq!(at("heave_acc"), 1.0);
        assert_eq!(at("roll"), 6.0);
        assert_eq!(at("defl_fl"), 7.0);
        assert_eq!(at("defl_rr"), 10.0);
        assert_eq!(at("road_rl"), 33.0);
    }
}
