//! `emsus replay RUN_DIR`: the measurements a recorded run's controllers were given, fed step by
//! step to a controller (the run's own, a built-in kind, a Python script or an FMU) without the bus; its
//! commands beside the recorded ones. Exit 0 when every compared command is identical, 1 when not.

use std::path::{Path, PathBuf};
use std::time::Instant;

use emsus_types::Corner;
use emsus_types::scenario::ControllerKind;

use emsus_studies::replay::{self, CornerReplay};

/// What to replay.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The run directory (of `emsus run`).
    pub run: PathBuf,
    /// Replay only this corner (repeatable; default: all four).
    #[arg(long, value_parser = corner)]
    pub corner: Vec<Corner>,
    /// Replay this built-in controller instead of the run's own.
    #[arg(long, conflicts_with_all = ["script", "fmu"])]
    pub controller: Option<ControllerKind>,
    /// Replay this Python controller script instead of the run's own.
    #[arg(long, value_name = "FILE", conflicts_with = "fmu")]
    pub script: Option<PathBuf>,
    /// Replay this controller FMU (FMI 2.0 or 3.0 co-simulation) instead of the run's own, with
    /// the run's `controller.variables` and `controller.parameters` when its controller was one.
    #[arg(long, value_name = "FILE")]
    pub fmu: Option<PathBuf>,
    /// The class in --script (default: its only class with a `step`, or its `step` function).
    #[arg(long, requires = "script")]
    pub class: Option<String>,
    /// Where to write the commands side by side (default RUN_DIR/replay.csv).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn corner(s: &str) -> Result<Corner, String> {
    Corner::ALL
        .into_iter()
        .find(|c| c.name() == s)
        .ok_or_else(|| format!("unknown corner `{s}`; expected FL, FR, RL or RR"))
}

/// The controller kind a run's summary names, when it is one kind at every corner.
fn run_kind(dir: &Path) -> Option<ControllerKind> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("controller")?.as_str()?.parse().ok()
}

/// Runs a replay; `Ok(true)` when every compared command is identical.
pub fn run(a: &ReplayArgs) -> anyhow::Result<bool> {
    replay::check_run_dir(&a.run)?;
    let mut loaded = emsus_run::input::load(&a.run.join("scenario.toml"), &[], None)?;
    let mut kind = a.controller.or_else(|| run_kind(&a.run));
    if let Some(script) = &a.script {
        kind = emsus_supervisor::python::apply_script(&mut loaded, None, Some(script), "--script")?;
        loaded.scenario.controller.class = a.class.clone();
    }
    if let Some(fmu) = &a.fmu {
        kind = emsus_supervisor::fmu::apply_fmu(&mut loaded, None, Some(fmu), "--fmu")?;
    }
    emsus_supervisor::fmu::check_fmus(&loaded, kind)?;
    // An FMU unpacks inside the run directory.
    emsus_controller::fmu::unpack_into(&a.run.join("fmu/replay"));
    let s = &loaded.scenario;
    let corners: Vec<Corner> = if a.corner.is_empty() {
        Corner::ALL.to_vec()
    } else {
        a.corner.clone()
    };
    let records = emsus_run::replay::read(&a.run)?;
    let python: Vec<Corner> = corners
        .iter()
        .copied()
        .filter(|&c| !s.controller.at(c, kind).kind.is_builtin())
        .collect();
    if !python.is_empty() {
        emsus_supervisor::python::check_scripts(&loaded, kind)?;
    }
    let out = a.out.clone().unwrap_or_else(|| a.run.join("replay.csv"));
    replay::check_out(&a.run, &out)?;
    let start = Instant::now();
    let from_python = if python.is_empty() {
        Vec::new()
    } else {
        let inputs = std::fs::canonicalize(a.run.join(emsus_run::replay::FILE))?;
        emsus_supervisor::python::replay(s, kind, &python, &inputs, records.len(), &a.run)?
    };
    // A controller that reads the look-ahead sensor gets it anew from the run's road.
    let road = match corners
        .iter()
        .any(|&c| s.controller.at(c, kind).reads_sensor_at(c))
    {
        true => Some(emsus_run::input::road_with_progress(&loaded, &mut |_| {})?),
        false => None,
    };
    let mut replayed = Vec::new();
    for &c in &corners {
        match python.iter().position(|&p| p == c) {
            Some(i) => replayed.push(from_python[i].clone()),
            None => replayed.push(replay::replay_rust(s, kind, c, &records, road.as_ref())?),
        }
    }
    let wall = start.elapsed().as_secs_f64();
    replay::write_csv(&out, &records, &corners, &replayed)?;
    let result = replay::compare(s, &records, &corners, &replayed);
    let steps = records.len() * corners.len();
    println!(
        "replayed {} steps at {} ({}) in {}: {:.0} controller steps/s",
        records.len(),
        corners
            .iter()
            .map(|c| c.name())
            .collect::<Vec<_>>()
            .join(" "),
        s.controller.label(kind),
        duration(wall),
        steps as f64 / wall.max(1e-9)
    );
    print_table(&result);
    println!("wrote {}", out.display());
    Ok(result.iter().all(|r| r.differing == 0))
}

/// A wall time for a person: milliseconds below a second.
fn duration(s: f64) -> String {
    if s < 1.0 {
        format!("{:.1} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

fn print_table(result: &[CornerReplay]) {
    println!(
        "{:<6} {:>9} {:>9} {:>9} {:>12} {:>16}",
        "corner", "compared", "skipped", "differ", "first step", "max |diff| (A)"
    );
    for r in result {
        println!(
            "{:<6} {:>9} {:>9} {:>9} {:>12} {:>16}",
            r.corner,
            r.compared,
            r.skipped,
            r.differing,
            r.first_difference_step
                .map_or("-".to_string(), |k| k.to_string()),
            format!("{:.3e}", r.max_abs_difference_a)
        );
    }
}

/// `emsus replay` as a command: exit 1 (an error) when the commands differ.
pub fn command(a: &ReplayArgs) -> anyhow::Result<()> {
    if run(a)? {
        println!("identical: the controller gives the recorded commands");
        Ok(())
    } else {
        Err(Differ.into())
    }
}

/// The replayed commands differ from the recorded ones (exit 1).
#[derive(Debug, thiserror::Error)]
#[error("the replayed commands differ from the recorded ones")]
pub struct Differ;
