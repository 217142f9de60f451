//! Sweeps: the product (or zip) of a base scenario's axes, each run in process on a pool of
//! workers, every run's result written atomically as it finishes (so a sweep resumes), and the
//! tables of the whole: `runs.csv` (a row per run) and `summary.csv` (grouped by every axis but
//! `seed`). The tables are the same whatever the number of workers: each run's result depends on
//! its scenario only, and the tables are made in run order.
//!
//! A sweep file:
//!
//! ```toml
//! scenario = "../c-grade-road.toml"    # relative to the sweep file
//! zip = [["speed_kmh", "duration_s"]]  # optional: axes that go together instead of crossed
//!
//! [axes]
//! seed = "1..=100"                     # a range "a..=b" or "a..b" of integers, or a list
//! speed_kmh = [20, 40]
//! duration_s = [5.0, 2.5]
//! "road.class" = ["B", "C", "D"]       # any key that --set takes
//! "controller.kind" = ["passive", "fuzzy-pid"]
//! ```
//!
//! `controller.kind` is applied as `--controller` is (every corner that kind, the scenario's own
//! parameters kept for the kinds they apply to, then the overrides checked against it; a
//! controller key on another axis goes to the runs whose kind takes it); `scenario` as an axis is
//! a list of base scenario files. Every other axis is a `--set KEY=VALUE` of the run.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context as _, bail};
use emsus_types::LoadedScenario;
use emsus_types::scenario::ControllerKind;
use serde::{Deserialize, Serialize};

use emsus_run::input::{self, InputError};
use emsus_run::metrics::Metrics;

mod claim;
mod plot;
mod pool;
mod tables;

pub use claim::*;
pub use plot::*;
pub use pool::*;
pub use tables::*;

/// The most runs a sweep may have: its run list and tables stay within a few GB of memory
/// (about 1.2 KB a run for the tables).
pub const MAX_RUNS: usize = 1_000_000;

/// The sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    /// The base scenario, relative to the sweep file (unless `scenario` is an axis).
    scenario: Option<PathBuf>,
    /// Groups of axes that vary together (same lengths) instead of being crossed.
    #[serde(default)]
    zip: Vec<Vec<String>>,
    /// The axes: a key and its values, in the file's order.
    axes: toml::Table,
}

/// One axis: its key and its values as TOML literals.
#[derive(Debug, Clone)]
pub struct Axis {
    /// The scenario key (`seed`, `road.class`, ...).
    pub key: String,
    /// The values, as they go after `KEY=` (TOML).
    pub values: Vec<String>,
}

/// One run of a sweep: its index and the value of each axis.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// Its index in the sweep (the product's order).
    pub index: usize,
    /// `(key, value)` per axis, in the axes' order.
    pub values: Vec<(String, String)>,
}

/// A sweep read and expanded.
pub struct Sweep {
    /// The sweep file.
    pub file: PathBuf,
    /// FNV-1a of the sweep file's text and of every base scenario's (a changed sweep is refused
    /// in a directory of the old one).
    pub hash: u64,
    /// The axes, in the file's order.
    pub axes: Vec<Axis>,
    /// Every run.
    pub runs: Vec<RunSpec>,
    /// The axes zipped with `controller.kind` (it included): they say which controller a run
    /// has (a tuned one's gains), so its passive twin has other values of them.
    pub controller_axes: Vec<String>,
    base: Option<PathBuf>,
}

fn bad(file: &Path, message: String) -> anyhow::Error {
    InputError(format!("error: {}: {message}", file.display())).into()
}

/// The values of an axis: a list of TOML values, or an integer range `"a..=b"` / `"a..b"`.
fn axis_values(file: &Path, key: &str, v: &toml::Value) -> anyhow::Result<Vec<String>> {
    let literal = |v: &toml::Value| match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    };
    match v {
        toml::Value::Array(items) if !items.is_empty() => Ok(items.iter().map(literal).collect()),
        toml::Value::String(s) => {
            let (a, b, inclusive) = if let Some((a, b)) = s.split_once("..=") {
                (a, b, true)
            } else if let Some((a, b)) = s.split_once("..") {
                (a, b, false)
            } else {
                return Err(bad(
                    file,
                    format!("axis `{key}`: `{s}` is not a range (`a..=b`) nor a list"),
                ));
            };
            let parse = |x: &str| x.trim().parse::<i64>();
            match (parse(a), parse(b)) {
                (Ok(a), Ok(b)) => {
                    let end = if inclusive { b } else { b - 1 };
                    if end < a {
                        return Err(bad(file, format!("axis `{key}`: the range `{s}` is empty")));
                    }
                    // Counted before it is expanded, so that a huge range is refused at once.
                    let len = (end as i128 - a as i128 + 1) as u128;
                    if len > MAX_RUNS as u128 {
                        return Err(bad(
                            file,
                            format!(
                                "axis `{key}`: the range `{s}` has {len} values; a sweep has at \
                                 most {MAX_RUNS} runs"
                            ),
                        ));
                    }
                    Ok((a..=end).map(|i| i.to_string()).collect())
                }
                _ => Err(bad(
                    file,
                    format!("axis `{key}`: the range `{s}` needs integer ends"),
                )),
            }
        }
        toml::Value::Table(_) => Err(bad(
            file,
            format!("axis `{key}`: a table; quote dotted keys (\"road.class\" = [...])"),
        )),
        _ => Err(bad(
            file,
            format!("axis `{key}`: expected a non-empty list of values or a range \"a..=b\""),
        )),
    }
}

/// Flattens nested tables of `[axes]` into dotted keys (`road.class`), in the file's order.
fn flatten(
    file: &Path,
    prefix: &str,
    t: &toml_edit::Table,
    out: &mut Vec<(String, toml::Value)>,
) -> anyhow::Result<()> {
    for (k, item) in t.iter() {
        let key = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        match item {
            toml_edit::Item::Table(inner) => flatten(file, &key, inner, out)?,
            toml_edit::Item::Value(toml_edit::Value::InlineTable(inner)) => {
                flatten(file, &key, &inner.clone().into_table(), out)?
            }
            toml_edit::Item::Value(v) => {
                let parsed: toml::Value = toml::from_str(&format!("x = {v}"))
                    .ok()
                    .and_then(|t: toml::Table| t.get("x").cloned())
                    .ok_or_else(|| bad(file, format!("axis `{key}`: cannot read its value")))?;
                out.push((key, parsed));
            }
            _ => {}
        }
    }
    Ok(())
}

/// The base scenario a `scenario` axis value names: relative to the sweep file's directory.
fn scenario_path(sweep_file: &Path, value: &str) -> PathBuf {
    let dir = sweep_file.parent().unwrap_or(Path::new("."));
    dir.join(value.trim_matches('"'))
}

impl Sweep {
    /// Reads a sweep file and expands its runs; every problem is bad input (exit 2).
    pub fn read(file: &Path) -> anyhow::Result<Sweep> {
        let text = emsus_types::load::read_text_file(file, 1 << 20)
            .map_err(|e| bad(file, format!("cannot read it: {e}")))?;
        let parsed: SweepFile =
            toml::from_str(&text).map_err(|e| bad(file, e.message().to_string()))?;
        let doc: toml_edit::DocumentMut = text
            .parse()
            .map_err(|e: toml_edit::TomlError| bad(file, e.to_string()))?;
        let mut flat = Vec::new();
        if let Some(axes) = doc.get("axes").and_then(|a| a.as_table()) {
            flatten(file, "", axes, &mut flat)?;
        }
        let _ = parsed.axes;
        if flat.is_empty() {
            return Err(bad(file, "`[axes]` names no axis".into()));
        }
        let base_dir = file.parent().unwrap_or(Path::new("."));
        let mut axes = Vec::new();
        for (key, v) in &flat {
            // A `scenario` value stays as written (relative to the sweep file), so the tables do
            // not depend on the directory the sweep was started from, nor on how its file was
            // named: a Slurm task names it by its absolute path.
            axes.push(Axis {
                key: key.clone(),
                values: axis_values(file, key, v)?,
            });
        }
        // A controller key on an axis must apply to some kind of the kind axis (it goes to the
        // runs whose kind takes it).
        if let Some(kinds) = axes.iter().find(|a| a.key == "controller.kind") {
            let kinds: Vec<ControllerKind> = kinds
                .values
                .iter()
                .filter_map(|v| v.trim_matches('"').parse().ok())
                .collect();
            for a in &axes {
                let param = a
                    .key
                    .strip_prefix("controller.")
                    .and_then(emsus_types::scenario::Param::find);
                if param.is_some_and(|p| !kinds.iter().any(|&k| p.applies_to(k))) {
                    let names: Vec<&str> = kinds.iter().map(|k| k.name()).collect();
                    return Err(bad(
                        file,
                        format!(
                            "axis `{}` applies to none of the kinds of `controller.kind` ({})",
                            a.key,
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        if parsed.scenario.is_none() && !axes.iter().any(|a| a.key == "scenario") {
            return Err(bad(
                file,
                "`scenario` is missing: the base scenario file (or a `scenario` axis)".into(),
            ));
        }
        // Zipped groups: one combined axis each, in the place of its first member.
        let mut groups: Vec<Vec<usize>> = Vec::new();
        let mut zipped = vec![false; axes.len()];
        for g in &parsed.zip {
            let mut members = Vec::new();
            for k in g {
                let Some(i) = axes.iter().position(|a| &a.key == k) else {
                    return Err(bad(file, format!("zip: `{k}` is not an axis")));
                };
                if zipped[i] {
                    return Err(bad(file, format!("zip: `{k}` is in two groups")));
                }
                zipped[i] = true;
                members.push(i);
            }
            let n = axes[members[0]].values.len();
            if let Some(&m) = members.iter().find(|&&m| axes[m].values.len() != n) {
                return Err(bad(
                    file,
                    format!(
                        "zip: `{}` has {} values, `{}` has {}; zipped axes need as many",
                        axes[members[0]].key,
                        n,
                        axes[m].key,
                        axes[m].values.len()
                    ),
                ));
            }
            groups.push(members);
        }
        // The product's factors, in the axes' order: a lone axis, or a zipped group.
        let mut factors: Vec<Vec<usize>> = Vec::new();
        for (i, &z) in zipped.iter().enumerate() {
            if !z {
                factors.push(vec![i]);
            } else if let Some(g) = groups.iter().find(|g| g[0] == i) {
                factors.push(g.clone());
            }
        }
        let mut runs = Vec::new();
        let sizes: Vec<usize> = factors.iter().map(|f| axes[f[0]].values.len()).collect();
        // Counted before the runs are made (without overflow), so that a sweep of too many runs
        // is refused in bounded memory.
        let total = sizes
            .iter()
            .try_fold(1usize, |n, &s| n.checked_mul(s).filter(|&n| n <= MAX_RUNS))
            .ok_or_else(|| {
                let product = sizes.iter().map(ToString::to_string).collect::<Vec<_>>();
                bad(
                    file,
                    format!(
                        "the axes make {} runs, more than the {MAX_RUNS} a sweep may have",
                        product.join(" x ")
                    ),
                )
            })?;
        for index in 0..total {
            // The last factor varies fastest.
            let mut rest = index;
            let mut pick = vec![0; factors.len()];
            for (j, &n) in sizes.iter().enumerate().rev() {
                pick[j] = rest % n;
                rest /= n;
            }
            let mut values = vec![(String::new(), String::new()); axes.len()];
            for (f, &p) in factors.iter().zip(&pick) {
                for &a in f {
                    values[a] = (axes[a].key.clone(), axes[a].values[p].clone());
                }
            }
            runs.push(RunSpec { index, values });
        }
        let base = parsed.scenario.map(|p| base_dir.join(p));
        let mut hashed = text.clone();
        let mut bases: Vec<PathBuf> = base.iter().cloned().collect();
        if let Some(a) = axes.iter().find(|a| a.key == "scenario") {
            bases.extend(a.values.iter().map(|v| scenario_path(file, v)));
        }
        for b in &bases {
            let text = emsus_types::load::read_text_file(b, emsus_types::load::MAX_SCENARIO_BYTES)
                .map_err(|e| bad(file, format!("base scenario {}: {e}", b.display())))?;
            hashed += &text;
        }
        let controller_axes = groups
            .iter()
            .find(|g| g.iter().any(|&i| axes[i].key == "controller.kind"))
            .map_or_else(
                || vec!["controller.kind".to_string()],
                |g| g.iter().map(|&i| axes[i].key.clone()).collect(),
            );
        Ok(Sweep {
            file: file.to_path_buf(),
            hash: emsus_types::scenario::fnv1a(hashed.as_bytes()),
            axes,
            runs,
            controller_axes,
            base,
        })
    }

    /// The scenario of one run, loaded and validated (its axis values as overrides) with the
    /// `--controller` kind of its `controller.kind` axis.
    pub fn load(&self, run: &RunSpec) -> anyhow::Result<(LoadedScenario, Option<ControllerKind>)> {
        let mut base = self.base.clone();
        let mut sets = Vec::new();
        let mut kind = None;
        for (key, value) in &run.values {
            match key.as_str() {
                "scenario" => base = Some(scenario_path(&self.file, value)),
                "controller.kind" => {
                    let name = value.trim_matches('"');
                    kind = Some(name.parse::<ControllerKind>().map_err(|e| {
                        bad(
                            &self.file,
                            format!("axis `controller.kind`, value {value}: {e}"),
                        )
                    })?);
                }
                _ => sets.push(format!("{key}={value}")),
            }
        }
        let base = base.unwrap_or_default();
        // With a kind axis, a controller key of another axis goes to the runs whose kind takes
        // it (a tuned gain zipped with the kind has a placeholder at the passive run).
        if let Some(k) = kind {
            sets.retain(|s| {
                let key = s.split_once('=').map_or("", |(k, _)| k);
                key.strip_prefix("controller.")
                    .and_then(emsus_types::scenario::Param::find)
                    .is_none_or(|p| p.applies_to(k))
            });
        }
        let loaded = input::load_as(&base, &sets, None, kind).map_err(|e| {
            InputError(format!(
                "{}\n(in run {} of sweep {}: {})",
                e.0,
                run.index,
                self.file.display(),
                describe(run)
            ))
        })?;
        Ok((loaded, kind))
    }
}

/// `key=value, ...` of a run.
pub fn describe(run: &RunSpec) -> String {
    run.values
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_run::metrics::Metrics;

    /// A sweep file `text` beside a base scenario `base.toml`, read.
    fn sweep(text: &str) -> (tempfile::TempDir, anyhow::Result<Sweep>) {
        let dir = tempfile::tempdir().expect("temp dir");
        let base = "name = \"base\"\nduration_s = 0.1\nspeed_kmh = 20.0\n[road]\nkind = \"flat\"\n";
        std::fs::write(dir.path().join("base.toml"), base).expect("base written");
        let file = dir.path().join("sweep.toml");
        std::fs::write(&file, format!("scenario = \"base.toml\"\n{text}")).expect("sweep written");
        let s = Sweep::read(&file);
        (dir, s)
    }

    fn values(s: &Sweep) -> Vec<String> {
        s.runs.iter().map(describe).collect()
    }

    #[test]
    fn axes_are_crossed_in_the_files_order_the_last_fastest() {
        let (_d, s) = sweep("[axes]\nseed = \"1..=2\"\nspeed_kmh = [20, 40, 60]\n");
        let s = s.expect("reads");
        assert_eq!(s.runs.len(), 6);
        assert_eq!(
            values(&s)[..3],
            [
                "seed=1, speed_kmh=20",
                "seed=1, speed_kmh=40",
                "seed=1, speed_kmh=60"
            ]
        );
        assert_eq!(s.runs[5].index, 5);
    }

    #[test]
    fn zipped_axes_go_together_and_ranges_may_be_half_open() {
        let (_d, s) = sweep(
            "zip = [[\"speed_kmh\", \"duration_s\"]]\n[axes]\nseed = \"0..2\"\nspeed_kmh = [20, 40]\nduration_s = [0.2, 0.1]\n",
        );
        let s = s.expect("reads");
        assert_eq!(
            values(&s),
            [
                "seed=0, speed_kmh=20, duration_s=0.2",
                "seed=0, speed_kmh=40, duration_s=0.1",
                "seed=1, speed_kmh=20, duration_s=0.2",
                "seed=1, speed_kmh=40, duration_s=0.1"
            ]
        );
    }

    #[test]
    fn a_sweep_without_axes_or_with_zipped_axes_of_other_lengths_is_refused() {
        let (_d, s) = sweep("[axes]\n");
        assert!(s.is_err());
        let (_d, s) = sweep(
            "zip = [[\"speed_kmh\", \"duration_s\"]]\n[axes]\nspeed_kmh = [20, 40]\nduration_s = [0.2]\n",
        );
        let message = format!("{:#}", s.err().expect("refused"));
        assert!(message.contains("sweep.toml"), "{message}");
    }

    #[test]
    fn a_sweep_of_more_runs_than_allowed_is_refused_before_its_runs_are_made() {
        let (_d, s) = sweep("[axes]\nseed = \"1..=100000000\"\n");
        let message = format!("{:#}", s.err().expect("refused"));
        assert!(message.contains("100000000 values"), "{message}");
        let (_d, s) = sweep("[axes]\nseed = \"1..=1000\"\nspeed_kmh = \"1..=1001\"\n");
        let message = format!("{:#}", s.err().expect("refused"));
        assert!(message.contains("1000 x 1001 runs"), "{message}");
        let (_d, s) = sweep("[axes]\nseed = \"-9223372036854775808..=9223372036854775807\"\n");
        assert!(s.is_err());
    }

    #[test]
    fn statistics_are_the_mean_the_sample_std_and_students_interval() {
        let [mean, std, ci95, min, max] = stats(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((mean, min, max), (2.5, 1.0, 4.0));
        assert!((std - 1.290_994_448_735_805_6).abs() < 1e-12, "{std}");
        // The half-width is t(0.975, 3) = 3.182 (to the table's three decimals) times the
        // standard error.
        assert!((ci95 / (std / 2.0) - 3.182).abs() < 1e-9, "{ci95}");
        // One value has no spread to estimate.
        assert_eq!(stats(&[7.0])[0], 7.0);
    }

    /// The results of a sweep whose runs have these heave RMS values, in run order.
    fn results(s: &Sweep, heave: &[f64]) -> Results {
        let mut r = Results::default();
        for (run, h) in s.runs.iter().zip(heave) {
            r.push(&RunResult {
                index: run.index,
                values: run.values.clone(),
                metrics: Metrics {
                    heave_acc_rms: *h,
                    tyre_load_rms: [100.0; 4],
                    deflection_rms: [0.01; 4],
                    ..Metrics::default()
                },
            });
        }
        r
    }

    #[test]
    fn changes_pair_each_run_with_its_passive_twin_of_the_same_seed() {
        let (_d, s) =
            sweep("[axes]\nseed = \"1..=3\"\n\"controller.kind\" = [\"passive\", \"skyhook\"]\n");
        let s = s.expect("reads");
        // Passive 1.0, 2.0, 4.0; skyhook -10 %, -20 %, -30 % of its own seed's passive run.
        let r = results(&s, &[1.0, 0.9, 2.0, 1.6, 4.0, 2.8]);
        let (csv, table) = changes(&s, &r).expect("a passive axis gives changes");
        let skyhook = csv
            .lines()
            .find(|l| l.contains("skyhook"))
            .expect("a skyhook row");
        let cells: Vec<&str> = skyhook.split(',').collect();
        let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
        let at = header
            .iter()
            .position(|h| *h == "heave_acc_rms_change_mean")
            .expect("column");
        let mean: f64 = cells[at].parse().expect("a number");
        assert!((mean + 20.0).abs() < 1e-9, "{mean}");
        assert!(table.contains("skyhook"), "{table}");
        // Without a passive value there is nothing to pair with.
        let (_d, s) = sweep("[axes]\n\"controller.kind\" = [\"pid\", \"skyhook\"]\n");
        let s = s.expect("reads");
        assert!(changes(&s, &results(&s, &[1.0, 1.0])).is_none());
    }

    #[test]
    fn the_summary_groups_by_every_axis_but_the_seed() {
        let (_d, s) = sweep("[axes]\nseed = \"1..=2\"\nspeed_kmh = [20, 40]\n");
        let s = s.expect("reads");
        let r = results(&s, &[1.0, 3.0, 2.0, 5.0]);
        let csv = summary_csv(&s, &r);
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        assert_eq!(rows.len(), 2, "{csv}");
        assert!(rows[0].starts_with("20,2,"), "{}", rows[0]);
        // Heave RMS at 20 km/h: seeds 1 and 2 gave 1.0 and 2.0.
        let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
        let at = header
            .iter()
            .position(|h| *h == "heave_acc_rms_mean")
            .expect("column");
        assert_eq!(rows[0].split(',').nth(at), Some("1.5"));
    }
}
