//! `plot.png`: body acceleration RMS against the first numeric axis, a line per controller.

#[allow(unused_imports)]
use super::*;

/// One line of the plot: its name and per x its mean and the half-width of its 95 % interval.
pub(crate) type Line = (String, Vec<(f64, f64, f64)>);

/// The lines of the plot: body acceleration RMS against the first numeric axis (not `seed`),
/// one line per `controller.kind` value (one line without that axis). `None` without a numeric
/// axis of two values or more.
pub(crate) fn plot_lines(sweep: &Sweep, results: &Results) -> Option<(String, Vec<Line>)> {
    let axis = sweep.axes.iter().find(|a| {
        a.key != "seed" && a.values.len() > 1 && a.values.iter().all(|v| v.parse::<f64>().is_ok())
    })?;
    let value_of = |r: &Row, key: &str| {
        r.values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.clone())
    };
    let kinds: Vec<String> = match sweep.axes.iter().find(|a| a.key == "controller.kind") {
        Some(a) => a.values.clone(),
        None => vec![String::new()],
    };
    let mut lines = Vec::new();
    for kind in kinds {
        let mut points = Vec::new();
        for x in &axis.values {
            let xs: Vec<f64> = results
                .rows
                .iter()
                .filter(|r| value_of(r, &axis.key).as_deref() == Some(x.as_str()))
                .filter(|r| {
                    kind.is_empty()
                        || value_of(r, "controller.kind").as_deref() == Some(kind.as_str())
                })
                .filter_map(|r| results.metric(r, "heave_acc_rms"))
                .collect();
            if xs.is_empty() {
                continue;
            }
            let [mean, _, ci, _, _] = stats(&xs);
            points.push((
                x.parse::<f64>().unwrap_or(f64::NAN),
                mean,
                if ci.is_finite() { ci } else { 0.0 },
            ));
        }
        let name = if kind.is_empty() {
            "all runs".to_string()
        } else {
            kind.trim_matches('"').to_string()
        };
        lines.push((name, points));
    }
    Some((axis.key.clone(), lines))
}

/// Draws `plot.png`: body acceleration RMS against the first numeric axis, a line per controller
/// with its 95 % confidence band. `Ok(false)` when the sweep has no such axis.
pub fn plot(sweep: &Sweep, results: &Results, path: &Path) -> anyhow::Result<bool> {
    use plotters::prelude::*;
    let Some((axis, lines)) = plot_lines(sweep, results) else {
        return Ok(false);
    };
    let all: Vec<&(f64, f64, f64)> = lines.iter().flat_map(|(_, p)| p).collect();
    let (x0, x1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let y1 = all.iter().map(|p| p.1 + p.2).fold(0.0_f64, f64::max) * 1.1;
    emsus_run::picture::png(path, (1000, 620), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("body acceleration RMS against {axis} (95 % confidence band)"),
                ("sans-serif", 22),
            )
            .margin(20)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-9), 0.0..y1.max(1e-9))?;
        chart
            .configure_mesh()
            .x_desc(axis.clone())
            .y_desc("body acceleration RMS (m/s^2)")
            .label_style(("sans-serif", 15))
            .draw()?;
        for (i, (name, points)) in lines.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let mut band: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1 + p.2)).collect();
            band.extend(points.iter().rev().map(|p| (p.0, p.1 - p.2)));
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))?;
            chart
                .draw_series(LineSeries::new(
                    points.iter().map(|p| (p.0, p.1)),
                    color.stroke_width(2),
                ))?
                .label(name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
        Ok(())
    })?;
    Ok(true)
}
