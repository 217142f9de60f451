//! `emsus replay`: the measurements a run's controllers were given (`controller_inputs.bin`, read
//! by `emsus_run::replay`) fed, step by step and without the bus, to a controller (Rust or
//! Python), its commands set beside the recorded ones.

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::Path;

use anyhow::{Context as _, bail};
use emsus_controller::ControllerTask;
use emsus_run::input::InputError;
use emsus_run::replay::Record;
use emsus_types::faults::{self, SampleAt};
use emsus_types::scenario::{ControllerKind, PreviewSource};
use emsus_types::stream;
use emsus_types::{Corner, Scenario};
use serde::Serialize;

/// How one corner's replayed commands compare with the recorded ones.
#[derive(Debug, Clone, Serialize)]
pub struct CornerReplay {
    /// The corner.
    pub corner: &'static str,
    /// Steps compared.
    pub compared: u64,
    /// Steps not compared: the recorded command was lost on its way (a `stream:current-command
    /// drop` fault), so the actuator never saw one.
    pub skipped: u64,
    /// Steps whose commands differ (NaN equals NaN).
    pub differing: u64,
    /// The first of them.
    pub first_difference_step: Option<u64>,
    /// The largest difference (A); infinite where one is NaN and the other is not.
    pub max_abs_difference_a: f64,
}

/// Whether two commands are the same current: equal (a zero of either sign is no current), or
/// both NaN.
fn same(a: f64, b: f64) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

/// Compares replayed commands (per corner, one per record) with the recorded ones.
pub fn compare(
    s: &Scenario,
    records: &[Record],
    corners: &[Corner],
    replayed: &[Vec<f64>],
) -> Vec<CornerReplay> {
    let schedule = s.fault_schedule();
    corners
        .iter()
        .zip(replayed)
        .map(|(&corner, commands)| {
            let mut r = CornerReplay {
                corner: corner.name(),
                compared: 0,
                skipped: 0,
                differing: 0,
                first_difference_step: None,
                max_abs_difference_a: 0.0,
            };
            for (rec, &mine) in records.iter().zip(commands) {
                let lost = faults::dropped(
                    &schedule,
                    SampleAt {
                        stream: stream::CURRENT_COMMAND,
                        step: rec.step,
                        corner,
                    },
                );
                if lost {
                    r.skipped += 1;
                    continue;
                }
                r.compared += 1;
                let theirs = rec.command_a[corner.index()];
                if !same(mine, theirs) {
                    r.differing += 1;
                    r.first_difference_step.get_or_insert(rec.step);
                    let d = (mine - theirs).abs();
                    let d = if d.is_nan() { f64::INFINITY } else { d };
                    r.max_abs_difference_a = r.max_abs_difference_a.max(d);
                }
            }
            r
        })
        .collect()
}

/// The commands a built-in controller gives for the records at `corner`, as the controller of
/// the run did: through its task, so that the run's faults (dropped states held, output faults)
/// apply at the same steps.
///
/// A controller that reads the look-ahead sensor gets its samples from the sensor of the run,
/// made anew on `road` (the run's road; its frames are the seed's, the same as in the run).
pub fn replay_rust(
    s: &Scenario,
    kind: Option<ControllerKind>,
    corner: Corner,
    records: &[Record],
    road: Option<&emsus_road::Road>,
) -> anyhow::Result<Vec<f64>> {
    let mut task = ControllerTask::new(corner, kind, s, 0)?;
    let mut sensor = match (task.reads_sensor(), road) {
        (true, Some(road)) => Some(emsus_sensor::SensorTask::new(s, road, 0)),
        (true, None) => anyhow::bail!(
            "the {corner} controller reads the sensor: its replay needs the run's road"
        ),
        (false, _) => None,
    };
    for look in sensor.as_mut().map(|t| t.before_run()).unwrap_or_default() {
        task.take_look_ahead(0, Some(&look));
    }
    // The sensor steps through every step in order, as in the run.
    let mut sensed = 0;
    // A rear corner with the preview takes its front's road: the front's task runs beside it on
    // the same records (its estimate comes from its own measurements and currents), handing
    // over its sample of the step before as on the bus.
    let mut front = match task.previews_from() {
        Some(f) => {
            if s.controller.at(f, kind).preview_source() == PreviewSource::Road {
                eprintln!(
                    "warning: the {corner} controller previews the true road under {f}, which \
                     controller_inputs.bin does not hold: its replay runs without that road"
                );
            }
            Some(ControllerTask::new(f, kind, s, 0)?)
        }
        None => None,
    };
    Ok(records
        .iter()
        .map(|r| {
            let state = r.state();
            if let Some(t) = &mut sensor {
                while sensed <= state.step {
                    if let Some(look) = t.step(sensed) {
                        task.take_look_ahead(sensed, Some(&look));
                    }
                    sensed += 1;
                }
            }
            if let Some(f) = &mut front {
                task.take_preview(f.preview_sample());
                f.step(&state);
            }
            task.step(&state).current_a
        })
        .collect())
}

/// Writes `path`: per step the recorded and the replayed command of each corner.
pub fn write_csv(
    path: &Path,
    records: &[Record],
    corners: &[Corner],
    replayed: &[Vec<f64>],
) -> anyhow::Result<()> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut out = BufWriter::new(file);
    let mut head = String::from("step");
    for c in corners {
        head += &format!(",recorded_{0},replayed_{0}", c.name());
    }
    writeln!(out, "{head}")?;
    for (i, r) in records.iter().enumerate() {
        write!(out, "{}", r.step)?;
        for (c, mine) in corners.iter().zip(replayed) {
            write!(out, ",{},{}", r.command_a[c.index()], mine[i])?;
        }
        writeln!(out)?;
    }
    out.flush()
        .with_context(|| format!("cannot write {}", path.display()))
}

/// The files of a run directory that `emsus replay --out` must not overwrite.
const RUN_OUTPUTS: [&str; 12] = [
    emsus_run::replay::FILE,
    "scenario.toml",
    "summary.json",
    "timeseries.csv",
    emsus_run::simulate::RECORDING,
    emsus_supervisor::ROLES_FILE,
    "emsus.log",
    "psd.csv",
    "bands.csv",
    "psd.png",
    "report.html",
    "changes.txt",
];

/// Refuses an `--out` that is one of the run's own outputs (it would be overwritten).
pub fn check_out(run: &Path, out: &Path) -> anyhow::Result<()> {
    let (Ok(run), Some(name)) = (std::fs::canonicalize(run), out.file_name()) else {
        return Ok(());
    };
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let same_dir = std::fs::canonicalize(parent).is_ok_and(|p| p == run);
    let theirs = RUN_OUTPUTS.iter().any(|f| name == *f);
    // A link to one of them counts too.
    let linked = std::fs::canonicalize(out).is_ok_and(|o| {
        o.parent() == Some(run.as_path()) && RUN_OUTPUTS.iter().any(|f| o.ends_with(f))
    });
    if (same_dir && theirs) || linked {
        bail!(InputError(format!(
            "error: --out {}: that is the run's own {}; replay writes its commands elsewhere \
             (by default replay.csv in the run directory)",
            out.display(),
            name.to_string_lossy()
        )));
    }
    Ok(())
}

/// Checks that a run directory can be replayed: its scenario and its inputs.
pub fn check_run_dir(dir: &Path) -> anyhow::Result<()> {
    if !dir.join("scenario.toml").is_file() {
        bail!(InputError(format!(
            "error: {}: not a run directory (it has no scenario.toml)",
            dir.display()
        )));
    }
    Ok(())
}
