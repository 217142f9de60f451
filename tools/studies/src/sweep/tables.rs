//! A sweep's tables: `runs.csv`, `summary.csv`, the printed table and the paired changes against
//! the passive car, with their statistics (mean, std, the 95 % interval by Student's t).

#[allow(unused_imports)]
use super::*;

/// The metrics of a run as named numbers (arrays per corner: `_fl` ... `_rr`), in a fixed order.
pub(crate) fn metric_columns(m: &Metrics) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let v = serde_json::to_value(m).unwrap_or_default();
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, f64)>) {
        const CORNERS: [&str; 4] = ["fl", "fr", "rl", "rr"];
        match v {
            serde_json::Value::Number(n) => {
                out.push((prefix.to_string(), n.as_f64().unwrap_or(f64::NAN)))
            }
            serde_json::Value::Array(items) if items.len() == 4 => {
                for (c, item) in CORNERS.iter().zip(items) {
                    walk(&format!("{prefix}_{c}"), item, out);
                }
            }
            serde_json::Value::Object(map) => {
                for (k, item) in map {
                    let name = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}_{k}")
                    };
                    walk(&name, item, out);
                }
            }
            _ => {}
        }
    }
    walk("", &v, &mut out);
    out
}

fn csv_value(v: &str) -> String {
    let v = v.trim_matches('"');
    if v.contains(',') || v.contains('"') {
        format!("\"{}\"", v.replace('"', "\"\""))
    } else {
        v.to_string()
    }
}

/// `runs.csv`: a row per run, its axis values and every metric.
pub fn write_runs_csv(
    sweep: &Sweep,
    results: &Results,
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    // Row by row into the writer: a table of 10 000 runs is 9 MB of text.
    write!(out, "run")?;
    for a in &sweep.axes {
        write!(out, ",{}", a.key)?;
    }
    for n in &results.names {
        write!(out, ",{n}")?;
    }
    writeln!(out)?;
    for r in &results.rows {
        write!(out, "{}", r.index)?;
        for (_, v) in &r.values {
            write!(out, ",{}", csv_value(v))?;
        }
        for x in &r.metrics {
            write!(out, ",{x}")?;
        }
        writeln!(out)?;
    }
    Ok(())
}

/// Mean, standard deviation (n - 1), the half-width of the 95 % confidence interval of the mean
/// (Student's t), min and max.
pub(crate) fn stats(xs: &[f64]) -> [f64; 5] {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 {
        xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    let std = var.sqrt();
    let ci = if xs.len() > 1 {
        t95(xs.len() - 1) * std / n.sqrt()
    } else {
        f64::NAN
    };
    let min = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [mean, std, ci, min, max]
}

/// The two-sided 95 % quantile of Student's t with `dof` degrees of freedom.
fn t95(dof: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match dof {
        0 => f64::NAN,
        1..=30 => T[dof - 1],
        31..=60 => 2.042 - (dof - 30) as f64 * (2.042 - 2.000) / 30.0,
        61..=120 => 2.000 - (dof - 60) as f64 * (2.000 - 1.980) / 60.0,
        _ => 1.960,
    }
}

/// A group of runs: its axis values (all but `seed`) and the indices of its runs in `results`.
pub type Group = (Vec<(String, String)>, Vec<usize>);

/// The groups of a sweep (every axis but `seed`), each with its runs, in first-run order.
pub(crate) fn groups(sweep: &Sweep, results: &Results) -> Vec<Group> {
    let mut order: Vec<Vec<(String, String)>> = Vec::new();
    let mut members: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    let _ = sweep;
    for (i, r) in results.rows.iter().enumerate() {
        let key: Vec<(String, String)> = r
            .values
            .iter()
            .filter(|(k, _)| k != "seed")
            .cloned()
            .collect();
        let g = match order.iter().position(|k| *k == key) {
            Some(g) => g,
            None => {
                order.push(key);
                order.len() - 1
            }
        };
        members.entry(g).or_default().push(i);
    }
    order
        .into_iter()
        .enumerate()
        .map(|(g, k)| (k, members.remove(&g).unwrap_or_default()))
        .collect()
}

/// The axes a sweep's groups are made by: every one but `seed`.
fn grouping_axes(sweep: &Sweep) -> Vec<&str> {
    sweep
        .axes
        .iter()
        .map(|a| a.key.as_str())
        .filter(|k| *k != "seed")
        .collect()
}

/// `summary.csv`: per group, the runs and mean, std, ci95, min, max of every metric.
pub fn summary_csv(sweep: &Sweep, results: &Results) -> String {
    let axes = grouping_axes(sweep);
    let names = &results.names;
    let mut out = axes.join(",");
    if !out.is_empty() {
        out.push(',');
    }
    out += "runs";
    for n in names {
        for s in ["mean", "std", "ci95", "min", "max"] {
            out += &format!(",{n}_{s}");
        }
    }
    out.push('\n');
    for (key, runs) in groups(sweep, results) {
        let mut row: Vec<String> = key.iter().map(|(_, v)| csv_value(v)).collect();
        row.push(runs.len().to_string());
        for m in 0..names.len() {
            let xs: Vec<f64> = runs
                .iter()
                .map(|&i| results.rows[i].metrics.get(m).copied().unwrap_or(f64::NAN))
                .collect();
            row.extend(stats(&xs).iter().map(|x| x.to_string()));
        }
        out += &row.join(",");
        out.push('\n');
    }
    out
}

/// The printed table: per group, body acceleration RMS (mean +- ci95) and a few more.
pub fn table(sweep: &Sweep, results: &Results) -> String {
    // In the order of the change table.
    let pick = [
        "heave_acc_rms",
        "pitch_acc_rms",
        "roll_acc_rms",
        "heave_acc_wk_rms",
    ];
    let groups = groups(sweep, results);
    let names: Vec<String> = groups
        .iter()
        .map(|(key, _)| {
            if key.is_empty() {
                "all".to_string()
            } else {
                describe(&RunSpec {
                    index: 0,
                    values: key.clone(),
                })
            }
        })
        .collect();
    let width = group_width(&names, "group");
    let mut out = format!("{:<width$} {:>5}", "group", "runs");
    for p in pick {
        out += &format!(" {:>22}", p);
    }
    out.push('\n');
    for (name, (_, runs)) in names.iter().zip(groups) {
        out += &format!("{name:<width$} {:>5}", runs.len());
        for p in pick {
            let xs: Vec<f64> = runs
                .iter()
                .filter_map(|&i| results.metric(&results.rows[i], p))
                .collect();
            let [mean, _, ci, _, _] = stats(&xs);
            out += &format!(" {:>22}", format!("{mean:.4} +- {ci:.4}"));
        }
        out.push('\n');
    }
    out += "each cell: the mean over the group's runs +- the half-width of its 95 % confidence \
            interval (Student's t)\n";
    out
}

/// The width of a table's group column: its longest name, at least the header's.
fn group_width(names: &[String], header: &str) -> usize {
    names
        .iter()
        .map(|n| n.chars().count())
        .chain([header.chars().count()])
        .max()
        .unwrap_or(0)
}

/// The quantities of the change table and how each is read from a run: one metric, or the
/// mean of the four corners' changes.
/// The energy drawn is given as itself (J): the passive car draws none.
const CHANGES: [(&str, &[&str]); 7] = [
    ("heave_acc_rms", &["heave_acc_rms"]),
    ("pitch_acc_rms", &["pitch_acc_rms"]),
    ("roll_acc_rms", &["roll_acc_rms"]),
    ("heave_acc_wk_rms", &["heave_acc_wk_rms"]),
    (
        "deflection_rms (mean of corners)",
        &[
            "deflection_rms_fl",
            "deflection_rms_fr",
            "deflection_rms_rl",
            "deflection_rms_rr",
        ],
    ),
    (
        "tyre_load_rms (mean of corners)",
        &[
            "tyre_load_rms_fl",
            "tyre_load_rms_fr",
            "tyre_load_rms_rl",
            "tyre_load_rms_rr",
        ],
    ),
    (ENERGY, &["energy_drawn_j"]),
];

/// The one quantity of [`CHANGES`] given in its own unit, not as a change.
const ENERGY: &str = "energy_drawn_j (J)";

/// Each non-passive group's change against the passive car, paired run by run (the same values of
/// every other axis, seed included; axes zipped with `controller.kind` go with the controller):
/// per quantity the mean of (active - passive) / passive in % with the half-width of its 95 %
/// interval (Student's t); the energy drawn as itself (J), the passive car drawing none. `None`
/// unless the sweep has a `controller.kind` axis with `passive` among its values.
pub fn changes(sweep: &Sweep, results: &Results) -> Option<(String, String)> {
    const KIND: &str = "controller.kind";
    let axis = sweep.axes.iter().find(|a| a.key == KIND)?;
    if !axis.values.iter().any(|v| v.trim_matches('"') == "passive") {
        return None;
    }
    let kind_of = |r: &Row| {
        r.values
            .iter()
            .find(|(k, _)| k == KIND)
            .map(|(_, v)| v.trim_matches('"').to_string())
    };
    // The passive twin: the same values of every axis but the controller's (the kind and what
    // is zipped with it).
    let twin_key = |r: &Row| -> Vec<(String, String)> {
        r.values
            .iter()
            .filter(|(k, _)| !sweep.controller_axes.contains(k))
            .cloned()
            .collect()
    };
    let passive: BTreeMap<Vec<(String, String)>, &Row> = results
        .rows
        .iter()
        .filter(|r| kind_of(r).as_deref() == Some("passive"))
        .map(|r| (twin_key(r), r))
        .collect();
    let axes = grouping_axes(sweep);
    let mut csv = axes.join(",");
    csv += ",runs";
    for (q, _) in CHANGES {
        let q = q.split(' ').next().unwrap_or(q);
        csv += &format!(",{q}_change_mean,{q}_change_ci95");
    }
    csv.push('\n');
    let title = "change against passive (%)";
    let groups = groups(sweep, results);
    let names: Vec<String> = groups
        .iter()
        .map(|(key, _)| {
            describe(&RunSpec {
                index: 0,
                values: key.clone(),
            })
        })
        .collect();
    let width = group_width(&names, title);
    let mut table = format!("{title:<width$} {:>5}", "runs");
    for (q, _) in CHANGES {
        let head = if q == ENERGY {
            q
        } else {
            q.split(' ').next().unwrap_or(q)
        };
        table += &format!(" {head:>26}");
    }
    table.push('\n');
    for (name, (key, runs)) in names.iter().zip(groups) {
        let active: Vec<&Row> = runs.iter().map(|&i| &results.rows[i]).collect();
        if active.first().and_then(|r| kind_of(r)).as_deref() == Some("passive") {
            continue;
        }
        let pairs: Vec<(&Row, &Row)> = active
            .iter()
            .filter_map(|r| passive.get(&twin_key(r)).map(|p| (*r, *p)))
            .collect();
        let mut row: Vec<String> = key.iter().map(|(_, v)| csv_value(v)).collect();
        row.push(pairs.len().to_string());
        table += &format!("{name:<width$} {:>5}", pairs.len());
        for (q, metrics) in CHANGES {
            let absolute = q == ENERGY;
            let xs: Vec<f64> = pairs
                .iter()
                .filter_map(|(a, p)| {
                    let each: Option<Vec<f64>> = metrics
                        .iter()
                        .map(|m| {
                            let (va, vp) = (results.metric(a, m)?, results.metric(p, m)?);
                            if absolute {
                                Some(va)
                            } else if va == vp {
                                // No change, also of a quantity both cars keep at 0 (roll on
                                // the bump).
                                Some(0.0)
                            } else if vp == 0.0 {
                                // No relative change from nothing: left out.
                                None
                            } else {
                                Some((va - vp) / vp * 100.0)
                            }
                        })
                        .collect();
                    let each = each?;
                    Some(each.iter().sum::<f64>() / each.len() as f64)
                })
                .collect();
            let [mean, _, ci, _, _] = stats(&xs);
            row.push(mean.to_string());
            row.push(ci.to_string());
            let cell = if mean.is_nan() {
                "-".to_string()
            } else {
                format!("{mean:.2} +- {ci:.2}")
            };
            table += &format!(" {cell:>26}");
        }
        csv += &row.join(",");
        csv.push('\n');
        table.push('\n');
    }
    table += "each cell: the mean over the pairs (each run against the passive run of the same \
              seed and axes) of (active - passive) / passive +- the half-width of its 95 % \
              confidence interval (Student's t); energy_drawn_j in J, the passive car draws none\n";
    Some((csv, table))
}
