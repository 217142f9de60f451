//! ISO 2631-1 frequency weighting W_k (vertical whole-body vibration), Annex A: band limiting
//! (2nd-order Butterworth high-pass 0.4 Hz and low-pass 100 Hz), acceleration-velocity transition
//! (f3 = f4 = 12.5 Hz, Q4 = 0.63) and upward step (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz,
//! Q6 = 0.91). Each analogue section is discretised by the bilinear transform, prewarped at its
//! own characteristic frequency.

use std::f64::consts::{PI, SQRT_2};

/// Analogue second-order section (b2 s^2 + b1 s + b0) / (a2 s^2 + a1 s + a0).
#[derive(Debug, Clone, Copy)]
struct Analog {
    b: [f64; 3],
    a: [f64; 3],
    prewarp_hz: f64,
}

impl Analog {
    /// The section's complex response at `f_hz` (the tests' reference).
    #[cfg(test)]
    fn response(&self, f_hz: f64) -> (f64, f64) {
        let w = 2.0 * PI * f_hz;
        // s = j w: s^2 = -w^2.
        let num = (self.b[0] - self.b[2] * w * w, self.b[1] * w);
        let den = (self.a[0] - self.a[2] * w * w, self.a[1] * w);
        let d2 = den.0 * den.0 + den.1 * den.1;
        (
            (num.0 * den.0 + num.1 * den.1) / d2,
            (num.1 * den.0 - num.0 * den.1) / d2,
        )
    }
}

fn sections() -> [Analog; 4] {
    let w = |f: f64| 2.0 * PI * f;
    let (w1, w2, w3, w4, w5, w6) = (w(0.4), w(100.0), w(12.5), w(12.5), w(2.37), w(3.35));
    let (q4, q5, q6) = (0.63, 0.91, 0.91);
    [
        Analog {
            b: [0.0, 0.0, 1.0],
            a: [w1 * w1, SQRT_2 * w1, 1.0],
            prewarp_hz: 0.4,
        },
        Analog {
            b: [w2 * w2, 0.0, 0.0],
            a: [w2 * w2, SQRT_2 * w2, 1.0],
            prewarp_hz: 100.0,
        },
        Analog {
            b: [1.0, 1.0 / w3, 0.0],
            a: [1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)],
            prewarp_hz: 12.5,
        },
        // Upward step: gain (f5 / f6)^2 = 1/2 below f5 rising to 1 above f6 (ISO 2631-1 A.2.4).
        Analog {
            b: [w5 * w5, w5 / q5, 1.0],
            a: [w6 * w6, w6 / q6, 1.0],
            prewarp_hz: 2.37,
        },
    ]
}

/// |W_k(f)| of the analogue weighting: the reference the digital filter is tested against.
#[cfg(test)]
fn wk_gain(f_hz: f64) -> f64 {
    let (mut re, mut im) = (1.0, 0.0);
    for s in sections() {
        let (r, i) = s.response(f_hz);
        (re, im) = (re * r - im * i, re * i + im * r);
    }
    (re * re + im * im).sqrt()
}

/// A digital biquad in direct form II transposed.
#[derive(Debug, Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    z: [f64; 2],
}

impl Biquad {
    fn from_analog(s: &Analog, dt_s: f64) -> Self {
        let wp = 2.0 * PI * s.prewarp_hz;
        // Bilinear transform s = K (1 - z^-1) / (1 + z^-1), prewarped so that wp maps exactly.
        let k = wp / emsus_math::tan(wp * dt_s / 2.0);
        let k2 = k * k;
        let [b0, b1, b2] = s.b;
        let [a0, a1, a2] = s.a;
        let d0 = a2 * k2 + a1 * k + a0;
        Self {
            b: [
                (b2 * k2 + b1 * k + b0) / d0,
                (2.0 * b0 - 2.0 * b2 * k2) / d0,
                (b2 * k2 - b1 * k + b0) / d0,
            ],
            a: [
                (2.0 * a0 - 2.0 * a2 * k2) / d0,
                (a2 * k2 - a1 * k + a0) / d0,
            ],
            z: [0.0; 2],
        }
    }

    fn next(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// The W_k weighting as a streaming filter at a fixed sample interval.
#[derive(Debug, Clone)]
pub(crate) struct WkFilter {
    stages: [Biquad; 4],
}

impl WkFilter {
    /// A filter for samples `dt_s` apart.
    pub fn new(dt_s: f64) -> Self {
        let s = sections();
        Self {
            stages: std::array::from_fn(|i| Biquad::from_analog(&s[i], dt_s)),
        }
    }

    /// Weighted value of the next sample.
    pub fn next(&mut self, x: f64) -> f64 {
        self.stages.iter_mut().fold(x, |v, st| st.next(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ISO 2631-1 Table 3 (W_k, as factor).
    #[test]
    fn analogue_weighting_matches_the_iso_table() {
        for (f, want) in [
            (0.5, 0.418),
            (1.0, 0.482),
            (2.0, 0.531),
            (4.0, 0.967),
            (8.0, 1.036),
            (16.0, 0.768),
        ] {
            let g = wk_gain(f);
            assert!(((g - want) / want).abs() < 0.02, "{f} Hz: {g} vs {want}");
        }
    }

    #[test]
    fn digital_filter_follows_the_analogue_weighting() {
        let dt = 0.001;
        for f in [1.0, 4.0, 8.0] {
            let mut filt = WkFilter::new(dt);
            let n = 20_000;
            let mut sum2 = 0.0;
            for k in 0..n {
                let y = filt.next(emsus_math::sin(2.0 * PI * f * k as f64 * dt));
                if k >= n / 2 {
                    sum2 += y * y;
                }
            }
            let gain = (2.0 * sum2 / (n / 2) as f64).sqrt();
            assert!(
                ((gain - wk_gain(f)) / wk_gain(f)).abs() < 0.01,
                "{f} Hz: {gain}"
            );
        }
    }
}
