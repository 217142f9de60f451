//! The frequency picture of a run: power spectral densities by Welch's method (Hann window, half
//! overlap, each segment's mean removed, one-sided), the active / passive ratio per frequency, and
//! the ISO 2631-1 one-third-octave band RMS of W_k-weighted heave acceleration.
//!
//! The transforms and the window are emsus-math's, so `psd.csv` has the same bits on every machine.

use std::path::Path;

use anyhow::Context as _;
use emsus_bus::columns::StepRow;
use emsus_math::{Complex64, Fft};

use crate::wk::WkFilter;

/// The signals whose spectra are written, in `psd.csv`'s column order.
pub const SIGNALS: [&str; 12] = [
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
    "road_rr",
];

/// Units of the spectra, by signal.
fn unit(signal: &str) -> &'static str {
    match signal {
        "heave_acc" | "heave_acc_wk" => "(m/s^2)^2/Hz",
        "pitch_acc" | "roll_acc" => "(rad/s^2)^2/Hz",
        s if s.starts_with("tyre_load") => "N^2/Hz",
        _ => "m^2/Hz",
    }
}

/// Welch's estimate, fed one segment at a time.
struct Welch {
    window: Vec<f64>,
    power: f64,
    fft: Fft,
    /// The windowed segment, and its transform after it (in place).
    buf: Vec<Complex64>,
    /// The transform's working space, kept between segments.
    scratch: Vec<Complex64>,
}

impl Welch {
    fn new(segment: usize) -> Self {
        let l = segment.max(1);
        let window: Vec<f64> = (0..l)
            .map(|m| 0.5 - 0.5 * emsus_math::cos(2.0 * std::f64::consts::PI * m as f64 / l as f64))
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
    fn add_pair(&mut self, x: Parts, y: Parts, acc_x: &mut [f64], acc_y: &mut [f64]) {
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
struct Parts<'a>(&'a [f64], &'a [f64]);

impl<'a> Parts<'a> {
    fn iter(self) -> impl Iterator<Item = &'a f64> {
        self.0.iter().chain(self.1)
    }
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

fn scale(mut acc: Vec<f64>, segments: usize, fs_hz: f64) -> Vec<f64> {
    for p in &mut acc {
        *p = if segments > 0 {
            *p / (fs_hz * segments as f64)
        } else {
            0.0
        };
    }
    acc
}

/// The signals of a run, their spectra estimated as the rows come (memory: a segment per signal,
/// whatever the run's length), two signals per transform. The segments are [`welch`]'s.
pub struct Series {
    fs_hz: f64,
    segment: usize,
    wk: WkFilter,
    welch: Welch,
    /// Per signal, a ring of the segment's length: row r in slot r mod the length.
    pending: [Vec<f64>; 12],
    acc: [Vec<f64>; 12],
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
            pending: std::array::from_fn(|_| vec![0.0; segment]),
            acc: std::array::from_fn(|_| vec![0.0; segment / 2 + 1]),
            segments: 0,
            rows: 0,
        }
    }

    /// Adds one row.
    pub fn add(&mut self, row: &StepRow) {
        let s = &row.state;
        let aw = self.wk.next(s.heave_acc_m_per_s2);
        let values = [
            s.heave_acc_m_per_s2,
            s.pitch_acc_rad_per_s2,
            s.roll_acc_rad_per_s2,
            aw,
            s.corners[0].tyre_load_n,
            s.corners[1].tyre_load_n,
            s.corners[2].tyre_load_n,
            s.corners[3].tyre_load_n,
            s.road_m[0],
            s.road_m[1],
            s.road_m[2],
            s.road_m[3],
        ];
        self.rows += 1;
        let l = self.segment;
        if l < 2 {
            return;
        }
        // A ring instead of a queue: the half of a segment that the next one shares is not
        // moved (l / 2 values of each signal a segment). Segment j starts at row j hop.
        let at = (self.rows - 1) % l;
        for (p, v) in self.pending.iter_mut().zip(values) {
            p[at] = v;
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
                .clone()
                .map(|acc| scale(acc, self.segments, self.fs_hz)),
        }
    }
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
    pub psd: [Vec<f64>; 12],
}

impl Spectra {
    /// Frequency resolution (Hz).
    pub fn df_hz(&self) -> f64 {
        self.fs_hz / self.segment as f64
    }

    /// Bin frequencies (Hz).
    pub fn freqs_hz(&self) -> Vec<f64> {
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
        let i = SIGNALS.iter().position(|s| *s == signal).unwrap_or(0);
        &self.psd[i]
    }

    /// Integral of a signal's PSD over [lo, hi] Hz, each bin a constant over its width.
    pub fn band_power(&self, signal: &str, lo_hz: f64, hi_hz: f64) -> f64 {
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

/// `psd.csv`: the frequency, then each signal's PSD; with `passive`, each signal as
/// `passive_X, active_X, ratio_X` (active / passive).
pub fn psd_csv(active: &Spectra, passive: Option<&Spectra>) -> Vec<u8> {
    use std::io::Write as _;
    // Written in place (no string per value): about 24 bytes a value. Writing into a Vec cannot
    // fail.
    let columns = SIGNALS.len() * if passive.is_some() { 3 } else { 1 };
    let mut out = Vec::with_capacity((columns + 1) * 24 * (active.psd[0].len() + 1));
    out.extend_from_slice(b"f_hz");
    for s in SIGNALS {
        let _ = match passive {
            Some(_) => write!(out, ",passive_{s},active_{s},ratio_{s}"),
            None => write!(out, ",{s}"),
        };
    }
    out.push(b'\n');
    for (k, f) in active.freqs_hz().iter().enumerate() {
        let _ = write!(out, "{f}");
        for (i, a) in active.psd.iter().enumerate() {
            let mut value = |x: f64| {
                out.push(b',');
                crate::lowerexp::push(&mut out, x);
            };
            match passive {
                Some(p) => {
                    let pv = p.psd[i][k];
                    value(pv);
                    value(a[k]);
                    value(if pv > 0.0 { a[k] / pv } else { f64::NAN });
                }
                None => value(a[k]),
            }
        }
        out.push(b'\n');
    }
    out
}

/// One ISO 2631-1 one-third-octave band: nominal centre and exact edges (Hz).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Exact centre 10^(k/10) Hz.
    pub centre_hz: f64,
    /// Lower edge, centre / 10^(1/20).
    pub lo_hz: f64,
    /// Upper edge, centre * 10^(1/20).
    pub hi_hz: f64,
}

/// The one-third-octave bands of ISO 2631-1's range, 0.5 Hz to 80 Hz, below the Nyquist
/// frequency of `fs_hz`.
pub fn third_octave_bands(fs_hz: f64) -> Vec<Band> {
    (-3..=19)
        .map(|k| {
            let centre_hz = emsus_math::powf(10.0, k as f64 / 10.0);
            let half = emsus_math::powf(10.0, 1.0 / 20.0);
            Band {
                centre_hz,
                lo_hz: centre_hz / half,
                hi_hz: centre_hz * half,
            }
        })
        .filter(|b| b.hi_hz < fs_hz / 2.0)
        .collect()
}

/// `bands.csv`: per one-third-octave band the RMS of W_k-weighted heave acceleration, passive and
/// active, and their ratio (the band RMS is the square root of the PSD's integral over the band).
pub fn bands_csv(active: &Spectra, passive: Option<&Spectra>) -> String {
    let mut out = String::from(match passive {
        Some(_) => "centre_hz,lo_hz,hi_hz,passive_rms,active_rms,ratio\n",
        None => "centre_hz,lo_hz,hi_hz,rms\n",
    });
    for b in third_octave_bands(active.fs_hz) {
        let rms = |s: &Spectra| s.band_power("heave_acc_wk", b.lo_hz, b.hi_hz).sqrt();
        let a = rms(active);
        out += &format!("{:.4},{:.4},{:.4}", b.centre_hz, b.lo_hz, b.hi_hz);
        match passive {
            Some(p) => {
                let pv = rms(p);
                out += &format!(
                    ",{pv:e},{a:e},{:e}\n",
                    if pv > 0.0 { a / pv } else { f64::NAN }
                );
            }
            None => out += &format!(",{a:e}\n"),
        }
    }
    out
}

/// Writes `psd.csv`, `bands.csv` and `psd.png` into `dir`; returns a line that says so and how the
/// spectra were estimated (for the user: the files hold numbers only).
pub fn write(
    dir: &Path,
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<String> {
    let put = |name: &str, text: &[u8]| {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
    };
    put("psd.csv", &psd_csv(active, passive))?;
    put("bands.csv", bands_csv(active, passive).as_bytes())?;
    plot(&dir.join("psd.png"), active, passive, modes, title)?;
    Ok(format!(
        "spectra ({}; PSD in {}): psd.csv, bands.csv (W_k heave RMS per one-third octave), psd.png",
        active.describe(),
        SIGNALS
            .iter()
            .map(|s| format!("{s} {}", unit(s)))
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

/// Draws `psd.png`: log-log PSDs of heave, pitch and roll acceleration and of the FL tyre load,
/// passive in grey and active in colour, the car's modes marked, and the W_k band RMS.
pub fn plot(
    path: &Path,
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<()> {
    crate::picture::png(path, (1400, 1000), |root| {
        draw(root, active, passive, modes, title)
    })
}

/// [`plot`]'s picture, drawn on `root`.
fn draw(
    root: &crate::picture::Area<'_>,
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(50);
    top.draw(&Text::new(
        format!("{title}: {}", active.describe()),
        (20, 15),
        ("sans-serif", 20),
    ))?;
    let panels = body.split_evenly((2, 2));
    let freqs = active.freqs_hz();
    let (f_lo, f_hi) = (active.df_hz().max(0.1), (active.fs_hz / 2.0).min(50.0));
    let active_colour = RGBColor(200, 60, 30);
    let passive_colour = RGBColor(130, 130, 130);
    for (panel, signal) in panels
        .iter()
        .zip(["heave_acc", "pitch_acc", "roll_acc", "tyre_load_fl"])
    {
        let series = |s: &Spectra| -> Vec<(f64, f64)> {
            freqs
                .iter()
                .zip(s.of(signal))
                .filter(|(f, p)| **f >= f_lo && **f <= f_hi && **p > 0.0)
                .map(|(f, p)| (*f, *p))
                .collect()
        };
        let a = series(active);
        let p = passive.map(series).unwrap_or_default();
        let (mut y0, mut y1) = a
            .iter()
            .chain(&p)
            .fold((f64::INFINITY, 0.0_f64), |(lo, hi), (_, v)| {
                (lo.min(*v), hi.max(*v))
            });
        if !y0.is_finite() || y1 <= 0.0 {
            (y0, y1) = (1e-12, 1.0);
        }
        y0 = y0.max(y1 * 1e-8);
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{signal} PSD ({})", unit(signal)),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(75)
            .build_cartesian_2d((f_lo..f_hi).log_scale(), (y0 * 0.5..y1 * 2.0).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .label_style(("sans-serif", 13))
            .draw()?;
        // Body modes labelled one under the other; the four wheel-hop modes (within a few
        // percent of each other) as one label.
        let wheels: Vec<f64> = modes
            .iter()
            .filter(|m| m.frequency_hz > 5.0)
            .map(|m| m.frequency_hz)
            .collect();
        let mut labels: Vec<(f64, String)> = modes
            .iter()
            .filter(|m| m.frequency_hz <= 5.0)
            .map(|m| {
                (
                    m.frequency_hz,
                    format!("{:?} {:.2} Hz", m.shape, m.frequency_hz),
                )
            })
            .collect();
        if let (Some(lo), Some(hi)) = (
            wheels.iter().copied().reduce(f64::min),
            wheels.iter().copied().reduce(f64::max),
        ) {
            labels.push((lo, format!("wheel hop {lo:.1}-{hi:.1} Hz")));
        }
        let colour = RGBColor(60, 110, 200).mix(0.6);
        for m in modes {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(m.frequency_hz, y0 * 0.5), (m.frequency_hz, y1 * 2.0)],
                colour.stroke_width(1),
            )))?;
        }
        for (i, (f, text)) in labels.iter().enumerate() {
            chart.draw_series(std::iter::once(Text::new(
                text.clone(),
                (f * 1.03, y1 * 1.6 / 4f64.powi(i as i32)),
                ("sans-serif", 12).into_font().color(&colour),
            )))?;
        }
        if passive.is_some() {
            chart
                .draw_series(LineSeries::new(p, passive_colour.stroke_width(2)))?
                .label("passive")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], passive_colour.stroke_width(2))
                });
        }
        chart
            .draw_series(LineSeries::new(a, active_colour.stroke_width(2)))?
            .label(if passive.is_some() { "active" } else { "run" })
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], active_colour.stroke_width(2))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_bus::rng::SplitMix64;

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
    fn the_streamed_spectra_are_the_batch_ones() {
        let mut rng = SplitMix64::stream(3, 0);
        let n = 5001;
        let x: Vec<f64> = (0..n).map(|_| rng.next_f64() - 0.5).collect();
        let mut series = Series::new(0.001, n);
        for (k, v) in x.iter().enumerate() {
            let state = emsus_bus::samples::PlantState {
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
    fn a_sine_peaks_at_its_frequency() {
        let fs = 1000.0;
        for f0 in [1.3, 3.3, 12.0] {
            let x: Vec<f64> = (0..20_000)
                .map(|m| emsus_math::sin(2.0 * std::f64::consts::PI * f0 * m as f64 / fs))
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
        let mut rng = SplitMix64::stream(7, 0);
        let x: Vec<f64> = (0..1024).map(|_| rng.next_f64() - 0.5).collect();
        let psd = welch(&x, 100.0, 1024);
        let mean = x.iter().sum::<f64>() / 1024.0;
        let w: Vec<f64> = (0..1024)
            .map(|m| 0.5 - 0.5 * emsus_math::cos(2.0 * std::f64::consts::PI * m as f64 / 1024.0))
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
                y = 0.95 * y + rng.next_f64() - 0.5;
                y
            })
            .collect();
        let seg = 4096;
        let psd = welch(&x, 1000.0, seg);
        let ratio = integral(&psd, 1000.0 / seg as f64) / variance(&x);
        assert!((ratio - 1.0).abs() < 0.01, "{ratio}");
    }

    #[test]
    fn the_iso_road_under_a_wheel_has_the_iso_psd_per_octave() {
        // At speed v the road under a wheel has the temporal PSD G_d(f / v) / v. Octaves from
        // 0.5 Hz: below, 8 s segments resolve an octave with two bins and the Hann window leaks.
        let v = 20.0 / 3.6;
        let duration_s = 120.0;
        let dt = 0.001;
        let params: emsus_bus::scenario::RoadParams =
            toml::from_str("kind = \"iso8608\"\nclass = \"C\"").expect("road");
        let vehicle = emsus_bus::scenario::VehicleParams::default();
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
        let gd = emsus_bus::scenario::IsoClass::C.gd_n0_m3();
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

    #[test]
    fn third_octave_bands_tile_iso_2631s_range() {
        let b = third_octave_bands(1000.0);
        assert_eq!(b.len(), 23);
        assert!((b[0].centre_hz - 0.501).abs() < 0.001);
        assert!((b[22].centre_hz - 79.43).abs() < 0.01);
        for w in b.windows(2) {
            assert!((w[0].hi_hz - w[1].lo_hz).abs() < 1e-12);
        }
    }
}
