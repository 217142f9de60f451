//! What `emsus tune` writes: `tuned.toml` (the scenario with the best parameters), `history.csv`
//! (every evaluation) and `history.png`.

#[allow(unused_imports)]
use super::*;

pub(super) fn write_outputs(
    dir: &Path,
    a: &Tune,
    params: &[Knob],
    base: &emsus_types::LoadedScenario,
    best: &[f64],
    history: &[(Vec<f64>, Score)],
) -> anyhow::Result<()> {
    let write = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("cannot write {}", p.display()))
    };
    let mut s = base.scenario.clone();
    // The scenario's own controller when every corner is of the kind tuned; else that kind's
    // defaults (the scenario's keys of its own kind would not apply to this one).
    s.controller = if s.controller.kinds(None) == [a.controller; 4] {
        s.controller.at(emsus_types::Corner::FrontLeft, None)
    } else {
        ControllerParams {
            kind: a.controller,
            ..ControllerParams::default()
        }
    };
    set(&mut s.controller, params, best);
    s.name = format!("{}-tuned", s.name);
    let text = toml::to_string(&s).context("the tuned scenario does not serialise")?;
    write(
        "tuned.toml",
        format!(
            "# `emsus tune {} --controller {} --params {} --seeds {}`: the best parameters found.\n{text}",
            a.scenario.display(),
            a.controller.name(),
            a.params.join(","),
            a.seeds
        ),
    )?;
    let mut csv = format!(
        "evaluation,{},objective,heave_change_pct,tyre_change_pct,deflection_change_pct\n",
        a.params
            .iter()
            .map(|p| super::knob::label(p))
            .collect::<Vec<_>>()
            .join(",")
    );
    for (i, (x, s)) in history.iter().enumerate() {
        let xs: Vec<String> = x.iter().map(ToString::to_string).collect();
        csv += &format!(
            "{i},{},{},{},{},{}\n",
            xs.join(","),
            s.objective,
            s.heave_pct,
            s.tyre_pct,
            s.deflection_pct
        );
    }
    write("history.csv", csv)?;
    plot(&dir.join("history.png"), history)
}

/// `history.png`: the objective of every evaluation and the best so far.
fn plot(path: &Path, history: &[(Vec<f64>, Score)]) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let values: Vec<f64> = history.iter().map(|(_, s)| s.objective).collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    let pad = ((hi - lo) * 0.05).max(1e-6);
    emsus_run::picture::png(path, (900, 500), |root| {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("tune: objective per evaluation", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0..values.len().max(1), (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("evaluation")
            .y_desc("mean heave RMS / passive + penalty")
            .draw()?;
        chart.draw_series(
            values
                .iter()
                .enumerate()
                .map(|(i, v)| Circle::new((i, *v), 3, BLUE.filled())),
        )?;
        let mut best = f64::INFINITY;
        let line: Vec<(usize, f64)> = values
            .iter()
            .enumerate()
            .map(|(i, v)| {
                best = best.min(*v);
                (i, best)
            })
            .collect();
        chart.draw_series(LineSeries::new(line, RED.stroke_width(2)))?;
        Ok(())
    })
}
