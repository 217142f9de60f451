//! `psd.png`: log-log PSDs of heave, pitch and roll acceleration and of the FL tyre load, passive
//! in grey and active in colour, the car's modes marked, and the W_k band RMS.

use std::path::Path;

use super::Spectra;

/// Draws `psd.png`: log-log PSDs of heave, pitch and roll acceleration and of the FL tyre load,
/// passive in grey and active in colour, the car's modes marked, and the W_k band RMS.
pub fn plot(
    path: &Path,
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<()> {
    plot_as(path, Layout::Grid, active, passive, modes, title)
}

/// How [`plot_as`] sets out its four panels.
#[derive(Debug, Clone, Copy)]
pub enum Layout {
    /// Two by two, 1400 x 1000 pixels: `psd.png`.
    Grid,
    /// One under the other, 1100 pixels wide: the report's figure, readable at the page's width.
    Column,
}

/// [`plot`]'s panels in `layout`.
pub fn plot_as(
    path: &Path,
    layout: Layout,
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<()> {
    let (size, grid) = match layout {
        Layout::Grid => ((1400, 1000), (2, 2)),
        Layout::Column => ((1100, 50 + 4 * 420), (4, 1)),
    };
    crate::picture::png(path, size, |root| {
        draw(root, grid, active, passive, modes, title)
    })
}

/// [`plot`]'s picture, drawn on `root`.
fn draw(
    root: &crate::picture::Area<'_>,
    grid: (usize, usize),
    active: &Spectra,
    passive: Option<&Spectra>,
    modes: &[emsus_plant::Mode],
    title: &str,
) -> anyhow::Result<()> {
    use plotters::prelude::*;
    root.fill(&WHITE)?;
    let (top, body) = root.split_vertically(50);
    // The report's column says how the spectra were made in its text.
    let heading = match grid {
        (2, 2) => format!("{title}: {}", active.describe()),
        _ => title.to_string(),
    };
    top.draw(&Text::new(heading, (20, 15), ("sans-serif", 20)))?;
    let panels = body.split_evenly(grid);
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
                format!("{signal} PSD ({})", super::unit_of(signal)),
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
