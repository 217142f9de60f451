//! `emsus sweep --slurm` through a real Slurm: the single-node cluster of `tools/slurm-local.sh`
//! (munged, slurmctld and slurmd from Debian's packages), real `sbatch`, `scancel` and `squeue`.
//!
//! The cluster is the one `SLURM_CONF` names (`.ci/run` starts it), else the tests start it
//! themselves. Where it cannot be had, a developer's run skips these tests; with
//! `EMSUS_REQUIRE_SLURM=1` (CI) they fail instead.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use support::{DEADLINE, path_arg, read_text as read, root};

/// The cluster's configuration file, or `None` (skip).
fn cluster() -> Option<String> {
    if let Ok(conf) = std::env::var("SLURM_CONF")
        && Path::new(&conf).is_file()
    {
        return Some(conf);
    }
    let out = Command::new("bash")
        .arg(root().join("tools/slurm-local.sh"))
        .arg("start")
        .stderr(Stdio::inherit())
        .output()
        .ok()
        .filter(|o| o.status.success());
    let conf = out.and_then(|o| {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .find_map(|l| l.strip_prefix("export SLURM_CONF=").map(str::to_string))
    });
    if conf.is_none() {
        assert!(
            std::env::var("EMSUS_REQUIRE_SLURM").as_deref() != Ok("1"),
            "EMSUS_REQUIRE_SLURM=1 but no Slurm: tools/slurm-local.sh start failed"
        );
        eprintln!("skipped: no local Slurm (tools/slurm-local.sh start failed)");
    }
    conf
}

/// `PROGRAM ARGS` with the cluster's configuration; its exit code, stdout and stderr.
fn run_with(conf: &str, program: &str, args: &[&str]) -> (Option<i32>, String, String) {
    let child = Command::new(program)
        .args(args)
        .current_dir(root())
        .env("SLURM_CONF", conf)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("start {program}: {e}"));
    let (tx, rx) = std::sync::mpsc::channel();
    let pid = child.id();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(DEADLINE) {
        Ok(Ok(o)) => (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        ),
        _ => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("{program} {args:?} did not finish within {DEADLINE:?}");
        }
    }
}

fn emsus(conf: &str, args: &[&str]) -> (Option<i32>, String, String) {
    run_with(conf, env!("CARGO_BIN_EXE_emsus"), args)
}

/// A 40-run sweep: two controllers x 20 seeds, 0.5 s each.
fn sweep_file(dir: &Path, axes: &str) -> PathBuf {
    support::sweep_file(dir, "", &format!("duration_s = [0.5]\n{axes}"))
}

const AXES: &str = "\"controller.kind\" = [\"passive\", \"fuzzy-pid\"]\nseed = \"1..=20\"\n";

#[test]
fn a_sweep_through_sbatch_as_four_array_tasks_collects_to_the_local_sweeps_tables() {
    let Some(conf) = cluster() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    let local = t.join("local");
    let (code, _, err) = emsus(
        &conf,
        &["sweep", path_arg(&file), "--out", path_arg(&local)],
    );
    assert_eq!(code, Some(0), "{err}");
    let on_slurm = t.join("slurm");
    let start = Instant::now();
    let (code, out, err) = emsus(
        &conf,
        &[
            "sweep",
            path_arg(&file),
            "--out",
            path_arg(&on_slurm),
            "--slurm",
            "--tasks",
            "4",
            "--submit",
            "--wait",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    eprintln!(
        "40 runs as 4 array tasks, submission to tables: {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(out.contains("collected 40 of 40 runs"), "{out}");
    for table in ["runs.csv", "summary.csv"] {
        assert_eq!(
            read(&local.join(table)),
            read(&on_slurm.join(table)),
            "{table}"
        );
    }
    let script = read(&on_slurm.join("slurm.sbatch"));
    assert!(script.contains("#SBATCH --array=0,1,2,3"), "{script}");
    for task in 0..4 {
        assert!(on_slurm.join(format!("slurm/task-{task}.log")).is_file());
    }
}

#[test]
fn a_cancelled_array_task_shows_up_as_missing_and_missing_completes_it() {
    let Some(conf) = cluster() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    let dir = t.join("sweep");
    let (code, out, err) = emsus(
        &conf,
        &[
            "sweep",
            path_arg(&file),
            "--out",
            path_arg(&dir),
            "--slurm",
            "--tasks",
            "4",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    // Held, so that the cancel lands before the task can run; then released.
    let script = dir.join("slurm.sbatch");
    let (code, job, err) = run_with(
        &conf,
        "sbatch",
        &["--hold", "--parsable", path_arg(&script)],
    );
    assert_eq!(code, Some(0), "{err}");
    let job = job.trim().split(';').next().unwrap_or_default().to_string();
    let (code, _, err) = run_with(&conf, "scancel", &[&format!("{job}_2")]);
    assert_eq!(code, Some(0), "{err}");
    let (code, _, err) = run_with(&conf, "scontrol", &["release", &job]);
    assert_eq!(code, Some(0), "{err}");
    support::wait_until(DEADLINE, "the array leaves the queue", || {
        run_with(&conf, "squeue", &["-h", "-j", &job])
            .1
            .trim()
            .is_empty()
    });
    let (code, out, err) = emsus(&conf, &["sweep", "collect", path_arg(&dir)]);
    assert_eq!(code, Some(1), "{out}\n{err}");
    assert!(out.contains("collected 30 of 40 runs"), "{out}");
    assert!(err.contains("task 2 of 4 did not finish its runs"), "{err}");
    assert!(err.contains("runs 2, 6, 10"), "{err}");
    let (code, out, err) = emsus(
        &conf,
        &[
            "sweep",
            path_arg(&file),
            "--out",
            path_arg(&dir),
            "--slurm",
            "--tasks",
            "4",
            "--submit",
            "--missing",
            "--wait",
        ],
    );
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("(1 task of 4)"), "{out}");
    assert!(out.contains("collected 40 of 40 runs"), "{out}");
    let local = t.join("local");
    let (code, _, err) = emsus(
        &conf,
        &["sweep", path_arg(&file), "--out", path_arg(&local)],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(read(&local.join("runs.csv")), read(&dir.join("runs.csv")));
}

#[test]
fn a_sweep_with_a_bad_axis_is_refused_before_anything_is_submitted() {
    let Some(conf) = cluster() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let file = sweep_file(tmp.path(), "\"road.class\" = [\"C\", \"Z\"]\n");
    let dir = tmp.path().join("sweep");
    let (code, out, err) = emsus(
        &conf,
        &[
            "sweep",
            path_arg(&file),
            "--out",
            path_arg(&dir),
            "--slurm",
            "--submit",
            "--wait",
        ],
    );
    assert_eq!(code, Some(2), "{out}\n{err}");
    assert!(err.contains("road.class"), "{err}");
    assert!(!dir.exists(), "the sweep directory was made");
}
