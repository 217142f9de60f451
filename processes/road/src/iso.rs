//! ISO 8608 random road by harmonic superposition.
//!
//! G_d(n) = G_d(n0) (n / n0)^-2 with n0 = 0.1 cycle/m (waviness 2). The band is split into
//! intervals; each contributes one cosine with the interval's exact power (amplitude
//! sqrt(2 * integral of G_d)) and a seeded random phase, so the variance over the band is exact for
//! every seed. Two ways to make the sum ([`Synthesis`]):
//!
//! - `ifft` (default): the intervals are the bins of a uniform grid of spectral lines k / P, and one
//!   inverse FFT of length N = P / dx gives the whole grid at once (O(N log N), milliseconds). The
//!   period P is at least 1 / ((high - low) / harmonics) and at least the road's length, so the road
//!   never repeats within a run; lines are phased from s = 0, so a seed's road does not depend on
//!   where the grid starts, nor on the run's length while the road is shorter than P (709 m by
//!   default). Both tracks come out of one complex transform (left real part, right imaginary).
//!   The transform is emsus-math's, as are the phases' sines: the same bits on every machine.
//! - `sum`: `harmonics` log-spaced intervals, each a cosine at a seeded random frequency inside it,
//!   evaluated point by point (O(harmonics x points), seconds for a long road): the roads of
//!   earlier emsus.
//!
//! Left and right: the right track's harmonic j is `gamma_j * left_j + sqrt(1 - gamma_j^2) *
//! independent_j` at the same frequency, so the tracks have the same PSD and coherence gamma_j^2:
//! gamma = 0 independent, 1 identical, exp(-n L_c) correlated (coherence falls to 1/e^2 at the
//! wavelength L_c, by default the track width: long waves lift both wheels, short ones do not).
//!
//! The sum is evaluated once onto a grid (default 5 mm, 70 points per wavelength at 2.83 cycle/m)
//! and linearly interpolated, so a step costs a lookup instead of thousands of cosines.

use emsus_math::{Complex64, Fft};
use emsus_types::scenario::{Synthesis, Tracks};

use crate::track_correlation;
use emsus_types::rng::SplitMix64;

/// Reference spatial frequency n0 (cycle/m).
pub const N0_CYCLES_PER_M: f64 = 0.1;

/// Variance (m^2) of an ISO 8608 road with G_d(n0) = `gd_n0_m3` between `lo` and `hi` cycle/m.
pub fn iso_band_variance_m2(gd_n0_m3: f64, lo: f64, hi: f64) -> f64 {
    gd_n0_m3 * N0_CYCLES_PER_M * N0_CYCLES_PER_M * (1.0 / lo - 1.0 / hi)
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct IsoSpec {
    /// G_d(n0) (m^3).
    pub gd_n0_m3: f64,
    /// Band [low, high] (cycle/m).
    pub band_cycles_per_m: [f64; 2],
    /// Number of harmonics.
    pub harmonics: usize,
    /// How to sum them.
    pub synthesis: Synthesis,
    /// Left/right relation.
    pub tracks: Tracks,
    /// Coherence length for correlated tracks (m).
    pub coherence_length_m: f64,
    /// Grid start (m).
    pub from_m: f64,
    /// Grid end (m).
    pub to_m: f64,
    /// Grid spacing (m).
    pub grid_step_m: f64,
    /// The run's seed.
    pub seed: u64,
}

/// A generated road on a grid.
#[derive(Debug, Clone)]
pub struct IsoRoad {
    from_m: f64,
    per_step_m: f64,
    left_m: Vec<f64>,
    right_m: Vec<f64>,
}

impl IsoRoad {
    /// Generates both tracks for `spec`.
    pub fn generate(spec: &IsoSpec) -> Self {
        Self::generate_with_progress(spec, &mut |_| {})
    }

    /// Generates both tracks for `spec`, telling `progress` the fraction done (0 to 1): a long
    /// road summed harmonic by harmonic takes tens of seconds.
    pub fn generate_with_progress(spec: &IsoSpec, progress: &mut dyn FnMut(f64)) -> Self {
        let points = ((spec.to_m - spec.from_m) / spec.grid_step_m).ceil() as usize + 1;
        let (left_m, right_m) = match spec.synthesis {
            Synthesis::Ifft => ifft(spec, points, progress),
            Synthesis::Sum => sum(spec, points, progress),
        };
        Self {
            from_m: spec.from_m,
            per_step_m: 1.0 / spec.grid_step_m,
            left_m,
            right_m,
        }
    }

    /// Grid values of one track (m), spaced `grid_step_m` from `from_m`.
    pub fn grid_m(&self, left: bool) -> &[f64] {
        if left { &self.left_m } else { &self.right_m }
    }

    /// Linearly interpolated height (m); held at the grid's ends outside it.
    #[inline]
    pub fn height_m(&self, left: bool, s_m: f64) -> f64 {
        let g = self.grid_m(left);
        // Compared, not f64::max and min (twelve lookups a step): the same values for every
        // distance, NaN included (0: the grid's start).
        let x = (s_m - self.from_m) * self.per_step_m;
        let x = if x > 0.0 { x } else { 0.0 };
        // Truncation is floor for x >= 0. Through i64, whose conversions are one instruction
        // each way (usize's are a dozen); x is at least 0 and the grid shorter than 2^53.
        let i = (x as i64).min(g.len() as i64 - 2);
        let frac = x - i as f64;
        let i = i as usize;
        let frac = if frac < 1.0 { frac } else { 1.0 };
        g[i] + frac * (g[i + 1] - g[i])
    }
}

/// The smallest 2^a 3^b 5^c at least `n`: lengths the FFT does fastest.
fn smooth_length(n: usize) -> usize {
    let mut best = n.next_power_of_two();
    let mut p5 = 1;
    while p5 < best {
        let mut p35 = p5;
        while p35 < best {
            let mut p = p35;
            while p < n {
                p *= 2;
            }
            best = best.min(p);
            p35 *= 3;
        }
        p5 *= 5;
    }
    best
}

/// Transform length for `spec`: a period of at least 1 / line spacing, at least half the band's
/// low end in spacing (so no line falls on zero frequency), and no shorter than the road.
fn ifft_length(spec: &IsoSpec, points: usize) -> usize {
    let [lo, hi] = spec.band_cycles_per_m;
    let spacing = ((hi - lo) / spec.harmonics.max(1) as f64).min(0.5 * lo);
    let period_points = (1.0 / (spacing * spec.grid_step_m)).ceil() as usize;
    smooth_length(points.max(period_points).max(2))
}

/// One spectral line of the `ifft` road: track heights are Re(c e^(i 2 pi k (s - from_m) / P)).
#[derive(Debug, Clone, Copy)]
struct Line {
    k: usize,
    left: Complex64,
    right: Complex64,
}

/// The lines of the `ifft` road of length `n`, seeded phases drawn in order of k.
fn lines(spec: &IsoSpec, n: usize) -> Vec<Line> {
    let spacing = 1.0 / (n as f64 * spec.grid_step_m);
    let [lo, hi] = spec.band_cycles_per_m;
    let mut left_rng = SplitMix64::stream(spec.seed, 1);
    let mut right_rng = SplitMix64::stream(spec.seed, 2);
    let tau = 2.0 * std::f64::consts::PI;
    let first = ((lo / spacing + 0.5).floor() as usize).max(1);
    let last = ((hi / spacing + 0.5).floor() as usize).min(n.div_ceil(2) - 1);
    let mut out = Vec::with_capacity(last + 1 - first);
    for k in first..=last {
        let line = k as f64 * spacing;
        let (a, b) = (
            (line - 0.5 * spacing).max(lo),
            (line + 0.5 * spacing).min(hi),
        );
        // Draw the phases even for an empty edge bin, so a line's phases depend only on k.
        let phase_left = tau * left_rng.next_f64();
        let phase_right = tau * right_rng.next_f64();
        if b <= a {
            continue;
        }
        let amplitude_m = (2.0 * iso_band_variance_m2(spec.gd_n0_m3, a, b)).sqrt();
        let gamma = track_correlation(spec.tracks, spec.coherence_length_m, line);
        let own = (1.0 - gamma * gamma).max(0.0).sqrt();
        // Phased from s = 0: the grid's first point is at from_m.
        let anchor = tau * line * spec.from_m;
        let left = emsus_math::from_polar(amplitude_m, phase_left + anchor);
        let right = left * gamma + emsus_math::from_polar(amplitude_m * own, phase_right + anchor);
        out.push(Line { k, left, right });
    }
    out
}

fn ifft(spec: &IsoSpec, points: usize, progress: &mut dyn FnMut(f64)) -> (Vec<f64>, Vec<f64>) {
    let n = ifft_length(spec, points);
    let mut z = vec![Complex64::new(0.0, 0.0); n];
    let i = Complex64::new(0.0, 1.0);
    for Line { k, left, right } in lines(spec, n) {
        // z = left + i right with both real: line k carries (cL + i cR) / 2 and its mirror
        // N - k the conjugates' (conj cL + i conj cR) / 2.
        z[k] += 0.5 * (left + i * right);
        z[n - k] += 0.5 * (left.conj() + i * right.conj());
    }
    progress(0.5);
    let mut scratch = vec![Complex64::new(0.0, 0.0); n];
    Fft::new(n).inverse(&mut z, &mut scratch);
    progress(1.0);
    z.truncate(points);
    let (left, right): (Vec<f64>, Vec<f64>) = z.into_iter().map(|c| (c.re, c.im)).unzip();
    if spec.tracks == Tracks::Identical {
        // The same bits, not the same values through two rounding paths.
        return (left.clone(), left);
    }
    (left, right)
}

fn sum(spec: &IsoSpec, points: usize, progress: &mut dyn FnMut(f64)) -> (Vec<f64>, Vec<f64>) {
    let mut left_m = vec![0.0; points];
    let mut right_m = vec![0.0; points];
    let mut freq_rng = SplitMix64::stream(spec.seed, 0);
    let mut left_rng = SplitMix64::stream(spec.seed, 1);
    let mut right_rng = SplitMix64::stream(spec.seed, 2);
    let [lo, hi] = spec.band_cycles_per_m;
    let ratio = hi / lo;
    let tau = 2.0 * std::f64::consts::PI;
    for j in 0..spec.harmonics {
        let n_lo = lo * emsus_math::powf(ratio, j as f64 / spec.harmonics as f64);
        let n_hi = lo * emsus_math::powf(ratio, (j + 1) as f64 / spec.harmonics as f64);
        let n = n_lo + freq_rng.next_f64() * (n_hi - n_lo);
        let amplitude_m = (2.0 * iso_band_variance_m2(spec.gd_n0_m3, n_lo, n_hi)).sqrt();
        let phase_left = tau * left_rng.next_f64();
        let phase_right = tau * right_rng.next_f64();
        let gamma = track_correlation(spec.tracks, spec.coherence_length_m, n);
        let own = (1.0 - gamma * gamma).max(0.0).sqrt();
        let theta0_left = tau * n * spec.from_m + phase_left;
        let theta0_right = tau * n * spec.from_m + phase_right;
        let delta = tau * n * spec.grid_step_m;
        let (sin_d, cos_d) = emsus_math::sin_cos(delta);
        let (mut sl, mut cl, mut sr, mut cr) = (0.0, 0.0, 0.0, 0.0);
        for m in 0..points {
            // Rotate the phasors point by point, re-anchoring exactly every 256 points so that
            // round-off cannot build up over a long grid.
            if m % 256 == 0 {
                let mm = m as f64;
                (sl, cl) = emsus_math::sin_cos(theta0_left + mm * delta);
                (sr, cr) = emsus_math::sin_cos(theta0_right + mm * delta);
            } else {
                (sl, cl) = (sl * cos_d + cl * sin_d, cl * cos_d - sl * sin_d);
                (sr, cr) = (sr * cos_d + cr * sin_d, cr * cos_d - sr * sin_d);
            }
            left_m[m] += amplitude_m * cl;
            right_m[m] += amplitude_m * (gamma * cl + own * cr);
        }
        progress((j + 1) as f64 / spec.harmonics as f64);
    }
    (left_m, right_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::scenario::IsoClass;

    #[test]
    fn lookups_interpolate_on_the_grid_and_hold_its_ends_outside_it() {
        let mut sp = spec(4, 10.0, 0.01);
        sp.from_m = -3.0;
        let road = IsoRoad::generate(&sp);
        let g = road.grid_m(true);
        let last = *g.last().expect("a grid");
        // On the grid: its points, and half-way the mean of two neighbours.
        for i in [0, 1, 17, 600, g.len() - 2] {
            let at = -3.0 + i as f64 * 0.01;
            assert!((road.height_m(true, at) - g[i]).abs() < 1e-15, "point {i}");
            let mid = road.height_m(true, at + 0.005);
            assert!(
                (mid - 0.5 * (g[i] + g[i + 1])).abs() < 1e-9,
                "between {i} and {}",
                i + 1
            );
        }
        // Before its start, far beyond its end, at any size of distance, and NaN: the ends.
        for s_m in [-3.5, -1e300, f64::NEG_INFINITY, f64::NAN] {
            assert_eq!(road.height_m(true, s_m), g[0], "{s_m}");
        }
        for s_m in [10.5, 1e6, 1e19, 1e300, f64::INFINITY] {
            assert_eq!(road.height_m(true, s_m), last, "{s_m}");
        }
    }

    #[test]
    fn the_ifft_road_is_the_sum_of_its_lines() {
        let mut s = spec(3, 60.0, 0.01);
        s.from_m = -3.7;
        s.tracks = Tracks::Correlated;
        let points = ((s.to_m - s.from_m) / s.grid_step_m).ceil() as usize + 1;
        let n = ifft_length(&s, points);
        let lines = lines(&s, n);
        assert!(lines.len() > 1000, "{} lines", lines.len());
        let road = IsoRoad::generate(&s);
        let tau = 2.0 * std::f64::consts::PI;
        for m in [0, 1, 17, 999, points / 2, points - 1] {
            let (mut l, mut r) = (0.0, 0.0);
            for line in &lines {
                let e = emsus_math::from_polar(1.0, tau * (line.k * m) as f64 / n as f64);
                l += (line.left * e).re;
                r += (line.right * e).re;
            }
            assert!((road.grid_m(true)[m] - l).abs() < 1e-12, "left at {m}");
            assert!((road.grid_m(false)[m] - r).abs() < 1e-12, "right at {m}");
        }
    }

    #[test]
    fn over_one_period_the_ifft_road_has_exactly_the_bands_variance() {
        for seed in [1, 2] {
            let s = spec(seed, 100.0, 0.005);
            let n = ifft_length(&s, 1);
            let mut whole = s.clone();
            whole.to_m = (n - 1) as f64 * s.grid_step_m;
            let road = IsoRoad::generate(&whole);
            assert_eq!(road.grid_m(true).len(), n);
            let variance = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
            let expected = iso_band_variance_m2(s.gd_n0_m3, 0.011, 2.83);
            for left in [true, false] {
                let v = variance(road.grid_m(left));
                assert!((v / expected - 1.0).abs() < 1e-9, "{v} against {expected}");
            }
        }
    }

    #[test]
    fn a_seeds_ifft_road_does_not_depend_on_where_the_grid_starts_or_ends() {
        let a = IsoRoad::generate(&spec(4, 30.0, 0.005));
        let mut later = spec(4, 200.0, 0.005);
        later.from_m = -3.5;
        let b = IsoRoad::generate(&later);
        for s_m in [0.0, 1.234, 29.5] {
            for left in [true, false] {
                let (ha, hb) = (a.height_m(left, s_m), b.height_m(left, s_m));
                assert!((ha - hb).abs() < 1e-9, "{s_m} m: {ha} against {hb}");
            }
        }
    }

    #[test]
    fn transform_lengths_are_smooth_and_long_enough() {
        assert_eq!(smooth_length(1), 1);
        assert_eq!(smooth_length(7), 8);
        assert_eq!(smooth_length(141_900), 144_000);
        assert_eq!(smooth_length(1 << 20), 1 << 20);
        // The default road: a 709 m period at 5 mm.
        let n = ifft_length(&spec(1, 30.0, 0.005), 6000);
        assert!(n as f64 * 0.005 >= 2000.0 / 2.819, "{n}");
        assert_eq!(ifft_length(&spec(1, 30.0, 0.005), 500_000), 500_000);
    }

    fn spec(seed: u64, to_m: f64, grid_step_m: f64) -> IsoSpec {
        IsoSpec {
            gd_n0_m3: IsoClass::C.gd_n0_m3(),
            band_cycles_per_m: [0.011, 2.83],
            harmonics: 2000,
            synthesis: Synthesis::Ifft,
            tracks: Tracks::Independent,
            coherence_length_m: 1.61,
            from_m: 0.0,
            to_m,
            grid_step_m,
            seed,
        }
    }

    fn rms(x: &[f64]) -> f64 {
        (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn class_c_has_about_15_mm_rms_over_the_default_band() {
        let expected = iso_band_variance_m2(IsoClass::C.gd_n0_m3(), 0.011, 2.83).sqrt();
        assert!((expected - 0.0152).abs() < 0.0002, "{expected}");
        let seeds = 10;
        let mean: f64 = (0..seeds)
            .map(|seed| rms(IsoRoad::generate(&spec(seed, 2000.0, 0.05)).grid_m(true)))
            .sum::<f64>()
            / seeds as f64;
        assert!(
            (mean - expected).abs() < 0.1 * expected,
            "mean rms {mean} m"
        );
    }

    /// Hann-windowed periodogram, averaged over seeds, integrated over each octave band.
    #[test]
    fn class_c_matches_the_iso_psd_in_every_octave_band() {
        let dx = 0.05;
        let n = 16_384;
        let length = n as f64 * dx;
        let window: Vec<f64> = (0..n)
            .map(|m| 0.5 - 0.5 * emsus_math::cos(2.0 * std::f64::consts::PI * m as f64 / n as f64))
            .collect();
        let window_power = window.iter().map(|w| w * w).sum::<f64>() / n as f64;
        let edges = [0.05, 0.1, 0.2, 0.4, 0.8, 1.6];
        let octaves: Vec<(f64, f64)> = edges
            .windows(2)
            .map(|w| (w[0], w[1]))
            .chain([(1.0, 2.0)])
            .collect();
        for synthesis in [Synthesis::Ifft, Synthesis::Sum] {
            let mut measured = vec![0.0; octaves.len()];
            let seeds = 8;
            for seed in 0..seeds {
                let mut s = spec(100 + seed, length, dx);
                s.synthesis = synthesis;
                let road = IsoRoad::generate(&s);
                let x = &road.grid_m(seed % 2 == 0)[..n];
                let top_bin = (2.0 * length) as usize + 1;
                for bin in (0.05 * length) as usize..=top_bin {
                    let f = bin as f64 / length;
                    let w = 2.0 * std::f64::consts::PI * bin as f64 / n as f64;
                    let (mut re, mut im) = (0.0, 0.0);
                    for (m, (xm, wm)) in x.iter().zip(&window).enumerate() {
                        let (s, c) = emsus_math::sin_cos(w * m as f64);
                        re += xm * wm * c;
                        im -= xm * wm * s;
                    }
                    let power = 2.0 * (re * re + im * im) / (n as f64 * n as f64) / window_power;
                    for (b, &(lo, hi)) in octaves.iter().enumerate() {
                        if f >= lo && f < hi {
                            measured[b] += power / seeds as f64;
                        }
                    }
                }
            }
            for (b, &(lo, hi)) in octaves.iter().enumerate() {
                let expected = iso_band_variance_m2(IsoClass::C.gd_n0_m3(), lo, hi);
                let ratio = measured[b] / expected;
                assert!(
                    (0.75..=1.25).contains(&ratio),
                    "{synthesis:?}, band {lo}-{hi} cycle/m: measured {:.3e} m^2, ISO {expected:.3e} m^2 (ratio {ratio:.3})",
                    measured[b]
                );
            }
        }
    }

    #[test]
    fn correlated_tracks_sit_between_independent_and_identical() {
        let corr = |tracks| {
            let mut s = spec(9, 2000.0, 0.05);
            s.tracks = tracks;
            let r = IsoRoad::generate(&s);
            let (l, rr) = (r.grid_m(true), r.grid_m(false));
            let c: f64 = l.iter().zip(rr).map(|(a, b)| a * b).sum();
            c / (l.iter().map(|a| a * a).sum::<f64>() * rr.iter().map(|b| b * b).sum::<f64>())
                .sqrt()
        };
        let identical = corr(Tracks::Identical);
        let correlated = corr(Tracks::Correlated);
        let independent = corr(Tracks::Independent);
        assert!((identical - 1.0).abs() < 1e-12);
        // Most of the variance sits at long wavelengths, where gamma is near 1.
        assert!(correlated > 0.5 && correlated < 0.999, "{correlated}");
        assert!(independent.abs() < 0.5, "{independent}");
    }
}
