//! A corner's preview from the look-ahead sensor (`controller.preview_source = "sensor"`): the
//! frames' heights fused into a profile of the road ahead of this wheel, step by step, on both
//! tracks of its axle, and the LQR's optimal feed-forward over it.
//!
//! The profile holds, for every step n ahead, the estimate of the road's height at t_n under this
//! wheel and under the other wheel of its axle: each frame's points (linearly interpolated between
//! them onto the steps they cover) weighted by the inverse of their variance (the sensor's model:
//! a point's noise grows with its distance), summed over every frame that saw the spot. That is
//! the least-squares estimate of the height from all frames (the minimum-variance one for
//! independent Gaussian errors): a spot is seen from the far limit on, in some sixty frames at
//! 20 km/h, and nearer frames, less noisy, count more. The feed-forward takes that estimate as the
//! road (certainty equivalence: for a linear plant with a quadratic cost the optimal control of an
//! uncertain road is the known-road control of its conditional mean): u = -K x - sum_j K_w[j]
//! w(k + j), w(n) = (h(n + 1) - h(n)) / dt the velocity of the axle's road (the mean of its two
//! tracks: the road the body's heave meets, so that no current goes to the road's roll), over the
//! steps the profile covers without a gap (the road beyond is taken as level, as the rear preview
//! does beyond its horizon). It minimises the LQR's expected cost given what the sensor saw. The
//! filter takes the road under its own wheel.
//!
//! Before fusing, a frame is checked against the last one it took: a frame equal to it bit for bit
//! (a frozen sensor; the car has moved) or whose heights disagree with it beyond both frames' noise
//! (the mean offset of a frame, its bias, removed; more than [`CHI2_LIMIT`] times the variance
//! expected) is rejected. The preview is on while the profile covers the road from the wheel to
//! where the sensor's near limit is: then the sensor is working (the spots nearer than that were
//! seen when they were farther). When it does not (a sensor lost or blinded, its frames rejected,
//! before the first frames came), the corner is the LQR on feedback only, and says so.

use nalgebra::Matrix4x1;

use crate::design::{CornerModel, Weights};
use crate::lqr::{MAX_PREVIEW_STEPS, PreviewError, preview_gains};
use emsus_types::samples::LookAhead;
use emsus_types::scenario::SensorParams;

/// The least standard deviation a point is given (m): the road between two points, which the
/// profile interpolates, is not known better than that.
pub const FLOOR_M: f64 = 0.0001;
/// The least standard deviation the check gives a point (m): the road's own roughness between a
/// frame's points, which two frames at different places interpolate differently.
pub const CHECK_FLOOR_M: f64 = 0.0005;
/// A frame is rejected when the mean of its squared disagreements with the last frame, each over
/// its expected variance, exceeds this (1 expected; about 0.15 its spread over 100 points).
pub const CHI2_LIMIT: f64 = 4.0;

/// The points two frames must share for one to be checked against the other.
pub const MIN_OVERLAP: usize = 10;

/// A frame as the check keeps it: its capture step and heights of this wheel's track.
#[derive(Debug, Clone)]
struct Frame {
    step: i64,
    heights_m: Vec<f64>,
}

/// What a corner's look-ahead did over a run.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LookAheadReport {
    /// Steps commanded with the feed-forward.
    pub with: u64,
    /// Steps on feedback only.
    pub without: u64,
    /// Frames received.
    pub frames: u64,
    /// Frames rejected by the check (frozen, or beyond their noise).
    pub rejected: u64,
    /// The stretches on feedback only after the preview was first on: from step, to step (the
    /// step it was back on; none: to the end).
    pub fallbacks: Vec<(u64, Option<u64>)>,
}

/// The look-ahead preview of one corner.
#[derive(Debug, Clone)]
pub struct SensorPreview {
    /// K_w[j], j < horizon.
    gains: Vec<f64>,
    ed: Matrix4x1<f64>,
    dt_s: f64,
    /// Steps per metre the car travels.
    steps_per_m: f64,
    /// From the front wheel to this one (m): 0 at the front, the wheelbase at the rear.
    offset_m: f64,
    /// The wheel track it reads (0 left, 1 right).
    track: usize,
    sensor: SensorParams,
    /// Cells ahead it must hold to be on: to where the near limit is.
    needed: u64,
    /// Per track (its own, then the other) and step n (at n % len): the sum of weights and of
    /// weighted heights.
    weight: [Vec<f64>; 2],
    weighted: [Vec<f64>; 2],
    /// The lowest step the cells hold.
    low: u64,
    /// The last frame it took, and the last it received.
    taken: Option<Frame>,
    received: Option<Frame>,
    on: bool,
    report: LookAheadReport,
}

impl SensorPreview {
    /// The look-ahead of the corner of model `m` with weights `w`: `track` 0 (left) or 1, `offset_m`
    /// behind the front wheel, reading a sensor of `sensor` at `speed_m_per_s`.
    pub fn new(
        m: &CornerModel,
        w: &Weights,
        sensor: &SensorParams,
        track: usize,
        offset_m: f64,
        speed_m_per_s: f64,
    ) -> Result<Self, PreviewError> {
        let steps_per_m = 1.0 / (speed_m_per_s * m.dt_s);
        let reach = ((offset_m + sensor.far_m) * steps_per_m).ceil() as usize;
        let horizon = reach.min(MAX_PREVIEW_STEPS);
        let (gains, ed) = preview_gains(m, w, horizon)?;
        let len = reach + 4;
        Ok(Self {
            gains,
            ed,
            dt_s: m.dt_s,
            steps_per_m,
            offset_m,
            track,
            needed: ((offset_m + sensor.near_m) * steps_per_m).floor() as u64,
            sensor: sensor.clone(),
            weight: [vec![0.0; len], vec![0.0; len]],
            weighted: [vec![0.0; len], vec![0.0; len]],
            low: 0,
            taken: None,
            received: None,
            on: false,
            report: LookAheadReport::default(),
        })
    }

    /// How a step's road velocity moves the state.
    pub fn ed(&self) -> Matrix4x1<f64> {
        self.ed
    }

    /// What it did so far.
    pub fn report(&self) -> &LookAheadReport {
        &self.report
    }

    fn len(&self) -> u64 {
        self.weight[0].len() as u64
    }

    fn cell(&self, n: u64) -> usize {
        (n % self.len()) as usize
    }

    /// The estimate of the road's height at step n on its own track (`side` 0) or the other
    /// (1), if the profile has one.
    fn height_m(&self, side: usize, n: u64) -> Option<f64> {
        let i = self.cell(n);
        let held = n >= self.low && n < self.low + self.len();
        let (w, wh) = (self.weight[side][i], self.weighted[side][i]);
        (held && w > 0.0).then(|| wh / w)
    }

    /// The mean of both tracks' heights at step n: the road the body's heave meets.
    fn axle_m(&self, n: u64) -> Option<f64> {
        Some(0.5 * (self.height_m(0, n)? + self.height_m(1, n)?))
    }

    /// Lets go of the cells behind step `k - 1`.
    fn advance(&mut self, k: u64) {
        let to = k.saturating_sub(1);
        let from = self.low.max(to.saturating_sub(self.len()));
        for n in from..to {
            let i = self.cell(n);
            for side in 0..2 {
                self.weight[side][i] = 0.0;
                self.weighted[side][i] = 0.0;
            }
        }
        self.low = self.low.max(to);
    }

    /// The variance given a point `d_m` ahead of the front wheel.
    fn variance(&self, d_m: f64, floor_m: f64) -> f64 {
        let s = self.sensor.noise_at_m(d_m);
        s * s + floor_m * floor_m
    }

    /// Takes the sample of step `k` (before the command of step k).
    pub fn receive(&mut self, k: u64, sample: Option<&LookAhead>) {
        self.advance(k);
        let Some(s) = sample.filter(|s| s.has_frame()) else {
            return;
        };
        self.report.frames += 1;
        let frame = Frame {
            step: s.frame_step,
            heights_m: s.track_m(self.track).to_vec(),
        };
        let against = match &self.taken {
            Some(t) if self.overlaps(t, &frame) => Some(t),
            _ => self.received.as_ref(),
        };
        let ok = against.is_none_or(|a| self.consistent(a, &frame, s));
        if ok {
            self.fuse(0, &frame.heights_m, frame.step, s);
            self.fuse(1, s.track_m(1 - self.track), frame.step, s);
            self.taken = Some(frame.clone());
        } else {
            self.report.rejected += 1;
        }
        self.received = Some(frame);
    }

    /// Whether frame `b` sees enough of the road `a` saw to be checked against it: at least
    /// [`MIN_OVERLAP`] of its points (or half of them, of a short frame).
    fn overlaps(&self, a: &Frame, b: &Frame) -> bool {
        let moved_m = (b.step - a.step).max(0) as f64 / self.steps_per_m;
        let points = b.heights_m.len().div_ceil(2).min(MIN_OVERLAP) as f64;
        moved_m + points * self.sensor.spacing_m <= self.sensor.far_m - self.sensor.near_m
    }

    /// The check of frame `b` against the earlier frame `a` (see the module's text).
    fn consistent(&self, a: &Frame, b: &Frame, s: &LookAhead) -> bool {
        let n = b.heights_m.len();
        if a.heights_m == b.heights_m && b.step != a.step {
            // Frozen, unless the road it shows is level (then nothing tells, and nothing is lost).
            return b.heights_m.iter().all(|&h| h == b.heights_m[0]);
        }
        let moved_m = (b.step - a.step).max(0) as f64 / self.steps_per_m;
        let mut pairs = Vec::with_capacity(n);
        for (i, &h) in b.heights_m.iter().enumerate() {
            let d = s.near_m + i as f64 * s.spacing_m;
            // Where that spot was in frame a.
            let x = (d + moved_m - s.near_m) / s.spacing_m;
            if x < 0.0 || x > (a.heights_m.len() - 1) as f64 {
                continue;
            }
            let j = (x.floor() as usize).min(a.heights_m.len().saturating_sub(2));
            let f = x - j as f64;
            let ha = a.heights_m[j]
                + f * (a.heights_m[(j + 1).min(a.heights_m.len() - 1)] - a.heights_m[j]);
            let var = self.variance(d, CHECK_FLOOR_M) + self.variance(d + moved_m, CHECK_FLOOR_M);
            pairs.push((h - ha, var));
        }
        if pairs.len() < 3 {
            return true;
        }
        // The bias: the mean disagreement, weighted.
        let wsum: f64 = pairs.iter().map(|(_, v)| 1.0 / v).sum();
        let mean = pairs.iter().map(|(r, v)| r / v).sum::<f64>() / wsum;
        let chi2 = pairs
            .iter()
            .map(|(r, v)| (r - mean) * (r - mean) / v)
            .sum::<f64>()
            / (pairs.len() - 1) as f64;
        chi2 <= CHI2_LIMIT
    }

    /// Adds the `heights_m` of a frame taken at `step` to the profile of track `side`.
    fn fuse(&mut self, side: usize, heights_m: &[f64], step: i64, s: &LookAhead) {
        let at = |i: usize| {
            let d = s.near_m + i as f64 * s.spacing_m;
            (d, step as f64 + (self.offset_m + d) * self.steps_per_m)
        };
        let top = self.low + self.len();
        for i in 1..heights_m.len() {
            let ((d0, x0), (d1, x1)) = (at(i - 1), at(i));
            let (h0, h1) = (heights_m[i - 1], heights_m[i]);
            let (v0, v1) = (self.variance(d0, FLOOR_M), self.variance(d1, FLOOR_M));
            let first = (x0.ceil().max(0.0) as u64).max(self.low);
            let last = (x1.ceil().max(0.0) as u64).min(top);
            for n in first..last {
                let f = (n as f64 - x0) / (x1 - x0);
                let h = h0 + f * (h1 - h0);
                let w = 1.0 / (v0 + f * (v1 - v0));
                let c = self.cell(n);
                self.weight[side][c] += w;
                self.weighted[side][c] += w * h;
            }
        }
    }

    /// The road's velocity under the wheel over [t_k-1, t_k] (for the filter) and the feed-forward
    /// current of step k, when the profile covers the wheel to the near limit; counts the step.
    pub fn at(&mut self, k: u64) -> Option<(f64, f64)> {
        self.advance(k);
        // The profile's cover: steps from k on with an estimate.
        let mut covered = 0u64;
        while covered <= self.gains.len() as u64 && self.axle_m(k + covered).is_some() {
            covered += 1;
        }
        let ready = covered > self.needed;
        if ready {
            self.report.with += 1;
        } else {
            self.report.without += 1;
        }
        if ready != self.on {
            match ready {
                true => {
                    tracing::info!(step = k, "look-ahead on");
                    if let Some(last) = self.report.fallbacks.last_mut() {
                        last.1 = Some(k);
                    }
                }
                false => {
                    // The run reports each fallback once it is over (summary and terminal).
                    tracing::info!(
                        step = k,
                        "look-ahead off: the sensor's profile ends {covered} steps ahead, short of \
                         its near limit; feedback only"
                    );
                    self.report.fallbacks.push((k, None));
                }
            }
            self.on = ready;
        }
        if !ready {
            return None;
        }
        // The feed-forward on the axle's road (the heave's); the filter on its own wheel's.
        let h = |n: u64| self.axle_m(n).unwrap_or(0.0);
        let span = (covered as usize - 1).min(self.gains.len());
        let mut feed = 0.0;
        let mut here = h(k);
        for (j, g) in self.gains.iter().take(span).enumerate() {
            let next = h(k + j as u64 + 1);
            feed += g * (next - here);
            here = next;
        }
        let own = |n: u64| self.height_m(0, n);
        let last = match (k.checked_sub(1).and_then(own), own(k)) {
            (Some(a), Some(b)) => (b - a) / self.dt_s,
            _ => 0.0,
        };
        Some((last, feed / self.dt_s))
    }
}

#[cfg(test)]
#[path = "lookahead_tests.rs"]
mod tests;
