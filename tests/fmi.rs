//! FMI: the car as an FMU (`emsus fmu export`), checked by FMPy, a tool emsus did not write (the
//! project's pinned Python environment has it).

mod support;

use std::path::PathBuf;
use std::process::Command;

use support::{DEADLINE, emsus, path_arg, root};

/// The Python with FMPy, or `None` (skip) when it cannot be had and CI does not require it.
fn python() -> Option<PathBuf> {
    support::tool(
        "EMSUS_PYTHON",
        "python-env.sh",
        &["-c", "import fmpy"],
        "EMSUS_REQUIRE_PYTHON",
        "Python with fmpy==0.3.32",
    )
}

#[test]
fn the_car_fmu_validates_in_fmpy_and_driven_by_a_runs_commands_gives_its_timeseries_to_the_bit() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let fmu = t.join("car.fmu");
    let set = ["--set", "duration_s=2"];
    let mut args = vec![
        "fmu",
        "export",
        "scenarios/c-grade-road.toml",
        "--out",
        path_arg(&fmu),
    ];
    args.extend(set);
    let export = emsus(&args, DEADLINE);
    assert_eq!(export.code, Some(0), "{}", export.stderr);
    // Skyhook runs of the same scenario: their commands drive the FMU. The seed and a vehicle
    // parameter set as the FMU's parameters give the runs with them set as overrides.
    for (name, extra, start) in [
        ("as-exported", vec![], "{}"),
        ("seed", vec!["--seed", "5"], r#"{"seed": 5}"#),
        (
            "lighter",
            vec!["--set", "vehicle.body_mass_kg=1500"],
            r#"{"vehicle.body_mass_kg": 1500.0}"#,
        ),
    ] {
        let run_dir = t.join(name);
        let mut args = vec![
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--controller",
            "skyhook",
            "--csv",
            "--no-record",
            "--out",
            path_arg(&run_dir),
        ];
        args.extend(set);
        args.extend(extra);
        let run = emsus(&args, DEADLINE);
        assert_eq!(run.code, Some(0), "{name}: {}", run.stderr);
        let out = Command::new(&python)
            .arg(root().join("tests/fmi/car_in_fmpy.py"))
            .arg(&fmu)
            .arg(run_dir.join("timeseries.csv"))
            .arg(start)
            .output()
            .expect("run FMPy");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
        assert_eq!(r["problems"], serde_json::json!([]), "{name}: {r}");
        assert_eq!(r["rows"], 2001, "{name}: {r}");
        assert_eq!(r["compared"], 2000 * 46, "{name}: {r}");
        assert_eq!(r["mismatches"], serde_json::json!([]), "{name}: {r}");
        eprintln!(
            "{name}: FMPy steps the car FMU at {} steps/s",
            r["steps_per_s"]
        );
    }
}

#[test]
fn the_car_fmu_with_a_pythonfmu_skyhook_in_fmpy_gives_the_body_acceleration_of_emsus_s_skyhook() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let car = t.join("car.fmu");
    let export = emsus(
        &[
            "fmu",
            "export",
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=2",
            "--out",
            path_arg(&car),
        ],
        DEADLINE,
    );
    assert_eq!(export.code, Some(0), "{}", export.stderr);
    // The controller FMU, built by a third-party tool from a Python class.
    let built = Command::new(&python)
        .args(["-m", "pythonfmu", "build", "-f"])
        .arg(root().join("tests/fmi/skyhook_fmu.py"))
        .arg("-d")
        .arg(t)
        .output()
        .expect("run pythonfmu");
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let hook = t.join("Skyhook.fmu");
    assert!(hook.is_file(), "pythonfmu wrote no {}", hook.display());
    let out = Command::new(&python)
        .arg(root().join("tests/fmi/cosim_skyhook.py"))
        .arg(&car)
        .arg(&hook)
        .current_dir(t)
        .output()
        .expect("run the co-simulation");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    assert_eq!(r["rows"], 2001, "{r}");
    // emsus's own skyhook, in process, on the same road.
    let dir = t.join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--controller",
            "skyhook",
            "--no-record",
            "--set",
            "duration_s=2",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let theirs = r["heave_acc_rms"].as_f64().expect("rms");
    let ours = support::summary(&dir)["metrics"]["heave_acc_rms"]
        .as_f64()
        .expect("rms");
    assert!(
        (theirs - ours).abs() <= 1e-9 * ours,
        "co-simulation {theirs} against emsus {ours}"
    );
    eprintln!("FMPy co-simulation: {} steps/s", r["steps_per_s"]);
}

#[test]
fn the_whole_active_car_as_an_fmu_with_no_inputs_gives_the_runs_timeseries_to_the_bit() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let fmu = t.join("active.fmu");
    let set = ["--set", "duration_s=2"];
    // The C road's fuzzy PID, and the LQR with the rear axle's preview (a cross-corner stream).
    for (name, extra) in [
        ("fuzzy-pid", vec![]),
        (
            "preview",
            vec![
                "--set",
                "controller.kind=lqr",
                "--set",
                "controller.preview=true",
            ],
        ),
    ] {
        let mut args = vec![
            "fmu",
            "export",
            "scenarios/c-grade-road.toml",
            "--with-controller",
            "--out",
            path_arg(&fmu),
        ];
        args.extend(set);
        args.extend(extra.iter().copied());
        let export = emsus(&args, DEADLINE);
        assert_eq!(export.code, Some(0), "{name}: {}", export.stderr);
        assert!(export.stdout.contains("no inputs"), "{}", export.stdout);
        let dir = t.join(name);
        let mut args = vec![
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--csv",
            "--no-record",
            "--out",
            path_arg(&dir),
        ];
        args.extend(set);
        args.extend(extra.iter().copied());
        let run = emsus(&args, DEADLINE);
        assert_eq!(run.code, Some(0), "{name}: {}", run.stderr);
        let out = Command::new(&python)
            .arg(root().join("tests/fmi/car_in_fmpy.py"))
            .arg(&fmu)
            .arg(dir.join("timeseries.csv"))
            .output()
            .expect("run FMPy");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let r: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
        assert_eq!(r["problems"], serde_json::json!([]), "{name}: {r}");
        assert_eq!(r["compared"], 2000 * 46, "{name}: {r}");
        assert_eq!(r["mismatches"], serde_json::json!([]), "{name}: {r}");
    }
    // A Python controller cannot be baked in: refused by name, no FMU.
    let python_fmu = t.join("python.fmu");
    let r = emsus(
        &[
            "fmu",
            "export",
            "scenarios/examples/python/skyhook.toml",
            "--with-controller",
            "--out",
            path_arg(&python_fmu),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--with-controller"), "{}", r.stderr);
    assert!(!python_fmu.exists());
}

#[test]
fn an_fmi_version_not_built_is_refused_naming_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let fmu = tmp.path().join("car.fmu");
    let r = emsus(
        &[
            "fmu",
            "export",
            "scenarios/c-grade-road.toml",
            "--out",
            path_arg(&fmu),
            "--fmi",
            "3",
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--fmi 3"), "{}", r.stderr);
    assert!(!fmu.exists());
}
