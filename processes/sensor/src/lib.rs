//! The look-ahead sensor of the front axle: what a stereo camera or a lidar behind the windscreen
//! reports of the road ahead of each front wheel (`[sensor]`). A frame every 1 / `frame_rate_hz`,
//! captured at step c: per front wheel track, the road's height at `near_m + i spacing_m` ahead of
//! the wheel, each with Gaussian noise of standard deviation `noise_m d / far_m` (a stereo pair's
//! height error grows with the distance), all offset by a bias that wanders as a random walk; a
//! frame arrives `latency_steps` after its capture, or is lost (dropouts in bursts: a two-state
//! Gilbert-Elliott chain whose lost state lasts `dropout_burst_frames` on average and holds the
//! fraction `dropout` of the frames). Every random number comes from the scenario's seed.
//!
//! Faults (`target = "sensor"`): `lost` (no frame from then on), `frozen` (the last frame again and
//! again, stamped as new), `noisy` (`noise_m` more noise than the model), `blind` (its frames lost
//! over a stretch, `at_s` to `until_s`).
//!
//! A model crate: no bus, no files, no clock. [`SensorTask`] is the role's step, used by the
//! in-process runner and the sensor process alike.

use std::collections::VecDeque;

use emsus_road::Road;
use emsus_types::faults::{Fault, Kind, Target};
use emsus_types::rng::SplitMix64;
use emsus_types::samples::{LOOK_AHEAD_POINTS, LookAhead};
use emsus_types::scenario::SensorParams;
use emsus_types::{Corner, Scenario};

/// The seed streams of the sensor's random numbers (see [`SplitMix64::stream`]).
const NOISE_STREAM: u64 = 0x5E45_0001;
const DROPOUT_STREAM: u64 = 0x5E45_0002;
const BIAS_STREAM: u64 = 0x5E45_0003;
const FAULT_STREAM: u64 = 0x5E45_0004;

/// A frame's heights: per track (left, right), per point.
pub type Heights = [[f64; LOOK_AHEAD_POINTS]; 2];

/// The front wheel of each track the sensor scans: FL (left), FR (right).
pub const TRACKS: [Corner; 2] = [Corner::FrontLeft, Corner::FrontRight];

/// A standard normal number from two uniform ones (Box-Muller).
fn normal(g: &mut SplitMix64) -> f64 {
    let u1 = 1.0 - g.next_f64(); // in (0, 1]
    let u2 = g.next_f64();
    (-2.0 * emsus_math::ln(u1)).sqrt() * emsus_math::cos(2.0 * std::f64::consts::PI * u2)
}

/// The sensor's model: its parameters, its random streams and its state.
#[derive(Debug, Clone)]
pub struct Sensor {
    params: SensorParams,
    dt_s: f64,
    frame_steps: u64,
    noise: SplitMix64,
    dropout: SplitMix64,
    bias: SplitMix64,
    extra: SplitMix64,
    /// The common height offset of the frames (m).
    bias_m: f64,
    /// Whether the dropout chain is in its lost state.
    losing: bool,
    /// The heights of the last frame it sent (what a frozen sensor repeats).
    last: Option<Heights>,
    /// Its faults.
    faults: Vec<Fault>,
}

impl Sensor {
    /// The sensor of a validated scenario (`[sensor]` or its defaults), with the scenario's
    /// sensor faults.
    pub fn new(s: &Scenario) -> Self {
        let params = s.sensor();
        Self {
            frame_steps: params.frame_steps(s.dt_s),
            dt_s: s.dt_s,
            noise: SplitMix64::stream(s.seed, NOISE_STREAM),
            dropout: SplitMix64::stream(s.seed, DROPOUT_STREAM),
            bias: SplitMix64::stream(s.seed, BIAS_STREAM),
            extra: SplitMix64::stream(s.seed, FAULT_STREAM),
            bias_m: 0.0,
            losing: false,
            last: None,
            faults: s
                .fault_schedule()
                .into_iter()
                .filter(|f| f.target == Target::Sensor)
                .collect(),
            params,
        }
    }

    /// Whether step `c` captures a frame.
    pub fn captures(&self, c: u64) -> bool {
        c.is_multiple_of(self.frame_steps)
    }

    /// The frame captured at step `c` (heights per track, ahead of the front wheels), or `None`
    /// when it is lost. `height_m(track, ahead_m)` is the true road's height `ahead_m` ahead of
    /// the front wheel of `TRACKS[track]` at t_c.
    pub fn capture(&mut self, c: i64, height_m: impl Fn(usize, f64) -> f64) -> Option<Heights> {
        let p = &self.params;
        let n = p.points();
        // Every draw is made whatever the faults: a fault changes what it hits, not the rest.
        let period_s = self.frame_steps as f64 * self.dt_s;
        self.bias_m += p.bias_drift_m_per_sqrt_s * period_s.sqrt() * normal(&mut self.bias);
        let mut heights = [[0.0; LOOK_AHEAD_POINTS]; 2];
        for (track, row) in heights.iter_mut().enumerate() {
            for (i, h) in row.iter_mut().enumerate().take(n) {
                let d = p.distance_m(i);
                *h = height_m(track, d) + self.bias_m + p.noise_at_m(d) * normal(&mut self.noise);
            }
        }
        let lost = self.next_lost();
        // No fault is active before the run.
        let on = |f: &Fault| u64::try_from(c).is_ok_and(|c| f.active(c));
        let active = |k: &Kind| self.faults.iter().any(|f| f.kind == *k && on(f));
        let extra_m = self
            .faults
            .iter()
            .filter(|f| on(f))
            .map(|f| match f.kind {
                Kind::Noisy(s) => s,
                _ => 0.0,
            })
            .fold(0.0, f64::max);
        for row in &mut heights {
            for h in row.iter_mut().take(n) {
                let e = normal(&mut self.extra);
                *h += extra_m * e;
            }
        }
        if lost || active(&Kind::Lost) || active(&Kind::Blind) {
            return None;
        }
        if active(&Kind::Frozen)
            && let Some(last) = self.last
        {
            return Some(last);
        }
        self.last = Some(heights);
        Some(heights)
    }

    /// One step of the dropout chain: whether this frame is lost.
    fn next_lost(&mut self) -> bool {
        let (f, burst) = (self.params.dropout, self.params.dropout_burst_frames);
        let u = self.dropout.next_f64();
        if f <= 0.0 {
            return false;
        }
        // Lost -> kept with 1 / burst (mean run `burst`); kept -> lost so that the lost state
        // holds the fraction f: p (1 - f) = f / burst.
        let to_lost = (f / (burst * (1.0 - f))).min(1.0);
        self.losing = match self.losing {
            true => u >= 1.0 / burst,
            false => u < to_lost,
        };
        self.losing
    }
}

/// The sensor role's step (see `emsus_types::protocol`): `LookAhead{k}` at each step a frame is
/// due, holding the frame that arrives then (or none, lost), after the frames from before the
/// run.
#[derive(Debug)]
pub struct SensorTask<'a> {
    road: &'a Road,
    sensor: Sensor,
    dt_s: f64,
    latency: u64,
    /// Frames captured and not yet arrived: the step they arrive at, the capture step, heights
    /// (none: lost).
    queue: VecDeque<(u64, i64, Option<Heights>)>,
    run_id: emsus_types::RunId,
    /// The capture steps of the frames taken before the run.
    before: Vec<i64>,
}

impl<'a> SensorTask<'a> {
    /// The sensor of a validated scenario on its `road`, stamping `run_id`.
    pub fn new(s: &Scenario, road: &'a Road, run_id: emsus_types::RunId) -> Self {
        Self {
            road,
            sensor: Sensor::new(s),
            dt_s: s.dt_s,
            latency: s.sensor().latency_steps,
            queue: VecDeque::new(),
            run_id,
            before: s
                .sensor()
                .before_run(s.vehicle.wheelbase_m(), s.speed_m_per_s(), s.dt_s),
        }
    }

    /// The frames it took before the run (the car was driving: see
    /// [`SensorParams::before_run`]), stamped step 0 and [`LookAhead::BEFORE`] (or lost), to hand
    /// over before the sample of step 0; call once, before [`Self::step`].
    pub fn before_run(&mut self) -> Vec<LookAhead> {
        let before = std::mem::take(&mut self.before);
        before
            .into_iter()
            .map(|c| {
                let frame = self.capture(c);
                let mut out = self.empty(0);
                out.frame_step = c;
                if let Some(h) = frame {
                    out.frame = LookAhead::BEFORE;
                    out.heights_m = h;
                }
                out
            })
            .collect()
    }

    /// The frame taken at step `c` of its road (`None`: lost).
    fn capture(&mut self, c: i64) -> Option<Heights> {
        let (t, road) = (c as f64 * self.dt_s, self.road);
        self.sensor.capture(c, |track, ahead| {
            road.height_ahead_m(TRACKS[track], t, ahead)
        })
    }

    /// The sample of step `k` without a frame.
    fn empty(&self, k: u64) -> LookAhead {
        let p = &self.sensor.params;
        LookAhead {
            run_id: self.run_id,
            step: k,
            points: p.points() as u32,
            near_m: p.near_m,
            spacing_m: p.spacing_m,
            ..LookAhead::default()
        }
    }

    /// Steps between two samples (a frame's).
    pub fn sample_steps(&self) -> u64 {
        self.sensor.frame_steps
    }

    /// Whether step `k` has a sample: a frame is due (captured `latency_steps` before).
    pub fn due(&self, k: u64) -> bool {
        self.sensor.params.due(k, self.dt_s)
    }

    /// `LookAhead{k}` at the steps a frame is due ([`Self::due`]): the frame, or none when it was
    /// lost (`frame` 0); `None` at the other steps. Steps must come in order from 0.
    pub fn step(&mut self, k: u64) -> Option<LookAhead> {
        if self.sensor.captures(k) {
            let frame = self.capture(k as i64);
            self.queue.push_back((k + self.latency, k as i64, frame));
        }
        if !self.due(k) {
            return None;
        }
        let mut out = self.empty(k);
        while let Some((due, captured, heights)) = self.queue.pop_front() {
            if due < k {
                continue;
            }
            out.frame_step = captured;
            if let Some(h) = heights {
                out.frame = LookAhead::FRAME;
                out.heights_m = h;
            }
            break;
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests;
