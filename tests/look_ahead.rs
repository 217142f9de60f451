//! The look-ahead sensor through the real binary: the same run in process and over the bus, its
//! faults and the fallback to feedback only, a killed sensor process, and bad sensor values.

mod support;

use std::path::{Path, PathBuf};

use support::{DEADLINE, bytes, emsus, path_arg, read_csv, refused, run_ok, summary};

const SCENARIO: &str = "scenarios/c-grade-road-look-ahead.toml";

/// The look-ahead scenario with `extra` (TOML lines) after it, written into `dir`.
fn scenario_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let base = std::fs::read_to_string(support::root().join(SCENARIO)).expect("scenario");
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{base}\n{extra}\n")).expect("write scenario");
    path
}

#[test]
fn the_sensor_gives_the_same_run_in_process_and_over_the_bus() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = support::root().join(SCENARIO);
    let (a, b) = (tmp.path().join("in-process"), tmp.path().join("bus"));
    run_ok(&scenario, &a, &["--in-process"]);
    run_ok(&scenario, &b, &[]);
    assert_eq!(
        bytes(&a.join("timeseries.csv")),
        bytes(&b.join("timeseries.csv")),
        "the rows differ"
    );
    let (sa, sb) = (summary(&a), summary(&b));
    assert_eq!(sa["metrics"], sb["metrics"]);
    assert_eq!(sa["look_ahead"], sb["look_ahead"]);
    // Every corner reads the sensor: each got its frames and used them (the rear corners a
    // wheelbase later), none rejected on the sensor's own noise.
    for c in ["FL", "FR", "RL", "RR"] {
        let l = &sa["look_ahead"][c];
        assert!(l["frames"].as_u64().expect("frames") > 130, "{l}");
        assert_eq!(l["rejected"], 0, "{l}");
        assert!(l["with"].as_u64().expect("with") > 3000, "{l}");
        assert_eq!(l["fallbacks"], serde_json::json!([]), "{l}");
    }
    // A replay of the bus run makes the sensor anew from the run's road and seed: the same
    // commands.
    let replay = emsus(&["replay", path_arg(&b)], DEADLINE);
    assert_eq!(replay.code, Some(0), "{}\n{}", replay.stdout, replay.stderr);
    assert!(replay.stdout.contains("identical"), "{}", replay.stdout);
    let bus = &sb["bus"];
    assert!(
        bus["rejected_samples"]["sensor"].is_u64(),
        "a sensor role: {bus}"
    );
    for (role, n) in bus["rejected_samples"].as_object().expect("roles") {
        assert_eq!(n, 0, "{role} rejected samples");
    }
    // Its frames are the seed's: a run of another seed on the same road (a bump, the same for
    // every seed) commands other currents, the same seed the same ones.
    let bump = |seed: &str, out: &Path| {
        run_ok(
            &support::root().join("scenarios/speed-bump.toml"),
            out,
            &[
                "--in-process",
                "--controller",
                "lqr-preview",
                "--set",
                "controller.preview_source=sensor",
                "--seed",
                seed,
            ],
        );
        read_csv(&out.join("timeseries.csv")).columns["command_fl"].clone()
    };
    let one = bump("1", &tmp.path().join("seed-1"));
    assert_eq!(one, bump("1", &tmp.path().join("seed-1-again")));
    assert_ne!(one, bump("2", &tmp.path().join("seed-2")));
}

#[test]
fn a_blinded_sensor_leaves_the_lqr_on_feedback_only_and_says_so() {
    let tmp = tempfile::tempdir().expect("temp dir");
    // Blind from 1 s to 4.5 s: what it saw before lasts (15 - 4.5) m / 5.56 m/s = 1.9 s.
    let blind = "[[fault]]\nat_s = 1.0\nuntil_s = 4.5\ntarget = \"sensor\"\nkind = \"blind\"";
    let scenario = scenario_with(tmp.path(), "blind", blind);
    let (a, b) = (tmp.path().join("in-process"), tmp.path().join("bus"));
    let r = run_ok(&scenario, &a, &["--in-process"]);
    assert!(
        r.stderr.contains("FL look-ahead off at step"),
        "{}",
        r.stderr
    );
    run_ok(&scenario, &b, &[]);
    assert_eq!(
        bytes(&a.join("timeseries.csv")),
        bytes(&b.join("timeseries.csv"))
    );
    let s = summary(&a);
    assert_eq!(s["faults"], summary(&b)["faults"]);
    let f = &s["faults"][0];
    let off = f["handled_step"].as_u64().unwrap_or_else(|| panic!("{s}"));
    assert!((2800..3000).contains(&off), "{f}");
    assert_eq!(f["detected_step"], off, "{f}");
    assert_eq!(
        f["handling"], "feedback only at FL, FR, RL, RR (look-ahead off)",
        "{f}"
    );
    for c in ["FL", "FR", "RL", "RR"] {
        let fallbacks = &s["look_ahead"][c]["fallbacks"];
        assert_eq!(
            fallbacks.as_array().map(Vec::len),
            Some(1),
            "{c}: {fallbacks}"
        );
    }
    // Feedback only, never passive: the corners go on commanding current.
    let csv = read_csv(&a.join("timeseries.csv"));
    for c in ["fl", "rr"] {
        let current = &csv.columns[&format!("current_{c}")][off as usize..];
        assert!(
            current.iter().any(|i| i.abs() > 0.2),
            "{c} passive after the fallback"
        );
    }
}

#[test]
fn a_killed_sensor_process_leaves_the_run_going_on_feedback_only() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let kill = "[[fault]]\nat_s = 1.0\ntarget = \"process:sensor\"\nkind = \"kill\"";
    let scenario = scenario_with(tmp.path(), "kill", kill);
    let dir = tmp.path().join("bus");
    run_ok(&scenario, &dir, &[]);
    let s = summary(&dir);
    assert!(s["bus"]["lost_roles"]["sensor"].is_u64(), "{s}");
    // The sensor runs ahead: what it sent before it died still lasts a while, then the corners
    // fall back, each once, and stay back.
    for c in ["FL", "FR", "RL", "RR"] {
        let f = s["look_ahead"][c]["fallbacks"]
            .as_array()
            .expect("fallbacks")
            .clone();
        assert_eq!(f.len(), 1, "{c}: {s}");
        assert!(f[0][1].is_null(), "{c} came back: {f:?}");
    }
    assert_eq!(read_csv(&dir.join("timeseries.csv")).rows, 5001);
}

#[test]
fn bad_sensor_values_are_input_errors_naming_the_key() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let base = std::fs::read_to_string(support::root().join(SCENARIO)).expect("scenario");
    let cases = [
        ("near_m = 4.5", "near_m = -1.0", "sensor.near_m"),
        (
            "far_m = 15.0",
            "far_m = 3.0",
            "`sensor.far_m` must be beyond sensor.near_m",
        ),
        (
            "noise_m = 0.003",
            "noise_m = nan",
            "`sensor.noise_m` must be a finite number",
        ),
        (
            "latency_steps = 50",
            "latency_steps = 3000",
            "sensor.latency_steps",
        ),
        ("dropout = 0.05", "dropout = 1.0", "sensor.dropout"),
        ("spacing_m = 0.1", "spacing_m = 0.01", "sensor.spacing_m"),
        (
            "dropout = 0.05",
            "dropout = 0.05\nrange_m = 20.0",
            "range_m",
        ),
    ];
    for (i, (from, to, needle)) in cases.iter().enumerate() {
        assert!(base.contains(from), "{from}");
        let path = tmp.path().join(format!("bad-{i}.toml"));
        std::fs::write(&path, base.replace(from, to)).expect("write");
        refused(&["run", "--in-process", path_arg(&path)], needle, DEADLINE);
    }
    // The car FMU does not carry the sensor: its controllers cannot be baked in.
    let fmu = tmp.path().join("car.fmu");
    refused(
        &[
            "fmu",
            "export",
            SCENARIO,
            "--with-controller",
            "--out",
            path_arg(&fmu),
        ],
        "read the look-ahead sensor",
        DEADLINE,
    );
    assert!(!fmu.exists());
    // A sensor fault's value too.
    let path = scenario_with(
        tmp.path(),
        "noisy",
        "[[fault]]\nat_s = 1.0\ntarget = \"sensor\"\nkind = \"noisy\"\nnoise_m = -0.01",
    );
    refused(
        &["run", "--in-process", path_arg(&path)],
        "fault[0].noise_m",
        DEADLINE,
    );
}
