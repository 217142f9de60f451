//! The Rerun logger through the real binary: the logger role records every run to
//! `recording.rrd`, which decodes to exactly the run's `timeseries.csv`, opens in the real Rerun
//! CLI, and survives Ctrl-C and a logger that dies.

mod support;

use std::path::{Path, PathBuf};
use std::time::Duration;

use support::{DEADLINE, emsus, path_arg, read_csv, summary};

/// The series written as `csv` in timeseries.csv.
fn by_csv(csv: &str) -> emsus_logger::Series {
    emsus_logger::series()
        .into_iter()
        .find(|s| s.csv == csv)
        .unwrap_or_else(|| panic!("no series for {csv}"))
}

fn run_ok(args: &[&str]) {
    let run = emsus(args, DEADLINE);
    assert_eq!(
        run.code,
        Some(0),
        "{args:?}\nstdout:\n{}\nstderr:\n{}",
        run.stdout,
        run.stderr
    );
}

/// A multi-process run of the speed bump with `timeseries.csv`, in `dir`.
fn bump_run_with_csv(dir: &Path) {
    run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--csv",
        "--out",
        path_arg(dir),
    ]);
}

/// Every recorded series equals its `timeseries.csv` column, one value per step, exactly.
fn assert_recording_equals_csv(dir: &Path) -> emsus_logger::Recording {
    let csv = read_csv(&dir.join("timeseries.csv"));
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert!(rec.closed, "a finished recording is whole");
    for s in emsus_logger::series() {
        let got = rec
            .series("", &s)
            .unwrap_or_else(|| panic!("{} missing; have {:?}", s.entity, rec.scalars.keys()));
        let want = &csv.columns[&s.csv];
        assert_eq!(got.len(), csv.rows, "{}: one value per step", s.name);
        for (i, ((step, v), w)) in got.iter().zip(want).enumerate() {
            assert_eq!(*step, i as i64, "{}: steps in order", s.name);
            assert_eq!(
                v.to_bits(),
                w.to_bits(),
                "{} step {i}: {v} against {w} in the CSV",
                s.name
            );
        }
    }
    rec
}

/// The car in 3D under `prefix` (`""` or `"active/"`) is drawn every `every` steps from the run's
/// own values: each wheel `exaggeration` times its height (the body corner's from heave, pitch and
/// roll, less the deflection) above the drawn radius, each force arrow in proportion to the force
/// and coloured by its sign. Returns the steps drawn.
fn assert_car_follows_csv(
    rec: &emsus_logger::Recording,
    csv: &support::Csv,
    prefix: &str,
    every: usize,
    exaggeration: f64,
) -> usize {
    use emsus_logger::scene::{FORCE_DOWN, FORCE_UP, WHEEL_RADIUS_M};
    let v = emsus_types::scenario::VehicleParams::default();
    let wheels = &rec.shapes[&format!("{prefix}car/wheels")];
    let arrows = &rec.shapes[&format!("{prefix}car/force")];
    let arrow_colours = &rec.colours[&format!("{prefix}car/force")];
    let steps: Vec<i64> = wheels.iter().map(|(k, _)| *k).collect();
    let want: Vec<i64> = (0..csv.rows as i64).step_by(every).collect();
    assert_eq!(steps, want, "{prefix}: drawn every {every} steps");
    let col = |name: &str, k: usize| csv.columns[name][k];
    let corners = ["fl", "fr", "rl", "rr"];
    let mut per_newton = Vec::new();
    for (((k, centres), (_, vectors)), (_, colours)) in wheels.iter().zip(arrows).zip(arrow_colours)
    {
        let k = *k as usize;
        for (i, c) in corners.iter().enumerate() {
            let lever = if i < 2 {
                -v.cg_to_front_m
            } else {
                v.cg_to_rear_m
            };
            let half = if i < 2 {
                v.half_track_front_m
            } else {
                v.half_track_rear_m
            };
            let y = if i % 2 == 0 { half } else { -half };
            let corner = col("heave", k) + lever * col("pitch", k) + y * col("roll", k);
            let wheel = corner - col(&format!("defl_{c}"), k);
            let z = f64::from(centres[i][2]);
            let expected = WHEEL_RADIUS_M + exaggeration * wheel;
            assert!(
                (z - expected).abs() < 1e-5,
                "{prefix} {c} step {k}: wheel at {z}, not {expected}"
            );
            let force = col(&format!("force_{c}"), k);
            let [r, g, b] = if force < 0.0 { FORCE_DOWN } else { FORCE_UP };
            let rgba = u32::from_be_bytes([r, g, b, 255]);
            assert_eq!(colours[i], rgba, "{prefix} {c} step {k}: force {force}");
            if force.abs() > 1.0 {
                per_newton.push(f64::from(vectors[i][2]) / force);
            }
        }
    }
    // One scale for every arrow: the force at the current limit is the same at every corner.
    if let (Some(lo), Some(hi)) = (
        per_newton.iter().copied().reduce(f64::min),
        per_newton.iter().copied().reduce(f64::max),
    ) {
        assert!(lo > 0.0 && (hi - lo) / hi < 1e-3, "{lo} .. {hi}");
    }
    steps.len()
}

#[test]
fn the_recording_of_a_multi_process_run_equals_its_csv() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("mp");
    bump_run_with_csv(&dir);
    let rec = assert_recording_equals_csv(&dir);
    let s = summary(&dir);
    let r = &s["recording"];
    assert_eq!(r["complete"], true, "{s}");
    assert_eq!(r["frames"], 5001, "{s}");
    assert_eq!(r["dropped"], 0, "{s}");
    assert!(rec.has_blueprint, "the default layout is in the file");
    // Every time-series panel has its legend setting (hidden: the key panel says the colours).
    let legends = |r: &emsus_logger::Recording| {
        r.blueprint_entities
            .iter()
            .filter(|e| e.ends_with("/PlotLegend"))
            .count()
    };
    let views = |comparing: bool| -> usize {
        emsus_logger::series::PANELS
            .iter()
            .map(|p| p.views(comparing))
            .sum()
    };
    assert_eq!(legends(&rec), views(false));
    assert!(
        rec.blueprint_entities
            .iter()
            .any(|e| e.starts_with("view/"))
    );
    assert_eq!(rec.properties["scenario"], "speed-bump");
    assert_eq!(rec.properties["seed"], s["seed"].to_string());
    assert_eq!(rec.properties["emsus_version"], env!("CARGO_PKG_VERSION"));
    let events: Vec<&str> = rec.events["events"]
        .iter()
        .map(|(_, t)| t.as_str())
        .collect();
    assert_eq!(events.first(), Some(&"run started"), "{events:?}");
    // Roles report done as they finish; the logger records those it has seen by its last step.
    assert!(
        events.iter().any(|e| e.ends_with("done at step 5000")),
        "{events:?}"
    );
    assert_eq!(
        events.last(),
        Some(&"run finished: 5001 steps recorded"),
        "{events:?}"
    );

    // The in-process runner records the same series.
    let ip = tmp.path().join("ip");
    run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--in-process",
        "--csv",
        "--out",
        path_arg(&ip),
    ]);
    let ip_rec = assert_recording_equals_csv(&ip);
    assert_eq!(ip_rec.scalars, rec.scalars);

    // The car in 3D, by the logger role and by the in-process recorder alike, at the default
    // rate and scale, with arrows that push in both directions over the bump.
    let csv = read_csv(&dir.join("timeseries.csv"));
    let view = emsus_types::scenario::ViewParams::default();
    let every = view.every_steps as usize;
    assert_eq!(
        assert_car_follows_csv(&rec, &csv, "", every, view.exaggeration),
        5000 / every + 1
    );
    assert_eq!(ip_rec.shapes, rec.shapes);
    assert_eq!(ip_rec.colours, rec.colours);
    let colours: std::collections::BTreeSet<u32> = rec.colours["car/force"]
        .iter()
        .flat_map(|(_, c)| c.iter().copied())
        .collect();
    assert_eq!(colours.len(), 2, "{colours:x?}");
}

#[test]
fn the_3d_view_is_drawn_at_the_rate_and_scale_of_the_scenarios_view_section() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--in-process",
        "--csv",
        "--set",
        "duration_s=1",
        "--set",
        "view.every_steps=25",
        "--set",
        "view.exaggeration=2",
        "--out",
        path_arg(&dir),
    ]);
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    let csv = read_csv(&dir.join("timeseries.csv"));
    assert_eq!(assert_car_follows_csv(&rec, &csv, "", 25, 2.0), 41);
    for part in ["body", "wheels", "force"] {
        assert_eq!(rec.shapes[&format!("car/{part}")].len(), 41, "{part}");
    }
    // Turned off, the recording has no car and its series are unchanged.
    let off = tmp.path().join("off");
    run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--in-process",
        "--set",
        "duration_s=1",
        "--set",
        "view.car=false",
        "--out",
        path_arg(&off),
    ]);
    let off_rec = emsus_logger::read(&off.join("recording.rrd")).expect("recording decodes");
    assert!(off_rec.shapes.is_empty(), "{:?}", off_rec.shapes.keys());
    assert_eq!(off_rec.scalars, rec.scalars);
    // A bad value names its key.
    let bad = emsus(
        &[
            "run",
            "scenarios/speed-bump.toml",
            "--in-process",
            "--set",
            "view.every_steps=0",
            "--out",
            path_arg(&tmp.path().join("bad")),
        ],
        DEADLINE,
    );
    assert_ne!(bad.code, Some(0));
    assert!(bad.stderr.contains("view.every_steps"), "{}", bad.stderr);
}

#[test]
fn no_record_writes_no_recording_and_starts_no_logger() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--set",
        "duration_s=0.5",
        "--no-record",
        "--out",
        path_arg(&dir),
    ]);
    assert!(!dir.join("recording.rrd").exists());
    assert!(!dir.join("logs/logger.log").exists());
    assert!(summary(&dir)["recording"].is_null());
}

/// The real Rerun CLI: `EMSUS_RERUN` if set, else the pinned one that `tools/rerun-cli.sh`
/// installs into a cached virtual environment. With `EMSUS_REQUIRE_RERUN=1` (CI) a CLI that cannot
/// be had fails the test instead of skipping it.
fn rerun_cli() -> Option<PathBuf> {
    support::tool(
        "EMSUS_RERUN",
        "rerun-cli.sh",
        &["--version"],
        "EMSUS_REQUIRE_RERUN",
        "Rerun CLI (rerun-sdk==0.36.3)",
    )
}

#[test]
fn the_rerun_cli_verifies_the_recordings_of_both_shipped_scenarios() {
    let Some(cli) = rerun_cli() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    for scenario in ["c-grade-road", "speed-bump"] {
        let dir = tmp.path().join(scenario);
        let file = format!("scenarios/{scenario}.toml");
        run_ok(&["run", &file, "--out", path_arg(&dir)]);
        let rrd = dir.join("recording.rrd");
        let out = std::process::Command::new(&cli)
            .args(["rrd", "verify"])
            .arg(&rrd)
            .output()
            .expect("run rerun rrd verify");
        let said = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        // It exits 0 on a file it cannot read at all, so its count is checked too.
        assert!(
            out.status.success() && said.contains("1 file verified without error"),
            "rerun rrd verify {}:\n{}\n{}",
            rrd.display(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // The README's way to read a recording from Python gives the CSV's numbers.
    let dir = tmp.path().join("py");
    bump_run_with_csv(&dir);
    let python = cli.with_file_name("python");
    let out = std::process::Command::new(&python)
        .arg(support::root().join("tools/read_recording.py"))
        .arg(dir.join("recording.rrd"))
        .arg("/deflection")
        .output()
        .expect("run tools/read_recording.py");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = read_csv(&dir.join("timeseries.csv"));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), csv.rows);
    for (k, line) in lines.iter().enumerate() {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().expect("number"))
            .collect();
        assert_eq!(v[0], k as f64, "{line}");
        for (i, c) in ["defl_fl", "defl_fr", "defl_rl", "defl_rr"]
            .iter()
            .enumerate()
        {
            assert_eq!(
                v[i + 1].to_bits(),
                csv.columns[*c][k].to_bits(),
                "{c} step {k}"
            );
        }
    }
}

#[test]
fn an_interrupted_run_has_a_whole_recording_of_every_collected_step() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, _) = support::stepping(&["scenarios/c-grade-road.toml", "--csv"], &dir);
    support::signal(run.pid, "INT");
    assert_eq!(
        run.wait_exit(Duration::from_secs(15)),
        Some(130),
        "{}",
        run.seen.join("\n")
    );
    let rows = read_csv(&dir.join("timeseries.csv")).rows;
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert!(rec.closed, "the logger closed its file");
    let heave = rec.series("", &by_csv("heave_acc")).expect("heave");
    // The rows and the frames end at the same step: the last the roles completed (a paced
    // logger may drop a frame that finds its writer busy, and counts it).
    let dropped = summary(&dir)["recording"]["dropped"]
        .as_u64()
        .expect("dropped") as usize;
    assert_eq!(
        heave.len() + dropped,
        rows,
        "{} recorded, {dropped} dropped, {rows} collected",
        heave.len()
    );
    let last = rec.events["events"].last().expect("events");
    assert!(last.1.starts_with("run stopped after step"), "{last:?}");
    // The summary says what the file holds.
    let s = summary(&dir);
    assert_eq!(s["recording"]["closed"], true, "{s}");
    assert_eq!(s["recording"]["complete"], true, "{s}");
    assert_eq!(s["recording"]["frames"], heave.len() as u64, "{s}");
}

#[test]
fn a_logger_that_dies_is_reported_and_the_run_goes_on_with_a_decodable_partial_file() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let rrd = dir.join("recording.rrd");
    let (mut run, _) = support::stepping(
        &[
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=4",
            "--csv",
        ],
        &dir,
    );
    // Some batches of series are on disk: kill the logger in the middle of the run.
    support::wait_until(Duration::from_secs(10), "recorded series on disk", || {
        emsus_logger::read(&rrd).is_ok_and(|r| {
            r.series("", &by_csv("heave_acc"))
                .is_some_and(|v| v.len() >= emsus_logger::recorder::BATCH_ROWS)
        })
    });
    let logger = support::child_pid(run.pid, &["role", "logger"]).expect("logger process");
    support::signal(&logger, "9");
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    let all = run.seen.join("\n");
    assert!(all.contains("warning: the logger ended"), "{all}");
    assert_eq!(
        read_csv(&dir.join("timeseries.csv")).rows,
        4001,
        "the run went on"
    );
    let s = summary(&dir);
    assert_eq!(s["recording"]["logger_died"], true, "{s}");
    assert_eq!(s["recording"]["complete"], false, "{s}");
    let rec = emsus_logger::read(&rrd).expect("the partial recording decodes");
    let n = rec.series("", &by_csv("heave_acc")).expect("heave").len();
    assert!(
        n > 0 && n < 4001,
        "{n} steps recorded before the logger died"
    );
    assert_eq!(s["recording"]["frames"], n as u64, "{s}");
    assert_eq!(s["recording"]["closed"], false, "{s}");
    assert!(!rec.closed, "a killed logger writes no footer");
}

#[test]
fn compare_records_the_passive_and_the_active_car_side_by_side() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("cmp");
    run_ok(&[
        "compare",
        "scenarios/speed-bump.toml",
        "--out",
        path_arg(&dir),
    ]);
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    for s in emsus_logger::series() {
        for run in ["passive", "active"] {
            let n = rec.series(run, &s).map(|v| v.len());
            assert_eq!(n, Some(5001), "{run} {}", s.name);
        }
    }
    // The same road under both cars; only the active one pushes.
    let road = by_csv("road_fl");
    assert_eq!(rec.series("passive", &road), rec.series("active", &road));
    let peak = |run: &str| {
        rec.series(run, &by_csv("force_fl"))
            .expect("force")
            .iter()
            .map(|(_, f)| f.abs())
            .fold(0.0, f64::max)
    };
    assert_eq!(peak("passive"), 0.0);
    assert!(peak("active") > 10.0);
    assert!(rec.has_blueprint);
    // A legend setting for each time-series panel: the per-corner ones split front and rear.
    let views: usize = emsus_logger::series::PANELS
        .iter()
        .map(|p| p.views(true))
        .sum();
    let legends = rec
        .blueprint_entities
        .iter()
        .filter(|e| e.ends_with("/PlotLegend"))
        .count();
    assert_eq!(legends, views);
    // The frequency picture is in the recording, and the seed's result in its event log.
    assert!(
        rec.images.contains(emsus_logger::SPECTRA),
        "{:?}",
        rec.images
    );
    // The two cars side by side over the same road, at the default rate.
    let body = |run: &str| rec.shapes[&format!("{run}/car/body")].clone();
    let (passive, active) = (body("passive"), body("active"));
    let poses = 5000 / emsus_types::scenario::ViewParams::default().every_steps as usize + 1;
    assert_eq!(passive.len(), poses);
    assert_eq!(active.len(), poses);
    assert!(
        passive
            .iter()
            .zip(&active)
            .all(|((a, p), (b, q))| { a == b && (q[0][1] - p[0][1]) > 1.5 })
    );
    let events = rec.events.get("active/events").expect("events");
    assert!(
        events
            .iter()
            .any(|(_, t)| t.starts_with("seed ") && t.contains(": body acceleration RMS")),
        "{events:?}"
    );
}

#[test]
fn viewer_without_a_rerun_viewer_warns_and_still_records_the_file() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    // No `rerun` on this PATH: the logger cannot spawn a viewer.
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_emsus"))
        .args([
            "run",
            "scenarios/speed-bump.toml",
            "--set",
            "duration_s=0.5",
            "--viewer",
            "--out",
            path_arg(&dir),
        ])
        .current_dir(support::root())
        .env("PATH", "/usr/bin:/bin")
        .output()
        .expect("run emsus");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let log = std::fs::read_to_string(dir.join("logs/logger.log")).expect("logger log");
    assert!(log.contains("no Rerun viewer"), "{log}");
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert_eq!(
        rec.series("", &by_csv("heave_acc")).map(|v| v.len()),
        Some(501)
    );
}
