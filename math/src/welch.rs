//! Welch's estimate of a power spectral density: Hann-windowed segments overlapping by half, each
//! with its mean removed, their periodograms averaged (one-sided). [`Welch`] takes one segment at
//! a time, two real signals per complex transform, so a run's spectra stream as its rows come.

use crate::{Complex64, Fft};

/// Welch's estimate, fed one segment at a time.
pub struct Welch {
    window: Vec<f64>,
    power: f64,
    fft: Fft,
    /// The windowed segment, and its transform after it (in place).
    buf: Vec<Complex64>,
    /// The transform's working space, kept between segments.
    scratch: Vec<Complex64>,
}

impl Welch {
    /// For segments of `segment` samples (the Hann window and the transform made once).
    pub fn new(segment: usize) -> Self {
        let l = segment.max(1);
        let window: Vec<f64> = (0..l)
            .map(|m| 0.5 - 0.5 * crate::cos(2.0 * std::f64::consts::PI * m as f64 / l as f64))
            .collect();
        let power = window.iter().map(|w| w * w).sum();
        let zero = Complex64::new(0.0, 0.0);
        Self {
            window,
            power,
            fft: Fft::new(l),
            buf: vec![zero; l],
            scratch: vec![zero; l],
        }
    }

    /// Adds the periodograms of two real segments `x` and `y` (of the segment's length, each
    /// as two parts, the second following the first, both split at the same point) into `acc_x`
    /// and `acc_y` (unscaled by fs), with one complex transform of x + i y: X_k = (Z_k + conj
    /// Z_(L-k)) / 2 and Y_k = (Z_k - conj Z_(L-k)) / 2i.
    pub fn add_pair(&mut self, x: Parts, y: Parts, acc_x: &mut [f64], acc_y: &mut [f64]) {
        let l = self.window.len();
        debug_assert_eq!(x.0.len(), y.0.len(), "segments split at different points");
        // Summed in the segment's order, as over one slice.
        let mean_x = x.iter().sum::<f64>() / l as f64;
        let mean_y = y.iter().sum::<f64>() / l as f64;
        // Part by part, as slices: zipped through the chains of parts the loop was not
        // vectorised.
        let mut at = 0;
        for (x, y) in [(x.0, y.0), (x.1, y.1)] {
            let (buf, window) = (&mut self.buf[at..], &self.window[at..]);
            for (((b, u), v), w) in buf.iter_mut().zip(x).zip(y).zip(window) {
                *b = Complex64::new((u - mean_x) * w, (v - mean_y) * w);
            }
            at += x.len();
        }
        self.fft.forward(&mut self.buf, &mut self.scratch);
        let (denominator, bins) = (4.0 * self.power, acc_x.len());
        let mut add = |k: usize, mirror: usize, twice: f64| {
            let (z, m) = (self.buf[k], self.buf[mirror].conj());
            acc_x[k] += twice * (z + m).norm_sqr() / denominator;
            acc_y[k] += twice * (z - m).norm_sqr() / denominator;
        };
        // One-sided: every bin but zero and (even lengths) Nyquist holds its mirror's power.
        add(0, 0, 1.0);
        for k in 1..bins {
            let twice = if l.is_multiple_of(2) && k == l / 2 {
                1.0
            } else {
                2.0
            };
            add(k, l - k, twice);
        }
    }
}

/// A segment in two parts, the second following the first (a ring buffer's two halves).
#[derive(Clone, Copy)]
pub struct Parts<'a>(pub &'a [f64], pub &'a [f64]);

impl<'a> Parts<'a> {
    /// Its values in order.
    pub fn iter(self) -> impl Iterator<Item = &'a f64> {
        self.0.iter().chain(self.1)
    }
}

/// The accumulated periodograms of `segments` segments as a one-sided PSD at `fs_hz`
/// (unit^2/Hz).
pub fn scale(mut acc: Vec<f64>, segments: usize, fs_hz: f64) -> Vec<f64> {
    for p in &mut acc {
        *p = if segments > 0 {
            *p / (fs_hz * segments as f64)
        } else {
            0.0
        };
    }
    acc
}

/// One-sided PSD of `x` sampled at `fs_hz` (unit^2/Hz at f_k = k fs / segment, k = 0 ..= segment
/// / 2): Hann-windowed segments of `segment` samples overlapping by half, each with its mean
/// removed, their periodograms averaged. Integrated over frequency it gives the variance.
pub fn welch(x: &[f64], fs_hz: f64, segment: usize) -> Vec<f64> {
    let l = segment.max(1);
    let mut acc = vec![0.0; l / 2 + 1];
    let mut unused = vec![0.0; l / 2 + 1];
    let zeros = vec![0.0; l];
    let mut w = Welch::new(l);
    let mut segments = 0;
    let mut start = 0;
    while start + l <= x.len() && l >= 2 {
        let (x, zeros) = (Parts(&x[start..start + l], &[]), Parts(&zeros, &[]));
        w.add_pair(x, zeros, &mut acc, &mut unused);
        segments += 1;
        start += (l / 2).max(1);
    }
    scale(acc, segments, fs_hz)
}

/// Welch's segment length for `n` samples: the longest power of two that leaves at least three
/// half-overlapping segments, at most 8192 and at least 16 (or `n` when shorter).
pub fn segment_length(n: usize) -> usize {
    if n < 32 {
        return n.max(1);
    }
    let mut seg = 16;
    while seg * 2 <= n / 2 && seg < 8192 {
        seg *= 2;
    }
    seg
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64, as `emsus_types::rng` has it (this crate has no generator of its own).
    struct Noise(u64);

    impl Noise {
        /// `SplitMix64::stream(seed, 0)`: its state, one output skipped.
        fn new(seed: u64) -> Self {
            let mut n = Self(seed);
            n.next();
            n
        }

        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }
    }

    fn variance(x: &[f64]) -> f64 {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64
    }

    fn integral(psd: &[f64], df: f64) -> f64 {
        psd.iter().sum::<f64>() * df
    }

    #[test]
    fn segment_lengths_leave_three_segments_and_stay_bounded() {
        assert_eq!(segment_length(5001), 2048);
        assert_eq!(segment_length(120_001), 8192);
        assert_eq!(segment_length(100), 32);
        assert_eq!(segment_length(10), 10);
    }

    #[test]
    fn a_sine_peaks_at_its_frequency() {
        let fs = 1000.0;
        for f0 in [1.3, 3.3, 12.0] {
            let x: Vec<f64> = (0..20_000)
                .map(|m| crate::sin(2.0 * std::f64::consts::PI * f0 * m as f64 / fs))
                .collect();
            let seg = segment_length(x.len());
            let psd = welch(&x, fs, seg);
            let peak = (0..psd.len())
                .max_by(|&a, &b| psd[a].total_cmp(&psd[b]))
                .unwrap_or(0);
            let df = fs / seg as f64;
            assert!(
                (peak as f64 * df - f0).abs() <= df,
                "{f0} Hz: peak at {}",
                peak as f64 * df
            );
            // Its power is the sine's, 1/2.
            assert!((integral(&psd, df) / 0.5 - 1.0).abs() < 0.01);
        }
    }

    #[test]
    fn the_psd_integrates_to_the_variance() {
        // Parseval: exact for one segment (against the windowed segment's own power) ...
        let mut rng = Noise::new(7);
        let x: Vec<f64> = (0..1024).map(|_| rng.next() - 0.5).collect();
        let psd = welch(&x, 100.0, 1024);
        let mean = x.iter().sum::<f64>() / 1024.0;
        let w: Vec<f64> = (0..1024)
            .map(|m| 0.5 - 0.5 * crate::cos(2.0 * std::f64::consts::PI * m as f64 / 1024.0))
            .collect();
        let windowed: f64 = x
            .iter()
            .zip(&w)
            .map(|(v, w)| ((v - mean) * w).powi(2))
            .sum();
        let expected = windowed / w.iter().map(|w| w * w).sum::<f64>();
        assert!((integral(&psd, 100.0 / 1024.0) / expected - 1.0).abs() < 1e-12);
        // ... and within 1 % of the variance for a long signal (here filtered noise).
        let mut y = 0.0;
        let x: Vec<f64> = (0..300_000)
            .map(|_| {
                y = 0.95 * y + rng.next() - 0.5;
                y
            })
            .collect();
        let seg = 4096;
        let psd = welch(&x, 1000.0, seg);
        let ratio = integral(&psd, 1000.0 / seg as f64) / variance(&x);
        assert!((ratio - 1.0).abs() < 0.01, "{ratio}");
    }
}
