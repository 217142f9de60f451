//! `[sensor]`: the look-ahead sensor of the front axle (a stereo camera or a lidar scanning the
//! road ahead), read by an LQR with `controller.preview_source = "sensor"`. Every value has its
//! unit in its name; the defaults are those of a production stereo road scanner (see
//! `docs/sensor.md` for where each figure comes from).

use serde::{Deserialize, Serialize};

use crate::problems::Problems;

/// The most points a frame holds per wheel track (the sample's fixed layout).
pub const MAX_POINTS: usize = 256;

/// The most frames of the stretch before the run the sensor hands over at its start.
pub const MAX_BEFORE_RUN: u64 = 48;

/// The look-ahead sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Nearest point it sees, ahead of the front wheel (m). Default 4.5.
    pub near_m: f64,
    /// Farthest point it sees, ahead of the front wheel (m). Default 15.
    pub far_m: f64,
    /// Distance between its points along each wheel track (m). Default 0.1.
    pub spacing_m: f64,
    /// Frames per second. Default 30.
    pub frame_rate_hz: f64,
    /// Steps from a frame's capture to its arrival at the controllers. Default 50 (50 ms at 1 ms).
    pub latency_steps: u64,
    /// Standard deviation of a point's height at the far limit (m); nearer points in proportion
    /// to their distance. Default 0.003.
    pub noise_m: f64,
    /// The height offset common to a frame wanders as a random walk of this many metres per
    /// square root of a second. Default 0.001.
    pub bias_drift_m_per_sqrt_s: f64,
    /// Fraction of frames lost, in [0, 1). Default 0.05.
    pub dropout: f64,
    /// Mean length of a run of lost frames (frames, at least 1). Default 3.
    pub dropout_burst_frames: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            near_m: 4.5,
            far_m: 15.0,
            spacing_m: 0.1,
            frame_rate_hz: 30.0,
            latency_steps: 50,
            noise_m: 0.003,
            bias_drift_m_per_sqrt_s: 0.001,
            dropout: 0.05,
            dropout_burst_frames: 3.0,
        }
    }
}

impl SensorParams {
    /// Points per wheel track in a frame.
    pub fn points(&self) -> usize {
        ((self.far_m - self.near_m) / self.spacing_m + 1e-9).floor() as usize + 1
    }

    /// Distance ahead of the front wheel of point `i` (m).
    pub fn distance_m(&self, i: usize) -> f64 {
        self.near_m + i as f64 * self.spacing_m
    }

    /// Steps between two frames at a step of `dt_s` (at least 1).
    pub fn frame_steps(&self, dt_s: f64) -> u64 {
        ((1.0 / (self.frame_rate_hz * dt_s)).round() as u64).max(1)
    }

    /// Whether a frame is due at step `k` on steps of `dt_s`: captured `latency_steps` before, at
    /// a step the frames are taken (every [`Self::frame_steps`] from step 0).
    pub fn due(&self, k: u64, dt_s: f64) -> bool {
        k.checked_sub(self.latency_steps)
            .is_some_and(|c| c % self.frame_steps(dt_s) == 0)
    }

    /// The capture steps (before 0, oldest first) of the frames the sensor took before the run
    /// that have arrived by its start: the car was driving, at the run's `speed_m_per_s`, and the
    /// sensor saw the road the wheels meet from step 0 on, the rear ones `wheelbase_m` behind (at
    /// most [`MAX_BEFORE_RUN`], the newest).
    pub fn before_run(&self, wheelbase_m: f64, speed_m_per_s: f64, dt_s: f64) -> Vec<i64> {
        let fs = self.frame_steps(dt_s);
        // The newest arrived by step 0; the oldest has its near point behind the rear wheel.
        let newest = self.latency_steps.div_ceil(fs).max(1);
        let reach = (wheelbase_m + self.near_m) / (speed_m_per_s * dt_s * fs as f64);
        let oldest = (reach.ceil() as u64 + 1).clamp(newest, newest + MAX_BEFORE_RUN - 1);
        (newest..=oldest)
            .rev()
            .map(|m| -((m * fs) as i64))
            .collect()
    }

    /// Standard deviation of the height of a point `d_m` ahead (m).
    pub fn noise_at_m(&self, d_m: f64) -> f64 {
        self.noise_m * d_m / self.far_m
    }

    /// Every problem of the section, for a run at `speed_m_per_s` on steps of `dt_s`.
    pub(crate) fn validate(&self, p: &mut Problems, speed_m_per_s: f64, dt_s: f64) {
        p.non_negative("sensor.near_m", self.near_m);
        if p.finite("sensor.far_m", self.far_m)
            && self.near_m.is_finite()
            && self.far_m <= self.near_m
        {
            p.add(
                "sensor.far_m",
                format!(
                    "must be beyond sensor.near_m = {} m, got {} m",
                    self.near_m, self.far_m
                ),
            );
        }
        p.positive("sensor.spacing_m", self.spacing_m);
        let span = self.far_m - self.near_m;
        if span > 0.0 && self.spacing_m > 0.0 && span.is_finite() && self.spacing_m.is_finite() {
            let points = span / self.spacing_m + 1.0;
            if points > MAX_POINTS as f64 {
                p.add(
                    "sensor.spacing_m",
                    format!(
                        "gives {points:.0} points per track from {} to {} m; at most {MAX_POINTS} \
                         (a spacing of at least {:.4} m)",
                        self.near_m,
                        self.far_m,
                        span / (MAX_POINTS - 1) as f64
                    ),
                );
            } else if points < 2.0 {
                p.add(
                    "sensor.spacing_m",
                    format!(
                        "must give at least two points between sensor.near_m and sensor.far_m \
                         (at most {span} m), got {} m",
                        self.spacing_m
                    ),
                );
            }
        }
        p.positive("sensor.frame_rate_hz", self.frame_rate_hz);
        if self.frame_rate_hz.is_finite() && dt_s > 0.0 && self.frame_rate_hz * dt_s > 1.0 {
            p.add(
                "sensor.frame_rate_hz",
                format!(
                    "must be at most one frame a step ({} Hz at dt_s = {dt_s}), got {}",
                    1.0 / dt_s,
                    self.frame_rate_hz
                ),
            );
        }
        p.non_negative("sensor.noise_m", self.noise_m);
        p.non_negative(
            "sensor.bias_drift_m_per_sqrt_s",
            self.bias_drift_m_per_sqrt_s,
        );
        if p.finite("sensor.dropout", self.dropout) && !(0.0..1.0).contains(&self.dropout) {
            p.add(
                "sensor.dropout",
                format!(
                    "must be a fraction of frames, 0 <= dropout < 1, got {}",
                    self.dropout
                ),
            );
        }
        if p.finite("sensor.dropout_burst_frames", self.dropout_burst_frames)
            && self.dropout_burst_frames < 1.0
        {
            p.add(
                "sensor.dropout_burst_frames",
                format!(
                    "must be at least 1 frame, got {}",
                    self.dropout_burst_frames
                ),
            );
        }
        // A frame must arrive while some of what it saw is still ahead of the wheel.
        let travelled_m = speed_m_per_s * dt_s * self.latency_steps as f64;
        if self.far_m.is_finite() && travelled_m >= self.far_m {
            p.add(
                "sensor.latency_steps",
                format!(
                    "{} steps are {travelled_m:.2} m at the run's speed, beyond the sensor's \
                     range (sensor.far_m = {} m): every point it sees is behind the wheel when \
                     it arrives",
                    self.latency_steps, self.far_m
                ),
            );
        }
    }
}
