//! What a recording holds: one scalar series per quantity, named once here for the writer, the
//! blueprint, the reader and the tests.

use emsus_bus::Corner;
use emsus_bus::samples::{ActuatorOutput, CurrentCommand, PlantState, RoadSample};

/// A quantity of the body.
struct BodyQuantity {
    path: &'static str,
    label: &'static str,
    unit: &'static str,
    csv: &'static str,
}

/// A quantity of each corner; its series are `PATH/FL` ... `PATH/RR`.
struct CornerQuantity {
    path: &'static str,
    label: &'static str,
    unit: &'static str,
    csv: &'static str,
}

const BODY: [BodyQuantity; 6] = [
    BodyQuantity {
        path: "body/acceleration/heave",
        label: "heave acceleration",
        unit: "m/s²",
        csv: "heave_acc",
    },
    BodyQuantity {
        path: "body/acceleration/pitch",
        label: "pitch acceleration",
        unit: "rad/s²",
        csv: "pitch_acc",
    },
    BodyQuantity {
        path: "body/acceleration/roll",
        label: "roll acceleration",
        unit: "rad/s²",
        csv: "roll_acc",
    },
    BodyQuantity {
        path: "body/heave",
        label: "heave",
        unit: "m",
        csv: "heave",
    },
    BodyQuantity {
        path: "body/angle/pitch",
        label: "pitch angle",
        unit: "rad",
        csv: "pitch",
    },
    BodyQuantity {
        path: "body/angle/roll",
        label: "roll angle",
        unit: "rad",
        csv: "roll",
    },
];

const CORNER: [CornerQuantity; 6] = [
    CornerQuantity {
        path: "deflection",
        label: "deflection",
        unit: "m",
        csv: "defl",
    },
    CornerQuantity {
        path: "tyre_load",
        label: "dynamic tyre load",
        unit: "N",
        csv: "tyre",
    },
    CornerQuantity {
        path: "current/command",
        label: "current command",
        unit: "A",
        csv: "command",
    },
    CornerQuantity {
        path: "current/actual",
        label: "actual current",
        unit: "A",
        csv: "current",
    },
    CornerQuantity {
        path: "force",
        label: "actuator force",
        unit: "N",
        csv: "force",
    },
    CornerQuantity {
        path: "road",
        label: "road height",
        unit: "m",
        csv: "road",
    },
];

/// Number of scalar series of one run.
pub const SERIES: usize = BODY.len() + 4 * CORNER.len();

/// Entity path of the text log of events (run start and end, role states, faults).
pub const EVENTS: &str = "events";

/// One scalar series.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Series {
    /// Entity path below the run's prefix, e.g. `deflection/FL`.
    pub path: String,
    /// Its name in the viewer, with the unit, e.g. `FL deflection (m)`.
    pub name: String,
    /// The `timeseries.csv` column with the same values, e.g. `defl_fl`.
    pub csv: String,
}

/// Every series of a run, in the order of [`Frame::values`].
pub fn series() -> Vec<Series> {
    let body = BODY.iter().map(|q| Series {
        path: q.path.to_string(),
        name: format!("{} ({})", q.label, q.unit),
        csv: q.csv.to_string(),
    });
    let corners = CORNER.iter().flat_map(|q| {
        Corner::ALL.iter().map(move |c| Series {
            path: format!("{}/{}", q.path, c.name()),
            name: format!("{} {} ({})", c.name(), q.label, q.unit),
            csv: format!("{}_{}", q.csv, c.suffix()),
        })
    });
    body.chain(corners).collect()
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
    fn every_series_has_a_distinct_path_and_csv_column_and_a_unit() {
        let s = series();
        assert_eq!(s.len(), SERIES);
        let paths: std::collections::BTreeSet<_> = s.iter().map(|x| &x.path).collect();
        let csv: std::collections::BTreeSet<_> = s.iter().map(|x| &x.csv).collect();
        assert_eq!((paths.len(), csv.len()), (SERIES, SERIES));
        assert!(s.iter().all(|x| x.name.ends_with(')')), "{s:?}");
        // Every series is shown by a panel.
        for x in &s {
            assert!(
                PANELS
                    .iter()
                    .any(|p| p.paths.iter().any(|q| x.path.starts_with(q))),
                "{} is in no panel",
                x.path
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
