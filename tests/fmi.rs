//! FMI: the car as an FMU (`emsus fmu export`), checked by FMPy and pythonfmu, tools emsus did not
//! write (the project's pinned Python environment has them).

mod support;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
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

/// The 2 s C road of every test here.
const SCENARIO: &str = "scenarios/c-grade-road.toml";
const TWO_SECONDS: [&str; 2] = ["--set", "duration_s=2"];

/// `emsus fmu export` of the 2 s C road into `fmu`, with `extra` arguments.
fn export(fmu: &Path, extra: &[&str]) -> support::Run {
    support::car_fmu_library();
    let mut args = vec!["fmu", "export", SCENARIO, "--out", path_arg(fmu)];
    args.extend(TWO_SECONDS);
    args.extend(extra);
    let r = emsus(&args, DEADLINE);
    assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
    r
}

/// An in-process run of the 2 s C road into `dir`, with `extra` arguments.
fn run_in_process(dir: &Path, extra: &[&str]) {
    let mut args = vec![
        "run",
        SCENARIO,
        "--in-process",
        "--csv",
        "--no-record",
        "--out",
        path_arg(dir),
    ];
    args.extend(TWO_SECONDS);
    args.extend(extra);
    let r = emsus(&args, DEADLINE);
    assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
}

/// `python tests/fmi/NAME ARGS` in `cwd`: the JSON object it prints.
fn script(python: &Path, name: &str, args: &[&OsStr], cwd: &Path) -> serde_json::Value {
    let out = Command::new(python)
        .arg(root().join("tests/fmi").join(name))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run Python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{name}: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).expect("JSON")
}

/// FMPy validates `fmu` and, simulated with the commands of the run in `dir` (the FMU's
/// parameters given `start`, JSON), gives its timeseries.csv bit for bit.
fn fmpy_gives_the_run(python: &Path, fmu: &Path, dir: &Path, start: &str) {
    let csv = dir.join("timeseries.csv");
    let args = [fmu.as_os_str(), csv.as_os_str(), OsStr::new(start)];
    let r = script(python, "car_in_fmpy.py", &args, dir);
    let what = dir.display();
    assert_eq!(r["problems"], serde_json::json!([]), "{what}: {r}");
    assert_eq!(r["rows"], 2001, "{what}: {r}");
    assert_eq!(r["compared"], 2000 * 46, "{what}: {r}");
    assert_eq!(r["mismatches"], serde_json::json!([]), "{what}: {r}");
    eprintln!(
        "{what}: FMPy steps the car FMU at {} steps/s",
        r["steps_per_s"]
    );
}

#[test]
fn the_car_fmu_validates_in_fmpy_and_driven_by_a_runs_commands_gives_its_timeseries_to_the_bit() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let (fmu2, fmu3) = (t.join("car.fmu"), t.join("car3.fmu"));
    export(&fmu2, &[]);
    export(&fmu3, &["--fmi", "3"]);
    // Skyhook runs of the same scenario: their commands drive the FMU, FMI 2.0 and 3.0. The seed
    // and a vehicle parameter set as the FMU's parameters give the runs with them set as
    // overrides.
    for (name, extra, start) in [
        ("as-exported", vec![], "{}"),
        ("seed", vec!["--seed", "5"], r#"{"seed": 5}"#),
        (
            "lighter",
            vec!["--set", "vehicle.body_mass_kg=1500"],
            r#"{"vehicle.body_mass_kg": 1500.0}"#,
        ),
    ] {
        let dir = t.join(name);
        let mut args = vec!["--controller", "skyhook"];
        args.extend(extra);
        run_in_process(&dir, &args);
        fmpy_gives_the_run(&python, &fmu2, &dir, start);
        fmpy_gives_the_run(&python, &fmu3, &dir, start);
    }
}

#[test]
fn a_measured_profile_road_goes_into_the_fmu_and_gives_the_runs_timeseries_to_the_bit() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let scenario = "scenarios/examples/measured-profile.toml";
    let fmu = t.join("profile.fmu");
    support::car_fmu_library();
    let r = emsus(
        &["fmu", "export", scenario, "--out", path_arg(&fmu)],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let dir = t.join("run");
    let r = emsus(
        &[
            "run",
            scenario,
            "--in-process",
            "--controller",
            "skyhook",
            "--csv",
            "--no-record",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let csv = dir.join("timeseries.csv");
    let r = script(
        &python,
        "car_in_fmpy.py",
        &[fmu.as_os_str(), csv.as_os_str()],
        t,
    );
    assert_eq!(r["problems"], serde_json::json!([]), "{r}");
    assert_eq!(r["rows"], 3001, "{r}");
    assert_eq!(r["mismatches"], serde_json::json!([]), "{r}");
}

#[test]
fn the_whole_active_car_as_an_fmu_with_no_inputs_gives_the_runs_timeseries_to_the_bit() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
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
        let fmu = t.join(format!("{name}.fmu"));
        let mut args = vec!["--with-controller"];
        args.extend(extra.iter().copied());
        let exported = export(&fmu, &args);
        assert!(exported.stdout.contains("no inputs"), "{}", exported.stdout);
        let dir = t.join(name);
        run_in_process(&dir, &extra);
        fmpy_gives_the_run(&python, &fmu, &dir, "{}");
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
fn the_car_fmu_with_a_pythonfmu_skyhook_in_fmpy_gives_the_body_acceleration_of_emsus_s_skyhook() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let car = t.join("car.fmu");
    export(&car, &[]);
    // The controller FMU, built by a third-party tool from a Python class.
    let hook = support::pythonfmu(&python, "skyhook_fmu.py", "Skyhook", t);
    // emsus's own skyhook, in process, on the same road.
    let dir = t.join("run");
    run_in_process(&dir, &["--controller", "skyhook"]);
    let ours = support::summary(&dir)["metrics"]["heave_acc_rms"]
        .as_f64()
        .expect("rms");
    // The car as FMI 2.0 (FMU2Slave) and as FMI 3.0 (FMU3Slave).
    let car3 = t.join("car3.fmu");
    export(&car3, &["--fmi", "3"]);
    for car in [&car, &car3] {
        let r = script(
            &python,
            "cosim_skyhook.py",
            &[car.as_os_str(), hook.as_os_str()],
            t,
        );
        assert_eq!(r["rows"], 2001, "{r}");
        let theirs = r["heave_acc_rms"].as_f64().expect("rms");
        assert!(
            (theirs - ours).abs() <= 1e-9 * ours,
            "{}: co-simulation {theirs} against emsus {ours}",
            car.display()
        );
        eprintln!(
            "FMPy co-simulation with {}: {} steps/s",
            car.display(),
            r["steps_per_s"]
        );
    }
}

#[test]
fn the_car_fmu_used_wrongly_fails_each_call_saying_why_and_goes_on_after() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let fmu = tmp.path().join("car.fmu");
    export(&fmu, &[]);
    let r = script(&python, "misuse.py", &[fmu.as_os_str()], tmp.path());
    for (case, says) in [
        (
            "a step of 1.5 dt",
            "a whole number of the scenario's dt_s = 0.001 s",
        ),
        (
            "a step from the wrong time",
            "not at the communication point 0.005 s",
        ),
        (
            "a parameter after initialisation",
            "set it before fmi2ExitInitializationMode",
        ),
        ("an output set", "heave_acc is an output of the car"),
        (
            "an unknown value reference",
            "no variable has value reference 100000",
        ),
        ("past the road's end", "the scenario's road ends at t = 2 s"),
    ] {
        assert_eq!(r[case]["status"], "error", "{case}: {r}");
        let log = r[case]["log"].as_str().expect("log");
        assert!(log.contains(says), "{case}: {log}");
    }
    assert_eq!(r["then a step"]["status"], "ok", "{r}");
}

#[test]
fn an_fmi_version_emsus_does_not_export_is_refused_naming_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let fmu = tmp.path().join("car.fmu");
    let r = emsus(
        &[
            "fmu",
            "export",
            SCENARIO,
            "--out",
            path_arg(&fmu),
            "--fmi",
            "1",
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--fmi 1"), "{}", r.stderr);
    assert!(!fmu.exists());
}

/// The actuator's quantities after the step from t_k are those of row k (the plant's row k + 1).
const HELD: [&str; 7] = [
    "current_",
    "command_",
    "force_",
    "voltage_",
    "power_",
    "copper_",
    "mechanical_",
];

#[test]
fn emsus_s_own_fmu_loader_drives_the_car_fmu_to_the_runs_timeseries_to_the_bit() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let car = t.join("car.fmu");
    export(&car, &[]);
    let dir = t.join("run");
    run_in_process(&dir, &["--controller", "skyhook"]);
    let csv = support::read_csv(&dir.join("timeseries.csv"));
    let car3 = t.join("car3.fmu");
    export(&car3, &["--fmi", "3"]);
    for path in [&car, &car3] {
        drive(
            path,
            &csv,
            &t.join(format!("unpacked-{}", path.display().to_string().len())),
        );
    }
}

/// Drives the car FMU at `path` (unpacked into `dir`) through emsus's loader with the commands
/// of the run of `csv`; its outputs must be the run's to the bit.
fn drive(path: &Path, csv: &support::Csv, dir: &Path) {
    use emsus_fmi_import::{Fmu, Instance};
    let fmu = Fmu::open(path).expect("open the car FMU");
    fmu.unpack(dir).expect("unpack");
    let mut car = Instance::new(&fmu, dir, "car").expect("instantiate");
    let d = &fmu.description;
    let vr = |name: &str| {
        d.variable(name)
            .unwrap_or_else(|| panic!("the car FMU has no `{name}`"))
            .value_reference
    };
    let corners = ["fl", "fr", "rl", "rr"];
    let inputs: Vec<u32> = corners
        .iter()
        .map(|c| vr(&format!("current_command_{c}")))
        .collect();
    let names: Vec<&String> = csv.header.iter().filter(|h| *h != "t").collect();
    let outputs: Vec<u32> = names.iter().map(|n| vr(n)).collect();
    let dt = d.default_step.expect("a step");
    car.enter_initialization_mode(0.0, d.default_stop)
        .expect("initialise");
    car.exit_initialization_mode().expect("initialise");
    let (mut got, mut commands) = (vec![0.0; outputs.len()], [0.0; 4]);
    let mut rows = Vec::with_capacity(csv.rows);
    for j in 1..csv.rows {
        for (c, x) in corners.iter().zip(&mut commands) {
            *x = csv.columns[&format!("command_{c}")][j - 1];
        }
        car.set_f64(&inputs, &commands).expect("set the commands");
        car.do_step((j - 1) as f64 * dt, dt).expect("step");
        car.get_f64(&outputs, &mut got).expect("get the outputs");
        rows.push(got.clone());
    }
    drop(car);
    // How fast: the same steps again, best of five instances, the commands at hand.
    let commands: Vec<[f64; 4]> = (0..csv.rows)
        .map(|j| corners.map(|c| csv.columns[&format!("command_{c}")][j]))
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut car = Instance::new(&fmu, dir, "car").expect("instantiate");
        car.enter_initialization_mode(0.0, d.default_stop)
            .expect("initialise");
        car.exit_initialization_mode().expect("initialise");
        let start = std::time::Instant::now();
        for (j, command) in commands[..csv.rows - 1].iter().enumerate() {
            car.set_f64(&inputs, command).expect("set the commands");
            car.do_step(j as f64 * dt, dt).expect("step");
            car.get_f64(&outputs, &mut got).expect("get the outputs");
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let wall = best;
    let mut mismatches = Vec::new();
    for (j, row) in rows.iter().enumerate().map(|(i, r)| (i + 1, r)) {
        for (name, value) in names.iter().zip(row) {
            let k = if HELD.iter().any(|h| name.starts_with(h)) {
                j - 1
            } else {
                j
            };
            let want = csv.columns[name.as_str()][k];
            if value.to_bits() != want.to_bits() && mismatches.len() < 10 {
                mismatches.push(format!("row {j} {name}: FMU {value}, run {want}"));
            }
        }
    }
    assert_eq!(rows.len(), 2000);
    assert!(mismatches.is_empty(), "{mismatches:#?}");
    eprintln!(
        "emsus's loader steps {} (FMI {}) at {:.0} steps/s (commands set, {} outputs read each \
         step)",
        path.display(),
        d.version,
        rows.len() as f64 / wall,
        outputs.len()
    );
}
