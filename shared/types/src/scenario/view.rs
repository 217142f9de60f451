//! `[view]`: how the recording shows the car in 3D. It changes what the recording holds, never the
//! run: it is left out of [`super::Scenario::fingerprint`] and of the scenario's text when it has
//! its defaults.

use serde::{Deserialize, Serialize};

use crate::problems::Problems;

/// The largest vertical exaggeration of the 3D view.
pub const MAX_EXAGGERATION: f64 = 100.0;

/// The 3D view of the car in the recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewParams {
    /// Log the car in 3D (body, wheels, road, actuator forces). Default true.
    pub car: bool,
    /// Log the car every this many steps (default 20: 50 frames per second at 1 ms, smooth to
    /// the eye, within the logger's budget).
    pub every_steps: u64,
    /// Vertical motion (heave, pitch, roll, wheel travel, road) drawn this many times its size
    /// (default 5, so that a class C road is visible); written in the view's name.
    pub exaggeration: f64,
}

impl Default for ViewParams {
    fn default() -> Self {
        Self {
            car: true,
            every_steps: 20,
            exaggeration: 5.0,
        }
    }
}

impl ViewParams {
    /// Whether every value is its default (then the section is not written).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    pub(crate) fn validate(&self, p: &mut Problems) {
        if self.every_steps == 0 {
            p.add("view.every_steps", "must be 1 or more, got 0".into());
        }
        p.positive("view.exaggeration", self.exaggeration);
        if self.exaggeration > MAX_EXAGGERATION {
            p.add(
                "view.exaggeration",
                format!(
                    "must be at most {MAX_EXAGGERATION}, got {}",
                    self.exaggeration
                ),
            );
        }
    }
}
