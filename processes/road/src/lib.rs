//! Road models: ISO 8608 random roads (classes A-H) by harmonic superposition, the paper's
//! trapezoid deceleration strip, a measured profile, a sine and a flat road.
//!
//! Geometry: the front axle is at road distance `s0 + v t`, the rear axle at `s0 + v t - (a + b)`
//! on the same track, so the rear wheels see the front track delayed by (a + b) / v. `s0` is 0 for
//! every road but a measured profile. Left wheels (FL, RL) run on the left track.
//!
//! This crate is a pure model: no bus, no files (a profile is parsed from text), no clock. Every
//! random number comes from the scenario's seed through [`SplitMix64`].

use emsus_types::scenario::{RoadKind, RoadParams, Tracks, VehicleParams};
use emsus_types::{Corner, RoadWindow};

mod iso;
mod profile;

pub use emsus_types::rng::SplitMix64;
pub use iso::{IsoRoad, iso_band_variance_m2};
pub use profile::{Profile, ProfileError};

/// Why a road could not be built for a scenario.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RoadError {
    /// A measured profile does not cover the distance the car travels.
    #[error(
        "the profile covers {first_m} m to {last_m} m but the run needs {needed_from_m:.3} m to \
         {needed_to_m:.3} m (rear axle at the start to front axle at the end); lengthen the profile \
         or change road.start_m"
    )]
    ProfileTooShort {
        /// First distance of the profile (m).
        first_m: f64,
        /// Last distance of the profile (m).
        last_m: f64,
        /// Where the rear axle starts (m).
        needed_from_m: f64,
        /// Where the front axle ends (m).
        needed_to_m: f64,
    },
    /// `kind = "profile"` without its profile.
    #[error("a profile road needs the profile's data")]
    MissingProfile,
}

/// The surface: height of each track as a function of road distance.
#[derive(Debug, Clone)]
enum Surface {
    Flat,
    Sine {
        amplitude_m: f64,
        wavelength_m: f64,
    },
    Bump {
        start_m: f64,
        top_m: f64,
        base_m: f64,
        height_m: f64,
    },
    Iso(IsoRoad),
    Profile(Profile),
}

impl Surface {
    /// Height (m) of the left (`left = true`) or right track at road distance `s_m`.
    #[inline]
    fn height_m(&self, left: bool, s_m: f64) -> f64 {
        match self {
            Surface::Flat => 0.0,
            Surface::Sine {
                amplitude_m,
                wavelength_m,
            } => amplitude_m * emsus_math::sin(2.0 * std::f64::consts::PI * s_m / wavelength_m),
            Surface::Bump {
                start_m,
                top_m,
                base_m,
                height_m,
            } => {
                let ramp = (base_m - top_m) / 2.0;
                let x = s_m - start_m;
                if x <= 0.0 || x >= *base_m {
                    0.0
                } else if x < ramp {
                    height_m * x / ramp
                } else if x <= ramp + top_m {
                    *height_m
                } else {
                    height_m * (base_m - x) / ramp
                }
            }
            Surface::Iso(road) => road.height_m(left, s_m),
            Surface::Profile(p) => p.height_m(left, s_m),
        }
    }
}

/// The road under the car: surface plus the car's path over it.
#[derive(Debug, Clone)]
pub struct Road {
    surface: Surface,
    speed_m_per_s: f64,
    front_start_m: f64,
    wheelbase_m: f64,
}

impl Road {
    /// Builds the road of a validated scenario. `profile` is the parsed profile file for
    /// `kind = "profile"` (the caller reads the file; this crate does no I/O). `progress` is told
    /// the fraction done while a random road is synthesised (tens of seconds for an hour's).
    pub fn new(
        params: &RoadParams,
        vehicle: &VehicleParams,
        speed_m_per_s: f64,
        duration_s: f64,
        seed: u64,
        profile: Option<Profile>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Self, RoadError> {
        let wheelbase_m = vehicle.wheelbase_m();
        let mut front_start_m = 0.0;
        let surface = match params.kind {
            RoadKind::Flat => Surface::Flat,
            RoadKind::Sine => Surface::Sine {
                amplitude_m: params.amplitude_m.unwrap_or(0.0),
                wavelength_m: params.wavelength_m.unwrap_or(1.0),
            },
            RoadKind::Bump => Surface::Bump {
                start_m: params.bump_start_m(),
                top_m: params.top_m(),
                base_m: params.base_m(),
                height_m: params.height_m(),
            },
            RoadKind::Iso8608 => {
                let coherence_length_m = params
                    .coherence_length_m
                    .unwrap_or(2.0 * vehicle.half_track_front_m);
                // One grid covers the rear axle's start to the front axle's end, with a margin.
                let from_m = -wheelbase_m - 1.0;
                let to_m = speed_m_per_s * duration_s + 1.0;
                let spec = iso::IsoSpec {
                    grid_step_m: 0.005,
                    gd_n0_m3: params.class().gd_n0_m3(),
                    band_cycles_per_m: params.band_cycles_per_m(),
                    harmonics: params.harmonics() as usize,
                    synthesis: params.synthesis(),
                    tracks: params.tracks(),
                    coherence_length_m,
                    from_m,
                    to_m,
                    seed,
                };
                Surface::Iso(IsoRoad::generate_with_progress(&spec, progress))
            }
            RoadKind::Profile => {
                let p = profile.ok_or(RoadError::MissingProfile)?;
                let (first_m, last_m) = p.range_m();
                front_start_m = params.start_m.unwrap_or(first_m + wheelbase_m);
                let needed_from_m = front_start_m - wheelbase_m;
                let needed_to_m = front_start_m + speed_m_per_s * duration_s;
                if needed_from_m < first_m || needed_to_m > last_m {
                    return Err(RoadError::ProfileTooShort {
                        first_m,
                        last_m,
                        needed_from_m,
                        needed_to_m,
                    });
                }
                Surface::Profile(p)
            }
        };
        Ok(Self {
            surface,
            speed_m_per_s,
            front_start_m,
            wheelbase_m,
        })
    }

    /// The road of a validated scenario `s` (its road, vehicle, speed, duration and seed; see
    /// [`Road::new`]).
    pub fn of_scenario(
        s: &emsus_types::Scenario,
        profile: Option<Profile>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Self, RoadError> {
        Self::new(
            &s.road,
            &s.vehicle,
            s.speed_m_per_s(),
            s.duration_s,
            s.seed,
            profile,
            progress,
        )
    }

    /// Road distance (m) under the wheel of `corner` at time `t_s`.
    pub fn distance_m(&self, corner: Corner, t_s: f64) -> f64 {
        let front = self.front_start_m + self.speed_m_per_s * t_s;
        if corner.is_front() {
            front
        } else {
            front - self.wheelbase_m
        }
    }

    /// Road height (m) `ahead_m` ahead of the wheel of `corner` at `t_s`, on its track (what a
    /// look-ahead sensor sees).
    pub fn height_ahead_m(&self, corner: Corner, t_s: f64, ahead_m: f64) -> f64 {
        self.surface
            .height_m(corner.is_left(), self.distance_m(corner, t_s) + ahead_m)
    }

    /// Road heights under the four wheels at `t_s` (m).
    pub fn heights_m(&self, t_s: f64) -> [f64; 4] {
        let d = Corner::ALL.map(|c| self.distance_m(c, t_s));
        // The surface's kind once, not at each wheel: a random road's grid lookups inline (the
        // distances first: 1 % fewer instructions in a run than computing them in the lookups).
        match &self.surface {
            Surface::Iso(road) => under_wheels(&d, |left, s_m| road.height_m(left, s_m)),
            surface => under_wheels(&d, |left, s_m| surface.height_m(left, s_m)),
        }
    }

    /// The road sample of step `k`: heights at t_k, t_k + dt/2 and t_k + dt.
    pub fn window(&self, k: u64, dt_s: f64) -> RoadWindow {
        let t = k as f64 * dt_s;
        RoadWindow {
            start_m: self.heights_m(t),
            mid_m: self.heights_m(t + dt_s / 2.0),
            end_m: self.heights_m(t + dt_s),
        }
    }
}

/// `height_m(left, s_m)` at each wheel's distance `d`: a loop, not `Corner::ALL.map`, whose
/// closure stayed a call of its own (three a step).
#[inline(always)]
fn under_wheels(d: &[f64; 4], height_m: impl Fn(bool, f64) -> f64) -> [f64; 4] {
    let mut h = [0.0; 4];
    for c in Corner::ALL {
        h[c.index()] = height_m(c.is_left(), d[c.index()]);
    }
    h
}

/// The road role's step (see `emsus_types::protocol`): the road under the wheels for each step.
#[derive(Debug, Clone)]
pub struct RoadTask<'a> {
    road: &'a Road,
    dt_s: f64,
    run_id: emsus_types::RunId,
}

impl<'a> RoadTask<'a> {
    /// `road` on a grid of `dt_s`, stamping `run_id`.
    pub fn new(road: &'a Road, dt_s: f64, run_id: emsus_types::RunId) -> Self {
        Self { road, dt_s, run_id }
    }

    /// `RoadSample{k}`: the heights at t_k, t_k + dt/2 and t_k + dt.
    pub fn step(&mut self, k: u64) -> emsus_types::samples::RoadSample {
        let w = self.road.window(k, self.dt_s);
        emsus_types::samples::RoadSample {
            run_id: self.run_id,
            step: k,
            start_m: w.start_m,
            mid_m: w.mid_m,
            end_m: w.end_m,
        }
    }
}

/// Left/right relation as a per-frequency correlation gamma(n) between the tracks' harmonics.
pub fn track_correlation(tracks: Tracks, coherence_length_m: f64, n_cycles_per_m: f64) -> f64 {
    match tracks {
        Tracks::Independent => 0.0,
        Tracks::Identical => 1.0,
        Tracks::Correlated => emsus_math::exp(-n_cycles_per_m * coherence_length_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(kind: RoadKind) -> RoadParams {
        RoadParams {
            kind,
            class: None,
            tracks: None,
            coherence_length_m: None,
            band_cycles_per_m: None,
            harmonics: None,
            synthesis: None,
            start_m: None,
            top_m: None,
            base_m: None,
            height_m: None,
            file: None,
            amplitude_m: None,
            wavelength_m: None,
        }
    }

    fn road(p: &RoadParams, seed: u64) -> Road {
        Road::new(
            p,
            &VehicleParams::default(),
            20.0 / 3.6,
            5.0,
            seed,
            None,
            &mut |_| {},
        )
        .expect("road")
    }

    #[test]
    fn the_bump_is_the_papers_trapezoid() {
        let r = road(&params(RoadKind::Bump), 0);
        let h = |x: f64| r.surface.height_m(true, x);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert_eq!(h(7.99), 0.0);
        assert!(close(h(8.05), 0.015));
        assert!(close(h(8.1), 0.03));
        assert!(close(r.surface.height_m(false, 8.2), 0.03));
        assert!(close(h(8.3), 0.03));
        assert!(close(h(8.35), 0.015));
        assert!(close(h(8.4), 0.0));
        assert_eq!(h(8.41), 0.0);
    }

    #[test]
    fn rear_track_is_the_front_track_delayed_by_the_wheelbase() {
        let v = 20.0 / 3.6;
        let delay_s = VehicleParams::default().wheelbase_m() / v;
        assert!((delay_s - 0.534).abs() < 0.001);
        let r = road(&params(RoadKind::Iso8608), 3);
        for k in 0..400 {
            let t = 0.6 + k as f64 * 0.01;
            let now = r.heights_m(t);
            let before = r.heights_m(t - delay_s);
            assert!(
                (now[Corner::RearLeft.index()] - before[Corner::FrontLeft.index()]).abs() < 1e-9
            );
            assert!(
                (now[Corner::RearRight.index()] - before[Corner::FrontRight.index()]).abs() < 1e-9
            );
        }
    }

    #[test]
    fn track_options_shape_the_left_right_relation() {
        let mut p = params(RoadKind::Iso8608);
        p.tracks = Some(Tracks::Identical);
        let r = road(&p, 1);
        let h = r.heights_m(1.0);
        assert_eq!(h[0], h[1]);
        p.tracks = Some(Tracks::Independent);
        let r = road(&p, 1);
        let h = r.heights_m(1.0);
        assert_ne!(h[0], h[1]);
    }

    #[test]
    fn a_seed_gives_the_same_road_and_another_seed_another() {
        let p = params(RoadKind::Iso8608);
        assert_eq!(road(&p, 5).heights_m(2.0), road(&p, 5).heights_m(2.0));
        assert_ne!(road(&p, 5).heights_m(2.0), road(&p, 6).heights_m(2.0));
    }
}
