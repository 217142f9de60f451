//! `[road]`: the road under the car.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::problems::Problems;

/// The most harmonics an ISO 8608 road may have: with `synthesis = "sum"` each is a pass over the
/// whole road's grid; with `ifft` they set the spectrum's resolution, so the transform's length.
pub const MAX_HARMONICS: u32 = 100_000;

/// How an ISO 8608 road is synthesised from its spectrum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Synthesis {
    /// One inverse FFT over a uniform grid of spectral lines (default): milliseconds for any road.
    #[default]
    Ifft,
    /// A cosine per log-spaced harmonic at a random frequency, summed over the grid: the roads of
    /// earlier emsus (a seed's road differs between the two); seconds for a long road.
    Sum,
}

/// Kind of road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoadKind {
    /// Random road of an ISO 8608 class, by harmonic superposition.
    Iso8608,
    /// The paper's trapezoid deceleration strip on both tracks.
    Bump,
    /// A measured profile from a CSV file `distance_m,left_m,right_m`.
    Profile,
    /// A sine wave, the same on both tracks.
    Sine,
    /// A flat road.
    Flat,
}

impl RoadKind {
    /// The name used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            RoadKind::Iso8608 => "iso8608",
            RoadKind::Bump => "bump",
            RoadKind::Profile => "profile",
            RoadKind::Sine => "sine",
            RoadKind::Flat => "flat",
        }
    }
}

/// ISO 8608 road class. G_d(n0) = 16e-6 m^3 for A, times 4 for each class after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum IsoClass {
    A,
    B,
    C,
    D,
    E,
    F,
    G,
    H,
}

impl IsoClass {
    /// Displacement PSD at n0 = 0.1 cycle/m, G_d(n0) (m^3).
    pub fn gd_n0_m3(self) -> f64 {
        16e-6 * 4f64.powi(self as i32)
    }
}

/// How the left and right tracks relate (the paper does not say).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Tracks {
    /// Independent random phases on each track (default).
    #[default]
    Independent,
    /// Both tracks the same.
    Identical,
    /// Partly correlated: coherence gamma^2(n) = exp(-2 n L_c), see `coherence_length_m`.
    Correlated,
}

/// The road under the car. Which keys apply depends on `kind`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadParams {
    /// `iso8608` | `bump` | `profile` | `sine` | `flat`.
    pub kind: RoadKind,
    /// iso8608: road class A-H. Default C.
    pub class: Option<IsoClass>,
    /// iso8608: `independent` (default) | `identical` | `correlated`.
    pub tracks: Option<Tracks>,
    /// iso8608, correlated tracks: coherence length L_c (m) of gamma(n) = exp(-n L_c).
    /// Default: the front track width 2 t_f.
    pub coherence_length_m: Option<f64>,
    /// iso8608: spatial frequency band [low, high] (cycle/m). Default [0.011, 2.83].
    pub band_cycles_per_m: Option<[f64; 2]>,
    /// iso8608: number of harmonics. Default 2000. With `synthesis = "ifft"` the spectral lines
    /// are spaced (high - low) / harmonics apart (finer when the road is longer than one period).
    pub harmonics: Option<u32>,
    /// iso8608: `ifft` (default) or `sum`, see [`Synthesis`].
    pub synthesis: Option<Synthesis>,
    /// bump: road distance of the bump's start (m); profile: profile distance under the front axle
    /// at t = 0 (default: the profile's first distance plus the wheelbase). Bump default 8.0.
    pub start_m: Option<f64>,
    /// bump: length of the flat top (m). Default 0.2.
    pub top_m: Option<f64>,
    /// bump: length of the base (m). Default 0.4.
    pub base_m: Option<f64>,
    /// bump: height (m). Default 0.03.
    pub height_m: Option<f64>,
    /// profile: CSV file `distance_m,left_m,right_m`, relative to the scenario file.
    pub file: Option<PathBuf>,
    /// sine: amplitude (m).
    pub amplitude_m: Option<f64>,
    /// sine: wavelength (m).
    pub wavelength_m: Option<f64>,
}

impl RoadParams {
    /// Road class, default C.
    pub fn class(&self) -> IsoClass {
        self.class.unwrap_or(IsoClass::C)
    }
    /// Track relation, default independent.
    pub fn tracks(&self) -> Tracks {
        self.tracks.unwrap_or_default()
    }
    /// Band (cycle/m), default [0.011, 2.83].
    pub fn band_cycles_per_m(&self) -> [f64; 2] {
        self.band_cycles_per_m.unwrap_or([0.011, 2.83])
    }
    /// Number of harmonics, default 2000.
    pub fn harmonics(&self) -> u32 {
        self.harmonics.unwrap_or(2000)
    }
    /// Synthesis, default ifft.
    pub fn synthesis(&self) -> Synthesis {
        self.synthesis.unwrap_or_default()
    }
    /// Bump start (m), default 8.0.
    pub fn bump_start_m(&self) -> f64 {
        self.start_m.unwrap_or(8.0)
    }
    /// Bump top (m), default 0.2.
    pub fn top_m(&self) -> f64 {
        self.top_m.unwrap_or(0.2)
    }
    /// Bump base (m), default 0.4.
    pub fn base_m(&self) -> f64 {
        self.base_m.unwrap_or(0.4)
    }
    /// Bump height (m), default 0.03.
    pub fn height_m(&self) -> f64 {
        self.height_m.unwrap_or(0.03)
    }

    pub(crate) fn validate(&self, p: &mut Problems) {
        let kind = self.kind.name();
        let iso = self.kind == RoadKind::Iso8608;
        let bump = self.kind == RoadKind::Bump;
        let profile = self.kind == RoadKind::Profile;
        let sine = self.kind == RoadKind::Sine;
        if !iso {
            p.not_for("road.class", &self.class, kind);
            p.not_for("road.tracks", &self.tracks, kind);
            p.not_for("road.band_cycles_per_m", &self.band_cycles_per_m, kind);
            p.not_for("road.harmonics", &self.harmonics, kind);
            p.not_for("road.synthesis", &self.synthesis, kind);
        }
        if !iso || self.tracks() != Tracks::Correlated {
            p.not_for(
                "road.coherence_length_m",
                &self.coherence_length_m,
                "iso8608 with tracks other than correlated",
            );
        }
        if !bump && !profile {
            p.not_for("road.start_m", &self.start_m, kind);
        }
        if !bump {
            p.not_for("road.top_m", &self.top_m, kind);
            p.not_for("road.base_m", &self.base_m, kind);
            p.not_for("road.height_m", &self.height_m, kind);
        }
        if !profile {
            p.not_for("road.file", &self.file, kind);
        }
        if !sine {
            p.not_for("road.amplitude_m", &self.amplitude_m, kind);
            p.not_for("road.wavelength_m", &self.wavelength_m, kind);
        }
        if let Some(l) = self.coherence_length_m {
            p.non_negative("road.coherence_length_m", l);
        }
        if let Some([lo, hi]) = self.band_cycles_per_m
            && p.finite("road.band_cycles_per_m", lo)
            && p.finite("road.band_cycles_per_m", hi)
        {
            if lo <= 0.0 || hi <= lo {
                p.add(
                    "road.band_cycles_per_m",
                    format!("must be [low, high] with 0 < low < high, got [{lo}, {hi}]"),
                );
            } else if hi > 10.0 {
                p.add(
                    "road.band_cycles_per_m",
                    format!(
                        "high end {hi} cycle/m is past the tyre envelope limit of about 10 cycle/m"
                    ),
                );
            }
        }
        match self.harmonics {
            Some(0) => p.add("road.harmonics", "must be at least 1".into()),
            Some(h) if h > MAX_HARMONICS => p.add(
                "road.harmonics",
                format!(
                    "must be at most {MAX_HARMONICS} (each costs a pass over the whole road), got {h}"
                ),
            ),
            _ => {}
        }
        if let Some(s) = self.start_m {
            p.finite("road.start_m", s);
        }
        if bump {
            p.positive("road.base_m", self.base_m());
            p.non_negative("road.top_m", self.top_m());
            p.finite("road.height_m", self.height_m());
            if self.top_m() >= self.base_m() {
                p.add(
                    "road.top_m",
                    format!(
                        "must be shorter than base_m = {} (a trapezoid needs ramps)",
                        self.base_m()
                    ),
                );
            }
        }
        if profile && self.file.is_none() {
            p.add(
                "road.file",
                "is required for kind = \"profile\" (a CSV file distance_m,left_m,right_m)".into(),
            );
        }
        if sine {
            match self.amplitude_m {
                Some(a) => p.non_negative("road.amplitude_m", a),
                None => p.add("road.amplitude_m", "is required for kind = \"sine\"".into()),
            }
            match self.wavelength_m {
                Some(w) => p.positive("road.wavelength_m", w),
                None => p.add(
                    "road.wavelength_m",
                    "is required for kind = \"sine\"".into(),
                ),
            }
        }
    }
}
