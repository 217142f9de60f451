//! Python controllers on the bus (the real binary, the real iceoryx2 Python binding of the pinned
//! virtual environment, real shared memory) and `emsus replay`.
//!
//! The Python comes from `tools/python-env.sh` (or `EMSUS_PYTHON`). Without network a developer
//! gets skipped tests; with `EMSUS_REQUIRE_PYTHON=1` (CI) they fail instead.

mod support;

use std::path::{Path, PathBuf};

use support::{DEADLINE, emsus, emsus_with, path_arg, root, summary};

fn python() -> Option<PathBuf> {
    support::controllers_python()
}

const SKYHOOK: &str = "scenarios/examples/python/skyhook.toml";
const PID: &str = "scenarios/examples/python/pid.toml";

/// A bus run of `scenario` with `extra` arguments, 2 s, its timeseries.csv as bytes.
fn csv_run(scenario: &Path, dir: &Path, extra: &[&str]) -> Vec<u8> {
    let mut args = vec!["--set", "duration_s=2.0"];
    args.extend(extra);
    support::faults::run_csv(scenario, dir, &args);
    std::fs::read(dir.join("timeseries.csv")).expect("timeseries.csv")
}

#[test]
fn python_skyhook_and_pid_at_every_corner_give_the_rust_runs_csv_to_the_byte() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let sky = root().join(SKYHOOK);
    let py = csv_run(&sky, &t.join("py-sky"), &[]);
    let rust = csv_run(&sky, &t.join("rust-sky"), &["--controller", "skyhook"]);
    assert!(py == rust, "Python skyhook differs from the Rust skyhook");
    assert_eq!(summary(&t.join("py-sky"))["controller"], "python");
    // The controllers did work: the commands are not all zero.
    let text = String::from_utf8_lossy(&py);
    assert!(text.lines().skip(100).any(|l| !l.contains(",0,0,0,0,")));

    let pid = root().join(PID);
    let script = root().join("scenarios/examples/python/pid.py");
    let py = csv_run(
        &pid,
        &t.join("py-pid"),
        &["--controller-script", path_arg(&script)],
    );
    let rust = csv_run(&pid, &t.join("rust-pid"), &["--controller", "pid"]);
    assert!(py == rust, "Python PID differs from the Rust PID");
    for corner in ["FL", "FR", "RL", "RR"] {
        let n = &summary(&t.join("py-pid"))["commands"][corner];
        assert_eq!(n["invalid"], 0, "{corner}: {n}");
        assert_eq!(n["missing"], 0, "{corner}: {n}");
    }
}

#[test]
fn a_mixed_run_with_one_python_corner_is_deterministic() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let pid = root().join(PID);
    let a = csv_run(&pid, &tmp.path().join("a"), &[]);
    let b = csv_run(&pid, &tmp.path().join("b"), &[]);
    assert!(a == b, "two runs of the mixed scenario differ");
    let s = summary(&tmp.path().join("a"));
    assert_eq!(
        s["controller"], "FL python, FR fuzzy-pid, RL fuzzy-pid, RR fuzzy-pid",
        "{s}"
    );
    assert!(
        s["bus"]["lost_roles"]
            .as_object()
            .is_some_and(|m| m.is_empty()),
        "{s}"
    );
}

/// A scenario of the C road, 2 s, with `controller` (TOML lines of `[controller]` and corner
/// tables) and `faults` appended.
fn scenario(dir: &Path, name: &str, controller: &str, faults: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(
        &path,
        format!(
            "name = \"{name}\"\nduration_s = 2.0\nspeed_kmh = 20.0\nseed = 3\n\n[road]\nkind = \
             \"iso8608\"\nclass = \"C\"\n\n{controller}\n{faults}"
        ),
    )
    .expect("write scenario");
    path
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

#[test]
fn a_python_controller_that_raises_at_step_1000_is_a_dead_controller_and_its_corner_goes_passive() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    write(
        t,
        "raises.py",
        "class Raises:\n    def reset(self, params):\n        self.k = 0\n\n    def step(self, m, dt_s):\n        \
         if self.k == 1000:\n            return 1.0 / 0.0\n        self.k += 1\n        return -8.0 * m.body_m_per_s\n",
    );
    let s = scenario(
        t,
        "raises",
        "[controller]\nkind = \"skyhook\"\n\n[controller.FL]\nkind = \"python\"\nscript = \"raises.py\"\n",
        "",
    );
    let dir = t.join("run");
    // No fault of the run ended it: the run failed (exit 1), its outputs complete, and the table
    // names the corner, the step and the exception.
    let run = emsus(
        &[
            "run",
            path_arg(&s),
            "--csv",
            "--no-record",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    let named = run
        .stdout
        .lines()
        .find(|l| l.trim_start().starts_with("controller:FL at step"))
        .unwrap_or_else(|| panic!("{}", run.stdout));
    assert!(named.contains("ZeroDivisionError"), "{named}");
    assert!(
        run.stderr.contains("without a fault of its own"),
        "{}",
        run.stderr
    );
    let csv = support::read_csv(&dir.join("timeseries.csv"));
    let sum = summary(&dir);
    assert!(sum["bus"]["lost_roles"]["controller:FL"].is_u64(), "{sum}");
    let end = sum["bus"]["lost_role_ends"]["controller:FL"]
        .as_str()
        .unwrap_or_else(|| panic!("{sum}"));
    assert!(end.contains("ZeroDivisionError"), "{end}");
    assert!(end.contains("logs/controller-FL.log"), "{end}");
    let log = std::fs::read_to_string(dir.join("logs/controller-FL.log")).expect("log");
    assert!(
        log.contains("Traceback") && log.contains("raises.py"),
        "{log}"
    );
    assert!(log.contains("step() raised at step 1000"), "{log}");

    let force = &csv.columns["force_fl"];
    let command = &csv.columns["command_fl"];
    assert_eq!(force.len(), 2001);
    // Working before: it commanded current. From within 5 steps of the failure: no command
    // reaches the actuator and the corner has no force, to the end.
    assert!(force[..1000].iter().any(|f| f.abs() > 1.0));
    for k in 1005..force.len() {
        assert!(command[k].is_nan(), "step {k}: command {}", command[k]);
        assert!(force[k].abs() < 1e-6, "step {k}: force {} N", force[k]);
    }
    assert!(
        sum["commands"]["FL"]["missing"].as_u64().unwrap_or(0) >= 995,
        "{sum}"
    );
    // The other corners went on.
    assert!(
        csv.columns["force_fr"][1500..]
            .iter()
            .any(|f| f.abs() > 1.0)
    );
}

#[test]
fn returns_that_are_not_a_current_within_the_limit_give_zero_current_and_are_counted() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    // Step 100: None, 200: a string, 300: NaN, 400: beyond the limit, 500: True, 600: an integer
    // beyond a float's range; else 0.5 A.
    write(
        t,
        "odd.py",
        "import math\n\nk = 0\n\ndef step(m, dt_s):\n    global k\n    k += 1\n    \
         return {101: None, 201: 'a', 301: math.nan, 401: 5.0, 501: True, 601: 10**400}.get(k, 0.5)\n",
    );
    let s = scenario(
        t,
        "odd",
        "[controller]\nkind = \"python\"\nscript = \"odd.py\"\n",
        "",
    );
    let dir = t.join("run");
    let csv = support::faults::run_csv(&s, &dir, &[]);
    let sum = summary(&dir);
    for corner in ["FL", "FR", "RL", "RR"] {
        assert_eq!(sum["commands"][corner]["invalid"], 6, "{corner}: {sum}");
        assert_eq!(sum["commands"][corner]["missing"], 0, "{corner}: {sum}");
    }
    for k in [100, 200, 300, 400, 500, 600] {
        assert!(csv.columns["command_fl"][k].is_nan(), "step {k}");
        // The step's mean current: it decays from 0.5 A with the coil's 0.16 ms (to 0.08 A).
        assert!(
            csv.columns["current_fl"][k].abs() < 0.5 * 0.2,
            "step {k}: the current falls"
        );
    }
    assert_eq!(csv.columns["command_fl"][150], 0.5);
}

#[test]
fn a_script_that_is_missing_does_not_import_or_lacks_its_class_is_refused_before_the_run() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    write(t, "broken.py", "import no_such_module_here\n");
    write(
        t,
        "noclass.py",
        "class Other:\n    def step(self, m, dt_s):\n        return 0.0\n",
    );
    let cases = [
        ("missing.py", "", "no such file"),
        ("broken.py", "", "ModuleNotFoundError"),
        ("noclass.py", "class = \"Mine\"\n", "has no class `Mine`"),
    ];
    for (script, class, expected) in cases {
        let s = scenario(
            t,
            "bad",
            &format!("[controller]\nkind = \"python\"\nscript = \"{script}\"\n{class}"),
            "",
        );
        for cmd in ["run", "validate"] {
            let dir = t.join(format!("out-{cmd}-{script}"));
            let mut args = vec![cmd, path_arg(&s)];
            if cmd == "run" {
                args.extend(["--out", path_arg(&dir)]);
            }
            let run = emsus(&args, DEADLINE);
            assert_eq!(
                run.code,
                Some(2),
                "{cmd} {script}: {}\n{}",
                run.stdout,
                run.stderr
            );
            assert!(
                run.stderr.contains(expected),
                "{cmd} {script}: {}",
                run.stderr
            );
            assert!(run.stderr.contains("controller.script"), "{}", run.stderr);
            assert!(!dir.exists(), "{cmd} {script}: a run directory was made");
        }
    }
    // A scenario key of another kind is refused too.
    let s = scenario(
        t,
        "ok",
        "[controller]\nkind = \"python\"\nscript = \"noclass.py\"\nkp = 1.0\n",
        "",
    );
    let run = emsus(&["validate", path_arg(&s)], DEADLINE);
    assert_eq!(run.code, Some(2));
    assert!(run.stderr.contains("controller.kp"), "{}", run.stderr);
}

#[test]
fn a_huge_params_table_is_checked_and_a_reset_that_never_returns_is_refused_after_a_deadline() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    // A table of about 900 KiB: once on the command line, `Argument list too long`.
    write(
        t,
        "big.py",
        "def reset(params):\n    assert len(params['blob']) == 900 * 1024\n\ndef step(m, dt_s):\n    return 0.0\n",
    );
    let blob = "x".repeat(900 * 1024);
    let s = scenario(
        t,
        "big",
        &format!(
            "[controller]\nkind = \"python\"\nscript = \"big.py\"\nparams = {{ blob = \"{blob}\" }}\n"
        ),
        "",
    );
    let r = emsus(&["validate", path_arg(&s)], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // A reset that sleeps for ever: refused once the check's deadline (10 s) passes.
    write(
        t,
        "sleepy.py",
        "import time\n\ndef reset(params):\n    time.sleep(3600)\n\ndef step(m, dt_s):\n    return 0.0\n",
    );
    let s = scenario(
        t,
        "sleepy",
        "[controller]\nkind = \"python\"\nscript = \"sleepy.py\"\n",
        "",
    );
    let r = emsus(&["validate", path_arg(&s)], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("took longer than 10 s"), "{}", r.stderr);
}

#[test]
fn the_python_package_is_found_where_emsus_python_package_says_and_its_absence_is_named() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    // The package copied elsewhere, as after the checkout it was built in moved.
    let moved = tmp.path().join("moved");
    let copy = std::process::Command::new("cp")
        .args(["-r"])
        .arg(root().join("tools/python"))
        .arg(&moved)
        .status()
        .expect("cp");
    assert!(copy.success());
    let py = python.to_string_lossy().into_owned();
    let vars = [
        ("EMSUS_PYTHON", py.as_str()),
        ("EMSUS_PYTHON_PACKAGE", path_arg(&moved)),
    ];
    let r = support::emsus_with(&vars, &["validate", SKYHOOK], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // An interpreter that fails and says nothing is named, not an empty message.
    let vars = [
        ("EMSUS_PYTHON", "/bin/false"),
        ("EMSUS_PYTHON_PACKAGE", path_arg(&moved)),
    ];
    let r = support::emsus_with(&vars, &["validate", SKYHOOK], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("/bin/false failed"), "{}", r.stderr);
    let gone = tmp.path().join("gone");
    let vars = [
        ("EMSUS_PYTHON", py.as_str()),
        ("EMSUS_PYTHON_PACKAGE", path_arg(&gone)),
    ];
    let r = support::emsus_with(&vars, &["validate", SKYHOOK], DEADLINE);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr.contains("cannot find emsus's Python package")
            && r.stderr.contains(path_arg(&gone))
            && r.stderr.contains("EMSUS_PYTHON_PACKAGE"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_python_layout_that_differs_from_the_rust_one_is_refused_naming_the_field() {
    let Some(python) = python() else {
        return;
    };
    let layout = emsus(&["layout", "--json"], DEADLINE);
    assert_eq!(layout.code, Some(0));
    let tmp = tempfile::tempdir().expect("temp dir");
    let json = write(tmp.path(), "layout.json", &layout.stdout);
    // The package's structures equal the Rust ones; a structure with one field altered (a
    // 4-byte float for the tyre load) is refused, naming that field.
    let check = "import ctypes, json, sys\nfrom emsus import layout as L\nrust = json.load(open(sys.argv[1]))\n\
                 assert L.differences(rust) == [], L.differences(rust)\n\
                 fields = [(n, ctypes.c_float if n == 'tyre_load_n' else t) for n, t in L.PlantCorner._fields_]\n\
                 Bad = type('PlantCorner', (ctypes.Structure,), {'_fields_': fields})\n\
                 Bad.type_name = classmethod(lambda c: 'emsus.PlantCorner.v1')\n\
                 try:\n    L.check(rust, {'PlantCorner': Bad})\nexcept L.LayoutMismatch as e:\n    print(e)\n    sys.exit(0)\nsys.exit(1)\n";
    let out = std::process::Command::new(&python)
        .args(["-c", check])
        .arg(&json)
        .env("PYTHONPATH", root().join("tools/python"))
        .output()
        .expect("python");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("PlantCorner.tyre_load_n: ty is 'f32' here, 'f64' in Rust"),
        "{stdout}"
    );
    assert!(
        stdout.contains("PlantCorner.in_contact: offset"),
        "{stdout}"
    );
}

#[test]
fn replay_of_a_run_with_its_own_controllers_gives_the_recorded_commands() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    // A mixed bus run: FL Python, the others Rust.
    let dir = t.join("mixed");
    csv_run(&root().join(PID), &dir, &[]);
    let run = emsus(&["replay", path_arg(&dir)], DEADLINE);
    assert_eq!(run.code, Some(0), "{}\n{}", run.stdout, run.stderr);
    assert!(run.stdout.contains("identical"), "{}", run.stdout);
    // Another controller at FL gives other commands: exit 1, the first differing step named.
    let run = emsus(
        &[
            "replay",
            path_arg(&dir),
            "--corner",
            "FL",
            "--controller",
            "skyhook",
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    let table = run
        .stdout
        .lines()
        .find(|l| l.starts_with("FL "))
        .expect("FL row");
    let cols: Vec<&str> = table.split_whitespace().collect();
    assert_eq!(cols[1], "2001", "{table}");
    assert_ne!(cols[3], "0", "{table}");
    assert!(cols[4].parse::<u64>().is_ok(), "{table}");
    let csv = support::read_csv(&dir.join("replay.csv"));
    assert_eq!(csv.columns["recorded_FL"].len(), 2001);

    // Dropped plant states: the Python skyhook holds the same steps as the Rust one (the bus runs
    // are identical), and the replay of either run holds them too.
    // With an output fault as well: the Python role sends NaN at the same steps.
    let drop = "[[fault]]\nat_s = 0.5\nuntil_s = 1.5\ntarget = \"stream:plant-state\"\nkind = \"drop\"\nfraction = 0.3\n\n[[fault]]\nat_s = 1.0\nuntil_s = 1.2\ntarget = \"controller:FR\"\nkind = \"nan\"\n";
    let sky = std::fs::read_to_string(root().join(SKYHOOK)).expect("scenario");
    let script = root().join("scenarios/examples/python/skyhook.py");
    let sky = sky.replace(
        "script = \"skyhook.py\"",
        &format!("script = {:?}", script.display().to_string()),
    );
    let s = write(t, "drop.toml", &format!("{sky}\n{drop}"));
    let py = csv_run(&s, &t.join("drop-py"), &[]);
    let rust = csv_run(&s, &t.join("drop-rust"), &["--controller", "skyhook"]);
    assert!(
        py == rust,
        "with dropped states the Python skyhook differs from the Rust one"
    );
    for run_dir in ["drop-py", "drop-rust"] {
        let run = emsus(&["replay", path_arg(&t.join(run_dir))], DEADLINE);
        assert_eq!(
            run.code,
            Some(0),
            "{run_dir}: {}\n{}",
            run.stdout,
            run.stderr
        );
    }
    // The fault did change the run.
    let plain = csv_run(
        &root().join(SKYHOOK),
        &t.join("plain"),
        &["--controller", "skyhook"],
    );
    assert!(plain != rust, "the dropped states changed nothing");
    let sum = summary(&t.join("drop-py"));
    assert_eq!(sum["commands"]["FR"]["invalid"], 200, "{sum}");
}

#[test]
fn an_external_python_controller_is_started_by_hand_from_the_printed_line() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let mut run = support::spawn(&[
        "run",
        PID,
        "--set",
        "duration_s=1.0",
        "--no-record",
        "--csv",
        "--external",
        "controller:FL",
        "--out",
        path_arg(&dir),
    ]);
    let _ = run.wait_line(DEADLINE, |l| l.starts_with("start controller:FL yourself"));
    let line = run.wait_line(DEADLINE, |l| l.contains("-m emsus.role"));
    let by_hand = std::process::Command::new("bash")
        .args(["-c", line.trim()])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start the controller by hand");
    let code = run.wait_exit(DEADLINE);
    let out = by_hand
        .wait_with_output()
        .expect("the hand-started controller");
    assert_eq!(code, Some(0));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("done, 1001 steps"));
    let s = summary(&dir);
    assert_eq!(s["steps"], 1000, "{s}");
}

#[test]
fn a_python_controller_that_never_becomes_ready_fails_the_run_naming_its_corner_and_cause() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    // Its reset passes the check before the run and raises in the role only.
    write(
        t,
        "unready.py",
        "import sys\n\ndef reset(params):\n    if not sys.argv[0].endswith('check.py'):\n        \
         raise RuntimeError('not ready in the role')\n\ndef step(m, dt_s):\n    return 0.0\n",
    );
    let s = scenario(
        t,
        "unready",
        "[controller]\nkind = \"skyhook\"\n\n[controller.RL]\nkind = \"python\"\nscript = \"unready.py\"\n",
        "",
    );
    let dir = t.join("run");
    let args = ["run", path_arg(&s), "--no-record", "--out", path_arg(&dir)];
    let run = emsus(&args, DEADLINE);
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    let named = run
        .stdout
        .lines()
        .find(|l| l.trim_start().starts_with("controller:RL at step 0:"))
        .unwrap_or_else(|| panic!("{}", run.stdout));
    assert!(
        named.contains("RuntimeError: not ready in the role"),
        "{named}"
    );
    // The outputs are complete: every step, the corner passive throughout.
    let sum = summary(&dir);
    assert_eq!(sum["steps"], 2000, "{sum}");
    assert_eq!(sum["commands"]["RL"]["missing"], 2001, "{sum}");
    // An interpreter that runs nothing (it passes the check, as `true` does) is the same failure.
    let dir = t.join("run-true");
    let args = ["run", path_arg(&s), "--no-record", "--out", path_arg(&dir)];
    let run = emsus_with(&[("EMSUS_PYTHON", "/bin/true")], &args, DEADLINE);
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    assert!(
        run.stdout
            .contains("controller:RL at step 0: exit status: 0"),
        "{}",
        run.stdout
    );
}

#[test]
fn four_python_controllers_slower_than_the_stall_limit_leave_a_passive_car_at_full_speed() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    write(
        t,
        "slow.py",
        "import time\n\ndef reset(params):\n    pass\n\ndef step(m, dt_s):\n    time.sleep(0.5)\n    return 1.0\n",
    );
    let s = scenario(
        t,
        "slow",
        "[controller]\nkind = \"python\"\nscript = \"slow.py\"\n",
        "",
    );
    let dir = t.join("run");
    // Each answers every half second, 100 times slower than the 2 000 steps of the run go: the
    // bus goes on without them, and at the end they are still behind, which fails the run.
    let run = emsus(
        &["run", path_arg(&s), "--no-record", "--out", path_arg(&dir)],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}\n{}", run.stdout, run.stderr);
    let sum = summary(&dir);
    assert_eq!(sum["steps"], 2000, "{sum}");
    for corner in ["FL", "FR", "RL", "RR"] {
        let missing = sum["commands"][corner]["missing"]
            .as_u64()
            .expect("missing");
        assert!(
            missing > 1900,
            "{corner}: {missing} steps without a command: {sum}"
        );
        assert!(
            run.stdout
                .contains(&format!("controller:{corner} at step 2000: stalled")),
            "{}",
            run.stdout
        );
    }
}

/// Whether process `pid` has ended (gone, or a zombie that holds nothing).
fn ended(pid: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).map_or(true, |s| {
        s.rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'))
    })
}

#[test]
fn a_process_a_python_controller_forks_ends_with_the_run_and_leaves_no_file_behind() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let pid_file = t.join("forked.pid");
    // At its first step in the role (not in the check before the run), the FR controller forks a
    // child that would sleep for five minutes, holding what its parent held.
    write(
        t,
        "forks.py",
        &format!(
            "import os, sys, time\nforked = False\n\ndef reset(params):\n    pass\n\n\
             def step(m, dt_s):\n    global forked\n    if not forked and \
             sys.argv[0].endswith('role.py'):\n        forked = True\n        pid = os.fork()\n        \
             if pid == 0:\n            time.sleep(300)\n            os._exit(0)\n        \
             open({:?}, 'w').write(str(pid))\n    return 0.0\n",
            pid_file.display().to_string()
        ),
    );
    let s = scenario(
        t,
        "forks",
        "[controller]\nkind = \"skyhook\"\n\n[controller.FR]\nkind = \"python\"\nscript = \"forks.py\"\n",
        "",
    );
    let dir = t.join("run");
    let run = emsus(
        &["run", path_arg(&s), "--no-record", "--out", path_arg(&dir)],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}\n{}", run.stdout, run.stderr);
    let pid = std::fs::read_to_string(&pid_file).expect("the controller forked");
    support::wait_until(
        std::time::Duration::from_secs(10),
        "the forked child to end",
        || ended(&pid),
    );
    let sum = summary(&dir);
    assert_eq!(
        sum["bus"]["leftover_resources"],
        serde_json::json!([]),
        "{sum}"
    );
    let prefix = sum["bus"]["prefix"].as_str().expect("prefix");
    assert_eq!(support::shm_files_of(prefix), Vec::<String>::new());
}

#[test]
fn an_interrupted_replay_ends_its_python_child() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let dir = t.join("run");
    csv_run(&root().join(SKYHOOK), &dir, &["--controller", "skyhook"]);
    // 50 ms a step: the replay of 2 001 steps would take 100 s.
    let slow = write(
        t,
        "slow.py",
        "import time\n\ndef reset(params):\n    pass\n\ndef step(m, dt_s):\n    time.sleep(0.05)\n    return 0.0\n",
    );
    for sig in ["TERM", "INT", "KILL"] {
        let mut replay = support::spawn(&[
            "replay",
            path_arg(&dir),
            "--corner",
            "FL",
            "--script",
            path_arg(&slow),
        ]);
        let mut child = None;
        support::wait_until(DEADLINE, "the Python replay to start", || {
            child = support::child_pid(replay.pid, &["emsus.replay"]);
            child.is_some()
        });
        let child = child.expect("the Python child");
        support::signal(replay.pid, sig);
        let code = replay.wait_exit(DEADLINE);
        // Interrupted (130) by Ctrl-C or SIGTERM, even where SIGINT came in ignored; killed
        // outright by SIGKILL. Never the replay run to its end (100 s).
        let expected = if sig == "KILL" { None } else { Some(130) };
        assert_eq!(code, expected, "SIG{sig}: {}", replay.seen.join("\n"));
        support::wait_until(
            std::time::Duration::from_secs(10),
            &format!("the Python child to end after SIG{sig} of emsus"),
            || ended(&child),
        );
    }
}
