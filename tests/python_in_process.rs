//! Python controllers in process on the command line: `run --in-process`, `compare` and `sweep`
//! drive the scenario's Python controllers over a pipe (`python -m emsus.inprocess`), with the
//! commands of the same controllers on the bus.

mod support;

use std::path::{Path, PathBuf};

use support::{DEADLINE, emsus, path_arg, root};

fn python() -> Option<PathBuf> {
    support::controllers_python()
}

const SKYHOOK: &str = "scenarios/examples/python/skyhook.toml";
const PID: &str = "scenarios/examples/python/pid.toml";

fn ok(args: &[&str]) {
    let run = emsus(args, DEADLINE);
    assert_eq!(run.code, Some(0), "{args:?}\n{}", run.stderr);
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("JSON")
}

#[test]
fn an_in_process_run_of_python_controllers_gives_the_bus_run_s_timeseries_to_the_byte() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let pid = root().join(PID);
    for (name, extra) in [("bus", None), ("in-process", Some("--in-process"))] {
        let out = t.join(name);
        let mut args = vec!["run", path_arg(&pid), "--csv", "--no-record", "--set"];
        args.extend(["duration_s=2.0", "--out", path_arg(&out)]);
        args.extend(extra);
        ok(&args);
    }
    let read = |name: &str| std::fs::read(t.join(name).join("timeseries.csv")).expect("csv");
    assert!(
        read("bus") == read("in-process"),
        "in process differs from the bus"
    );
    let inputs =
        |name: &str| std::fs::read(t.join(name).join("controller_inputs.bin")).expect("bin");
    assert!(inputs("bus") == inputs("in-process"));
}

#[test]
fn compare_and_sweep_of_a_python_controller_give_the_numbers_of_the_same_rust_controller() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let sky = root().join(SKYHOOK);
    // The Python skyhook is the Rust skyhook's operations in the same order: the same numbers.
    let (py_dir, rust_dir) = (t.join("py"), t.join("rust"));
    let common = [
        "--seeds",
        "2",
        "--set",
        "duration_s=1.0",
        "--no-record",
        "--out",
    ];
    let mut args = vec!["compare", path_arg(&sky)];
    args.extend(common);
    ok(&[args.as_slice(), &[path_arg(&py_dir)]].concat());
    ok(&[
        args.as_slice(),
        &[path_arg(&rust_dir), "--controller", "skyhook"],
    ]
    .concat());
    let (py, rust) = (
        json(&t.join("py/compare.json")),
        json(&t.join("rust/compare.json")),
    );
    assert_eq!(py["controller"], "python");
    assert_eq!(py["rows"], rust["rows"]);
    assert_eq!(py["seeds"], rust["seeds"]);

    let sweep = |name: &str, axis: &str| {
        let file = t.join(format!("{name}.toml"));
        let text = format!(
            "scenario = \"{}\"\n\n[axes]\n{axis}seed = [1, 2, 3]\nduration_s = [1.0]\n",
            sky.display()
        );
        std::fs::write(&file, text).expect("sweep file");
        let out = t.join(format!("{name}-sweep"));
        ok(&[
            "sweep",
            path_arg(&file),
            "--workers",
            "2",
            "--out",
            path_arg(&out),
        ]);
        std::fs::read_to_string(out.join("runs.csv")).expect("runs.csv")
    };
    // A column of runs.csv as written.
    let column = |text: &str, name: &str| -> Vec<String> {
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let i = header.iter().position(|h| *h == name).expect(name);
        lines
            .map(|l| l.split(',').nth(i).expect("cell").to_string())
            .collect()
    };
    let py = sweep("py", "");
    let rust = sweep("rust", "\"controller.kind\" = [\"skyhook\"]\n");
    for name in ["heave_acc_rms", "tyre_load_rms_fl", "energy_drawn_j"] {
        let (a, b) = (column(&py, name), column(&rust, name));
        // Three runs on two workers: a worker's Python process serves a second run.
        assert_eq!(a.len(), 3);
        assert_eq!(a, b, "{name}");
    }
}

#[test]
fn a_python_controller_that_raises_ends_an_in_process_run_with_its_traceback() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    std::fs::write(
        t.join("late.py"),
        "def step(m, dt):\n    global n\n    n = globals().get('n', 0) + 1\n    if n == 500:\n        raise RuntimeError('at its 500th step')\n    return 0.0\n",
    )
    .expect("script");
    std::fs::write(
        t.join("late.toml"),
        "name = \"late\"\nduration_s = 1.0\nspeed_kmh = 20.0\nseed = 1\n[road]\nkind = \"iso8608\"\nclass = \"C\"\n[controller]\nkind = \"python\"\nscript = \"late.py\"\n",
    )
    .expect("scenario");
    let out = t.join("run");
    let run = emsus(
        &[
            "run",
            path_arg(&t.join("late.toml")),
            "--in-process",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    assert!(run.stderr.contains("at its 500th step"), "{}", run.stderr);
    assert!(run.stderr.contains("stopped at step 499"), "{}", run.stderr);
}

#[test]
fn tune_searches_a_python_controller_s_params_as_it_searches_the_same_rust_gain() {
    if python().is_none() {
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let sky = root().join(SKYHOOK);
    let tune = |name: &str, kind: &str, key: &str| {
        let out = t.join(name);
        ok(&[
            "tune",
            path_arg(&sky),
            "--controller",
            kind,
            "--params",
            key,
            "--seeds",
            "1..=3",
            "--test-seeds",
            "101..=102",
            "--iterations",
            "4",
            "--set",
            "duration_s=1.0",
            "--out",
            path_arg(&out),
        ]);
        std::fs::read_to_string(out.join("history.csv")).expect("history.csv")
    };
    // The bounds of the table's skyhook gain, given to the Python one: the same search.
    let py = tune("py", "python", "params.skyhook_n_s_per_m=0..10000");
    let rust = tune("rust", "skyhook", "skyhook_n_s_per_m");
    let (py_head, py_rows) = py.split_once('\n').expect("header");
    let (rust_head, rust_rows) = rust.split_once('\n').expect("header");
    assert!(
        py_head.starts_with("evaluation,params.skyhook_n_s_per_m,objective"),
        "{py_head}"
    );
    assert!(
        rust_head.starts_with("evaluation,skyhook_n_s_per_m,objective"),
        "{rust_head}"
    );
    assert!(py_rows.lines().count() >= 4, "{py_rows}");
    assert_eq!(py_rows, rust_rows);
    let tuned = std::fs::read_to_string(t.join("py/tuned.toml")).expect("tuned.toml");
    assert!(tuned.contains("[controller.params]"), "{tuned}");
    let bad = emsus(
        &[
            "tune",
            path_arg(&sky),
            "--controller",
            "python",
            "--params",
            "params.k=5..1",
        ],
        DEADLINE,
    );
    assert_eq!(bad.code, Some(2), "{}", bad.stderr);
    assert!(bad.stderr.contains("params.NAME=LO..HI"), "{}", bad.stderr);
}
