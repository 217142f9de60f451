//! The spectra's files: `psd.csv`, `bands.csv` (the W_k-weighted heave RMS per one-third
//! octave) and, through [`super::plot`], `psd.png`.

use std::path::Path;

use super::{SIGNALS, Spectra};

/// `psd.csv`: the frequency, then each signal's PSD; with `passive`, each signal as
/// `passive_X, active_X, ratio_X` (active / passive).
pub fn psd_csv(active: &Spectra, passive: Option<&Spectra>) -> Vec<u8> {
    use std::io::Write as _;
    // Written in place (no string per value): about 24 bytes a value. Writing into a Vec cannot
    // fail.
    let columns = SIGNALS.len() * if passive.is_some() { 3 } else { 1 };
    let mut out = Vec::with_capacity((columns + 1) * 24 * (active.psd[0].len() + 1));
    out.extend_from_slice(b"f_hz");
    for s in SIGNALS.iter().map(|s| &s.name) {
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
pub(crate) fn third_octave_bands(fs_hz: f64) -> Vec<Band> {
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
        crate::whole::write(&p, text)
    };
    put("psd.csv", &psd_csv(active, passive))?;
    put("bands.csv", bands_csv(active, passive).as_bytes())?;
    super::plot(&dir.join("psd.png"), active, passive, modes, title)?;
    Ok(format!(
        "spectra ({}; PSD in {}): psd.csv, bands.csv (W_k heave RMS per one-third octave), psd.png",
        active.describe(),
        SIGNALS
            .iter()
            .map(|s| format!("{} {}", s.name, s.unit))
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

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
