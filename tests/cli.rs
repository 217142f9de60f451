//! Whole-program tests: the real `emsus` binary on the shipped scenarios and on bad input.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use support::{DEADLINE, emsus, path_arg, read_csv, root, summary, toml_files};

#[test]
fn c_grade_road_run_writes_summary_csv_and_table() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--csv",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    for row in [
        "body heave acceleration",
        "deflection RR",
        "dynamic tyre load FL",
        "ISO 2631-1 Wk",
    ] {
        assert!(
            run.stdout.contains(row),
            "table lacks `{row}`:\n{}",
            run.stdout
        );
    }
    let s = summary(&out);
    assert_eq!(s["steps"], 5000);
    assert_eq!(s["scenario"], "c-grade-road");
    assert_eq!(s["controller"], "fuzzy-pid");
    assert!(s["wall_s"].as_f64().expect("wall_s") > 0.0);
    assert!(s["steps_per_s"].as_f64().expect("steps_per_s") > 0.0);
    let m = &s["metrics"];
    for key in ["heave_acc_rms", "pitch_acc_rms", "roll_acc_rms"] {
        let v = m[key].as_f64().unwrap_or_else(|| panic!("{key}"));
        assert!(v.is_finite() && v > 0.0, "{key} = {v}");
    }
    for key in ["deflection_rms", "tyre_load_rms"] {
        let a = m[key].as_array().unwrap_or_else(|| panic!("{key}"));
        assert_eq!(a.len(), 4, "{key}");
        assert!(
            a.iter().all(|v| v.as_f64().is_some_and(|x| x > 0.0)),
            "{key}: {a:?}"
        );
    }
    let csv = read_csv(&out.join("timeseries.csv"));
    assert_eq!(csv.rows, 5001, "one row per t_k, k = 0 ..= 5000");
    for col in [
        "t",
        "heave_acc",
        "defl_fl",
        "tyre_rr",
        "current_fl",
        "force_rr",
        "road_rl",
    ] {
        assert!(csv.columns.contains_key(col), "missing column {col}");
    }
    // The metrics are those of the rows written.
    let heave = &csv.columns["heave_acc"];
    let rms = (heave.iter().map(|x| x * x).sum::<f64>() / heave.len() as f64).sqrt();
    let reported = m["heave_acc_rms"].as_f64().expect("number");
    assert!(
        (rms - reported).abs() < 1e-12 * reported.max(1.0),
        "{rms} vs {reported}"
    );
    // The actuator obeys its limit and the road is the class-C road.
    assert!(
        csv.columns["current_fl"]
            .iter()
            .all(|i| i.abs() <= 1.8 + 1e-12)
    );
    let road = &csv.columns["road_fl"];
    let road_rms = (road.iter().map(|x| x * x).sum::<f64>() / road.len() as f64).sqrt();
    assert!(road_rms > 0.003 && road_rms < 0.05, "road rms {road_rms} m");
    assert!(out.join("emsus.log").is_file());
}

#[test]
fn the_same_scenario_and_seed_give_byte_identical_outputs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut files = Vec::new();
    for name in ["a", "b"] {
        let out = tmp.path().join(name);
        let run = emsus(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--set",
                "duration_s=1",
                "--csv",
                "--out",
                path_arg(&out),
            ],
            DEADLINE,
        );
        assert_eq!(run.code, Some(0), "{}", run.stderr);
        files.push(std::fs::read(out.join("timeseries.csv")).expect("csv"));
    }
    assert_eq!(files[0], files[1]);
    let other = tmp.path().join("seed");
    let run = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=1",
            "--seed",
            "99",
            "--csv",
            "--out",
            path_arg(&other),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    assert_ne!(
        files[0],
        std::fs::read(other.join("timeseries.csv")).expect("csv"),
        "--seed changes the road"
    );
}

#[test]
fn active_control_reduces_body_acceleration_against_passive() {
    // Skyhook through the real runner: with the actuator's sign wrong (force on the wheel only, or
    // on both masses as in the paper's equations) this would not hold.
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut rms = Vec::new();
    for kind in ["passive", "skyhook"] {
        let out = tmp.path().join(kind);
        let run = emsus(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--controller",
                kind,
                "--out",
                path_arg(&out),
            ],
            DEADLINE,
        );
        assert_eq!(run.code, Some(0), "{}", run.stderr);
        rms.push(
            summary(&out)["metrics"]["heave_acc_rms"]
                .as_f64()
                .expect("number"),
        );
    }
    assert!(
        rms[1] < 0.9 * rms[0],
        "skyhook {} vs passive {} m/s^2",
        rms[1],
        rms[0]
    );
}

#[test]
fn every_shipped_scenario_validates() {
    let files: Vec<PathBuf> = ["scenarios", "scenarios/examples"]
        .into_iter()
        .flat_map(toml_files)
        .collect();
    assert!(files.len() >= 5, "{files:?}");
    for f in files {
        let run = emsus(&["validate", path_arg(&f)], DEADLINE);
        assert_eq!(run.code, Some(0), "{}: {}", f.display(), run.stderr);
        assert!(run.stdout.starts_with("ok: "), "{}", run.stdout);
    }
}

#[test]
fn measured_profile_example_runs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/examples/measured-profile.toml",
            "--csv",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let csv = read_csv(&out.join("timeseries.csv"));
    // The pothole is under the left track only.
    let min_left = csv.columns["road_fl"]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let min_right = csv.columns["road_fr"]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    assert!(
        min_left < -0.03 && min_right > -0.01,
        "{min_left} {min_right}"
    );
}

/// Every file of `tests/bad-scenarios/` declares what it expects in its header:
/// `# expect: FRAGMENT`, optionally `# line: N` and `# key: KEY`.
#[test]
fn bad_scenarios_are_rejected_with_file_line_and_key() {
    let files = toml_files("tests/bad-scenarios");
    assert!(files.len() >= 25, "only {} bad scenarios", files.len());
    let tmp = tempfile::tempdir().expect("temp dir");
    for file in files {
        let text = std::fs::read_to_string(&file).expect("read");
        let header = |tag: &str| {
            text.lines()
                .find_map(|l| l.strip_prefix(&format!("# {tag}: ")))
                .map(str::to_string)
        };
        let expect = header("expect").unwrap_or_else(|| "the file is empty".to_string());
        let rel = file
            .strip_prefix(root())
            .expect("inside root")
            .to_str()
            .expect("utf-8")
            .to_string();
        let out = tmp.path().join(file.file_stem().expect("stem"));
        for args in [
            vec!["validate", rel.as_str()],
            vec!["run", rel.as_str(), "--out", path_arg(&out)],
        ] {
            let run = emsus(&args, DEADLINE);
            let what = format!("{args:?}: stderr:\n{}", run.stderr);
            assert_eq!(run.code, Some(2), "{what}");
            assert!(!run.stderr.contains("panicked"), "{what}");
            assert!(run.stderr.contains(&expect), "expected `{expect}`; {what}");
            let located = match header("line") {
                Some(line) => format!("{rel}:{line}:"),
                None => rel.clone(),
            };
            assert!(
                run.stderr.contains(&located),
                "expected `{located}`; {what}"
            );
            if let Some(key) = header("key") {
                assert!(
                    run.stderr.contains(&format!("`{key}`")),
                    "expected key `{key}`; {what}"
                );
            }
        }
        assert!(
            !out.exists(),
            "{rel}: a rejected run must not create its directory"
        );
    }
}

#[test]
fn bad_command_lines_are_rejected_with_exit_code_2() {
    let cases: [(&[&str], &str); 7] = [
        (
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--controller",
                "h-infinity",
            ],
            "unknown controller `h-infinity`",
        ),
        (
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--set",
                "vehicle.body_mas_kg=1",
            ],
            "`vehicle.body_mas_kg` unknown field",
        ),
        (
            &["run", "scenarios/c-grade-road.toml", "--set", "seed"],
            "expected KEY=VALUE",
        ),
        (
            &["run", "no/such/scenario.toml"],
            "cannot read scenario file no/such/scenario.toml",
        ),
        (
            &["compare", "scenarios/c-grade-road.toml", "--seeds", "0"],
            "--seeds",
        ),
        (
            &["run", "scenarios/c-grade-road.toml", "--stall-ms", "0"],
            "--stall-ms must be a number of milliseconds greater than 0",
        ),
        (
            &["bench", "--in-process", "--repeats", "0"],
            "for '--repeats <REPEATS>'",
        ),
    ];
    for (args, fragment) in cases {
        let run = emsus(args, DEADLINE);
        assert_eq!(run.code, Some(2), "{args:?}: {}", run.stderr);
        assert!(
            run.stderr.contains(fragment),
            "{args:?}: expected `{fragment}` in {}",
            run.stderr
        );
        assert!(!run.stderr.contains("panicked"));
    }
}

/// `emsus compare` of the C road, two seeds of 2 s, into `out`.
fn compare_two_short_seeds(out: &std::path::Path, extra: &[&str]) -> support::Run {
    let mut args = vec![
        "compare",
        "scenarios/c-grade-road.toml",
        "--seeds",
        "2",
        "--set",
        "duration_s=2",
        "--out",
        path_arg(out),
    ];
    args.extend(extra);
    let run = emsus(&args, DEADLINE);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    run
}

#[test]
fn compare_reports_every_paper_quantity_with_the_papers_claims() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("cmp");
    let run = compare_two_short_seeds(&out, &[]);
    assert!(run.stdout.contains("over 2 seeds"), "{}", run.stdout);
    let cmp: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("compare.json")).expect("compare.json"),
    )
    .expect("json");
    let rows = cmp["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 13);
    assert_eq!(rows[0]["paper_change_pct"].as_f64(), Some(-59.08));
    assert!(
        rows[0]["change_pct_mean"].as_f64().expect("number") < 0.0,
        "fuzzy PID must reduce body acceleration"
    );
    assert!(out.join("compare.txt").is_file());
    // What std is, said where it is printed: the per-seed change, in points.
    let std = rows[0]["change_pct_std"].as_f64().expect("std");
    let body = run
        .stdout
        .lines()
        .find(|l| l.starts_with("body acceleration RMS"))
        .expect("body row");
    assert!(body.contains(&format!("{std:.2}")), "{body}");
    assert!(
        run.stdout
            .contains("std and min..max: of each seed's change, in percentage points"),
        "{}",
        run.stdout
    );
    // The frequency picture: 2001 rows give Welch segments of 512 samples, 257 bins to 500 Hz.
    assert!(run.stdout.contains("512 samples"), "{}", run.stdout);
    let psd = read_csv(&out.join("psd.csv"));
    assert_eq!(psd.rows, 257);
    for col in [
        "passive_heave_acc",
        "active_heave_acc",
        "ratio_heave_acc",
        "ratio_tyre_load_rr",
    ] {
        assert!(
            psd.header.iter().any(|h| h == col),
            "{col}: {:?}",
            psd.header
        );
    }
    // Around the body modes (1-2.5 Hz) the controller takes power off the body.
    let f = &psd.columns["f_hz"];
    let band = |col: &str| -> f64 {
        f.iter()
            .zip(&psd.columns[col])
            .filter(|(f, _)| (0.9..=2.5).contains(*f))
            .map(|(_, p)| p)
            .sum()
    };
    assert!(
        band("active_heave_acc") < 0.9 * band("passive_heave_acc"),
        "active {} passive {}",
        band("active_heave_acc"),
        band("passive_heave_acc")
    );
    let bands = read_csv(&out.join("bands.csv"));
    assert_eq!(bands.rows, 23);
    assert!((bands.columns["centre_hz"][0] - 0.5012).abs() < 1e-3);
    let png = std::fs::read(out.join("psd.png")).expect("psd.png");
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 20_000,
        "{} bytes",
        png.len()
    );
}

#[test]
fn the_heave_spectrum_of_a_sine_road_run_peaks_at_the_sines_frequency() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("sine");
    // 2 m waves at 20 km/h: 2.78 Hz, away from the body (about 1.2 Hz) and wheel (12 Hz) modes.
    let run = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--no-record",
            "--controller",
            "passive",
            "--set",
            "road={kind=\"sine\",amplitude_m=0.01,wavelength_m=2.0}",
            "--set",
            "duration_s=8",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let psd = read_csv(&out.join("psd.csv"));
    let (f, p) = (&psd.columns["f_hz"], &psd.columns["heave_acc"]);
    let peak = (0..p.len())
        .max_by(|&a, &b| p[a].total_cmp(&p[b]))
        .expect("bins");
    let df = f[1] - f[0];
    let sine_hz = 20.0 / 3.6 / 2.0;
    assert!(
        (f[peak] - sine_hz).abs() <= df,
        "peak at {} Hz, df {df}",
        f[peak]
    );
    // The road under the wheel too.
    let r = &psd.columns["road_fl"];
    let peak = (0..r.len())
        .max_by(|&a, &b| r[a].total_cmp(&r[b]))
        .expect("bins");
    assert!(
        (f[peak] - sine_hz).abs() <= df,
        "road peak at {} Hz",
        f[peak]
    );
}

#[test]
fn fuzzy_surface_grid_covers_the_universe() {
    let run = emsus(
        &["fuzzy-surface", "--table", "paper-c", "--step", "1"],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let rows: Vec<Vec<f64>> = run
        .stdout
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 49);
    assert!(rows.iter().all(|r| (-3.0..=3.0).contains(&r[2])));
    // At the term centres one rule fires fully: NB/NB -> PB, whose half set has centroid 8/3.
    assert_eq!(rows[0], vec![-3.0, -3.0, 2.666667]);
    // Table 8 row Z, column Z is Z.
    assert_eq!(rows[24], vec![0.0, 0.0, 0.0]);
    let bump = emsus(
        &["fuzzy-surface", "--table", "paper-bump", "--step", "1"],
        DEADLINE,
    );
    // Table 9 differs from Table 8 in row PM (e = 2) only.
    let mut differs_in_pm = 0;
    for (a, b) in run.stdout.lines().zip(bump.stdout.lines()).skip(1) {
        let e: f64 = a.split(',').next().expect("e").parse().expect("number");
        if e == 2.0 {
            differs_in_pm += usize::from(a != b);
        } else {
            assert_eq!(a, b);
        }
    }
    // PM row: `PS Z NS NM NM NM NB` (8) vs `PS Z NS NS NM NB NB` (9), columns Z and PM.
    assert_eq!(differs_in_pm, 2);
}

#[test]
fn bench_reports_in_process_steps_per_second_as_json() {
    let run = emsus(
        &["bench", "--in-process", "--json", "--repeats", "1"],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let b: serde_json::Value = serde_json::from_str(&run.stdout).expect("json");
    assert!(b["in_process_steps_per_s"].as_f64().expect("number") > 0.0);
    assert_eq!(b["steps"], 5000);
}

#[test]
fn runs_started_together_get_directories_of_their_own_and_an_existing_out_is_refused_unless_forced()
{
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = root().join("scenarios/c-grade-road.toml");
    let scenario = path_arg(&scenario).to_string();
    // Three runs at once without --out, from one working directory: three directories, each
    // holding its own run.
    let runs: Vec<_> = (1..=3)
        .map(|seed| {
            let (cwd, scenario) = (tmp.path().to_path_buf(), scenario.clone());
            std::thread::spawn(move || {
                let seed = seed.to_string();
                let args = ["run", &scenario, "--in-process", "--csv", "--no-record"];
                let mut args = args.to_vec();
                args.extend(["--seed", &seed]);
                support::emsus_in(&cwd, &args, DEADLINE)
            })
        })
        .collect();
    for r in runs {
        let r = r.join().expect("run thread");
        assert_eq!(r.code, Some(0), "{}", r.stderr);
    }
    let mut seeds = Vec::new();
    for entry in std::fs::read_dir(tmp.path().join("runs")).expect("runs/") {
        let dir = entry.expect("entry").path();
        seeds.push(summary(&dir)["seed"].as_u64().expect("seed"));
        let csv = read_csv(&dir.join("timeseries.csv"));
        assert_eq!(csv.columns["t"].len(), 5001, "{}", dir.display());
    }
    seeds.sort();
    assert_eq!(seeds, vec![1, 2, 3], "one directory per run");
    // An --out that holds files is refused, and nothing in it is touched.
    let out = tmp.path().join("out");
    std::fs::create_dir(&out).expect("out");
    std::fs::write(out.join("timeseries.csv"), "stale").expect("stale file");
    let args = [
        "run",
        "scenarios/speed-bump.toml",
        "--in-process",
        "--no-record",
    ];
    let mut refused = args.to_vec();
    refused.extend(["--out", path_arg(&out)]);
    let r = emsus(&refused, DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("is not empty") && r.stderr.contains("--force"),
        "{}",
        r.stderr
    );
    assert_eq!(
        std::fs::read_to_string(out.join("timeseries.csv")).expect("kept"),
        "stale"
    );
    // With --force it is emptied first: nothing of the earlier run survives.
    let mut forced = refused.clone();
    forced.push("--force");
    let r = emsus(&forced, DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(
        !out.join("timeseries.csv").exists(),
        "the stale CSV survived"
    );
    assert!(out.join("summary.json").exists());
}

#[test]
fn a_device_or_an_oversized_file_is_refused_as_a_scenario_or_a_profile() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let r = emsus(&["validate", "/dev/zero"], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("not a regular file"), "{}", r.stderr);
    let big = tmp.path().join("big.toml");
    std::fs::write(&big, vec![b'#'; 2 << 20]).expect("big file");
    let r = emsus(&["validate", path_arg(&big)], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("more than the"), "{}", r.stderr);
    // A profile that is a device.
    let text = std::fs::read_to_string(root().join("scenarios/examples/measured-profile.toml"))
        .expect("scenario");
    let file_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("file"))
        .expect("a file key");
    let scenario = tmp.path().join("device-profile.toml");
    std::fs::write(&scenario, text.replace(file_line, "file = \"/dev/zero\"")).expect("write");
    let r = emsus(&["validate", path_arg(&scenario)], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("road.file") && r.stderr.contains("not a regular file"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_run_beyond_what_the_machine_can_do_or_a_huge_name_is_refused_before_it_starts() {
    for (set, expect) in [
        ("duration_s=1e308", "steps of dt_s"),
        ("duration_s=1e6", "more than the 36000000"),
        ("speed_kmh=1e6", "km of road"),
    ] {
        let r = emsus(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--in-process",
                "--set",
                set,
            ],
            DEADLINE,
        );
        assert_eq!(r.code, Some(2), "{set}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{set}: {}", r.stderr);
        assert!(r.stderr.contains(expect), "{set}: {}", r.stderr);
    }
    // An hour stays possible.
    let r = emsus(
        &[
            "validate",
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=3600",
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let name = format!("name=\"{}\"", "n".repeat(5000));
    let r = emsus(
        &["validate", "scenarios/c-grade-road.toml", "--set", &name],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("at most 120 characters"), "{}", r.stderr);
}

#[test]
fn bus_only_flags_are_refused_with_in_process() {
    for extra in [vec!["--realtime"], vec!["--external", "controller:FL"]] {
        let mut args = vec!["run", "scenarios/speed-bump.toml", "--in-process"];
        args.extend(extra.iter());
        let r = emsus(&args, DEADLINE);
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        assert!(
            r.stderr.contains(extra[0])
                && r.stderr.contains("cannot be combined with --in-process"),
            "{args:?}: {}",
            r.stderr
        );
    }
}

/// Starts `emsus ARGS` and sends it `sig` once `ready` holds (its outputs are being written);
/// the exit code and the output.
fn signalled(args: &[&str], sig: &str, ready: impl FnMut() -> bool) -> (Option<i32>, String) {
    let mut run = support::spawn(args);
    support::wait_until(DEADLINE, "the run is under way", ready);
    support::signal(run.pid, sig);
    let code = run.wait_exit(Duration::from_secs(30));
    (code, run.seen.join("\n"))
}

#[test]
fn an_interrupted_in_process_run_exits_130_with_outputs_complete_up_to_its_last_step() {
    for sig in ["INT", "TERM"] {
        let tmp = tempfile::tempdir().expect("temp dir");
        let out = tmp.path().join("run");
        let csv = out.join("timeseries.csv");
        let (code, seen) = signalled(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--in-process",
                "--set",
                "duration_s=300",
                "--csv",
                "--out",
                path_arg(&out),
            ],
            sig,
            // While the run goes on its CSV is not whole: it is written as `.partial`.
            || {
                std::fs::metadata(out.join("timeseries.csv.partial"))
                    .is_ok_and(|m| m.len() > 1_000_000)
            },
        );
        assert_eq!(code, Some(130), "SIG{sig}: {seen}");
        let s = summary(&out);
        assert_eq!(s["interrupted"], true, "SIG{sig}: {s}");
        let steps = s["steps"].as_u64().expect("steps");
        assert!(steps > 0 && steps < 300_000, "SIG{sig}: {steps}");
        // Whole lines only, one per step run.
        let text = std::fs::read_to_string(&csv).expect("csv");
        assert!(text.ends_with('\n'), "SIG{sig}: the CSV ends mid-line");
        assert_eq!(read_csv(&csv).rows as u64, steps + 1, "SIG{sig}");
        let rec = emsus_logger::read(&out.join("recording.rrd")).expect("recording decodes");
        assert!(rec.closed, "SIG{sig}: the recording was closed");
        assert_eq!(rec.frames(), steps + 1, "SIG{sig}");
        assert_eq!(s["recording"]["frames"], steps + 1, "SIG{sig}: {s}");
        assert_eq!(s["recording"]["complete"], true, "SIG{sig}: {s}");
        let last = rec.events["events"].last().expect("events");
        assert!(last.1.starts_with("run stopped after step"), "{last:?}");
    }
}

/// Whether process `pid` has used `ticks` clock ticks of CPU (it is doing its work).
fn has_worked(pid: u32, ticks: u64) -> bool {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // After the command's name in parentheses (field 2) come the state (field 3) and the rest:
    // utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let field = |n: usize| {
        f.get(n - 3)
            .and_then(|x| x.parse::<u64>().ok())
            .unwrap_or(0)
    };
    field(14) + field(15) >= ticks
}

#[test]
fn an_interrupted_bench_exits_130_without_a_table_of_runs_that_did_not_happen() {
    for extra in [&["--in-process", "--repeats", "100000"][..], &[][..]] {
        let mut args = vec!["bench"];
        args.extend_from_slice(extra);
        let mut run = support::spawn(&args);
        let pid = run.pid;
        support::wait_until(DEADLINE, "the bench is under way", || has_worked(pid, 30));
        support::signal(pid, "INT");
        let code = run.wait_exit(Duration::from_secs(60));
        let seen = run.seen.join("\n");
        assert_eq!(code, Some(130), "{args:?}: {seen}");
        assert!(
            !seen.contains("steps/s"),
            "{args:?}: a table after an interruption: {seen}"
        );
    }
}

#[test]
fn an_interrupted_tune_exits_130_keeping_its_history_and_the_best_found() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("tune");
    let mut run = support::spawn(&[
        "tune",
        "scenarios/c-grade-road.toml",
        "--controller",
        "fuzzy-pid",
        "--params",
        "kp,ki,kd,e_scale,ec_scale",
        "--seeds",
        "1..=20",
        "--test-seeds",
        "21..=21",
        "--iterations",
        "100000",
        "--set",
        "duration_s=5",
        "--out",
        path_arg(&out),
    ]);
    let pid = run.pid;
    support::wait_until(DEADLINE, "the search is under way", || has_worked(pid, 100));
    support::signal(pid, "INT");
    let code = run.wait_exit(Duration::from_secs(60));
    let seen = run.seen.join("\n");
    assert_eq!(code, Some(130), "{seen}");
    let history = std::fs::read_to_string(out.join("history.csv")).expect("history.csv kept");
    assert!(history.lines().count() >= 2, "{history}");
    let tuned = out.join("tuned.toml");
    let r = emsus(&["validate", path_arg(&tuned)], DEADLINE);
    assert_eq!(
        r.code,
        Some(0),
        "the best so far does not validate: {}",
        r.stderr
    );
}

#[test]
fn an_interrupted_compare_exits_130_with_the_pairs_it_finished_and_a_closed_recording() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("cmp");
    let rrd = out.join("recording.rrd");
    let (code, seen) = signalled(
        &[
            "compare",
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=200",
            "--seeds",
            "3",
            "--out",
            path_arg(&out),
        ],
        "INT",
        || std::fs::metadata(&rrd).is_ok_and(|m| m.len() > 500_000),
    );
    assert_eq!(code, Some(130), "{seen}");
    let cmp: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("compare.json")).expect("compare.json"),
    )
    .expect("JSON");
    assert_eq!(cmp["interrupted"], true, "{cmp}");
    assert!(cmp["seeds"].as_array().expect("seeds").len() < 3, "{cmp}");
    assert!(
        std::fs::read_to_string(out.join("compare.txt"))
            .expect("compare.txt")
            .contains("interrupted")
    );
    let rec = emsus_logger::read(&rrd).expect("recording decodes");
    assert!(rec.closed, "the recording was closed");
    assert!(rec.frames() > 0);
}

#[test]
fn a_bad_override_is_named_instead_of_a_line_of_the_file() {
    for (set, key) in [
        ("duration_s=-1", "duration_s"),
        ("road.class=Z", "road.class"),
        ("road.harmonics=1000000", "road.harmonics"),
    ] {
        let r = emsus(
            &["validate", "scenarios/c-grade-road.toml", "--set", set],
            DEADLINE,
        );
        assert_eq!(r.code, Some(2), "{set}: {}", r.stderr);
        let says = format!("error: --set {set} (over scenarios/c-grade-road.toml): `{key}`");
        assert!(r.stderr.contains(&says), "{set}: {}", r.stderr);
        assert!(
            !r.stderr.contains("c-grade-road.toml:"),
            "{set}: {}",
            r.stderr
        );
    }
}

#[test]
fn a_profile_with_heights_beyond_a_road_surface_is_refused_naming_its_line() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let csv = tmp.path().join("huge.csv");
    std::fs::write(
        &csv,
        "distance_m,left_m,right_m\n0,0,0\n1000,1e300,0\n2000,0,0\n",
    )
    .expect("profile");
    let set = format!("road.file={}", path_arg(&csv));
    let r = emsus(
        &[
            "run",
            "scenarios/examples/measured-profile.toml",
            "--in-process",
            "--set",
            &set,
            "--out",
            path_arg(&tmp.path().join("run")),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("line 3: left_m = 1e300 m is beyond +-10 m"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_full_disk_fails_the_run_naming_the_file_it_could_not_write() {
    // A 64 KiB tmpfs as the run directory (CI runs as root, which may mount one).
    let tmp = tempfile::tempdir().expect("temp dir");
    let mnt = tmp.path().join("full");
    std::fs::create_dir(&mnt).expect("mount point");
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs", path_arg(&mnt)])
        .status()
        .expect("mount");
    assert!(
        mounted.success(),
        "cannot mount a tmpfs: run the tests as root"
    );
    for runner in ["--in-process", "--no-pin"] {
        let out = mnt.join(runner.trim_start_matches('-'));
        let r = emsus(
            &[
                "run",
                "scenarios/speed-bump.toml",
                runner,
                "--csv",
                "--out",
                path_arg(&out),
            ],
            DEADLINE,
        );
        assert_eq!(r.code, Some(1), "{runner}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{runner}: {}", r.stderr);
        let named = r.stderr.lines().any(|l| {
            l.starts_with("error:")
                && l.contains("No space left on device")
                && l.contains(path_arg(&out))
        });
        assert!(named, "{runner}: {}", r.stderr);
        let _ = std::fs::remove_dir_all(&out);
    }
    let _ = std::process::Command::new("umount").arg(&mnt).status();
}

#[test]
fn layout_json_lists_every_sample_type_with_its_fields_and_the_protocol() {
    let r = emsus(&["layout", "--json"], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON");
    let types = doc["types"].as_array().expect("a list of types");
    let find = |rust: &str| {
        types
            .iter()
            .find(|t| t["rust"] == rust)
            .unwrap_or_else(|| panic!("{rust} missing"))
    };
    let control = find("Control");
    assert_eq!(control["type_name"], "emsus.Control.v2");
    assert_eq!(control["size"], 48);
    assert_eq!(control["align"], 8);
    let hash = control["fields"]
        .as_array()
        .expect("fields")
        .iter()
        .find(|f| f["name"] == "scenario_hash")
        .expect("scenario_hash");
    assert_eq!((&hash["offset"], &hash["ty"]), (&32.into(), &"u64".into()));
    let state = find("PlantState");
    let corners = &state["fields"][8];
    assert_eq!(corners["name"], "corners");
    assert_eq!(corners["ty"], "[PlantCorner; 4]");
    assert_eq!(
        corners["size"],
        find("PlantCorner")["size"].as_u64().expect("size") * 4
    );
    // The protocol a role in another language needs, beside the layouts.
    let p = &doc["protocol"];
    assert_eq!(
        p["services"]["current_command"]["name"],
        "emsus/current-command/{corner}"
    );
    assert_eq!(p["services"]["plant_state"]["name"], "emsus/plant-state");
    assert_eq!(p["progress_prefix"], "emsus/progress/");
    assert_eq!(p["control_commands"]["refuse"], 3);
    assert_eq!(p["replay"]["record_bytes"], 168);
    assert_eq!(p["corners"], serde_json::json!(["FL", "FR", "RL", "RR"]));
}

#[test]
fn a_compare_report_is_one_page_that_a_real_browser_renders_with_its_table_and_plot() {
    let Some(chromium) = support::tool(
        "EMSUS_CHROMIUM",
        "chromium.sh",
        &["--headless", "--no-sandbox", "--version"],
        "EMSUS_REQUIRE_CHROMIUM",
        "headless Chromium",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("cmp");
    compare_two_short_seeds(&out, &["--no-record", "--report"]);
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).expect("report.html");
    // Self-contained: the plot inside, nothing fetched, no script.
    assert!(
        html.contains("src=\"data:image/png;base64,"),
        "no embedded image"
    );
    assert!(!html.contains("<script") && !html.contains("http://") && !html.contains("https://"));
    assert!(
        html.contains("compare scenarios/c-grade-road.toml --seeds 2"),
        "no command"
    );
    // The spectra said in words, not the console's line; the figure one panel under another at
    // the page's width (1100 pixels); bands the road does not reach marked, not given a ratio.
    assert!(html.contains("are Welch estimates (Hann window"), "{html}");
    assert!(
        !html.contains("psd.csv, bands.csv (W_k heave RMS"),
        "{html}"
    );
    let b64 = html.split("data:image/png;base64,").nth(1).expect("image");
    let head = base64_prefix(&b64[..32]);
    let size = |at: usize| u32::from_be_bytes([head[at], head[at + 1], head[at + 2], head[at + 3]]);
    assert_eq!(size(16), 1100, "figure width");
    assert!(
        size(20) > size(16),
        "one panel under another: {}x{}",
        size(16),
        size(20)
    );
    assert!(!out.join(".report-psd.png").exists());
    let bands = read_csv(&out.join("bands.csv"));
    let largest = bands.columns["passive_rms"]
        .iter()
        .copied()
        .fold(0.0, f64::max);
    let empty = bands.columns["passive_rms"]
        .iter()
        .filter(|p| **p < 1e-3 * largest)
        .count();
    assert!(empty > 0, "a 20 km/h road reaches every band?");
    let table = html
        .split("id=\"bands-table\"")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .expect("bands table");
    assert_eq!(table.matches("no passive energy").count(), empty, "{table}");
    let url = format!("file://{}", page.display());
    let browser = |args: &[&str]| {
        let o = Command::new("timeout")
            .arg("120")
            .arg(&chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--hide-scrollbars",
            ])
            .args(args)
            .arg(&url)
            .output()
            .expect("run chromium");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o
    };
    // The page as the browser loaded it: the table with its 13 quantities and the paper's claim.
    let dom = String::from_utf8_lossy(&browser(&["--dump-dom"]).stdout).into_owned();
    let table = dom
        .split("id=\"comparison-table\"")
        .nth(1)
        .and_then(|t| t.split("</table>").next())
        .expect("the comparison table in the loaded page");
    assert_eq!(table.matches("<tr>").count(), 14, "header and 13 rows");
    assert!(table.contains("-59.08"));
    // Rendered: a picture holding the plot's red lines (the active car's PSD), so the embedded
    // image decoded and was drawn.
    let shot = tmp.path().join("report.png");
    browser(&[
        &format!("--screenshot={}", shot.display()),
        "--window-size=1280,3000",
    ]);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&shot).expect("screenshot"),
    ));
    let mut reader = decoder.read_info().expect("png");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("frame");
    assert_eq!((info.width, info.height), (1280, 3000));
    let channels = info.line_size / info.width as usize;
    let red = buf[..info.buffer_size()]
        .chunks(channels)
        .filter(|p| p[0] > 180 && p[1] < 90 && p[2] < 60)
        .count();
    assert!(red > 2000, "{red} red pixels: the plot is not on the page");
}

/// The bytes of a base64 text (standard alphabet, whole groups of four).
fn base64_prefix(text: &str) -> Vec<u8> {
    const ABC: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let six: Vec<u32> = text
        .bytes()
        .map(|c| ABC.iter().position(|a| *a == c).expect("base64") as u32)
        .collect();
    six.chunks_exact(4)
        .flat_map(|g| {
            let n = g[0] << 18 | g[1] << 12 | g[2] << 6 | g[3];
            [(n >> 16) as u8, (n >> 8) as u8, n as u8]
        })
        .collect()
}

/// The change (%) of quantity `q` in a comparison's `compare.json` under `out`.
fn change_pct(out: &std::path::Path, q: &str) -> f64 {
    let cmp: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("compare.json")).expect("compare.json"),
    )
    .expect("json");
    cmp["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .find(|r| r["quantity"] == q)
        .and_then(|r| r["change_pct_mean"].as_f64())
        .unwrap_or_else(|| panic!("no {q} in {cmp}"))
}

#[test]
fn lqr_its_preview_skyhook_groundhook_and_the_oracle_take_acceleration_off_the_body_in_order_of_merit()
 {
    let tmp = tempfile::tempdir().expect("temp dir");
    let body = "body acceleration RMS (m/s^2)";
    let mut changes = std::collections::BTreeMap::new();
    for kind in [
        "fuzzy-pid",
        "skyhook-groundhook",
        "lqr",
        "lqr-preview",
        "oracle",
    ] {
        let out = tmp.path().join(kind);
        compare_two_short_seeds(&out, &["--controller", kind]);
        changes.insert(kind, change_pct(&out, body));
    }
    assert!(changes.values().all(|c| *c < -10.0), "{changes:?}");
    // The LQR with its filter does better than the paper's structure, with the tyres held at
    // least as well as the passive car's.
    assert!(changes["lqr"] < changes["fuzzy-pid"], "{changes:?}");
    // The rear corners' preview of the road the front ones report helps; the oracle, which
    // reads the plant's true state and the road ahead of every wheel, is the bound.
    assert!(changes["lqr-preview"] < changes["lqr"], "{changes:?}");
    assert!(changes["oracle"] < changes["lqr-preview"], "{changes:?}");
    let lqr = tmp.path().join("lqr");
    for c in ["FL", "FR", "RL", "RR"] {
        let tyre = change_pct(&lqr, &format!("tyre dynamic load {c} RMS (N)"));
        assert!(tyre < 5.0, "{c}: {tyre} %");
    }
    // Over the bus, the controller processes design and run the same LQR: the same metrics as
    // in process.
    let metrics = |extra: &[&str], dir: &str| {
        let dir = tmp.path().join(dir);
        let mut args = vec![
            "run",
            "scenarios/c-grade-road.toml",
            "--controller",
            "lqr",
            "--set",
            "duration_s=1",
            "--out",
            path_arg(&dir),
        ];
        args.extend(extra);
        let run = emsus(&args, DEADLINE);
        assert_eq!(run.code, Some(0), "{}", run.stderr);
        summary(&dir)["metrics"]["heave_acc_rms"].clone()
    };
    let bus = metrics(&["--no-record"], "bus");
    let ip = metrics(&["--no-record", "--in-process"], "ip");
    assert!(bus.as_f64().is_some_and(|v| v > 0.0), "{bus}");
    assert_eq!(bus, ip);
    // Weights of another kind are reported, not ignored.
    let bad = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--set",
            "controller.r_current=0.1",
            "--out",
            path_arg(&tmp.path().join("bad")),
        ],
        DEADLINE,
    );
    assert_ne!(bad.code, Some(0));
    assert!(
        bad.stderr.contains("controller.r_current") && bad.stderr.contains("fuzzy-pid"),
        "{}",
        bad.stderr
    );
}

#[test]
fn tune_searches_a_controllers_gains_and_reports_them_on_held_out_seeds() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("tune");
    let run = emsus(
        &[
            "tune",
            "scenarios/c-grade-road.toml",
            "--controller",
            "pid",
            "--params",
            "kp,ki",
            "--seeds",
            "1..=2",
            "--test-seeds",
            "101..=102",
            "--set",
            "duration_s=0.5",
            "--iterations",
            "8",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    // Each held-out change with its 95 % interval over the two test seeds: a number.
    let tuned = run
        .stdout
        .lines()
        .find(|l| l.starts_with("test seeds 101..=102 (tuned): heave acceleration RMS "))
        .unwrap_or_else(|| panic!("{}", run.stdout));
    let interval: f64 = tuned
        .split("+- ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{tuned}"));
    assert!(interval.is_finite() && interval >= 0.0, "{tuned}");
    // Every evaluation in the history; the best is no worse than the start (the first).
    let history = read_csv(&out.join("history.csv"));
    assert!(history.rows > 8, "{} evaluations", history.rows);
    let objective = &history.columns["objective"];
    let best = objective.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(best <= objective[0], "{best} vs {}", objective[0]);
    // The tuned scenario is valid and holds the best evaluation's gains.
    let tuned = out.join("tuned.toml");
    let check = emsus(&["validate", path_arg(&tuned)], DEADLINE);
    assert_eq!(check.code, Some(0), "{}", check.stderr);
    let text = std::fs::read_to_string(&tuned).expect("tuned.toml");
    let at = objective
        .iter()
        .position(|v| *v == best)
        .expect("best evaluation");
    let kp = history.columns["kp"][at];
    assert!(text.contains("kind = \"pid\""), "{text}");
    assert!(text.contains(&format!("kp = {kp:?}")), "kp {kp}: {text}");
    assert!(out.join("history.png").is_file());
    // A key that cannot be tuned is named.
    let bad = emsus(
        &[
            "tune",
            "scenarios/c-grade-road.toml",
            "--controller",
            "pid",
            "--params",
            "kp,wheel_mass",
            "--out",
            path_arg(&tmp.path().join("bad")),
        ],
        DEADLINE,
    );
    assert_eq!(bad.code, Some(2), "{}", bad.stderr);
    assert!(bad.stderr.contains("`wheel_mass`"), "{}", bad.stderr);
}

#[test]
fn the_rear_preview_takes_acceleration_off_the_rear_corners_and_is_the_same_over_the_bus() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = "scenarios/c-grade-road-preview.toml";
    let run = |name: &str, extra: &[&str]| {
        let dir = tmp.path().join(name);
        let mut args = vec![
            "run",
            scenario,
            "--csv",
            "--no-record",
            "--set",
            "duration_s=3",
            "--out",
            path_arg(&dir),
        ];
        args.extend(extra);
        let r = emsus(&args, DEADLINE);
        assert_eq!(r.code, Some(0), "{args:?}\n{}", r.stderr);
        (read_csv(&dir.join("timeseries.csv")), summary(&dir))
    };
    let (plain, s_plain) = run("plain", &["--in-process", "--controller", "lqr"]);
    let (estimate, s_estimate) = run("estimate", &["--in-process"]);
    let (perfect, _) = run(
        "perfect",
        &[
            "--in-process",
            "--set",
            "controller.preview_source=\"road\"",
        ],
    );
    assert!(s_plain.get("preview").is_none(), "{s_plain}");
    // Every rear step counted; without the preview only until a wheelbase of road is in.
    let warm_up = support::preview_warm_up_steps(20.0, 0.001);
    for c in ["RL", "RR"] {
        let p = &s_estimate["preview"][c];
        assert_eq!(p["without"], warm_up, "{s_estimate}");
        assert_eq!(p["with"], 3001 - warm_up, "{s_estimate}");
    }
    // From when the preview is on, the rear corners' bodies move less; a perfect road
    // estimate does at least as well as the front's own, within a few per cent.
    let from = warm_up as usize + 100;
    for i in [2, 3] {
        let rms = |csv| support::corner_body_acc_rms(csv, i, from);
        let (p, e, t) = (rms(&plain), rms(&estimate), rms(&perfect));
        assert!(t < 0.9 * p, "corner {i}: perfect preview {t} vs none {p}");
        assert!(e < 0.9 * p, "corner {i}: estimated preview {e} vs none {p}");
        assert!(t < 1.05 * e, "corner {i}: perfect {t} vs estimated {e}");
    }
    // Over the bus the front controllers publish the preview on its own topic: the same run.
    let (_, s_bus) = run("bus", &[]);
    assert_eq!(s_bus["metrics"], s_estimate["metrics"]);
    assert_eq!(s_bus["preview"], s_estimate["preview"]);
    let rejected = &s_bus["bus"]["rejected_samples"];
    assert!(
        ["controller:RL", "controller:RR"]
            .iter()
            .all(|r| rejected[r] == 0),
        "{rejected}"
    );
    // A preview the speed leaves no step for is refused before any process starts, over the bus
    // as in process, the reason said once.
    let too_fast = tmp.path().join("too-fast");
    for extra in [&[][..], &["--in-process"][..]] {
        let mut args = vec![
            "run",
            scenario,
            "--set",
            "speed_kmh=4000",
            "--no-record",
            "--out",
            path_arg(&too_fast),
        ];
        args.extend(extra);
        let r = emsus(&args, DEADLINE);
        assert_eq!(r.code, Some(2), "{args:?}\n{}", r.stderr);
        assert_eq!(
            r.stderr.matches("a preview needs at least 3").count(),
            1,
            "{}",
            r.stderr
        );
        assert!(
            r.stderr
                .contains("the RL LQR cannot have controller.preview"),
            "{}",
            r.stderr
        );
    }
    // Replay runs each rear corner's front beside it on the recorded inputs: the same commands.
    let replay = emsus(&["replay", path_arg(&tmp.path().join("bus"))], DEADLINE);
    assert_eq!(replay.code, Some(0), "{}", replay.stderr);
    assert!(
        replay
            .stdout
            .contains("identical: the controller gives the recorded commands"),
        "{}",
        replay.stdout
    );
}

#[test]
fn every_problem_of_a_scenario_is_reported_in_one_pass_in_file_order_with_the_nearest_name() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let file = tmp.path().join("typos.toml");
    std::fs::write(
        &file,
        "name = \"typos\"\nduration_s = 1.0\nspeed_kmh = 20.0\nsead = 3\n\n[vehicle]\n\
         body_mas_kg = 1500\nsprung_mass_kg = -1\n\n[road]\nkind = \"flat\"\n\n[controller]\n\
         kind = \"pid\"\nkpp = 1.0\n",
    )
    .expect("write");
    let run = emsus(&["validate", path_arg(&file)], DEADLINE);
    assert_eq!(run.code, Some(2), "{}", run.stderr);
    let errors: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("error: "))
        .collect();
    // (line, key, the name suggested): every unknown key, in file order.
    let expected = [
        (4, "sead", Some("seed")),
        (7, "vehicle.body_mas_kg", Some("body_mass_kg")),
        (8, "vehicle.sprung_mass_kg", None),
        (15, "controller.kpp", Some("kp")),
    ];
    assert_eq!(errors.len(), expected.len(), "{}", run.stderr);
    for (got, (line, key, hint)) in errors.iter().zip(expected) {
        let name = key.rsplit('.').next().unwrap_or(key);
        let located = format!("typos.toml:{line}: `{key}` unknown field `{name}`");
        assert!(got.contains(&located), "{got}: expected {located}");
        match hint {
            Some(h) => assert!(got.ends_with(&format!("did you mean `{h}`?")), "{got}"),
            None => assert!(!got.contains("did you mean"), "{got}"),
        }
    }
    // Once the names are right, the values are checked in the same pass as any name left.
    let fixed = std::fs::read_to_string(&file)
        .expect("read")
        .replace("sead", "seed")
        .replace("body_mas_kg", "body_mass_kg")
        .replace("sprung_mass_kg = -1\n", "")
        .replace("kpp = 1.0", "kp = -1.0\nki = -1.0");
    std::fs::write(&file, fixed).expect("write");
    let run = emsus(&["validate", path_arg(&file)], DEADLINE);
    assert_eq!(run.code, Some(2), "{}", run.stderr);
    let errors = run
        .stderr
        .lines()
        .filter(|l| l.starts_with("error: "))
        .count();
    assert_eq!(errors, 2, "{}", run.stderr);
    assert!(
        run.stderr.contains("typos.toml:14: `controller.kp`"),
        "{}",
        run.stderr
    );
    assert!(
        run.stderr.contains("typos.toml:15: `controller.ki`"),
        "{}",
        run.stderr
    );
}

#[test]
fn a_plant_that_diverges_fails_the_run_naming_its_first_non_finite_quantity_and_step() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for mode in ["--in-process", "--no-record"] {
        let dir = tmp.path().join(mode.trim_start_matches('-'));
        let run = emsus(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--set",
                "vehicle.body_mass_kg=1e-300",
                mode,
                "--csv",
                "--out",
                path_arg(&dir),
            ],
            DEADLINE,
        );
        assert_eq!(run.code, Some(1), "{mode}: {}", run.stderr);
        let line = run
            .stderr
            .lines()
            .find(|l| l.contains("the plant diverged: `"))
            .unwrap_or_else(|| panic!("{mode}: {}", run.stderr));
        // The outputs hold every step before the one named, all of them finite.
        let s = support::summary(&dir);
        let said = match mode {
            "--in-process" => &s["diverged"],
            _ => &s["bus"]["failure"],
        };
        let (_, from) = line.split_once("the plant diverged").expect("named");
        assert!(
            said.as_str().is_some_and(|d| d.contains(from)),
            "{mode}: {s}"
        );
        let csv = read_csv(&dir.join("timeseries.csv"));
        let (name, rest) = from
            .split_once('`')
            .and_then(|(_, r)| r.split_once('`'))
            .expect("quoted name");
        let step: usize = rest
            .split("at step ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{line}"));
        assert_eq!(csv.rows, step, "{mode}: {line}");
        assert!(
            csv.columns[name].iter().all(|v| v.is_finite()),
            "{mode}: {name} is finite before step {step}"
        );
        assert_eq!(s["steps"].as_u64(), Some(step as u64 - 1), "{mode}: {s}");
        assert!(!run.stderr.contains("stuck"), "{}", run.stderr);
    }
}

#[test]
fn replay_refuses_an_inputs_file_that_was_cut_emptied_or_belongs_to_another_scenario() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let run = tmp.path().join("run");
    let made = emsus(
        &[
            "run",
            "scenarios/speed-bump.toml",
            "--in-process",
            "--no-record",
            "--set",
            "duration_s=1",
            "--out",
            path_arg(&run),
        ],
        DEADLINE,
    );
    assert_eq!(made.code, Some(0), "{}", made.stderr);
    let replay = |dir: &Path, extra: &[&str]| {
        let mut args = vec!["replay", path_arg(dir)];
        args.extend(extra);
        emsus(&args, DEADLINE)
    };
    let whole = replay(&run, &[]);
    assert_eq!(whole.code, Some(0), "{}", whole.stderr);
    // One format for every number, and a wall time in a unit it can be read in.
    let table: Vec<&str> = whole
        .stdout
        .lines()
        .filter(|l| {
            ["FL ", "FR ", "RL ", "RR "]
                .iter()
                .any(|c| l.starts_with(c))
        })
        .collect();
    assert_eq!(table.len(), 4, "{}", whole.stdout);
    for row in table {
        assert!(row.ends_with("0.000e0"), "{row}");
    }
    assert!(!whole.stdout.contains("in 0.000 s"), "{}", whole.stdout);
    let inputs = std::fs::read(run.join("controller_inputs.bin")).expect("inputs");
    let copy = |name: &str, bytes: &[u8], scenario_edit: Option<(&str, &str)>| {
        let dir = tmp.path().join(name);
        std::fs::create_dir(&dir).expect("dir");
        let mut scenario = std::fs::read_to_string(run.join("scenario.toml")).expect("scenario");
        if let Some((from, to)) = scenario_edit {
            assert!(scenario.contains(from), "{scenario}");
            scenario = scenario.replacen(from, to, 1);
        }
        std::fs::write(dir.join("scenario.toml"), scenario).expect("scenario");
        std::fs::write(dir.join("controller_inputs.bin"), bytes).expect("inputs");
        dir
    };
    let record = 168;
    let cases = [
        (
            copy("cut", &inputs[..inputs.len() - 400 * record - 17], None),
            "says it holds 1001 steps but holds 600 and 151 bytes",
        ),
        (
            copy("header-only", &inputs[..32], None),
            "says it holds 1001 steps but holds 0",
        ),
        (
            copy("other-seed", &inputs, Some(("seed = 0", "seed = 7"))),
            "belongs to another scenario",
        ),
    ];
    for (dir, needle) in cases {
        let r = replay(&dir, &[]);
        assert_eq!(
            r.code,
            Some(2),
            "{}: {}{}",
            dir.display(),
            r.stdout,
            r.stderr
        );
        assert!(r.stderr.contains(needle), "{}: {}", dir.display(), r.stderr);
        assert!(!r.stdout.contains("identical"), "{}", r.stdout);
    }
    // --out never overwrites the run's own files, and --script is named as given.
    let before = std::fs::read(run.join("controller_inputs.bin")).expect("inputs");
    let target = run.join("controller_inputs.bin");
    let r = replay(&run, &["--out", path_arg(&target)]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("the run's own controller_inputs.bin"),
        "{}",
        r.stderr
    );
    assert_eq!(std::fs::read(&target).expect("inputs"), before);
    let r = replay(&run, &["--script", "/nonexistent/ctl.py"]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("error: --script /nonexistent/ctl.py"),
        "{}",
        r.stderr
    );
}
