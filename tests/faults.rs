//! Faults through the real binary: a failed actuator leaves a passive strut, an invalid command
//! gets zero current, and every fault is reported in the summary and the recording.

mod support;

use std::path::{Path, PathBuf};

use support::{Csv, DEADLINE, emsus, path_arg, read_csv, summary};

/// `scenarios/actuator-fault-fl.toml` with its `[[fault]]` replaced by `fault` (TOML lines).
fn with_fault(dir: &Path, name: &str, fault: &str) -> PathBuf {
    let base = std::fs::read_to_string(support::root().join("scenarios/actuator-fault-fl.toml"))
        .expect("scenario");
    let head = &base[..base.find("[[fault]]").expect("a fault")];
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{head}[[fault]]\n{fault}\n")).expect("write scenario");
    path
}

fn run_csv(scenario: &Path, dir: &Path, extra: &[&str]) -> Csv {
    let mut args = vec![
        "run",
        path_arg(scenario),
        "--csv",
        "--no-record",
        "--out",
        path_arg(dir),
    ];
    args.extend(extra);
    let run = emsus(&args, DEADLINE);
    assert_eq!(run.code, Some(0), "{args:?}\n{}", run.stderr);
    read_csv(&dir.join("timeseries.csv"))
}

fn all_finite(csv: &Csv, except: &[&str]) {
    for (name, column) in &csv.columns {
        if except.contains(&name.as_str()) {
            continue;
        }
        assert!(
            column.iter().all(|x| x.is_finite()),
            "{name} has NaN or inf"
        );
    }
}

#[test]
fn an_open_circuit_leaves_a_passive_strut_at_that_corner() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let open = run_csv(
        &support::root().join("scenarios/actuator-fault-fl.toml"),
        &tmp.path().join("open"),
        &["--in-process"],
    );
    // The reference: the same run with the FL actuator giving no force from the same step by
    // another route (its force scaled by zero while its coil keeps being driven).
    let zero = with_fault(
        tmp.path(),
        "zero",
        "at_s = 2.0\ntarget = \"actuator:FL\"\nkind = \"derate\"\nfactor = 0.0",
    );
    let reference = run_csv(&zero, &tmp.path().join("ref"), &["--in-process"]);
    let k0 = 2000;
    for col in ["defl_fl", "tyre_fl", "defl_rr", "heave_acc"] {
        let (a, b) = (&open.columns[col], &reference.columns[col]);
        for k in k0..open.rows {
            assert_eq!(a[k].to_bits(), b[k].to_bits(), "{col} at step {k}");
        }
    }
    for k in k0..open.rows {
        assert_eq!(open.columns["force_fl"][k], 0.0, "force at step {k}");
        assert_eq!(open.columns["current_fl"][k], 0.0, "current at step {k}");
    }
    assert!(reference.columns["current_fl"][k0 + 100].abs() > 0.0);
    // Before the fault the FL actuator pushed; the other corners keep pushing after it.
    assert!(
        open.columns["force_fl"][..k0]
            .iter()
            .any(|f| f.abs() > 10.0)
    );
    assert!(
        open.columns["force_fr"][k0..]
            .iter()
            .any(|f| f.abs() > 10.0)
    );
    all_finite(&open, &[]);
    assert!(open.columns["defl_fl"].iter().all(|d| d.abs() < 0.1));
}

#[test]
fn faults_are_reported_in_the_summary_and_the_recording_of_a_bus_run() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/actuator-fault-fl.toml",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let s = summary(&dir);
    let f = &s["faults"][0];
    assert_eq!(f["target"], "actuator:FL", "{s}");
    assert_eq!(f["kind"], "open-circuit");
    assert_eq!(f["injected_step"], 2000);
    assert_eq!(f["detected_step"], 2000);
    assert_eq!(f["handled_step"], 2000);
    let before = s["metrics_before_fault"]["heave_acc_rms"]
        .as_f64()
        .expect("before");
    let after = s["metrics_after_fault"]["heave_acc_rms"]
        .as_f64()
        .expect("after");
    assert!(before > 0.0 && after > 0.0, "{s}");
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording");
    let events = &rec.events["events"];
    let at = |prefix: &str| {
        events
            .iter()
            .find(|(_, t)| t.starts_with(prefix))
            .map(|(k, _)| *k)
    };
    assert_eq!(at("fault 0 injected"), Some(2000), "{events:?}");
    assert_eq!(at("fault 0 detected and handled"), Some(2000), "{events:?}");
}

#[test]
fn a_controller_sending_nan_or_out_of_range_gets_zero_current_within_five_steps() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for (name, kind) in [("nan", "nan"), ("range", "out-of-range")] {
        let scenario = with_fault(
            tmp.path(),
            name,
            &format!("at_s = 1.0\nuntil_s = 3.0\ntarget = \"controller:RR\"\nkind = \"{kind}\""),
        );
        let dir = tmp.path().join(name);
        let csv = run_csv(&scenario, &dir, &[]);
        for k in 1005..3000 {
            assert!(
                csv.columns["current_rr"][k].abs() < 1e-6,
                "{kind}: current {} at step {k}",
                csv.columns["current_rr"][k]
            );
        }
        // The corner comes back when the controller does.
        assert!(
            csv.columns["current_rr"][3100..]
                .iter()
                .any(|i| i.abs() > 0.1)
        );
        all_finite(&csv, &["command_rr"]);
        let f = &summary(&dir)["faults"][0];
        assert_eq!(f["detected_step"], 1000, "{f}");
        assert_eq!(f["ended_step"], 3000, "{f}");
    }
}

/// A bus run of a shipped scenario with its CSV; exits 0.
fn bus_run(scenario: &str, dir: &Path) -> (Csv, serde_json::Value) {
    let csv = run_csv(&support::root().join(scenario), dir, &[]);
    (csv, summary(dir))
}

fn detected(s: &serde_json::Value) -> usize {
    let f = &s["faults"][0];
    let k = f["detected_step"].as_u64().unwrap_or_else(|| panic!("{s}"));
    assert!(k >= f["injected_step"].as_u64().expect("injected"), "{f}");
    assert_eq!(f["handled_step"], k, "{f}");
    k as usize
}

#[test]
fn a_killed_controller_leaves_its_corner_passive_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (csv, s) = bus_run("scenarios/controller-crash.toml", &dir);
    let k = detected(&s);
    assert!(s["bus"]["lost_roles"]["controller:RR"].is_u64(), "{s}");
    // Zero current from the step the command went missing: within five steps it is gone.
    for i in k + 5..csv.rows {
        assert!(csv.columns["current_rr"][i].abs() < 1e-6, "step {i}");
        assert!(csv.columns["force_rr"][i].abs() < 1e-3, "step {i}");
    }
    assert!(csv.columns["force_fl"][k..].iter().any(|f| f.abs() > 10.0));
    all_finite(&csv, &["command_rr"]);
    assert_eq!(csv.rows, 5001);
    assert_eq!(
        support::shm_files_of(s["bus"]["prefix"].as_str().expect("prefix")),
        Vec::<String>::new()
    );
}

#[test]
fn a_killed_actuator_process_means_no_force_at_any_corner() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (csv, s) = bus_run("scenarios/actuator-process-crash.toml", &dir);
    let k = detected(&s);
    for c in ["fl", "fr", "rl", "rr"] {
        let force = &csv.columns[&format!("force_{c}")];
        assert!(
            force[..k].iter().any(|f| f.abs() > 10.0),
            "{c} pushed before"
        );
        assert!(
            force[k..].iter().all(|f| *f == 0.0),
            "{c} pushes after the loss"
        );
    }
    all_finite(
        &csv,
        &["command_fl", "command_fr", "command_rl", "command_rr"],
    );
    assert_eq!(csv.rows, 5001);
}

#[test]
fn losing_the_road_to_a_fault_ends_the_run_with_exit_1_and_complete_outputs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = with_fault(
        tmp.path(),
        "road",
        "at_s = 1.0\ntarget = \"process:road\"\nkind = \"kill\"",
    );
    let dir = tmp.path().join("run");
    let run = emsus(
        &["run", path_arg(&scenario), "--csv", "--out", path_arg(&dir)],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert!(run.stderr.contains("role road ended"), "{}", run.stderr);
    let s = summary(&dir);
    let steps = s["steps"].as_u64().expect("steps");
    assert!(steps >= 1000, "{s}");
    assert_eq!(read_csv(&dir.join("timeseries.csv")).rows as u64, steps + 1);
    assert!(emsus_logger::read(&dir.join("recording.rrd")).is_ok());
}

#[test]
fn when_the_supervisor_is_killed_every_role_ends_within_a_second_and_clean_removes_the_rest() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, prefix) = support::stepping(&["scenarios/c-grade-road.toml"], &dir);
    let children: Vec<String> =
        std::fs::read_to_string(format!("/proc/{0}/task/{0}/children", run.pid))
            .expect("children")
            .split_whitespace()
            .map(str::to_string)
            .collect();
    assert_eq!(children.len(), 8, "seven stepping roles and the logger");
    support::signal(run.pid, "9");
    assert_eq!(
        run.wait_exit(std::time::Duration::from_secs(5)),
        None,
        "killed"
    );
    support::wait_until(std::time::Duration::from_secs(1), "every role gone", || {
        children
            .iter()
            .all(|pid| !Path::new(&format!("/proc/{pid}")).exists() || zombie(pid))
    });
    let clean = emsus(&["clean"], DEADLINE);
    assert_eq!(clean.code, Some(0), "{}", clean.stderr);
    assert_eq!(support::shm_files_of(&prefix), Vec::<String>::new());
}

/// A process that has ended and waits for its parent to collect it.
fn zombie(pid: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'))
    })
}

#[test]
fn a_kill_matrix_of_twenty_runs_each_losing_a_random_non_critical_role_all_finish() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let roles = [
        "process:controller:FL",
        "process:controller:FR",
        "process:controller:RL",
        "process:controller:RR",
        "process:actuator",
        "process:logger",
    ];
    // A fixed pseudo-random sequence (SplitMix64), so that a failure can be replayed.
    let mut x: u64 = 0x5eed_2026;
    let mut next = || {
        x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    for i in 0..20 {
        let role = roles[(next() % roles.len() as u64) as usize];
        // Inside the run with room to spare: the plant may lead the supervisor by some hundred
        // steps, and a role killed after its last step is not lost to the run.
        let at_ms = 100 + next() % 1300;
        let scenario = with_fault(
            tmp.path(),
            &format!("kill-{i}"),
            &format!(
                "at_s = {}\ntarget = \"{role}\"\nkind = \"kill\"",
                at_ms as f64 / 1000.0
            ),
        );
        let dir = tmp.path().join(format!("run-{i}"));
        let run = emsus(
            &[
                "run",
                path_arg(&scenario),
                "--set",
                "duration_s=2",
                "--out",
                path_arg(&dir),
            ],
            std::time::Duration::from_secs(60),
        );
        assert_eq!(
            run.code,
            Some(0),
            "run {i}: {role} at {at_ms} ms\n{}",
            run.stderr
        );
        let s = summary(&dir);
        assert_eq!(s["steps"], 2000, "run {i}: {s}");
        assert!(
            s["bus"]["lost_roles"][role.trim_start_matches("process:")].is_u64(),
            "run {i}: {role} was lost: {s}"
        );
        let rec = emsus_logger::read(&dir.join("recording.rrd"))
            .unwrap_or_else(|e| panic!("run {i}: {role}: {e}"));
        // Unless the logger itself was the one lost, the recording holds every step.
        if role != "process:logger" {
            let heave = emsus_logger::series()
                .into_iter()
                .find(|x| x.csv == "heave_acc")
                .expect("series");
            let n = rec.series("", &heave).map_or(0, |v| v.len());
            assert_eq!(n, 2001, "run {i}: {role}");
        }
        let prefix = s["bus"]["prefix"].as_str().expect("prefix");
        assert_eq!(
            support::shm_files_of(prefix),
            Vec::<String>::new(),
            "run {i}"
        );
    }
}

#[test]
fn every_file_of_a_running_run_is_owner_only() {
    use std::os::unix::fs::PermissionsExt as _;
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, prefix) = support::stepping(
        &["scenarios/speed-bump.toml", "--set", "duration_s=2"],
        &dir,
    );
    let files = support::shm_files_of(&prefix);
    assert!(files.len() > 10, "{files:?}");
    for f in &files {
        let meta = std::fs::metadata(f).expect("metadata");
        if meta.is_file() {
            let mode = meta.permissions().mode() & 0o777;
            assert_eq!(mode & 0o077, 0, "{f} is {mode:o}");
        }
    }
    assert_eq!(run.wait_exit(DEADLINE), Some(0));
}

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
fn a_stopped_road_or_a_delayed_stream_is_waited_for_and_nothing_is_lost_or_stale() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let stop =
        |target: &str| format!("at_s = 1.0\nuntil_s = 1.4\ntarget = \"{target}\"\nkind = \"stop\"");
    // 200 steps held back by 2 ms each: 0.4 s too.
    let delay = "at_s = 1.0\nuntil_s = 1.2\ntarget = \"stream:plant-state\"\nkind = \"delay\"\n\
                 delay_ms = 2.0";
    for (target, fault) in [
        ("process:road", stop("process:road")),
        ("stream:plant-state", delay.to_string()),
    ] {
        let name = target.replace(':', "-");
        let scenario = with_fault(tmp.path(), &name, &fault);
        let bus = run_csv(&scenario, &tmp.path().join(format!("{name}-bus")), &[]);
        // In process there is nothing to stop: the same run without the fault.
        let plain = run_csv(
            &scenario,
            &tmp.path().join(format!("{name}-ip")),
            &["--in-process"],
        );
        for (col, values) in &plain.columns {
            let got = &bus.columns[col];
            assert!(
                values
                    .iter()
                    .zip(got)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{target}: {col} differs"
            );
        }
        let s = summary(&tmp.path().join(format!("{name}-bus")));
        assert!(
            s["wall_s"].as_f64().expect("wall") >= 0.4,
            "{target}: the run waited 0.4 s for it: {s}"
        );
        assert_eq!(s["faults_not_applied"], serde_json::json!([]), "{s}");
    }
}

#[test]
fn a_stopped_controller_leaves_its_corner_passive_and_catches_up_when_it_is_back() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = with_fault(
        tmp.path(),
        "stop",
        "at_s = 1.0\nuntil_s = 2.5\ntarget = \"process:controller:FL\"\nkind = \"stop\"",
    );
    let dir = tmp.path().join("run");
    let csv = run_csv(&scenario, &dir, &["--stall-ms", "50"]);
    let s = summary(&dir);
    let f = &s["faults"][0];
    let k = detected(&s);
    let back = f["recovered_step"]
        .as_u64()
        .unwrap_or_else(|| panic!("{f}")) as usize;
    // Continued when the supervisor has collected step 2500; the plant may be ahead of it, by at
    // most the supervisor's buffer (2048 steps), so it is back before the run ends.
    assert!((2500..5000).contains(&back), "{f}");
    assert_eq!(f["ended_step"], 2500, "{f}");
    // Passive within five steps of its command going missing, to the step it answered again.
    for i in k + 5..back {
        assert!(
            csv.columns["current_fl"][i].abs() < 1e-6,
            "step {i} (detected {k}, back {back})"
        );
    }
    // The bus did not wait for it: the other corners and the plant went on through the stop.
    assert!(
        s["bus"]["skipped_for_stalled"].as_u64().expect("skipped") > 0,
        "{s}"
    );
    assert!(
        csv.columns["current_fl"][back..]
            .iter()
            .any(|i| i.abs() > 0.1),
        "FL active again"
    );
    assert!(
        csv.columns["current_fr"][k..back]
            .iter()
            .any(|i| i.abs() > 0.1)
    );
    // What it answered for steps the bus had left behind was dropped and counted, never used.
    assert!(
        s["bus"]["rejected_samples"]["actuator"]
            .as_u64()
            .expect("rejected")
            > 0,
        "{s}"
    );
    all_finite(&csv, &["command_fl"]);
    assert_eq!(csv.rows, 5001);
}

#[test]
fn dropped_commands_and_states_hit_the_same_steps_in_both_runners() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let plain = run_csv(
        &with_fault(
            tmp.path(),
            "none",
            "at_s = 4.9\ntarget = \"actuator:FL\"\nkind = \"derate\"\nfactor = 1.0",
        ),
        &tmp.path().join("none"),
        &["--in-process"],
    );
    for stream in ["current-command", "plant-state"] {
        let scenario = with_fault(
            tmp.path(),
            stream,
            &format!(
                "at_s = 1.0\nuntil_s = 3.0\ntarget = \"stream:{stream}\"\nkind = \"drop\"\n\
                 fraction = 0.2"
            ),
        );
        let bus_dir = tmp.path().join(format!("{stream}-bus"));
        let bus = run_csv(&scenario, &bus_dir, &[]);
        let ip = run_csv(
            &scenario,
            &tmp.path().join(format!("{stream}-ip")),
            &["--in-process"],
        );
        for (col, values) in &ip.columns {
            assert!(
                values
                    .iter()
                    .zip(&bus.columns[col])
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{stream}: {col} differs between the runners"
            );
        }
        // Nothing changes before the fault; after it, the run is another one.
        let fl = &bus.columns["current_fl"];
        assert!((0..1000).all(|k| fl[k].to_bits() == plain.columns["current_fl"][k].to_bits()));
        assert!((1000..3000).any(|k| fl[k].to_bits() != plain.columns["current_fl"][k].to_bits()));
        all_finite(&bus, &[]);
        let s = summary(&bus_dir);
        assert_eq!(s["faults_not_applied"], serde_json::json!([]), "{s}");
        if stream == "current-command" {
            // A lost command is a passive step at its corner (the step's mean current far below
            // what was sent): about a fifth of the steps inside the fault, none outside.
            let sent = &bus.columns["command_fl"];
            let share = |from: usize, to: usize| {
                let driven: Vec<usize> = (from..to).filter(|&k| sent[k].abs() > 0.1).collect();
                let lost = driven
                    .iter()
                    .filter(|&&k| fl[k].abs() < 0.25 * sent[k].abs())
                    .count();
                lost as f64 / driven.len() as f64
            };
            assert!(
                (0.14..0.26).contains(&share(1000, 3000)),
                "{}",
                share(1000, 3000)
            );
            assert_eq!(share(0, 1000), 0.0);
            assert_eq!(share(3000, 5000), 0.0);
            assert!(detected(&s) >= 1000, "{s}");
        }
    }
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
