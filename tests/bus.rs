//! The multi-process bus through the real binary: every role its own process over iceoryx2
//! shared memory. Each run gets its own prefix (a fresh run id), so the tests run in parallel.

mod support;

use std::path::Path;
use std::time::Duration;

use support::{DEADLINE, emsus, path_arg, read_csv, shm_files_of, spawn, summary};

fn run_ok(args: &[&str]) -> serde_json::Value {
    let run = emsus(args, DEADLINE);
    assert_eq!(
        run.code,
        Some(0),
        "{args:?}\nstdout:\n{}\nstderr:\n{}",
        run.stdout,
        run.stderr
    );
    let dir = args
        .iter()
        .position(|a| *a == "--out")
        .map(|i| args[i + 1])
        .expect("--out");
    summary(Path::new(dir))
}

#[test]
fn multi_process_runs_are_byte_identical_to_in_process_runs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for scenario in [
        "scenarios/c-grade-road.toml",
        "scenarios/speed-bump.toml",
        "scenarios/actuator-fault-fl.toml",
    ] {
        let mp = tmp.path().join("mp");
        let ip = tmp.path().join("ip");
        let m = run_ok(&["run", scenario, "--csv", "--out", path_arg(&mp)]);
        let i = run_ok(&[
            "run",
            scenario,
            "--in-process",
            "--csv",
            "--out",
            path_arg(&ip),
        ]);
        assert_eq!(m["mode"], "multi-process");
        assert_eq!(i["mode"], "in-process");
        let (a, b) = (
            std::fs::read(mp.join("timeseries.csv")).expect("csv"),
            std::fs::read(ip.join("timeseries.csv")).expect("csv"),
        );
        assert!(
            a == b,
            "{scenario}: timeseries.csv differs between the runners"
        );
        assert_eq!(m["metrics"], i["metrics"], "{scenario}");
        assert_eq!(m["steps"], i["steps"]);
        let bus = &m["bus"];
        assert_eq!(bus["rows"], 5001);
        // The plant times its own stepping: about the supervisor's span, from the start command
        // to the last row it collected. The plant stops its clock just after the last output
        // reaches it, which can be after the supervisor's poll found it: by microseconds on an
        // idle machine, by as long as the plant waits for a CPU on a loaded one (53 ms seen
        // with the test binaries sharing two cores).
        let plant = bus["plant_stepping_s"].as_f64().expect("plant_stepping_s");
        let span = bus["stepping_s"].as_f64().expect("stepping_s");
        assert!(
            plant > 0.5 * span && plant <= 1.1 * span + 0.1,
            "plant {plant} s, supervisor {span} s"
        );
        for (role, n) in bus["rejected_samples"].as_object().expect("rejected") {
            assert_eq!(n, 0, "{role} rejected samples");
        }
        assert_eq!(
            bus["leftover_resources"].as_array().map(Vec::len),
            Some(0),
            "{bus}"
        );
        for d in [&mp, &ip] {
            std::fs::remove_dir_all(d).expect("clean");
        }
    }
}

#[test]
fn three_concurrent_runs_are_isolated_and_agree() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dirs: Vec<_> = (0..3).map(|i| tmp.path().join(format!("run{i}"))).collect();
    let mut runs: Vec<_> = dirs
        .iter()
        .map(|d| {
            spawn(&[
                "run",
                "scenarios/c-grade-road.toml",
                "--set",
                "duration_s=2",
                "--csv",
                "--out",
                path_arg(d),
            ])
        })
        .collect();
    for r in &mut runs {
        assert_eq!(r.wait_exit(DEADLINE), Some(0), "{}", r.seen.join("\n"));
    }
    let csv: Vec<Vec<u8>> = dirs
        .iter()
        .map(|d| std::fs::read(d.join("timeseries.csv")).expect("csv"))
        .collect();
    assert!(
        csv[0] == csv[1] && csv[1] == csv[2],
        "concurrent runs disagree"
    );
    let prefixes: Vec<String> = dirs
        .iter()
        .map(|d| {
            summary(d)["bus"]["prefix"]
                .as_str()
                .expect("prefix")
                .to_string()
        })
        .collect();
    assert!(prefixes[0] != prefixes[1] && prefixes[1] != prefixes[2] && prefixes[0] != prefixes[2]);
}

#[test]
fn a_run_leaves_nothing_in_shared_memory_or_the_iceoryx2_root() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let s = run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--set",
        "duration_s=1",
        "--out",
        path_arg(&dir),
    ]);
    let prefix = s["bus"]["prefix"].as_str().expect("prefix");
    assert!(prefix.starts_with("emsus_"), "{prefix}");
    assert_eq!(shm_files_of(prefix), Vec::<String>::new());
}

/// A paced run of the C road (5 s of wall time) with its CSV, once it is stepping.
fn stepping_realtime_run(dir: &Path) -> support::Spawned {
    support::stepping(&["scenarios/c-grade-road.toml", "--csv"], dir).0
}

#[test]
fn ctrl_c_stops_the_run_with_exit_code_130_and_complete_outputs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    // Real time, so that the run is still going when the signal comes.
    let mut run = stepping_realtime_run(&dir);
    support::signal(run.pid, "INT");
    assert_eq!(
        run.wait_exit(Duration::from_secs(5)),
        Some(130),
        "{}",
        run.seen.join("\n")
    );
    let s = summary(&dir);
    assert_eq!(s["interrupted"], true);
    let steps = s["steps"].as_u64().expect("steps");
    assert!(steps > 0 && steps < 5000, "{steps}");
    let csv = read_csv(&dir.join("timeseries.csv"));
    assert_eq!(
        csv.rows as u64,
        steps + 1,
        "every collected step is in the CSV"
    );
    assert_eq!(
        shm_files_of(s["bus"]["prefix"].as_str().expect("prefix")),
        Vec::<String>::new()
    );
}

#[test]
fn losing_the_plant_ends_the_run_naming_it_with_complete_outputs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = stepping_realtime_run(&dir);
    let log = std::fs::read_to_string(dir.join("logs/plant.log")).expect("log");
    assert!(log.contains("starting"), "{log}");
    let victim = support::child_pid(run.pid, &["role", "plant"]).expect("plant");
    support::signal(&victim, "9");
    let code = run.wait_exit(Duration::from_secs(15));
    assert_eq!(code, Some(1), "{}", run.seen.join("\n"));
    let all = run.seen.join("\n");
    assert!(all.contains("role plant ended"), "{all}");
    assert!(all.contains("plant.log"), "{all}");
    // The outputs hold every step up to where the run stopped.
    let s = summary(&dir);
    assert!(s["bus"]["failure"].as_str().is_some(), "{s}");
    let steps = s["steps"].as_u64().expect("steps");
    assert_eq!(read_csv(&dir.join("timeseries.csv")).rows as u64, steps + 1);
    // The logger was asked to close its recording: it is whole, up to where the run stopped.
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert!(rec.closed, "the recording was closed");
    let last = rec.events["events"].last().expect("events");
    assert!(last.1.starts_with("run stopped after step"), "{last:?}");
}

#[test]
fn realtime_runs_report_deadlines_and_latency() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let s = run_ok(&[
        "run",
        "scenarios/speed-bump.toml",
        "--realtime",
        "--set",
        "duration_s=1",
        "--out",
        path_arg(&dir),
    ]);
    let rt = &s["bus"]["realtime"];
    assert!(rt["deadline_misses"].as_u64().is_some(), "{s}");
    let p99 = rt["latency_p99_s"].as_f64().expect("p99");
    assert!(p99 > 0.0 && p99 < 1.0, "{p99}");
    // Paced, the logger never delays a step: a frame it could not keep up with (a loaded
    // machine) is dropped and counted, so every step is in the file or in the count.
    let r = &s["recording"];
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert_eq!(r["frames"], rec.frames(), "{s}");
    let dropped = r["dropped"].as_u64().expect("dropped");
    assert_eq!(rec.frames() + dropped, 1001, "{s}");
    assert_eq!(r["complete"], true, "{s}");
    // Paced: 1000 steps of 1 ms take about a second.
    assert!(s["wall_s"].as_f64().expect("wall") >= 0.99, "{s}");
}

/// A 1 s bus run of the speed bump with its CSV, in `dir`, waiting for controller:FL to be
/// started by hand, and the command line it printed for it.
fn run_waiting_for_fl(dir: &Path) -> (support::Spawned, Vec<String>) {
    let mut run = spawn(&[
        "run",
        "scenarios/speed-bump.toml",
        "--set",
        "duration_s=1",
        "--external",
        "controller:FL",
        "--csv",
        "--out",
        path_arg(dir),
    ]);
    run.wait_line(Duration::from_secs(30), |l| {
        l.starts_with("start controller:FL yourself")
    });
    let command = run.wait_line(Duration::from_secs(5), |l| l.contains(" role controller "));
    let args = command.split_whitespace().map(str::to_string).collect();
    (run, args)
}

/// Runs a role's command line (program first) in the workspace root, killed past the deadline (a
/// role that hangs fails the test instead of holding the suite).
fn start_role(args: &[String]) -> support::Run {
    let mut command = std::process::Command::new(&args[0]);
    command.args(&args[1..]).current_dir(support::root());
    support::run_command(command, DEADLINE)
}

#[test]
fn an_external_role_started_by_hand_joins_the_run() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, command) = run_waiting_for_fl(&dir);
    let role = start_role(&command);
    assert_eq!(role.code, Some(0), "{}", role.stderr);
    assert_eq!(run.wait_exit(DEADLINE), Some(0), "{}", run.seen.join("\n"));
    assert_eq!(read_csv(&dir.join("timeseries.csv")).rows, 1001);
}

#[test]
fn an_external_role_started_with_another_scenario_is_refused_naming_both() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let (mut run, mut args) = run_waiting_for_fl(&dir);
    // The printed command, with the other shipped scenario in place of the run's copy.
    let at = args
        .iter()
        .position(|a| a == "--scenario")
        .expect("--scenario")
        + 1;
    args[at] = "scenarios/c-grade-road.toml".into();
    let role = start_role(&args);
    let role_err = &role.stderr;
    assert_ne!(role.code, Some(0), "{role_err}");
    assert!(
        role_err.contains("the supervisor refused this role"),
        "{role_err}"
    );
    assert_eq!(run.wait_exit(DEADLINE), Some(1), "{}", run.seen.join("\n"));
    let all = run.seen.join("\n");
    assert!(
        all.contains("refused the controller:FL: it steps scenario"),
        "{all}"
    );
    // Both fingerprints are named, and they differ.
    let hashes: Vec<&str> = all
        .split_whitespace()
        .filter(|w| w.len() == 16 && w.chars().all(|c| c.is_ascii_hexdigit()))
        .collect();
    assert!(hashes.len() >= 2 && hashes[0] != hashes[1], "{all}");
    assert!(
        role_err.contains(hashes[0]) && role_err.contains(hashes[1]),
        "{role_err}"
    );
}

#[test]
fn a_role_that_never_comes_is_reported_after_the_ready_deadline() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/speed-bump.toml",
            "--external",
            "road",
            "--ready-timeout-s",
            "1",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert!(
        run.stderr.contains("roles not Ready within 1 s: road"),
        "{}",
        run.stderr
    );
    // The logger, told to stop while it waited for the start, closed its file and went.
    assert!(
        !run.stderr.contains("did not exit in time"),
        "{}",
        run.stderr
    );
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording decodes");
    assert!(rec.closed && rec.frames() == 0);
    let clean = emsus(&["clean"], DEADLINE);
    assert_eq!(clean.code, Some(0), "{}", clean.stderr);
}

#[test]
fn a_road_that_takes_longer_to_make_than_the_ready_deadline_is_waited_for_while_it_shows_progress()
{
    // 100 000 harmonics summed one by one over 8 s of road make a few seconds of synthesis (3.6 s
    // here) against a 1 s ready deadline (the road tells its progress every 0.25 s); the
    // in-process run of the same road is the reference.
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut csvs = Vec::new();
    for runner in ["--ready-timeout-s=1", "--in-process"] {
        let dir = tmp.path().join(runner.trim_start_matches('-'));
        let run = emsus(
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--set",
                "duration_s=8",
                "--set",
                "road.harmonics=100000",
                "--set",
                "road.synthesis=sum",
                runner,
                "--no-record",
                "--csv",
                "--out",
                path_arg(&dir),
            ],
            DEADLINE,
        );
        assert_eq!(run.code, Some(0), "{runner}: {}", run.stderr);
        assert_eq!(read_csv(&dir.join("timeseries.csv")).rows, 8001);
        if runner != "--in-process" {
            assert!(
                run.stderr.contains("waiting for the road: preparing"),
                "{}",
                run.stderr
            );
        }
        csvs.push(std::fs::read(dir.join("timeseries.csv")).expect("csv"));
    }
    assert!(
        csvs[0] == csvs[1],
        "the bus run's road is the in-process run's"
    );
}
