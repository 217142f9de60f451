//! Process faults through the real binary: a killed or stopped role, a lost road, a killed
//! supervisor, a kill matrix, and what a running run leaves readable to others.

mod support;

use std::path::Path;

use support::faults::*;
use support::{DEADLINE, emsus, path_arg, read_csv, summary};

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
    // The handling names every corner, not the first one.
    assert_eq!(
        s["faults"][0]["handling"], "all corners: no force (passive struts)",
        "{s}"
    );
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
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("the recording decodes");
    // The summary says what the file holds: the logger closed it with every collected step.
    assert!(rec.closed);
    assert_eq!(s["recording"]["closed"], true, "{s}");
    assert_eq!(s["recording"]["frames"], rec.frames(), "{s}");
    assert!(rec.frames() > steps, "{} frames", rec.frames());
    assert_eq!(s["recording"]["complete"], true, "{s}");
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
    let gone = |pid: &String| !Path::new(&format!("/proc/{pid}")).exists() || zombie(pid);
    let logger = children
        .iter()
        .find(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| c.contains("logger"))
        })
        .cloned();
    // The kernel kills the stepping roles with their supervisor (no scheduling can delay a
    // SIGKILL's effect for long); the logger is sent SIGTERM and first closes its recording.
    support::wait_until(
        std::time::Duration::from_secs(1),
        "every stepping role gone",
        || {
            children
                .iter()
                .filter(|pid| Some(*pid) != logger.as_ref())
                .all(gone)
        },
    );
    support::wait_until(
        std::time::Duration::from_secs(10),
        "the logger gone",
        || logger.iter().all(gone),
    );
    let clean = emsus(&["clean"], DEADLINE);
    assert_eq!(clean.code, Some(0), "{}", clean.stderr);
    assert_eq!(support::shm_files_of(&prefix), Vec::<String>::new());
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
fn another_user_writing_into_every_domain_segment_cannot_make_a_run_fail() {
    // Needs root to create the second user (CI runs as root).
    let root_user = std::process::Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
    if !root_user {
        eprintln!("skipped: creating the attacker's user needs root");
        return;
    }
    let user = format!("emsusatk{}", std::process::id() % 100_000);
    let made = std::process::Command::new("useradd")
        .args(["--no-create-home", "--shell", "/bin/sh", &user])
        .status()
        .expect("useradd");
    assert!(made.success(), "useradd {user}");
    // For at most 60 s, write 16 bytes of 0xff into every domain segment it can open.
    let attack = "end=$(( $(date +%s) + 60 )); while [ $(date +%s) -lt $end ]; do \
                  for f in /dev/shm/emsus_*global_mgmt; do [ -e \"$f\" ] && \
                  printf '\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377\\377' \
                  2>/dev/null 1<>\"$f\"; done; done";
    let mut attacker = std::process::Command::new("runuser")
        .args(["-u", &user, "--", "sh", "-c", attack])
        .spawn()
        .expect("start the attacker");
    let tmp = tempfile::tempdir().expect("temp dir");
    let runs: Vec<_> = (0..3)
        .map(|i| {
            let dir = tmp.path().join(format!("run{i}"));
            std::thread::spawn(move || {
                let args = ["run", "scenarios/speed-bump.toml", "--no-record", "--out"];
                let mut args = args.to_vec();
                args.push(path_arg(&dir));
                emsus(&args, DEADLINE)
            })
        })
        .collect();
    let results: Vec<_> = runs.into_iter().map(|r| r.join().expect("run")).collect();
    // Killing runuser leaves its shell writing into the segments of the other tests' runs (one
    // of them then found a file of its run left behind): end every process of the user, and
    // remove the user once nothing of it is left (a killed child stays a zombie for a moment,
    // and userdel refuses a user with a process, zombie or not).
    let _ = attacker.kill();
    let _ = attacker.wait();
    let quiet = |program: &str, args: &[&str]| {
        std::process::Command::new(program)
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    support::wait_until(DEADLINE, "the attacker and its user are gone", || {
        quiet("pkill", &["-KILL", "-u", &user]);
        quiet("userdel", &[&user]);
        !quiet("id", &["-u", &user])
    });
    for r in results {
        assert_eq!(r.code, Some(0), "a run failed under attack:\n{}", r.stderr);
    }
}

#[test]
fn ctrl_c_during_start_up_leaves_no_file_of_the_run_behind() {
    // Early and later in the start-up: once the roles file is written, and once the roles have
    // made more and more of their nodes and ports.
    for files in [0, 4, 12, 24, 40] {
        let tmp = tempfile::tempdir().expect("temp dir");
        let dir = tmp.path().join("run");
        let mut run =
            support::spawn(&["run", "scenarios/speed-bump.toml", "--out", path_arg(&dir)]);
        let roles = dir.join("roles.json");
        support::wait_until(DEADLINE, "roles.json", || roles.exists());
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&roles).expect("roles")).expect("json");
        let prefix = format!("emsus_{}_", doc["run_id"].as_str().expect("run_id"));
        support::wait_until(DEADLINE, "the roles start", || {
            support::shm_files_of(&prefix).len() >= files
        });
        support::signal(run.pid, "INT");
        let code = run.wait_exit(DEADLINE);
        assert!(
            matches!(code, Some(130) | Some(0)),
            "{code:?}: {}",
            run.seen.join("\n")
        );
        assert_eq!(
            support::shm_files_of(&prefix),
            Vec::<String>::new(),
            "after {files} files"
        );
    }
}

#[test]
fn a_lost_front_controller_turns_the_rear_preview_off_and_the_run_goes_on() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let base = std::fs::read_to_string(support::root().join("scenarios/c-grade-road-preview.toml"))
        .expect("scenario");
    let scenario = tmp.path().join("lost-front.toml");
    std::fs::write(
        &scenario,
        format!(
            "{base}\n[[fault]]\nat_s = 2.0\ntarget = \"process:controller:FL\"\nkind = \"kill\"\n"
        ),
    )
    .expect("write scenario");
    let dir = tmp.path().join("run");
    let csv = run_csv(&scenario, &dir, &[]);
    let s = summary(&dir);
    let k = detected(&s);
    assert!(s["bus"]["lost_roles"]["controller:FL"].is_u64(), "{s}");
    assert_eq!(csv.rows, 5001);
    // RR keeps its preview from FR; RL's is off from the loss on, its feedback is not.
    let warm_up = support::preview_warm_up_steps(20.0, 0.001);
    let (rl, rr) = (&s["preview"]["RL"], &s["preview"]["RR"]);
    assert_eq!(rr["without"], warm_up, "{s}");
    let rl_without = rl["without"].as_u64().expect("counts");
    assert!(
        rl_without >= warm_up + (5001 - k as u64) - 20,
        "RL without its preview {rl_without} steps, lost at {k}: {s}"
    );
    assert!(rl["with"].as_u64().expect("counts") > 1000, "{s}");
    assert_eq!(s["commands"]["RL"]["missing"], 0, "{s}");
    assert!(
        csv.columns["current_rl"][k + 100..]
            .iter()
            .any(|i| i.abs() > 0.1),
        "RL still controls"
    );
    let log = std::fs::read_to_string(dir.join("logs/controller-RL.log")).expect("RL log");
    assert!(log.contains("rear preview off"), "{log}");
}

#[test]
fn a_controller_stop_that_ends_in_the_last_steps_leaves_a_complete_run_that_succeeds() {
    // The stop ends 50 steps before the end: the states the controller waited for are gone, so it
    // could never report done; every step was collected all the same.
    let tmp = tempfile::tempdir().expect("temp dir");
    let s = tmp.path().join("late-stop.toml");
    std::fs::write(
        &s,
        "name = \"late-stop\"\nduration_s = 1.0\nspeed_kmh = 20.0\n[road]\nkind = \"flat\"\n\
         [controller]\nkind = \"pid\"\n[[fault]]\nat_s = 0.3\nuntil_s = 0.95\n\
         target = \"process:controller:FL\"\nkind = \"stop\"\n",
    )
    .expect("scenario");
    let out = tmp.path().join("run");
    let r = emsus(
        &["run", path_arg(&s), "--no-record", "--out", path_arg(&out)],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let sum = summary(&out);
    assert_eq!(sum["steps"], 1000, "{sum}");
    assert!(sum["bus"]["failure"].is_null(), "{sum}");
    assert_eq!(sum["faults"][0]["ended_step"], 950, "{sum}");
    // On a slow machine it may catch up in the 50 steps left; else it is ended and counted lost.
    let recovered = sum["faults"][0]["recovered_step"].is_number();
    let lost = sum["bus"]["lost_roles"]["controller:FL"].is_number();
    assert!(
        recovered != lost,
        "neither recovered nor lost, or both: {sum}"
    );
}

#[test]
fn two_stopped_controllers_go_passive_and_the_bus_keeps_its_speed_until_they_are_back() {
    // FL and FR stopped together, then continued: the plant skips both in one wait, not one
    // stall limit per state for each (which made the bus crawl at a few steps per second).
    let tmp = tempfile::tempdir().expect("temp dir");
    let s = tmp.path().join("two-stops.toml");
    let stop = |c: &str| {
        format!(
            "[[fault]]\nat_s = 0.5\nuntil_s = 1.5\ntarget = \"process:controller:{c}\"\nkind = \"stop\"\n"
        )
    };
    std::fs::write(
        &s,
        format!(
            "name = \"two-stops\"\nduration_s = 4.0\nspeed_kmh = 20.0\n[road]\nkind = \"iso8608\"\n\
             class = \"C\"\n[controller]\nkind = \"pid\"\n{}{}",
            stop("FL"),
            stop("FR")
        ),
    )
    .expect("scenario");
    let dir = tmp.path().join("run");
    let csv = run_csv(&s, &dir, &[]);
    let sum = summary(&dir);
    assert_eq!(csv.rows, 4001);
    assert!(
        sum["bus"]["skipped_for_stalled"].as_u64().expect("skipped") > 0,
        "{sum}"
    );
    for (i, corner) in ["fl", "fr"].iter().enumerate() {
        let f = &sum["faults"][i];
        let k = f["detected_step"].as_u64().unwrap_or_else(|| panic!("{f}")) as usize;
        let back = f["recovered_step"]
            .as_u64()
            .unwrap_or_else(|| panic!("{f}")) as usize;
        let current = &csv.columns[&format!("current_{corner}")];
        assert!(
            current[k + 5..back].iter().all(|a| a.abs() < 1e-6),
            "{corner}: passive from {k} to {back}"
        );
        assert!(
            current[back..].iter().any(|a| a.abs() > 0.1),
            "{corner} back"
        );
    }
    // The other corners were controlled throughout.
    assert!(
        csv.columns["current_rl"][1000..1500]
            .iter()
            .any(|a| a.abs() > 0.1)
    );
}
