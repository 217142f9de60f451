//! `emsus tune`: searches a controller's parameters (Nelder-Mead, from `argmin`) to minimise the
//! body's heave acceleration RMS on training seeds, with the tyre load and deflection RMS held to
//! the passive car's plus a margin (a penalty beyond it), then reports the result on held-out test
//! seeds. Each evaluation runs the training seeds in process on a pool of workers, the roads built
//! once. Writes `tuned.toml` (the scenario with the best parameters), `history.csv` (every
//! evaluation) and `history.png`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use anyhow::Context as _;
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use emsus_run::input::{self, InputError};
use emsus_run::metrics::Metrics;
use emsus_run::simulate::simulate_metrics;
use emsus_types::scenario::{ControllerKind, ControllerParams, PARAMS, Param};

mod knob;
mod outputs;

use knob::Knob;

use outputs::write_outputs;

/// Sets the parameters `params` of `c` to `x`.
fn set(c: &mut ControllerParams, params: &[Knob], x: &[f64]) {
    for (t, v) in params.iter().zip(x) {
        t.set(c, *v);
    }
}

/// The parameters `tune` can search: the numbers of the parameter table with tuning bounds.
pub(crate) fn tunable() -> impl Iterator<Item = &'static Param> {
    PARAMS.iter().filter(|p| p.tune.is_some())
}

/// What `emsus tune` is asked to do (the command line's `TuneArgs`, resolved).
#[derive(Debug, Clone)]
pub struct Tune {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The controller kind to tune (every corner).
    pub controller: ControllerKind,
    /// The parameters to search, keys of `[controller]`.
    pub params: Vec<String>,
    /// Training seeds, `a..=b`.
    pub seeds: String,
    /// Held-out test seeds, `a..=b`.
    pub test_seeds: String,
    /// Tyre load and deflection RMS may exceed the passive car's by this fraction.
    pub margin: f64,
    /// Nelder-Mead iterations.
    pub iterations: u64,
    /// Scenario overrides, `KEY=VALUE`.
    pub set: Vec<String>,
    /// Output directory (default runs/<scenario>-tune-<UTC time>/).
    pub out: Option<PathBuf>,
}

/// An inclusive range of seeds `a..=b`.
fn seeds(flag: &str, s: &str) -> anyhow::Result<Vec<u64>> {
    let bad = || {
        InputError(format!(
            "error: --{flag} `{s}`: expected a range a..=b of seeds"
        ))
    };
    let (a, b) = s.split_once("..=").ok_or_else(bad)?;
    let (a, b): (u64, u64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if b < a {
        return Err(bad().into());
    }
    if b - a >= MAX_SEEDS {
        return Err(InputError(format!(
            "error: --{flag} `{s}`: {} seeds, more than the {MAX_SEEDS} a tuning takes",
            u128::from(b - a) + 1
        ))
        .into());
    }
    Ok((a..=b).collect())
}

/// The most seeds of a training or a test set.
const MAX_SEEDS: u64 = 10_000;

/// The summary of a set of runs against the passive car on the same seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Score {
    /// What is minimised: mean heave RMS over the passive's, plus the penalty.
    pub objective: f64,
    /// Mean change of heave acceleration RMS (%).
    pub heave_pct: f64,
    /// Mean change of tyre load RMS, the four corners' mean (%).
    pub tyre_pct: f64,
    /// Mean change of deflection RMS, the four corners' mean (%).
    pub deflection_pct: f64,
    /// Half-widths of the 95 % intervals (Student's t over the seeds) of the three changes (%
    /// points), as the sweep's paired changes have them.
    pub ci95_pct: [f64; 3],
}

/// The score of `active` against `passive`, seed by seed.
pub(crate) fn score(active: &[Metrics], passive: &[Metrics], margin: f64) -> Score {
    let n = active.len().max(1) as f64;
    let mean4 = |v: [f64; 4], p: [f64; 4]| (0..4).map(|i| v[i] / p[i]).sum::<f64>() / 4.0;
    // Per seed, the ratios to passive of heave, tyre load and deflection; then per quantity.
    let per_seed: Vec<[f64; 3]> = active
        .iter()
        .zip(passive)
        .map(|(a, p)| {
            [
                a.heave_acc_rms / p.heave_acc_rms,
                mean4(a.tyre_load_rms, p.tyre_load_rms),
                mean4(a.deflection_rms, p.deflection_rms),
            ]
        })
        .collect();
    let ratios: [Vec<f64>; 3] = std::array::from_fn(|q| per_seed.iter().map(|r| r[q]).collect());
    let [heave, tyre, defl] = ratios.each_ref().map(|r| r.iter().sum::<f64>() / n);
    let over = |r: f64| (r - 1.0 - margin).max(0.0);
    Score {
        objective: heave + 10.0 * (over(tyre) + over(defl)),
        heave_pct: (heave - 1.0) * 100.0,
        tyre_pct: (tyre - 1.0) * 100.0,
        deflection_pct: (defl - 1.0) * 100.0,
        ci95_pct: ratios.map(|r| {
            let pct: Vec<f64> = r.iter().map(|r| (r - 1.0) * 100.0).collect();
            crate::sweep::stats(&pct)[2]
        }),
    }
}

/// Minimises `f` over the box `bounds` by Nelder-Mead from `start` (in the box), in coordinates
/// scaled to [0, 1] and clamped to it; returns the best point and its value.
pub(crate) fn minimise<F>(
    f: F,
    start: &[f64],
    bounds: &[(f64, f64)],
    iterations: u64,
) -> anyhow::Result<(Vec<f64>, f64)>
where
    F: Fn(&[f64]) -> anyhow::Result<f64>,
{
    struct Scaled<'a, F> {
        f: F,
        bounds: &'a [(f64, f64)],
    }
    impl<F: Fn(&[f64]) -> anyhow::Result<f64>> CostFunction for Scaled<'_, F> {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, u: &Vec<f64>) -> Result<f64, argmin::core::Error> {
            let x = unscale(u, self.bounds);
            (self.f)(&x).map_err(|e| argmin::core::Error::msg(e.to_string()))
        }
    }
    fn unscale(u: &[f64], bounds: &[(f64, f64)]) -> Vec<f64> {
        u.iter()
            .zip(bounds)
            .map(|(u, (lo, hi))| lo + u.clamp(0.0, 1.0) * (hi - lo))
            .collect()
    }
    let u0: Vec<f64> = start
        .iter()
        .zip(bounds)
        .map(|(x, (lo, hi))| if hi > lo { (x - lo) / (hi - lo) } else { 0.0 })
        .collect();
    // The first simplex: the start and a step of a tenth of the box along each axis (inwards).
    let mut simplex = vec![u0.clone()];
    for i in 0..u0.len() {
        let mut v = u0.clone();
        v[i] += if v[i] > 0.9 { -0.1 } else { 0.1 };
        simplex.push(v);
    }
    let solver = NelderMead::new(simplex).with_sd_tolerance(1e-6)?;
    let res = Executor::new(Scaled { f, bounds }, solver)
        .configure(|s| s.max_iters(iterations))
        .run()?;
    let state = res.state();
    let best = state
        .get_best_param()
        .cloned()
        .context("the search found no point")?;
    Ok((unscale(&best, bounds), state.get_best_cost()))
}

/// Runs the search, writes its outputs and prints its result.
pub fn run(a: &Tune) -> anyhow::Result<()> {
    let base = input::load_as(&a.scenario, &a.set, None, Some(a.controller))?;
    input::check_road(&base)?;
    let bad = |m: String| anyhow::Error::from(InputError(format!("error: {m}")));
    // Every key must apply to the kind tuned (else the tuned scenario would not validate), and
    // appear once.
    let own = base
        .scenario
        .controller
        .at(emsus_types::Corner::FrontLeft, Some(a.controller));
    let params = knob::knobs(&a.params, a.controller, &own).map_err(bad)?;
    if a.controller == ControllerKind::Fmu {
        emsus_supervisor::fmu::check_fmus(&base, Some(a.controller))?;
    }
    emsus_supervisor::python::check_scripts(&base, Some(a.controller))?;
    let bounds: Vec<(f64, f64)> = params.iter().map(Knob::bounds).collect();
    if !(a.margin.is_finite() && a.margin >= 0.0) {
        return Err(InputError(format!(
            "error: --margin must be a finite number >= 0, got {}",
            a.margin
        ))
        .into());
    }
    let train = seeds("seeds", &a.seeds)?;
    let test = seeds("test-seeds", &a.test_seeds)?;
    if let Some(both) = train.iter().find(|s| test.contains(s)) {
        return Err(bad(format!(
            "--seeds {} and --test-seeds {} share seed {both}: the held-out seeds must be others",
            a.seeds, a.test_seeds
        )));
    }
    let reads = input::files_read(&base);
    let dir = emsus_run::output::run_dir(
        a.out.as_deref(),
        false,
        &base.scenario.name,
        "-tune",
        &reads,
    )?;
    let kind = Some(a.controller);
    let stop = emsus_supervisor::interrupt_flag()?;
    // An FMU unpacks once, inside the tune's directory.
    emsus_controller::fmu::unpack_into(&dir.join("fmu"));
    // The start: the scenario's own values (its defaults where it has none), in the box.
    let start: Vec<f64> = params
        .iter()
        .zip(&bounds)
        .map(|(t, (lo, hi))| t.value(&own).unwrap_or(*lo).clamp(*lo, *hi))
        .collect();
    let train_set = Seeds::new(&base, &train, &stop)?;
    let history: Mutex<Vec<(Vec<f64>, Score)>> = Mutex::new(Vec::new());
    let evaluate = |x: &[f64]| -> anyhow::Result<f64> {
        let s = train_set.score(&params, x, kind, a.margin, &stop)?;
        history
            .lock()
            .map_err(|_| anyhow::anyhow!("history lock"))?
            .push((x.to_vec(), s));
        Ok(s.objective)
    };
    let searched = minimise(evaluate, &start, &bounds, a.iterations);
    let history = history
        .into_inner()
        .map_err(|_| anyhow::anyhow!("history lock"))?;
    let interrupted = || stop.load(std::sync::atomic::Ordering::SeqCst);
    let (best, best_objective) = match searched {
        Ok(found) => found,
        // Stopped by Ctrl-C or SIGTERM: what was found so far is kept.
        Err(_) if interrupted() => {
            let Some((x, s)) = history
                .iter()
                .min_by(|a, b| a.1.objective.total_cmp(&b.1.objective))
            else {
                return Err(emsus_run::Interrupted.into());
            };
            write_outputs(&dir, a, &params, &base, x, &history)?;
            eprintln!(
                "interrupted after {} evaluations: the best so far (objective {:.4}) is in {}",
                history.len(),
                s.objective,
                dir.display()
            );
            return Err(emsus_run::Interrupted.into());
        }
        Err(e) => return Err(e),
    };
    // The search's first evaluation is of the start.
    let first = history.first().map_or(f64::NAN, |(_, s)| s.objective);
    // Written before the held-out runs, so that an interruption there keeps them.
    write_outputs(&dir, a, &params, &base, &best, &history)?;
    // Held out: the scenario's own parameters against the tuned ones.
    let test_set = Seeds::new(&base, &test, &stop)?;
    let before = test_set.score(&params, &start, kind, a.margin, &stop)?;
    let after = test_set.score(&params, &best, kind, a.margin, &stop)?;
    let pairs: Vec<String> = a
        .params
        .iter()
        .zip(&best)
        .map(|(p, v)| format!("{} = {v:.6}", knob::label(p)))
        .collect();
    println!(
        "tuned {} on {} training seeds in {} evaluations: objective {first:.4} -> \
         {best_objective:.4}; {}",
        a.controller.name(),
        train.len(),
        history.len(),
        pairs.join(", ")
    );
    for (name, s) in [("as given", before), ("tuned", after)] {
        println!(
            "test seeds {} ({name}): heave acceleration RMS {:+.2} +- {:.2} %, tyre load \
             {:+.2} +- {:.2} %, deflection {:+.2} +- {:.2} % against passive (95 % intervals)",
            a.test_seeds,
            s.heave_pct,
            s.ci95_pct[0],
            s.tyre_pct,
            s.ci95_pct[1],
            s.deflection_pct,
            s.ci95_pct[2]
        );
    }
    println!("wrote {}", dir.display());
    Ok(())
}

/// A set of seeds: each one's scenario and road, and the passive car's metrics on it.
struct Seeds {
    runs: Vec<(emsus_types::LoadedScenario, emsus_road::Road)>,
    passive: Vec<Metrics>,
}

impl Seeds {
    fn new(
        base: &emsus_types::LoadedScenario,
        seeds: &[u64],
        stop: &AtomicBool,
    ) -> anyhow::Result<Self> {
        let mut runs = Vec::new();
        for &seed in seeds {
            let mut loaded = base.clone();
            loaded.scenario.seed = seed;
            let road = input::road(&loaded)?;
            runs.push((loaded, road));
        }
        let passive = parallel(&runs, stop, |(l, r)| {
            simulate_metrics(l, r, Some(ControllerKind::Passive), stop, None, None)
        })?;
        Ok(Self { runs, passive })
    }

    fn score(
        &self,
        params: &[Knob],
        x: &[f64],
        kind: Option<ControllerKind>,
        margin: f64,
        stop: &AtomicBool,
    ) -> anyhow::Result<Score> {
        let active = parallel(&self.runs, stop, |(l, r)| {
            let mut l = l.clone();
            set(&mut l.scenario.controller, params, x);
            // A Python controller, in process: a process of its own a run.
            let mut python = emsus_supervisor::python::InProcess::start(&l, kind)?;
            let external = python
                .as_mut()
                .map(|p| p as &mut dyn emsus_run::simulate::External);
            emsus_run::simulate::simulate_with(&l, r, kind, stop, None, None, external)
        })?;
        Ok(score(&active, &self.passive, margin))
    }
}

/// `f` of every item on the studies' pool, on as many threads as the machine has cores; an error
/// when a run stopped.
fn parallel<T: Sync, F>(items: &[T], stop: &AtomicBool, f: F) -> anyhow::Result<Vec<Metrics>>
where
    F: Fn(&T) -> anyhow::Result<Option<Metrics>> + Sync,
{
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    crate::pool::map(items, workers, stop, f)?
        .into_iter()
        .map(|r| match r {
            Some(Some(m)) => Ok(m),
            // Stopped before it ran, or during its run.
            Some(None) | None => Err(emsus_run::Interrupted.into()),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nelder_mead_finds_the_minimum_of_a_convex_toy_objective() {
        let f = |x: &[f64]| Ok((x[0] - 3.0).powi(2) + 2.0 * (x[1] + 1.0).powi(2) + 0.5);
        let (best, value) =
            minimise(f, &[0.0, 0.0], &[(-10.0, 10.0), (-5.0, 5.0)], 200).expect("runs");
        assert!((best[0] - 3.0).abs() < 1e-3, "{best:?}");
        assert!((best[1] + 1.0).abs() < 1e-3, "{best:?}");
        assert!((value - 0.5).abs() < 1e-6, "{value}");
    }

    #[test]
    fn a_minimum_outside_the_box_is_found_on_its_edge() {
        let f = |x: &[f64]| Ok((x[0] - 20.0).powi(2));
        let (best, _) = minimise(f, &[1.0], &[(0.0, 10.0)], 200).expect("runs");
        assert!((best[0] - 10.0).abs() < 1e-6, "{best:?}");
    }
}
