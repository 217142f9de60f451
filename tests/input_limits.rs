//! Input that once made emsus hang, fill memory or panic (what a new user and an attacker tried):
//! every file emsus reads is bounded and refused unless it is a regular file, before it is opened;
//! counts and durations from the command line are checked before anything is allocated or
//! converted. Each case runs the real binary against a short deadline and expects a clear error
//! (exit 2) that names the file or the flag.

mod support;

/// Exit 2 with `needle` in the error.
fn refused(args: &[&str], needle: &str) {
    support::refused(args, needle, QUICK);
}

use std::path::{Path, PathBuf};
use std::time::Duration;

use support::{emsus, path_arg};

/// Far less than the seconds a hang, a 5 GB read or an 11 GB allocation took.
const QUICK: Duration = Duration::from_secs(20);

/// A FIFO at `dir/name` (opening it to read would wait for a writer for ever).
fn fifo(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    let made = std::process::Command::new("mkfifo")
        .arg(&path)
        .status()
        .expect("mkfifo runs");
    assert!(made.success(), "mkfifo {}", path.display());
    path
}

#[test]
fn devices_and_pipes_are_refused_as_points_scenarios_and_sweep_bases_without_waiting() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let pipe = fifo(tmp.path(), "pipe");
    refused(
        &[
            "fuzzy-surface",
            "--table",
            "paper-c",
            "--points",
            "/dev/zero",
        ],
        "not a regular file",
    );
    refused(
        &[
            "fuzzy-surface",
            "--table",
            "paper-c",
            "--points",
            path_arg(&pipe),
        ],
        "not a regular file",
    );
    refused(&["validate", path_arg(&pipe)], "not a regular file");
    refused(
        &["run", path_arg(&pipe), "--in-process"],
        "not a regular file",
    );
    refused(&["sweep", path_arg(&pipe)], "not a regular file");
    for base in ["/dev/zero", path_arg(&pipe)] {
        let sweep = tmp.path().join("sweep.toml");
        std::fs::write(
            &sweep,
            format!("scenario = {base:?}\n[axes]\nseed = [1, 2]\n"),
        )
        .expect("sweep written");
        refused(&["sweep", path_arg(&sweep)], "not a regular file");
    }
}

#[test]
fn a_sweep_of_too_many_runs_is_refused_before_its_runs_are_made() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let base = support::flat_scenario(tmp.path(), "flat.toml", 0.1);
    let sweep = tmp.path().join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "scenario = {:?}\n[axes]\nseed = \"1..=100000000\"\n",
            path_arg(&base)
        ),
    )
    .expect("sweep written");
    refused(
        &["sweep", path_arg(&sweep)],
        "a sweep has at most 1000000 runs",
    );
}

#[test]
fn a_surface_step_that_makes_no_grid_or_a_huge_one_is_refused() {
    for step in ["1e-9", "5e-324", "1e300", "0", "-1", "NaN", "inf"] {
        let flag = format!("--step={step}");
        refused(
            &["fuzzy-surface", "--table", "ki", &flag],
            "--step must be a number",
        );
    }
    let r = emsus(&["fuzzy-surface", "--table", "ki", "--step", "0.5"], QUICK);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(r.stdout.lines().count(), 1 + 13 * 13);
}

#[test]
fn durations_from_the_command_line_are_checked_as_the_scenarios_are() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let s = support::flat_scenario(tmp.path(), "flat.toml", 0.1);
    for (flag, value) in [
        ("--ready-timeout-s", "inf"),
        ("--ready-timeout-s", "1e300"),
        ("--ready-timeout-s=-1", ""),
        ("--ready-timeout-s", "0"),
        ("--stall-ms", "1e300"),
        ("--stall-ms", "NaN"),
    ] {
        let mut args = vec!["run", path_arg(&s), "--no-record", flag];
        if !value.is_empty() {
            args.push(value);
        }
        let name = flag.split('=').next().unwrap_or(flag);
        refused(&args, &format!("{name} must be a number of"));
    }
}

#[test]
fn tune_refuses_keys_of_another_kind_a_key_twice_and_shared_seeds_before_its_first_run() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let s = support::flat_scenario(tmp.path(), "flat.toml", 0.1);
    let out = tmp.path().join("tune");
    let tune = |params: &str, seeds: &str, test: &str| {
        vec![
            "tune".to_string(),
            path_arg(&s).to_string(),
            "--controller".into(),
            "skyhook".into(),
            "--params".into(),
            params.into(),
            "--seeds".into(),
            seeds.into(),
            "--test-seeds".into(),
            test.into(),
            "--out".into(),
            path_arg(&out).to_string(),
        ]
    };
    let cases = [
        (
            tune("kp", "1..=2", "3..=4"),
            "`kp` does not apply to --controller skyhook",
        ),
        (
            tune("skyhook_n_s_per_m,skyhook_n_s_per_m", "1..=2", "3..=4"),
            "`skyhook_n_s_per_m` is given twice",
        ),
        (tune("skyhook_n_s_per_m", "1..=5", "5..=9"), "share seed 5"),
        (
            tune("skyhook_n_s_per_m", "1..=18446744073709551615", "0..=0"),
            "more than the 10000",
        ),
    ];
    for (args, needle) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&args, needle);
    }
    assert!(!out.exists(), "a refused tune wrote {}", out.display());
}
