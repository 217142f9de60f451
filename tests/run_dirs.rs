//! Run and sweep directories are never shared, and `--force` deletes only what a run may delete:
//! not a live run's files, not what a link points to, not the files the run itself reads.

mod support;

/// `emsus run S --in-process --no-record --out OUT` refused with `needle`, with and without
/// `--force`.
fn refused_with_and_without_force(s: &Path, out: &Path, needle: &str) {
    for force in [false, true] {
        let mut args = vec![
            "run",
            path_arg(s),
            "--in-process",
            "--no-record",
            "--out",
            path_arg(out),
        ];
        if force {
            args.push("--force");
        }
        refused(&args, needle);
    }
}

/// Exit 2 with `needle` in the error.
fn refused(args: &[&str], needle: &str) {
    support::refused(args, needle, DEADLINE);
}

use std::path::Path;
use std::time::Duration;

use support::{DEADLINE, emsus, path_arg, summary};

#[test]
fn the_directory_of_a_live_run_is_refused_with_or_without_force() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let s = support::flat_scenario(tmp.path(), "s.toml", 3.0);
    let dir = tmp.path().join("run");
    // A paced run over the bus takes its 3 s of simulated time in wall time.
    let live = std::process::Command::new(env!("CARGO_BIN_EXE_emsus"))
        .args([
            "run",
            path_arg(&s),
            "--realtime",
            "--no-record",
            "--out",
            path_arg(&dir),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("a live run starts");
    support::wait_until(DEADLINE, "the live run reserves its directory", || {
        dir.join(".emsus-run").exists()
    });
    refused_with_and_without_force(&s, &dir, "is the directory of a live run");
    let out = live.wait_with_output().expect("the live run ends");
    assert!(out.status.success(), "the live run failed");
    // Its outputs are its own and whole.
    assert_eq!(summary(&dir)["steps"], 3000);
    assert!(dir.join("psd.csv").is_file());
}

#[test]
fn force_never_follows_a_link_nor_deletes_what_the_run_reads() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let s = support::flat_scenario(t, "s.toml", 0.1);
    // Another user's directory behind a planted link.
    let theirs = t.join("theirs");
    std::fs::create_dir(&theirs).expect("their directory");
    std::fs::write(theirs.join("precious"), "keep").expect("their file");
    let link = t.join("link");
    std::os::unix::fs::symlink(&theirs, &link).expect("link planted");
    refused_with_and_without_force(&s, &link, "is a symbolic link");
    assert!(
        theirs.join("precious").is_file(),
        "--force deleted through the link"
    );
    // A link inside --out is removed, not followed.
    let out = t.join("out");
    std::fs::create_dir(&out).expect("out");
    std::os::unix::fs::symlink(&theirs, out.join("inner")).expect("inner link");
    let r = emsus(
        &[
            "run",
            path_arg(&s),
            "--in-process",
            "--no-record",
            "--out",
            path_arg(&out),
            "--force",
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(!out.join("inner").exists() && theirs.join("precious").is_file());
    // The run's own scenario inside --out: --force would delete it.
    let inside = support::flat_scenario(&out, "mine.toml", 0.1);
    refused(
        &[
            "run",
            path_arg(&inside),
            "--in-process",
            "--no-record",
            "--out",
            path_arg(&out),
            "--force",
        ],
        "which this run reads",
    );
    assert!(inside.is_file());
}

#[test]
fn a_sweep_refuses_a_runs_directory_and_one_another_live_sweep_holds() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let s = support::flat_scenario(t, "s.toml", 0.1);
    let sweep = t.join("sweep.toml");
    std::fs::write(&sweep, "scenario = \"s.toml\"\n[axes]\nseed = [1, 2]\n").expect("sweep");
    let run = t.join("run");
    let r = emsus(
        &[
            "run",
            path_arg(&s),
            "--in-process",
            "--no-record",
            "--out",
            path_arg(&run),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    refused(
        &["sweep", path_arg(&sweep), "--out", path_arg(&run)],
        "is the directory of a run",
    );
    // A directory held by a live process (this test's own pid stands for another sweep) ...
    let held = t.join("held");
    std::fs::create_dir(&held).expect("held");
    std::fs::write(
        held.join(".emsus-sweep"),
        format!("{}\n", std::process::id()),
    )
    .expect("lock");
    refused(
        &["sweep", path_arg(&sweep), "--out", path_arg(&held)],
        "is in use by the sweep of pid",
    );
    // ... and the lock of one that ended, which is taken over.
    let ended = std::process::Command::new("true")
        .spawn()
        .expect("a process");
    let pid = ended.id();
    let _ = ended.wait_with_output();
    std::fs::write(held.join(".emsus-sweep"), format!("{pid}\n")).expect("stale lock");
    let r = emsus(
        &["sweep", path_arg(&sweep), "--out", path_arg(&held)],
        Duration::from_secs(60),
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(held.join("runs.csv").is_file());
    assert!(
        !held.join(".emsus-sweep").exists(),
        "the sweep left its lock behind"
    );
}

/// A tmpfs of `size` mounted at a new folder of `tmp`, unmounted when dropped; `None` where this
/// user cannot mount (not root), unless CI requires it.
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    fn mount(tmp: &Path, size: &str) -> Option<Self> {
        let at = tmp.join("disk");
        std::fs::create_dir(&at).expect("mount point");
        let ok = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&at)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            assert!(
                std::env::var_os("CI").is_none(),
                "CI runs as root and must mount a small tmpfs"
            );
            eprintln!("skipped: cannot mount a tmpfs here (not root)");
            return None;
        }
        Some(Self(at))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount")
            .arg("-l")
            .arg(&self.0)
            .status();
    }
}

#[test]
fn a_full_disk_leaves_outputs_that_end_on_a_whole_record_and_do_not_look_whole() {
    let tmp = tempfile::tempdir().expect("temp dir");
    // About a fifth of the CSV of a 5 s run fits.
    let Some(disk) = SmallDisk::mount(tmp.path(), "1m") else {
        return;
    };
    let out = disk.0.join("run");
    let run = support::emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--no-record",
            "--csv",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert!(run.stderr.contains("No space left"), "{}", run.stderr);
    assert!(!run.stderr.contains("panicked"), "{}", run.stderr);
    for name in ["timeseries.csv", "controller_inputs.bin", "summary.json"] {
        assert!(!out.join(name).exists(), "{name} looks whole");
    }
    let csv = std::fs::read(out.join("timeseries.csv.partial")).expect("the partial CSV");
    assert!(
        csv.len() > 1000 && csv.ends_with(b"\n"),
        "{} bytes",
        csv.len()
    );
    let text = String::from_utf8(csv).expect("utf-8");
    let width = text.lines().next().expect("header").split(',').count();
    assert!(text.lines().all(|l| l.split(',').count() == width));
    if let Ok(bin) = std::fs::metadata(out.join("controller_inputs.bin.partial")) {
        let record = (8 + 16 * 8 + 4 * 8) as u64;
        assert_eq!(
            bin.len().saturating_sub(32) % record,
            0,
            "{} bytes",
            bin.len()
        );
    }
}
