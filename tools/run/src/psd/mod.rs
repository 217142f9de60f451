//! The frequency picture of a run: power spectral densities by Welch's method (emsus-math's
//! [`emsus_math::welch`], so `psd.csv` has the same bits on every machine), the active / passive
//! ratio per frequency, and the ISO 2631-1 one-third-octave band RMS of W_k-weighted heave
//! acceleration. The signals are columns of the step table (`emsus_types::columns`), plus the
//! W_k-weighted heave acceleration.

use std::sync::LazyLock;

use emsus_math::welch::{Parts, Welch, scale, segment_length};
use emsus_types::columns::{COLUMNS, Column, Read, StepRow};

use crate::wk::WkFilter;

mod plot;
mod tables;

pub use plot::{Layout, plot, plot_as};
pub use tables::{Band, bands_csv, psd_csv, write};

/// The unit of the PSD of the signal `name` (empty for an unknown one).
fn unit_of(name: &str) -> &'static str {
    SIGNALS
        .iter()
        .find(|s| s.name == name)
        .map_or("", |s| s.unit.as_str())
}

/// Where a signal's values come from.
#[derive(Clone, Copy)]
enum Source {
    /// One value of a column of the step table: the column's index in [`COLUMNS`] and the value's
    /// (the corner's, for a corner quantity).
    Column(usize, usize),
    /// The heave acceleration through the ISO 2631-1 W_k filter.
    HeaveWk,
}

/// How many signals have a spectrum: the values of the columns with a spectrum name, and the
/// W_k-weighted heave.
const SIGNAL_COUNT: usize = {
    let (mut n, mut i) = (1, 0);
    while i < COLUMNS.len() {
        if COLUMNS[i].spectrum.is_some() {
            n += COLUMNS[i].width();
        }
        i += 1;
    }
    n
};

/// Each signal's source, in `psd.csv`'s order: the body's columns with a spectrum, the
/// W_k-weighted heave, then the corners' columns. A constant, so that each row's reads compile to
/// direct loads of the sample's fields.
const SOURCES: [Source; SIGNAL_COUNT] = {
    let mut out = [Source::HeaveWk; SIGNAL_COUNT];
    let mut n = 0;
    let mut pass = 0;
    while pass < 2 {
        let mut i = 0;
        while i < COLUMNS.len() {
            let c = &COLUMNS[i];
            // The body's columns on the first pass, the corners' on the second.
            if c.spectrum.is_some() && (c.width() == 1) == (pass == 0) {
                let mut v = 0;
                while v < c.width() {
                    out[n] = Source::Column(i, v);
                    n += 1;
                    v += 1;
                }
            }
            i += 1;
        }
        if pass == 0 {
            // The W_k-weighted heave follows the body's signals.
            n += 1;
        }
        pass += 1;
    }
    out
};

/// A signal whose spectrum a run writes.
pub struct Signal {
    /// Its name in `psd.csv` (`heave_acc`, `tyre_load_fl`, ...).
    pub name: String,
    /// The unit of its PSD (`(m/s^2)^2/Hz`).
    pub unit: String,
}

/// The unit of the PSD of a quantity in `unit`.
fn psd_unit(unit: &str) -> String {
    let u = unit.replace('²', "^2");
    if u.contains('/') {
        format!("({u})^2/Hz")
    } else {
        format!("{u}^2/Hz")
    }
}

/// The signals whose spectra are written, in `psd.csv`'s column order: the columns of the step
/// table that have a spectrum name, the body's first, with the W_k-weighted heave acceleration
/// after them.
pub(crate) static SIGNALS: LazyLock<Vec<Signal>> = LazyLock::new(|| {
    let named = |column: &Column, v: usize| match (column.spectrum, column.width()) {
        (Some(name), 1) => name.to_string(),
        (name, _) => format!(
            "{}_{}",
            name.unwrap_or(column.name),
            emsus_types::Corner::ALL[v].suffix()
        ),
    };
    let heave = SOURCES.iter().find_map(|s| match s {
        Source::Column(i, _) => Some(psd_unit(COLUMNS[*i].unit)),
        Source::HeaveWk => None,
    });
    SOURCES
        .iter()
        .map(|&source| match source {
            Source::Column(i, v) => Signal {
                name: named(&COLUMNS[i], v),
                unit: psd_unit(COLUMNS[i].unit),
            },
            Source::HeaveWk => Signal {
                name: "heave_acc_wk".into(),
                unit: heave.clone().unwrap_or_default(),
            },
        })
        .collect()
});

/// The signals of a run, their spectra estimated as the rows come (memory: a segment per signal,
/// whatever the run's length), two signals per transform. The segments are Welch's ([`emsus_math::welch`]).
pub struct Series {
    fs_hz: f64,
    segment: usize,
    wk: WkFilter,
    welch: Welch,
    /// How each signal's value is read from a row (`None`: the W_k-weighted heave), in
    /// [`SIGNALS`]'s order.
    reads: Vec<Option<(Read, usize)>>,
    /// Per signal, a ring of the segment's length: row r in slot r mod the length.
    pending: Vec<Vec<f64>>,
    acc: Vec<Vec<f64>>,
    segments: usize,
    rows: usize,
}

impl Series {
    /// For a run of `rows` rows `dt_s` apart (the segment length is chosen for it).
    pub fn new(dt_s: f64, rows: usize) -> Self {
        let segment = segment_length(rows);
        Self {
            fs_hz: 1.0 / dt_s,
            segment,
            wk: WkFilter::new(dt_s),
            welch: Welch::new(segment),
            reads: SOURCES
                .iter()
                .map(|s| match *s {
                    Source::Column(i, v) => Some((COLUMNS[i].read, v)),
                    Source::HeaveWk => None,
                })
                .collect(),
            pending: SOURCES.iter().map(|_| vec![0.0; segment]).collect(),
            acc: SOURCES.iter().map(|_| vec![0.0; segment / 2 + 1]).collect(),
            segments: 0,
            rows: 0,
        }
    }

    /// Adds one row.
    pub fn add(&mut self, row: &StepRow) {
        let aw = self.wk.next(row.state.heave_acc_m_per_s2);
        self.rows += 1;
        let l = self.segment;
        if l < 2 {
            return;
        }
        // A ring instead of a queue: the half of a segment that the next one shares is not
        // moved (l / 2 values of each signal a segment). Segment j starts at row j hop.
        let at = (self.rows - 1) % l;
        for (p, read) in self.pending.iter_mut().zip(&self.reads) {
            p[at] = match *read {
                Some((Read::Body(f), _)) => f(row),
                Some((Read::Corner(f), v)) => f(row, v),
                None => aw,
            };
        }
        let hop = (l / 2).max(1);
        let first = self.segments * hop;
        if self.rows - first == l {
            let head = first % l;
            for (p, acc) in self.pending.chunks(2).zip(self.acc.chunks_mut(2)) {
                let ([x, y], [ax, ay]) = (p, acc) else {
                    continue;
                };
                let (x, y) = (Parts(&x[head..], &x[..head]), Parts(&y[head..], &y[..head]));
                self.welch.add_pair(x, y, ax, ay);
            }
            self.segments += 1;
        }
    }

    /// Rows so far.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether no row was added.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The spectra of every signal so far.
    pub fn spectra(&self) -> Spectra {
        Spectra {
            segment: self.segment,
            fs_hz: self.fs_hz,
            averaged: 1,
            psd: self
                .acc
                .iter()
                .map(|acc| scale(acc.clone(), self.segments, self.fs_hz))
                .collect(),
        }
    }
}

/// The spectra of a run's signals (or the mean of several runs' spectra).
#[derive(Debug, Clone)]
pub struct Spectra {
    /// Samples per Welch segment.
    pub segment: usize,
    /// Sampling rate (Hz).
    pub fs_hz: f64,
    /// How many runs' spectra are averaged in.
    pub averaged: usize,
    /// One PSD per signal of [`SIGNALS`].
    pub psd: Vec<Vec<f64>>,
}

impl Spectra {
    /// Frequency resolution (Hz).
    pub(crate) fn df_hz(&self) -> f64 {
        self.fs_hz / self.segment as f64
    }

    /// Bin frequencies (Hz).
    pub(crate) fn freqs_hz(&self) -> Vec<f64> {
        (0..self.psd[0].len())
            .map(|k| k as f64 * self.df_hz())
            .collect()
    }

    /// Adds another run's spectra into the mean (same segment and rate).
    pub fn average_in(&mut self, other: &Spectra) {
        let n = self.averaged as f64;
        for (mine, theirs) in self.psd.iter_mut().zip(&other.psd) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                *a = (*a * n + b) / (n + 1.0);
            }
        }
        self.averaged += 1;
    }

    /// The PSD of a signal by name.
    pub fn of(&self, signal: &str) -> &[f64] {
        let i = SIGNALS.iter().position(|s| s.name == signal).unwrap_or(0);
        &self.psd[i]
    }

    /// Integral of a signal's PSD over [lo, hi] Hz, each bin a constant over its width.
    pub(crate) fn band_power(&self, signal: &str, lo_hz: f64, hi_hz: f64) -> f64 {
        let df = self.df_hz();
        self.of(signal)
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let (a, b) = ((k as f64 - 0.5) * df, (k as f64 + 0.5) * df);
                let overlap = (b.min(hi_hz) - a.max(lo_hz).max(0.0)).max(0.0);
                p * overlap
            })
            .sum()
    }

    /// What the estimate is, for files and captions.
    pub fn describe(&self) -> String {
        format!(
            "Welch, Hann window, {} samples ({:.3} s) per segment, half overlap, resolution {:.4} Hz{}",
            self.segment,
            self.segment as f64 / self.fs_hz,
            self.df_hz(),
            if self.averaged > 1 {
                format!(", mean of {} runs", self.averaged)
            } else {
                String::new()
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_math::welch::welch;
    use emsus_types::rng::SplitMix64;

    #[test]
    fn the_signals_are_the_columns_with_a_spectrum_and_the_weighted_heave() {
        let names: Vec<&str> = SIGNALS.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "heave_acc",
                "pitch_acc",
                "roll_acc",
                "heave_acc_wk",
                "tyre_load_fl",
                "tyre_load_fr",
                "tyre_load_rl",
                "tyre_load_rr",
                "road_fl",
                "road_fr",
                "road_rl",
                "road_rr"
            ]
        );
        let units: Vec<&str> = SIGNALS.iter().map(|s| s.unit.as_str()).collect();
        let body = [
            "(m/s^2)^2/Hz",
            "(rad/s^2)^2/Hz",
            "(rad/s^2)^2/Hz",
            "(m/s^2)^2/Hz",
        ];
        assert_eq!(&units[..4], body);
        assert_eq!((units[4], units[8]), ("N^2/Hz", "m^2/Hz"));
    }

    #[test]
    fn the_streamed_spectra_are_the_batch_ones() {
        let mut rng = SplitMix64::stream(3, 0);
        let n = 5001;
        let x: Vec<f64> = (0..n).map(|_| rng.next_f64() - 0.5).collect();
        let mut series = Series::new(0.001, n);
        for (k, v) in x.iter().enumerate() {
            let state = emsus_types::samples::PlantState {
                step: k as u64,
                heave_acc_m_per_s2: *v,
                ..Default::default()
            };
            series.add(&StepRow::new(
                &state,
                &Default::default(),
                n as u64 - 1,
                0.001,
            ));
        }
        let s = series.spectra();
        assert_eq!(s.segment, 2048);
        // Streamed in pairs of signals per transform, batch one by one: the same to round-off.
        for (a, b) in s.of("heave_acc").iter().zip(welch(&x, 1000.0, 2048)) {
            assert!(
                (a - b).abs() <= 1e-12 * b.abs().max(1e-30),
                "{a} against {b}"
            );
        }
        assert!(s.of("pitch_acc").iter().all(|p| *p <= 1e-20));
    }

    #[test]
    fn the_iso_road_under_a_wheel_has_the_iso_psd_per_octave() {
        // At speed v the road under a wheel has the temporal PSD G_d(f / v) / v. Octaves from
        // 0.5 Hz: below, 8 s segments resolve an octave with two bins and the Hann window leaks.
        let v = 20.0 / 3.6;
        let duration_s = 120.0;
        let dt = 0.001;
        let params: emsus_types::scenario::RoadParams =
            toml::from_str("kind = \"iso8608\"\nclass = \"C\"").expect("road");
        let vehicle = emsus_types::scenario::VehicleParams::default();
        let seg = 8192;
        let mut mean = vec![0.0; seg / 2 + 1];
        let seeds = 4;
        for seed in 0..seeds {
            let road =
                emsus_road::Road::new(&params, &vehicle, v, duration_s, seed, None, &mut |_| {})
                    .expect("road");
            let x: Vec<f64> = (0..=(duration_s / dt) as usize)
                .map(|k| road.heights_m(k as f64 * dt)[0])
                .collect();
            for (m, p) in mean.iter_mut().zip(welch(&x, 1.0 / dt, seg)) {
                *m += p / seeds as f64;
            }
        }
        let df = 1.0 / (dt * seg as f64);
        let gd = emsus_types::scenario::IsoClass::C.gd_n0_m3();
        for lo in [0.5, 1.0, 2.0, 4.0, 8.0] {
            let hi = 2.0 * lo;
            let measured: f64 = mean
                .iter()
                .enumerate()
                .filter(|(k, _)| (*k as f64 * df) >= lo && (*k as f64 * df) < hi)
                .map(|(_, p)| p * df)
                .sum();
            // The integral of G_d(f / v) / v over [lo, hi] Hz is the spatial band [lo, hi] / v.
            let expected = emsus_road::iso_band_variance_m2(gd, lo / v, hi / v);
            let ratio = measured / expected;
            assert!(
                (0.8..=1.2).contains(&ratio),
                "{lo}-{hi} Hz: ratio {ratio:.3}"
            );
        }
    }
}
