//! `emsus fault`: faults injected by hand into a running bus run.

mod support;

use support::{DEADLINE, emsus, path_arg, read_csv, summary};

#[test]
fn emsus_fault_kills_a_role_of_a_running_run_and_rejects_what_it_cannot_inject() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, _) = support::stepping(
        &["scenarios/c-grade-road.toml", "--set", "duration_s=2"],
        &dir,
    );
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
    // Paced at 1 kHz, a 0.3 s stop is about 300 steps of zero current at RL (less the stall
    // limit, five steps when paced), while the other corners go on.
    let current = &csv.columns["current_rl"];
    let longest_passive = current
        .split(|i| i.abs() > 1e-6)
        .map(<[f64]>::len)
        .max()
        .unwrap_or(0);
    assert!(
        (150..600).contains(&longest_passive),
        "RL passive for {longest_passive} steps"
    );
    assert!(current[current.len() - 100..].iter().any(|i| i.abs() > 0.1));
    assert!(
        summary(&dir)["bus"]["skipped_for_stalled"]
            .as_u64()
            .expect("skipped")
            > 0
    );
}
