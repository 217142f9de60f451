//! What a run writes: the run directory, `timeseries.csv`, `summary.json` and the printed table.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::Context as _;
use emsus_types::Corner;
use serde::Serialize;

use crate::metrics::Metrics;
use crate::whole::{Records, Stream};
use emsus_types::columns::{StepRow, csv_header, csv_line};

/// The file that reserves a run directory for one run (it holds the run's pid).
pub const RESERVATION: &str = ".emsus-run";

/// Makes the run directory and reserves it for this run alone: `DIR` when given (an existing
/// one must be empty, or is emptied first with `force`), else a new `runs/<scenario>-<UTC
/// time>/` (with a suffix if taken). Creating the directory, and its reservation file, are
/// atomic, so two runs never share one. `reads` are the files the run reads (its scenario,
/// profile, scripts): `force` never deletes them.
pub fn run_dir(
    out: Option<&Path>,
    force: bool,
    scenario_name: &str,
    what: &str,
    reads: &[PathBuf],
) -> anyhow::Result<PathBuf> {
    let dir = match out {
        Some(dir) => given_dir(dir, force, reads)?,
        None => new_dir(scenario_name, what)?,
    };
    let reservation = dir.join(RESERVATION);
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&reservation)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => {
                anyhow::Error::from(crate::input::InputError(format!(
                    "error: {} is in use by another run (it holds {RESERVATION}); choose another \
                     --out",
                    dir.display()
                )))
            }
            _ => anyhow::Error::from(e).context(format!(
                "cannot reserve the run directory {}",
                dir.display()
            )),
        })?;
    writeln!(file, "{}", std::process::id())
        .with_context(|| format!("cannot write {}", reservation.display()))?;
    Ok(dir)
}

/// The pid a pid file (a run's reservation, a sweep's lock) names, if that process lives and is
/// not this one.
pub fn live_pid_in(file: &Path) -> Option<u32> {
    let text = emsus_types::load::read_text_file(file, 64).ok()?;
    let pid: u32 = text.trim().parse().ok()?;
    (pid != std::process::id() && Path::new("/proc").join(pid.to_string()).exists()).then_some(pid)
}

/// The pid of the live run that holds the reservation of `dir`, if one does (a reservation of a
/// run that ended, or of this process, is not live).
pub fn live_owner(dir: &Path) -> Option<u32> {
    live_pid_in(&dir.join(RESERVATION))
}

/// `--out DIR`: created if missing; if it exists it must be empty, or `force` empties it. A
/// symbolic link is refused (`force` would empty what it points to), and so is a directory a live
/// run holds, or one that holds a file this run reads (`reads`).
fn given_dir(dir: &Path, force: bool, reads: &[PathBuf]) -> anyhow::Result<PathBuf> {
    let bad = |msg: String| anyhow::Error::from(crate::input::InputError(format!("error: {msg}")));
    if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(bad(format!(
            "--out {} is a symbolic link; give the directory itself (a run never writes through, \
             nor empties, a link)",
            dir.display()
        )));
    }
    if let Some(pid) = live_owner(dir) {
        return Err(bad(format!(
            "--out {} is the directory of a live run (pid {pid}, in its {RESERVATION}); choose \
             another directory, with or without --force",
            dir.display()
        )));
    }
    match std::fs::read_dir(dir) {
        Ok(mut entries) => {
            if entries.next().is_some() {
                if !force {
                    return Err(bad(format!(
                        "--out {} is not empty: an earlier run's files would mix with this \
                         one's; choose another directory, or add --force to empty it first",
                        dir.display()
                    )));
                }
                let inside = std::fs::canonicalize(dir)?;
                if let Some(f) = reads
                    .iter()
                    .find(|f| std::fs::canonicalize(f).is_ok_and(|f| f.starts_with(&inside)))
                {
                    return Err(bad(format!(
                        "--force would delete {}, which this run reads; put it outside --out {}",
                        f.display(),
                        dir.display()
                    )));
                }
                for entry in std::fs::read_dir(dir)? {
                    let path = entry?.path();
                    // A link inside is removed, never followed.
                    let is_dir = std::fs::symlink_metadata(&path).is_ok_and(|m| m.is_dir());
                    let removed = if is_dir {
                        std::fs::remove_dir_all(&path)
                    } else {
                        std::fs::remove_file(&path)
                    };
                    removed
                        .with_context(|| format!("--force: cannot remove {}", path.display()))?;
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create run directory {}", dir.display()))?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            return Err(bad(format!("--out {} is not a directory", dir.display())));
        }
        Err(e) => {
            return Err(anyhow::Error::from(e)
                .context(format!("cannot read run directory {}", dir.display())));
        }
    }
    Ok(dir.to_path_buf())
}

/// A new directory under `runs/`, named after the scenario and the time.
fn new_dir(scenario_name: &str, what: &str) -> anyhow::Result<PathBuf> {
    let name: String = scenario_name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let runs = PathBuf::from("runs");
    std::fs::create_dir_all(&runs).with_context(|| format!("cannot create {}", runs.display()))?;
    let base = runs.join(format!("{name}{what}-{}", utc_stamp()));
    let (mut dir, mut n) = (base.clone(), 0u64);
    loop {
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            // Taken (by an earlier run, or one starting this very second): the next suffix.
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                n += 1;
                dir = PathBuf::from(format!("{}-{n}", base.display()));
            }
            Err(e) => {
                return Err(anyhow::Error::from(e)
                    .context(format!("cannot create run directory {}", dir.display())));
            }
        }
    }
}

/// `YYYYmmdd-HHMMSS` in UTC.
fn utc_stamp() -> String {
    let secs = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Writes rows to `timeseries.csv` as they come (see [`crate::whole`]).
pub struct CsvWriter {
    out: Stream,
    line: String,
}

impl CsvWriter {
    /// Creates `dir/timeseries.csv` with its header.
    pub fn create(dir: &Path) -> anyhow::Result<Self> {
        let mut out = Stream::create(&dir.join("timeseries.csv"), Records::Lines, 1 << 13)?;
        out.write(format!("{}\n", csv_header()).as_bytes())?;
        Ok(Self {
            out,
            line: String::new(),
        })
    }

    /// Appends a row.
    pub fn write(&mut self, row: &StepRow) -> anyhow::Result<()> {
        csv_line(row, &mut self.line);
        self.out.write(self.line.as_bytes())
    }

    /// Flushes the file and gives it its name.
    pub fn finish(self) -> anyhow::Result<()> {
        self.out.finish()
    }

    /// Leaves the file unfinished, ending on a whole record (another output failed).
    pub fn abandon(self) {
        self.out.abandon();
    }
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    crate::whole::write(path, (text + "\n").as_bytes())
}

/// The printed table of a run's metrics.
pub fn metrics_table(m: &Metrics) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "{:<34} {:>12} {:>12}  unit", "quantity", "RMS", "peak");
    let mut row = |name: String, rms: f64, peak: Option<f64>, unit: &str| {
        let peak = peak.map_or(String::from("-"), |p| format!("{p:.5}"));
        let _ = writeln!(t, "{name:<34} {rms:>12.5} {peak:>12}  {unit}");
    };
    row(
        "body heave acceleration".into(),
        m.heave_acc_rms,
        Some(m.heave_acc_peak),
        "m/s^2",
    );
    row(
        "body pitch acceleration".into(),
        m.pitch_acc_rms,
        Some(m.pitch_acc_peak),
        "rad/s^2",
    );
    row(
        "body roll acceleration".into(),
        m.roll_acc_rms,
        Some(m.roll_acc_peak),
        "rad/s^2",
    );
    for c in Corner::ALL {
        let i = c.index();
        row(
            format!("deflection {c}"),
            m.deflection_rms[i] * 1000.0,
            Some(m.deflection_peak[i] * 1000.0),
            "mm",
        );
    }
    for c in Corner::ALL {
        let i = c.index();
        row(
            format!("dynamic tyre load {c}"),
            m.tyre_load_rms[i],
            Some(m.tyre_load_peak[i]),
            "N",
        );
    }
    row(
        "heave acc. ISO 2631-1 Wk".into(),
        m.heave_acc_wk_rms,
        None,
        "m/s^2",
    );
    row(
        "heave acc. VDV (Wk)".into(),
        m.heave_acc_vdv,
        None,
        "m/s^1.75",
    );
    for c in Corner::ALL {
        let i = c.index();
        row(format!("actuator current {c}"), m.current_rms[i], None, "A");
        row(format!("actuator force {c}"), m.force_rms[i], None, "N");
    }
    let sat: Vec<String> = m
        .saturated_fraction
        .iter()
        .map(|f| format!("{:.1}%", f * 100.0))
        .collect();
    let lift: Vec<String> = m.lift_off_s.iter().map(|s| format!("{:.3}", s)).collect();
    let _ = writeln!(
        t,
        "{:<34} {}",
        "time at current limit FL FR RL RR",
        sat.join(" ")
    );
    let _ = writeln!(
        t,
        "{:<34} {:.2} J drawn, {:.2} J regenerated",
        "actuator energy (all corners)", m.energy_drawn_j, m.energy_regenerated_j
    );
    let _ = writeln!(
        t,
        "{:<34} {:.2} J copper loss, {:.2} J mechanical work",
        "", m.copper_loss_j, m.mechanical_work_j
    );
    let _ = writeln!(
        t,
        "{:<34} {} s",
        "tyre lift-off FL FR RL RR",
        lift.join(" ")
    );
    t
}

/// The printed block of a run's faults, scheduled and injected by hand: what, at which time it
/// was injected, detected, handled, ended and recovered, how it was handled; then the body's
/// metrics before the first fault and from it on. Empty for a run without a fault.
pub fn faults_table(
    faults: &[emsus_types::faults::FaultRecord],
    dt_s: f64,
    before: Option<&Metrics>,
    after: Option<&Metrics>,
) -> String {
    let mut t = String::new();
    if faults.is_empty() {
        return t;
    }
    let at = |k: Option<u64>| k.map_or(String::from("-"), |k| format!("{:.3} s", k as f64 * dt_s));
    let _ = writeln!(
        t,
        "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9}  handling",
        "fault", "injected", "detected", "handled", "ended", "recovered"
    );
    for f in faults {
        let what = format!(
            "{} {} {}{}",
            f.index,
            f.target,
            f.kind,
            if f.manual { " (by hand)" } else { "" }
        );
        let _ = writeln!(
            t,
            "{what:<34} {:>9} {:>9} {:>9} {:>9} {:>9}  {}",
            at(Some(f.injected_step)),
            at(f.detected_step),
            at(f.handled_step),
            at(f.ended_step),
            at(f.recovered_step),
            if f.handling.is_empty() {
                "-"
            } else {
                &f.handling
            }
        );
    }
    let (Some(b), Some(a)) = (before, after) else {
        return t;
    };
    let first = faults.iter().map(|f| f.injected_step).min().unwrap_or(0);
    let _ = writeln!(
        t,
        "{:<34} {:>12} {:>12}  unit (two stretches of the road, not a comparison)",
        format!("RMS before / from {}", at(Some(first))),
        "before",
        "after"
    );
    let mut row = |name: String, b: f64, a: f64, unit: &str| {
        let _ = writeln!(t, "{name:<34} {b:>12.5} {a:>12.5}  {unit}");
    };
    row(
        "body heave acceleration".into(),
        b.heave_acc_rms,
        a.heave_acc_rms,
        "m/s^2",
    );
    row(
        "body pitch acceleration".into(),
        b.pitch_acc_rms,
        a.pitch_acc_rms,
        "rad/s^2",
    );
    row(
        "body roll acceleration".into(),
        b.roll_acc_rms,
        a.roll_acc_rms,
        "rad/s^2",
    );
    for c in Corner::ALL {
        let i = c.index();
        row(
            format!("deflection {c}"),
            b.deflection_rms[i] * 1000.0,
            a.deflection_rms[i] * 1000.0,
            "mm",
        );
    }
    for c in Corner::ALL {
        let i = c.index();
        row(
            format!("actuator current {c}"),
            b.current_rms[i],
            a.current_rms[i],
            "A",
        );
    }
    t
}
