//! Overrides apply after the effective kind: `--controller K` (or `--set controller.kind=K`)
//! decides the kind first, the file's keys of its own kind give way, and every `--set` is then
//! checked against K. The run's `scenario.toml` is the scenario that ran.

mod support;

use std::path::Path;

use support::{DEADLINE, emsus, path_arg, summary};

const C: &str = "scenarios/c-grade-road.toml";

/// `emsus run C --in-process --no-record --set duration_s=0.5 EXTRA --out DIR`.
fn run(dir: &Path, extra: &[&str]) -> support::Run {
    let mut args = vec![
        "run",
        C,
        "--in-process",
        "--no-record",
        "--set",
        "duration_s=0.5",
    ];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", path_arg(dir)]);
    emsus(&args, DEADLINE)
}

#[test]
fn a_key_of_the_kind_given_on_the_command_line_applies_and_one_of_another_kind_is_refused() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    // The file is a fuzzy PID's; lqr's preview applies once the kind is lqr.
    // (1.5 s: the rear meets the front's road a wheelbase, 0.53 s, later.)
    let preview = [
        "--controller",
        "lqr",
        "--set",
        "controller.preview=true",
        "--set",
        "duration_s=1.5",
    ];
    let r = run(&t.join("preview"), &preview);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let s = summary(&t.join("preview"));
    assert_eq!(s["controller"], "lqr");
    assert!(
        s["preview"]["RL"]["with"].as_u64().is_some_and(|n| n > 0),
        "{s}"
    );
    // The file's kp is a fuzzy PID's: it gives way to the kind an override sets.
    let r = run(&t.join("kind"), &["--set", "controller.kind=lqr"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(summary(&t.join("kind"))["controller"], "lqr");
    // An override the kind does not take is refused, naming it and the kind.
    let r = run(
        &t.join("kp"),
        &["--controller", "skyhook", "--set", "controller.kp=2"],
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("--set controller.kp=2")
            && r.stderr.contains("does not apply to kind = \"skyhook\""),
        "{}",
        r.stderr
    );
    // One it takes changes the run.
    for (name, extra) in [
        ("sky", vec!["--controller", "skyhook"]),
        (
            "sky3000",
            vec![
                "--controller",
                "skyhook",
                "--set",
                "controller.skyhook_n_s_per_m=3000",
            ],
        ),
    ] {
        let r = run(&t.join(name), &extra);
        assert_eq!(r.code, Some(0), "{name}: {}", r.stderr);
    }
    let rms = |d: &str| summary(&t.join(d))["metrics"]["heave_acc_rms"].as_f64();
    assert_ne!(rms("sky"), rms("sky3000"));
}

#[test]
fn the_runs_scenario_toml_is_the_scenario_that_ran_and_reproduces_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let first = t.join("first");
    let r = run(&first, &["--controller", "skyhook", "--csv"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let resolved = std::fs::read_to_string(first.join("scenario.toml")).expect("scenario.toml");
    assert!(resolved.contains("kind = \"skyhook\""), "{resolved}");
    assert!(
        !resolved.contains("kp ="),
        "a fuzzy PID's key in a skyhook's scenario:\n{resolved}"
    );
    let again = t.join("again");
    let r = emsus(
        &[
            "run",
            path_arg(&first.join("scenario.toml")),
            "--in-process",
            "--no-record",
            "--csv",
            "--out",
            path_arg(&again),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).expect("timeseries.csv");
    assert!(
        csv(&first) == csv(&again),
        "the resolved scenario does not reproduce the run"
    );
    assert_eq!(summary(&again)["controller"], "skyhook");
}

#[test]
fn a_sweep_axis_of_a_controller_key_goes_to_the_runs_whose_kind_takes_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let base = std::fs::canonicalize(C).unwrap_or_else(|_| support::root().join(C));
    let sweep = t.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "scenario = {:?}\n[axes]\nduration_s = [0.5]\n\"controller.kind\" = [\"passive\", \"skyhook\"]\n\
             \"controller.skyhook_n_s_per_m\" = [2000, 3000]\n",
            path_arg(&base)
        ),
    )
    .expect("sweep");
    let r = emsus(
        &["sweep", path_arg(&sweep), "--out", path_arg(&t.join("out"))],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let runs = std::fs::read_to_string(t.join("out/runs.csv")).expect("runs.csv");
    assert_eq!(runs.lines().count(), 1 + 4, "{runs}");
    // A key no kind of the sweep takes is refused before any run.
    std::fs::write(
        &sweep,
        format!(
            "scenario = {:?}\n[axes]\n\"controller.kind\" = [\"passive\", \"skyhook\"]\n\
             \"controller.q_body_acc\" = [1, 2]\n",
            path_arg(&base)
        ),
    )
    .expect("sweep");
    let r = emsus(
        &["sweep", path_arg(&sweep), "--out", path_arg(&t.join("bad"))],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("`controller.q_body_acc` applies to none of the kinds"),
        "{}",
        r.stderr
    );
}
