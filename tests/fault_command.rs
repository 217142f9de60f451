//! `emsus fault`: faults injected by hand into a running bus run.

mod support;

use std::path::Path;

use support::{DEADLINE, emsus, path_arg, read_csv, summary};

/// A paced bus run of the C road for `seconds`, in `dir`, once it is stepping. Long enough that a
/// fault requested once it steps lands while it runs on a loaded 2-core machine (2 s was not:
/// a request still waiting in the mailbox at the run's end is refused).
fn paced(dir: &Path, seconds: u32) -> support::Spawned {
    let duration = format!("duration_s={seconds}");
    support::stepping(&["scenarios/c-grade-road.toml", "--set", &duration], dir).0
}

#[test]
fn emsus_fault_kills_a_role_of_a_running_run_and_rejects_what_it_cannot_inject() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = paced(&dir, 5);
    let hit = emsus(
        &["fault", path_arg(&dir), "process:controller:FL", "kill"],
        DEADLINE,
    );
    assert_eq!(hit.code, Some(0), "{}", hit.stderr);
    assert!(
        hit.stdout.starts_with("killed controller:FL"),
        "{}",
        hit.stdout
    );
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    let s = summary(&dir);
    assert!(s["bus"]["lost_roles"]["controller:FL"].is_u64(), "{s}");
    // Listed like a scheduled fault, marked manual, with metrics before and after it.
    let f = &s["faults"][0];
    assert_eq!(f["manual"], true, "{s}");
    assert_eq!(f["target"], "process:controller:FL", "{f}");
    assert_eq!(f["kind"], "kill", "{f}");
    let injected = f["injected_step"].as_u64().expect("injected");
    let detected = f["detected_step"].as_u64().expect("detected");
    assert!(injected > 0 && detected >= injected, "{f}");
    assert!(
        f["handling"].as_str().expect("handling").contains("FL"),
        "{f}"
    );
    for m in ["metrics_before_fault", "metrics_after_fault"] {
        assert!(
            s[m]["heave_acc_rms"].as_f64().is_some_and(|x| x > 0.0),
            "{m}: {s}"
        );
    }
    // The printed table shows it, marked as injected by hand, at the step it was.
    let row = run
        .seen
        .iter()
        .find(|l| l.starts_with("0 process:controller:FL kill (by hand)"))
        .unwrap_or_else(|| panic!("no fault row:\n{}", run.seen.join("\n")));
    let dt = s["dt_s"].as_f64().expect("dt");
    assert!(
        row.contains(&format!("{:.3} s", injected as f64 * dt)),
        "{row}: injected at step {injected}"
    );
    assert!(
        run.seen.iter().any(|l| l.starts_with("RMS before / from ")),
        "{}",
        run.seen.join("\n")
    );
    // The run is over: nothing left to kill.
    let late = emsus(
        &["fault", path_arg(&dir), "process:plant", "kill"],
        DEADLINE,
    );
    assert_eq!(late.code, Some(1), "{}", late.stderr);
    for (args, says) in [
        (vec!["actuator:FL", "open-circuit"], "cannot be injected"),
        (
            vec!["process:plant", "stop", "--for-s=-1"],
            "--for-s must be",
        ),
        (vec!["process:plant", "explode"], "unknown kind `explode`"),
        (vec!["process:wheel", "kill"], "unknown target"),
    ] {
        let mut all = vec!["fault", path_arg(&dir)];
        all.extend(&args);
        let r = emsus(&all, DEADLINE);
        assert_eq!(r.code, Some(2), "{args:?}: {}", r.stderr);
        assert!(r.stderr.contains(says), "{args:?}: {}", r.stderr);
    }
    let nowhere = emsus(
        &["fault", "/nonexistent", "process:plant", "kill"],
        DEADLINE,
    );
    assert_eq!(nowhere.code, Some(2));
    assert!(nowhere.stderr.contains("roles.json"), "{}", nowhere.stderr);
}

#[test]
fn emsus_fault_stops_a_controller_by_hand_and_its_corner_goes_passive_until_it_is_back() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, _) = support::stepping(
        &[
            "scenarios/c-grade-road.toml",
            "--set",
            "duration_s=2",
            "--csv",
        ],
        &dir,
    );
    let hit = emsus(
        &[
            "fault",
            path_arg(&dir),
            "process:controller:RL",
            "stop",
            "--for-s",
            "0.3",
        ],
        DEADLINE,
    );
    assert_eq!(hit.code, Some(0), "{}", hit.stderr);
    assert!(
        hit.stdout.contains("continued controller:RL"),
        "{}",
        hit.stdout
    );
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    let csv = read_csv(&dir.join("timeseries.csv"));
    // Paced, a 0.3 s stop is 0.3 s of steps of zero current at RL (less the stall limit, five
    // steps when paced), while the other corners go on. The steps a wall second holds are the
    // run's own (a loaded machine paces slower than 1 kHz), and a loaded machine may wake the
    // supervisor's continue late: up to half a second is allowed for that.
    let s = summary(&dir);
    let per_s = s["steps_per_s"].as_f64().expect("steps_per_s");
    let current = &csv.columns["current_rl"];
    let longest_passive = current
        .split(|i| i.abs() > 1e-6)
        .map(<[f64]>::len)
        .max()
        .unwrap_or(0) as f64;
    assert!(
        longest_passive >= 0.5 * 0.3 * per_s && longest_passive <= (0.3 + 0.5) * per_s,
        "RL passive for {longest_passive} steps at {per_s} steps/s"
    );
    assert!(current[current.len() - 100..].iter().any(|i| i.abs() > 0.1));
    assert!(s["bus"]["skipped_for_stalled"].as_u64().expect("skipped") > 0);
}

#[test]
fn an_interrupted_fault_command_still_has_its_stopped_role_continued_and_the_run_finishes() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = paced(&dir, 3);
    let mut hit = support::spawn(&[
        "fault",
        path_arg(&dir),
        "process:plant",
        "stop",
        "--for-s",
        "2",
    ]);
    hit.wait_line(DEADLINE, |l| l.starts_with("stopped plant"));
    // Ctrl-C on the fault command while its role is stopped.
    support::signal(hit.pid, "INT");
    hit.wait_exit(DEADLINE);
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    let s = summary(&dir);
    assert_eq!(s["steps"], 3000, "{s}");
    let f = &s["faults"][0];
    assert_eq!(
        (&f["target"], &f["kind"], &f["manual"]),
        (&"process:plant".into(), &"stop".into(), &true.into()),
        "{f}"
    );
    assert_eq!(s["bus"]["continued_stops"], serde_json::json!([]), "{s}");
}

#[test]
fn a_role_stopped_by_another_process_is_continued_by_the_supervisor_and_reported() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = paced(&dir, 3);
    let plant = support::child_pid(run.pid, &["role", "plant"]).expect("plant");
    support::signal(&plant, "STOP");
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    let s = summary(&dir);
    assert_eq!(s["steps"], 3000, "{s}");
    let continued = s["bus"]["continued_stops"]
        .as_array()
        .expect("continued_stops");
    assert_eq!(continued.len(), 1, "{s}");
    assert!(
        continued[0]
            .as_str()
            .expect("text")
            .starts_with("plant (pid"),
        "{s}"
    );
}

#[test]
fn a_stop_longer_than_the_roles_wait_for_a_sample_is_refused_by_the_supervisor() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = paced(&dir, 5);
    let hit = emsus(
        &[
            "fault",
            path_arg(&dir),
            "process:road",
            "stop",
            "--for-s",
            "30",
        ],
        DEADLINE,
    );
    assert_eq!(hit.code, Some(1), "{}", hit.stderr);
    assert!(hit.stderr.contains("at most 9 s"), "{}", hit.stderr);
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    assert_eq!(summary(&dir)["faults"], serde_json::json!([]));
}
