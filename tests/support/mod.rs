//! Shared helpers of the workspace-level tests: launch the real `emsus` binary with a hard
//! deadline, find the golden vectors, read CSV files.

#![allow(dead_code)] // each test binary uses its own subset

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The golden vectors: `tests/golden/` in the checkout, or `EMSUS_GOLDEN_DIR`.
pub fn golden_dir() -> PathBuf {
    let dir = std::env::var_os("EMSUS_GOLDEN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("tests/golden"));
    assert!(
        dir.join("passive_bump.csv").is_file(),
        "golden vectors not found in {} (tests/golden/ of the checkout, or EMSUS_GOLDEN_DIR)",
        dir.display()
    );
    dir
}

/// Result of one run of the binary.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// `emsus ARGS` in the workspace root, no input, output piped.
fn command(args: &[&str]) -> Command {
    command_in(&root(), args)
}

/// `emsus ARGS` in `cwd`, no input, output piped.
fn command_in(cwd: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_emsus"));
    c.args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// Runs `emsus ARGS` in the workspace root; kills it and fails the test past `deadline`.
pub fn emsus(args: &[&str], deadline: Duration) -> Run {
    emsus_in(&root(), args, deadline)
}

/// Runs `emsus ARGS` in `cwd`; kills it and fails the test past `deadline`.
pub fn emsus_in(cwd: &Path, args: &[&str], deadline: Duration) -> Run {
    wait_for(command_in(cwd, args), args, deadline)
}

/// Runs `emsus ARGS` in the workspace root with the variables `vars` set.
pub fn emsus_with(vars: &[(&str, &str)], args: &[&str], deadline: Duration) -> Run {
    let mut c = command_in(&root(), args);
    c.envs(vars.iter().copied());
    wait_for(c, args, deadline)
}

/// Runs `command` (another program that runs emsus) with output piped; kills it and fails the
/// test past `deadline`.
pub fn run_command(mut command: Command, deadline: Duration) -> Run {
    command
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    wait_for(command, &[], deadline)
}

/// Held (shared) while a child is spawned, and (alone) while a test writes a program it will run:
/// a child forked between the write's open and close would hold the file open for writing until
/// it execs, and running the program then fails with "Text file busy".
pub static EXEC: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// `command.spawn()` under [`EXEC`].
pub fn spawn_child(command: &mut Command) -> std::io::Result<std::process::Child> {
    let _held = EXEC.read().unwrap_or_else(|e| e.into_inner());
    command.spawn()
}

fn wait_for(mut command: Command, args: &[&str], deadline: Duration) -> Run {
    let child = spawn_child(&mut command).expect("start emsus");
    let pid = child.id();
    let (tx, rx) = mpsc::channel::<std::io::Result<Output>>();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(deadline) {
        Ok(out) => {
            let out = out.expect("wait for emsus");
            Run {
                code: out.status.code(),
                stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            }
        }
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!(
                "emsus {args:?} did not finish within {deadline:?}{}",
                run_logs(args)
            );
        }
    }
}

/// The tails of the role logs of the run directory given with `--out`, for a failure message.
fn run_logs(args: &[&str]) -> String {
    let Some(dir) = args.iter().position(|a| *a == "--out").map(|i| args[i + 1]) else {
        return String::new();
    };
    let mut out = String::new();
    let mut logs: Vec<PathBuf> = std::fs::read_dir(Path::new(dir).join("logs"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    logs.push(Path::new(dir).join("emsus.log"));
    for log in logs {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        out.push_str(&format!(
            "\n--- {}:\n{}",
            log.display(),
            lines[lines.len().saturating_sub(8)..].join("\n")
        ));
    }
    out
}

/// The `.toml` files of a folder under the workspace root, sorted.
pub fn toml_files(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap_or_else(|e| panic!("read {dir}: {e}"))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// The usual deadline of one command.
pub const DEADLINE: Duration = Duration::from_secs(120);

/// A CSV file as its header and numeric columns.
pub struct Csv {
    pub header: Vec<String>,
    pub columns: BTreeMap<String, Vec<f64>>,
    pub rows: usize,
}

pub fn read_csv(path: &Path) -> Csv {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let mut columns: BTreeMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    let mut rows = 0;
    for line in lines.filter(|l| !l.is_empty()) {
        rows += 1;
        for (h, v) in header.iter().zip(line.split(',')) {
            let x: f64 = v
                .parse()
                .unwrap_or_else(|_| panic!("{}: `{v}` in column {h}", path.display()));
            columns.get_mut(h).expect("column").push(x);
        }
    }
    Csv {
        header,
        columns,
        rows,
    }
}

/// A running `emsus` whose output lines can be awaited.
pub struct Spawned {
    pub pid: u32,
    lines: mpsc::Receiver<String>,
    exit: mpsc::Receiver<std::process::ExitStatus>,
    pub seen: Vec<String>,
}

/// Starts `emsus ARGS` in the workspace root with stdout and stderr read line by line.
pub fn spawn(args: &[&str]) -> Spawned {
    use std::io::BufRead as _;
    let mut child = spawn_child(&mut command(args)).expect("start emsus");
    let (tx, lines) = mpsc::channel();
    for stream in [
        Box::new(child.stdout.take().expect("stdout")) as Box<dyn std::io::Read + Send>,
        Box::new(child.stderr.take().expect("stderr")),
    ] {
        let tx = tx.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stream)
                .lines()
                .map_while(Result::ok)
            {
                let _ = tx.send(line);
            }
        });
    }
    let pid = child.id();
    let (etx, exit) = mpsc::channel();
    std::thread::spawn(move || {
        if let Ok(status) = child.wait() {
            let _ = etx.send(status);
        }
    });
    Spawned {
        pid,
        lines,
        exit,
        seen: Vec::new(),
    }
}

impl Spawned {
    /// Waits for an output line that satisfies `pred`; fails the test past `deadline`.
    pub fn wait_line(&mut self, deadline: Duration, pred: impl Fn(&str) -> bool) -> String {
        let until = std::time::Instant::now() + deadline;
        loop {
            let left = until.saturating_duration_since(std::time::Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if pred(&line) {
                        return line;
                    }
                }
                Err(_) => {
                    self.kill();
                    panic!(
                        "no such line within {deadline:?}; output so far:\n{}",
                        self.seen.join("\n")
                    );
                }
            }
        }
    }

    /// Waits for the exit code; fails the test past `deadline`.
    pub fn wait_exit(&mut self, deadline: Duration) -> Option<i32> {
        match self.exit.recv_timeout(deadline) {
            Ok(status) => {
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                status.code()
            }
            Err(_) => {
                self.kill();
                panic!(
                    "emsus did not exit within {deadline:?}; output:\n{}",
                    self.seen.join("\n")
                );
            }
        }
    }

    fn kill(&self) {
        let _ = Command::new("kill")
            .args(["-9", &self.pid.to_string()])
            .status();
    }
}

/// Files in /dev/shm and the iceoryx2 root whose name holds `prefix`.
pub fn shm_files_of(prefix: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.contains(prefix) {
                out.push(e.path().display().to_string());
            }
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), prefix, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), prefix, &mut out);
    walk(&emsus_bus::iceoryx_root(), prefix, &mut out);
    out
}

/// A path as a command-line argument.
pub fn path_arg(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// `emsus run SCENARIO --csv --no-record --out DIR EXTRA...`, which must succeed.
pub fn run_ok(scenario: &Path, dir: &Path, extra: &[&str]) -> Run {
    let mut args = vec![
        "run",
        path_arg(scenario),
        "--csv",
        "--no-record",
        "--out",
        path_arg(dir),
    ];
    args.extend(extra);
    let r = emsus(&args, DEADLINE);
    assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
    r
}

/// A file's bytes.
pub fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The summary of a run directory.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The pid of the child of `parent` whose command line contains every one of `words`.
pub fn child_pid(parent: u32, words: &[&str]) -> Option<String> {
    let children =
        std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children")).ok()?;
    children
        .split_whitespace()
        .find(|pid| {
            std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| words.iter().all(|w| c.contains(w)))
        })
        .map(str::to_string)
}

/// Sends signal `sig` (`INT`, `9`, ...) to process `pid` with kill(1); whether it was still there
/// is for the caller's assertions to show.
pub fn signal(pid: impl std::fmt::Display, sig: &str) {
    let _ = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status();
}

/// Waits until `cond` holds, polling; fails the test with `what` past `deadline`.
pub fn wait_until(deadline: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    let until = std::time::Instant::now() + deadline;
    while !cond() {
        assert!(
            std::time::Instant::now() < until,
            "{what}: not within {deadline:?}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A paced (`--realtime`) bus run of `args` (scenario and options) in `dir`, once it is stepping,
/// and its bus prefix.
pub fn stepping(args: &[&str], dir: &Path) -> (Spawned, String) {
    let mut all = vec!["run"];
    all.extend(args);
    all.extend(["--realtime", "--out", path_arg(dir)]);
    let mut run = spawn(&all);
    run.wait_line(Duration::from_secs(30), |l| l.starts_with("step "));
    let plant = child_pid(run.pid, &["role", "plant"]).expect("plant");
    let cmdline = std::fs::read_to_string(format!("/proc/{plant}/cmdline")).expect("cmdline");
    let args: Vec<&str> = cmdline.split('\0').collect();
    let run_id = args[args
        .iter()
        .position(|a| *a == "--run-id")
        .expect("--run-id")
        + 1];
    (run, format!("emsus_{run_id}_"))
}
pub mod faults;

/// The car FMU's shared library beside the emsus binary under test, where `emsus fmu export`
/// looks for it, built once a test binary: `cargo build` builds it (a default member), `cargo
/// test` does not (it builds no other package's cdylib), so a fresh checkout's tests make it
/// here. A no-op when it is up to date.
pub fn car_fmu_library() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let bin = PathBuf::from(env!("CARGO_BIN_EXE_emsus"));
            let release = bin.parent().expect("the binary's folder").to_path_buf();
            let target = release.parent().expect("the target folder");
            let status = Command::new(env!("CARGO"))
                .args([
                    "build",
                    "--release",
                    "--quiet",
                    "-p",
                    "emsus-car-fmu",
                    "--manifest-path",
                ])
                .arg(root().join("Cargo.toml"))
                .env("CARGO_TARGET_DIR", target)
                .status()
                .expect("run cargo");
            assert!(status.success(), "cargo build -p emsus-car-fmu: {status}");
            let lib = release.join("libemsus_car_fmu.so");
            assert!(lib.is_file(), "{} was not built", lib.display());
            lib
        })
        .clone()
}

/// The Python of the controllers (the pinned virtual environment with iceoryx2), or `None`
/// (skip) when it cannot be had and CI does not require it.
pub fn controllers_python() -> Option<PathBuf> {
    tool(
        "EMSUS_PYTHON",
        "python-env.sh",
        &["-c", "import iceoryx2"],
        "EMSUS_REQUIRE_PYTHON",
        "Python with iceoryx2==0.10.0",
    )
}

/// An external program a test needs (the Rerun CLI, the controllers' Python, a headless browser):
/// `$env` if set, else the path that `bash tools/<script>` prints (the script installs it, pinned,
/// where it can); it must run `check`. When it cannot be had the test is skipped, unless
/// `$require` is 1 (CI), which fails it.
pub fn tool(env: &str, script: &str, check: &[&str], require: &str, what: &str) -> Option<PathBuf> {
    let candidate = match std::env::var_os(env) {
        Some(p) => Some(PathBuf::from(p)),
        None => Command::new("bash")
            .arg(root().join("tools").join(script))
            .stderr(Stdio::inherit())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim())),
    };
    let works = |p: &PathBuf| {
        Command::new(p)
            .args(check)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    if let Some(p) = candidate.filter(works) {
        return Some(p);
    }
    assert!(
        std::env::var(require).as_deref() != Ok("1"),
        "{require}=1 but no {what}: let tools/{script} install it or set {env}"
    );
    eprintln!("skipped: no {what} (tools/{script} could not provide it)");
    None
}

/// A file's text; a missing one fails the test naming it.
pub fn read_text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `dir/sweep.toml`: a sweep of the C road with the top-level lines `head` (a `zip`, say) and the
/// `[axes]` lines `axes`.
pub fn sweep_file(dir: &Path, head: &str, axes: &str) -> PathBuf {
    let p = dir.join("sweep.toml");
    let scenario = root().join("scenarios/c-grade-road.toml");
    std::fs::write(
        &p,
        format!(
            "scenario = {:?}\n{head}\n[axes]\n{axes}",
            scenario.display().to_string()
        ),
    )
    .expect("write sweep");
    p
}

/// RMS of the body's vertical acceleration at corner `i` (FL 0 .. RR 3) of a run's
/// timeseries.csv, from heave, pitch and roll by the corner equation of the default car, from
/// row `from` on.
pub fn corner_body_acc_rms(csv: &Csv, i: usize, from: usize) -> f64 {
    let v = emsus_types::scenario::VehicleParams::default();
    let (lp, lr) = (v.pitch_lever_m()[i], v.roll_lever_m()[i]);
    let c = |n: &str| &csv.columns[n][from..];
    let sum: f64 = c("heave_acc")
        .iter()
        .zip(c("pitch_acc"))
        .zip(c("roll_acc"))
        .map(|((h, p), r)| (h + lp * p + lr * r).powi(2))
        .sum();
    (sum / (csv.rows - from) as f64).sqrt()
}

/// Steps a rear corner of the default car on `scenario` runs without its preview at the start:
/// until it holds the front's road of a wheelbase (whole steps of wheelbase / (v dt), plus one).
pub fn preview_warm_up_steps(speed_kmh: f64, dt_s: f64) -> u64 {
    let v = emsus_types::scenario::VehicleParams::default();
    (v.wheelbase_m() / (speed_kmh / 3.6 * dt_s)).floor() as u64 + 1
}

/// A flat-road scenario `name` of `duration_s` in `dir`, for tests of the command line.
pub fn flat_scenario(dir: &Path, name: &str, duration_s: f64) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "name = \"flat\"\nduration_s = {duration_s}\nspeed_kmh = 20.0\n[road]\nkind = \"flat\"\n"
    );
    std::fs::write(&path, text).expect("scenario written");
    path
}

/// Runs `emsus ARGS` and expects bad input: exit 2 with `needle` in the error.
pub fn refused(args: &[&str], needle: &str, deadline: Duration) {
    let r = emsus(args, deadline);
    assert_eq!(r.code, Some(2), "{args:?}: {}\n{}", r.stdout, r.stderr);
    assert!(
        r.stderr.contains(needle),
        "{args:?}: expected `{needle}` in:\n{}",
        r.stderr
    );
}

/// `pythonfmu build` of `tests/fmi/SCRIPT` into `dir`: the FMU it wrote (`CLASS.fmu`).
pub fn pythonfmu(python: &Path, script: &str, class: &str, dir: &Path) -> PathBuf {
    let built = Command::new(python)
        .args(["-m", "pythonfmu", "build", "-f"])
        .arg(root().join("tests/fmi").join(script))
        .arg("-d")
        .arg(dir)
        .output()
        .expect("run pythonfmu");
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let fmu = dir.join(format!("{class}.fmu"));
    assert!(fmu.is_file(), "pythonfmu wrote no {}", fmu.display());
    fmu
}
