//! `emsus compare`: the passive car against the scenario's controller on the same road and seed,
//! for one or several seeds, next to the paper's claimed reductions.

use std::fmt::Write as _;

use emsus_types::Corner;
use emsus_types::scenario::RoadKind;
use serde::Serialize;

use emsus_run::metrics::Metrics;

/// The paper's claimed RMS reductions (%), Sections 5.3 and 5.4, in the order of [`quantities`].
fn paper_reduction_pct(road: RoadKind) -> Option<[f64; 11]> {
    match road {
        RoadKind::Iso8608 => Some([
            59.08, 3.06, 3.54, 13.20, 9.84, 11.98, 16.42, 2.87, 1.42, 2.09, 5.04,
        ]),
        RoadKind::Bump => Some([
            33.34, 4.82, 4.10, 21.26, 21.40, 25.01, 24.24, 11.43, 11.91, 14.91, 15.03,
        ]),
        RoadKind::Profile | RoadKind::Sine | RoadKind::Flat => None,
    }
}

/// Named values of one run, in a fixed order.
pub type Quantities = Vec<(String, f64)>;

/// Every compared quantity: the paper's eleven, then the comfort measures.
pub fn quantities(m: &Metrics) -> Quantities {
    let mut q = vec![
        ("body acceleration RMS (m/s^2)".to_string(), m.heave_acc_rms),
        (
            "roll acceleration RMS (rad/s^2)".to_string(),
            m.roll_acc_rms,
        ),
        (
            "pitch acceleration RMS (rad/s^2)".to_string(),
            m.pitch_acc_rms,
        ),
    ];
    for c in Corner::ALL {
        q.push((
            format!("deflection {c} RMS (mm)"),
            m.deflection_rms[c.index()] * 1000.0,
        ));
    }
    for c in Corner::ALL {
        q.push((
            format!("tyre dynamic load {c} RMS (N)"),
            m.tyre_load_rms[c.index()],
        ));
    }
    q.push(("body acc. Wk RMS (m/s^2)".to_string(), m.heave_acc_wk_rms));
    q.push(("body acc. VDV (m/s^1.75)".to_string(), m.heave_acc_vdv));
    q
}

/// One row of the comparison.
#[derive(Debug, Clone, Serialize)]
pub struct CompareRow {
    /// Quantity and unit.
    pub quantity: String,
    /// Passive value, mean over seeds.
    pub passive_mean: f64,
    /// Active value, mean over seeds.
    pub active_mean: f64,
    /// Change (active - passive) / passive in %, mean over seeds; negative is a reduction.
    pub change_pct_mean: f64,
    /// Sample standard deviation of the change over seeds (%), 0 for one seed.
    pub change_pct_std: f64,
    /// Smallest and largest change over seeds (%).
    pub change_pct_range: [f64; 2],
    /// The paper's claimed change (%), negative for its reductions, where it claims one.
    pub paper_change_pct: Option<f64>,
}

/// The whole comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Scenario name.
    pub scenario: String,
    /// Active controller.
    pub controller: String,
    /// Seeds run (both cars), in order.
    pub seeds: Vec<u64>,
    /// Stopped by Ctrl-C or SIGTERM: `seeds` holds the pairs finished before.
    pub interrupted: bool,
    /// False when the road does not depend on the seed, so every seed gives the same run.
    pub seed_matters: bool,
    /// Rows.
    pub rows: Vec<CompareRow>,
}

impl Comparison {
    /// Builds the rows from paired passive and active metrics, one pair per seed.
    pub fn new(
        scenario: &str,
        controller: &str,
        road: RoadKind,
        seeds: Vec<u64>,
        pairs: &[(Metrics, Metrics)],
    ) -> Self {
        let paper = paper_reduction_pct(road);
        let per_seed: Vec<(Quantities, Quantities)> = pairs
            .iter()
            .map(|(p, a)| (quantities(p), quantities(a)))
            .collect();
        let n = pairs.len() as f64;
        let count = per_seed.first().map_or(0, |(p, _)| p.len());
        let rows = (0..count)
            .map(|q| {
                let passive: Vec<f64> = per_seed.iter().map(|(p, _)| p[q].1).collect();
                let active: Vec<f64> = per_seed.iter().map(|(_, a)| a[q].1).collect();
                let change: Vec<f64> = passive
                    .iter()
                    .zip(&active)
                    .map(|(p, a)| if *p != 0.0 { (a - p) / p * 100.0 } else { 0.0 })
                    .collect();
                let mean = change.iter().sum::<f64>() / n;
                let var = if change.len() > 1 {
                    change.iter().map(|c| (c - mean).powi(2)).sum::<f64>() / (n - 1.0)
                } else {
                    0.0
                };
                CompareRow {
                    quantity: per_seed[0].0[q].0.clone(),
                    passive_mean: passive.iter().sum::<f64>() / n,
                    active_mean: active.iter().sum::<f64>() / n,
                    change_pct_mean: mean,
                    change_pct_std: var.sqrt(),
                    change_pct_range: [
                        change.iter().copied().fold(f64::INFINITY, f64::min),
                        change.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ],
                    paper_change_pct: paper.and_then(|p| p.get(q).map(|r| -r)),
                }
            })
            .collect();
        Self {
            scenario: scenario.to_string(),
            controller: controller.to_string(),
            seeds,
            interrupted: false,
            seed_matters: road == RoadKind::Iso8608,
            rows,
        }
    }

    /// The printed table.
    pub fn table(&self) -> String {
        let mut t = String::new();
        let seeds = self.seeds.len();
        let _ = writeln!(
            t,
            "{}: passive vs {} over {seeds} seed{} ({})",
            self.scenario,
            self.controller,
            if seeds == 1 { "" } else { "s" },
            self.seeds
                .iter()
                .map(u64::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        );
        if self.interrupted {
            let _ = writeln!(t, "(interrupted: only the seeds above were run)");
        }
        if !self.seed_matters && seeds > 1 {
            let _ = writeln!(
                t,
                "(this road does not depend on the seed: every seed gives the same run)"
            );
        }
        let _ = writeln!(
            t,
            "{:<34} {:>11} {:>11} {:>9} {:>8} {:>17} {:>8}",
            "quantity", "passive", "active", "change%", "std", "min..max", "paper%"
        );
        for r in &self.rows {
            let paper = r
                .paper_change_pct
                .map_or("-".to_string(), |p| format!("{p:.2}"));
            let range = format!("{:.1}..{:.1}", r.change_pct_range[0], r.change_pct_range[1]);
            let _ = writeln!(
                t,
                "{:<34} {:>11.5} {:>11.5} {:>9.2} {:>8.2} {:>17} {:>8}",
                r.quantity,
                r.passive_mean,
                r.active_mean,
                r.change_pct_mean,
                r.change_pct_std,
                range,
                paper
            );
        }
        let _ = writeln!(
            t,
            "change%: (active - passive) / passive, the mean over the seeds; std and min..max: \
             of each seed's change, in percentage points; paper%: the paper's figure"
        );
        t
    }
}
