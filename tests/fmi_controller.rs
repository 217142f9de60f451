//! Controller FMUs (`kind = "fmu"`): FMUs emsus did not write (pythonfmu's, the Modelica
//! Association's Reference FMUs built from their vendored sources) as corner controllers, over
//! the bus and in process, and bad FMUs refused before a run.

mod support;

use std::io::Write as _;
use std::path::{Path, PathBuf};

use support::{DEADLINE, bytes, emsus, path_arg, pythonfmu, read_csv, root, run_ok, summary};

/// The Python with pythonfmu, or `None` (skip) when it cannot be had and CI does not require it.
fn python() -> Option<PathBuf> {
    support::tool(
        "EMSUS_PYTHON",
        "python-env.sh",
        &["-c", "import pythonfmu"],
        "EMSUS_REQUIRE_PYTHON",
        "Python with pythonfmu==0.7.0",
    )
}

/// A 2 s C-road scenario in `dir` named `name.toml` with `controller` as its controller tables.
fn scenario(dir: &Path, name: &str, controller: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\nduration_s = 2.0\nspeed_kmh = 20.0\nseed = 1\n\n[road]\nkind = \
         \"iso8608\"\nclass = \"C\"\n\n{controller}"
    );
    std::fs::write(&path, text).expect("write the scenario");
    path
}

#[test]
fn a_pythonfmu_skyhook_at_every_corner_commands_what_the_built_in_skyhook_does_to_the_byte() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let fmu = pythonfmu(&python, "skyhook_fmu.py", "Skyhook", t);
    let s = scenario(
        t,
        "fmu",
        "[controller]\nkind = \"fmu\"\nfmu = \"Skyhook.fmu\"\n",
    );
    let plain = scenario(t, "plain", "[controller]\nkind = \"passive\"\n");
    run_ok(&s, &t.join("bus"), &[]);
    run_ok(&plain, &t.join("builtin"), &["--controller", "skyhook"]);
    // The same FMU named on the command line, in process: four instances in one process.
    run_ok(
        &plain,
        &t.join("inproc"),
        &["--in-process", "--controller-fmu", path_arg(&fmu)],
    );
    let want = bytes(&t.join("builtin/timeseries.csv"));
    assert!(bytes(&t.join("bus/timeseries.csv")) == want, "over the bus");
    assert!(
        bytes(&t.join("inproc/timeseries.csv")) == want,
        "in process"
    );
    // Each corner's process unpacked its own copy inside the run directory, and logged what the
    // FMU logged.
    for c in ["FL", "FR", "RL", "RR"] {
        let unpacked = t.join(format!("bus/fmu/{c}/Skyhook-1/modelDescription.xml"));
        assert!(unpacked.is_file(), "{}", unpacked.display());
        let log = support::read_text(&t.join(format!("bus/logs/controller-{c}.log")));
        assert!(
            log.contains("skyhook FMU: 2500.0 N s/m, first step of 0.001 s"),
            "{c}: {log}"
        );
    }
    let s = summary(&t.join("bus"));
    assert_eq!(s["controller"], "fmu", "{s}");
    // The scenario's faults at an FMU corner as at a built-in one: a NaN output, dropped states.
    let faults = "\n[[fault]]\nat_s = 0.5\nuntil_s = 0.7\ntarget = \"controller:FL\"\nkind = \"nan\"\n\n\
                  [[fault]]\nat_s = 1.0\nuntil_s = 1.5\ntarget = \"stream:plant-state\"\n\
                  kind = \"drop\"\nfraction = 0.3\n";
    let s = scenario(
        t,
        "fmu-faults",
        &format!("[controller]\nkind = \"fmu\"\nfmu = \"Skyhook.fmu\"\n{faults}"),
    );
    let plain = scenario(
        t,
        "plain-faults",
        &format!("[controller]\nkind = \"skyhook\"\n{faults}"),
    );
    run_ok(&s, &t.join("bus-faults"), &[]);
    run_ok(&plain, &t.join("builtin-faults"), &[]);
    let want = bytes(&t.join("builtin-faults/timeseries.csv"));
    assert!(
        bytes(&t.join("bus-faults/timeseries.csv")) == want,
        "with faults"
    );
    let csv = read_csv(&t.join("bus-faults/timeseries.csv"));
    assert!(
        csv.columns["command_fl"][500..700]
            .iter()
            .all(|c| c.is_nan())
    );
    // The built-in skyhook's recorded measurements fed to the FMU: the same commands.
    let r = emsus(
        &[
            "replay",
            path_arg(&t.join("builtin")),
            "--fmu",
            path_arg(&fmu),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.stdout.contains("identical"), "{}", r.stdout);
    assert!(
        t.join("builtin/fmu/replay/Skyhook-1/modelDescription.xml")
            .is_file()
    );
}

#[test]
fn the_reference_state_space_fmu_as_a_linear_law_runs_as_the_same_law_in_python() {
    let Some(_python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let fmu = emsus_reference_fmus::fmu("StateSpace", 3);
    // y = C x + D u with the state out of the way (A, B, C zero; the Reference StateSpace's
    // structural parameters cannot be set: its setUInt64 counts a value before it checks the
    // count): the current is D's first row times three of the corner's measurements.
    let fmu_table = format!(
        "[controller]\nkind = \"fmu\"\nfmu = \"{}\"\n\n[controller.variables]\n\
         body_acc_m_per_s2 = \"u[1]\"\nbody_m_per_s = \"u[2]\"\ndeflection_m_per_s = \"u[3]\"\n\
         current_a = \"y[1]\"\n\n[controller.parameters]\nA = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n\
         B = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\nC = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]\n\
         D = [[-0.05, -2.0, -0.5], [0, 0, 0], [0, 0, 0]]\n",
        fmu.display()
    );
    let with_fmu = scenario(t, "state-space", &fmu_table);
    std::fs::write(
        t.join("linear.py"),
        "class Linear:\n    def reset(self, params, corner):\n        self.d = params[\"d\"]\n\n\
         \x20   def step(self, m, dt_s):\n        u = (m.body_acc_m_per_s2, m.body_m_per_s, \
         m.deflection_m_per_s)\n        y = 0.0\n        for d, x in zip(self.d, u):\n\
         \x20           y += d * x\n        return y\n",
    )
    .expect("write the Python law");
    let with_python = scenario(
        t,
        "python",
        "[controller]\nkind = \"python\"\nscript = \"linear.py\"\nclass = \"Linear\"\n\
         params = { d = [-0.05, -2.0, -0.5] }\n",
    );
    run_ok(&with_fmu, &t.join("fmu"), &[]);
    run_ok(&with_fmu, &t.join("fmu-inproc"), &["--in-process"]);
    run_ok(&with_python, &t.join("python"), &[]);
    assert!(
        bytes(&t.join("fmu/timeseries.csv")) == bytes(&t.join("fmu-inproc/timeseries.csv")),
        "the FMU over the bus and in process"
    );
    let (a, b) = (
        read_csv(&t.join("fmu/timeseries.csv")),
        read_csv(&t.join("python/timeseries.csv")),
    );
    assert_eq!(a.rows, 2001);
    let mut largest = 0.0f64;
    for c in ["fl", "fr", "rl", "rr"] {
        let key = format!("command_{c}");
        for (x, y) in a.columns[&key].iter().zip(&b.columns[&key]) {
            largest = largest.max((x - y).abs());
        }
        assert!(
            a.columns[&key].iter().any(|x| x.abs() > 0.05),
            "{c} commands"
        );
    }
    assert!(largest <= 1e-12, "the FMU and Python differ by {largest} A");
}

#[test]
fn a_controller_fmu_that_fails_its_step_leaves_its_corner_passive_as_a_crashed_controller() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    pythonfmu(&python, "failing_fmu.py", "Failing", t);
    let s = scenario(
        t,
        "failing",
        "[controller]\nkind = \"fuzzy-pid\"\n\n[controller.RR]\nkind = \"fmu\"\nfmu = \
         \"Failing.fmu\"\n",
    );
    let dir = t.join("run");
    let r = emsus(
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
    // Lost without a fault of the run's: exit 1, as a Rust controller that crashed.
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(r.stderr.contains("controller:RR"), "{}", r.stderr);
    let s = summary(&dir);
    let k = s["bus"]["lost_roles"]["controller:RR"]
        .as_u64()
        .unwrap_or_else(|| panic!("RR lost: {s}")) as usize;
    assert!(k >= 1000, "lost at step {k}, before its FMU failed");
    let csv = read_csv(&dir.join("timeseries.csv"));
    assert_eq!(csv.rows, 2001);
    assert!(csv.columns["current_rr"][..1000].iter().any(|c| *c > 0.4));
    for i in k + 5..csv.rows {
        assert!(csv.columns["current_rr"][i].abs() < 1e-6, "step {i}");
    }
    assert!(csv.columns["force_fl"][k..].iter().any(|f| f.abs() > 10.0));
    let log = support::read_text(&dir.join("logs/controller-RR.log"));
    assert!(
        log.contains("the controller's sensor is gone") && log.contains("fmi2DoStep returned"),
        "{log}"
    );
    // In process: the corner commands zero from the step its FMU failed, and the run says so.
    let dir = t.join("inproc");
    let r = emsus(
        &[
            "run",
            path_arg(&t.join("failing.toml")),
            "--in-process",
            "--csv",
            "--no-record",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr.contains("controller:RR at step 1000") && r.stderr.contains("fmi2DoStep"),
        "{}",
        r.stderr
    );
    let csv = read_csv(&dir.join("timeseries.csv"));
    assert_eq!(csv.rows, 2001);
    assert!(csv.columns["command_rr"][..1000].iter().all(|c| *c == 0.5));
    assert!(csv.columns["command_rr"][1000..].iter().all(|c| *c == 0.0));
}

/// A copy of the Reference StateSpace FMU (FMI 3) at `to`, each entry passed through `edit`
/// (return `None` to leave it out), then `extra` entries added.
fn state_space_edited(
    to: &Path,
    mut edit: impl FnMut(&str, Vec<u8>) -> Option<(String, Vec<u8>)>,
    extra: &[(&str, &[u8])],
) -> PathBuf {
    let from = emsus_reference_fmus::fmu("StateSpace", 3);
    let mut zip = zip::ZipArchive::new(std::fs::File::open(from).expect("open")).expect("zip");
    let mut out = zip::ZipWriter::new(std::fs::File::create(to).expect("create"));
    let options = zip::write::SimpleFileOptions::default();
    for i in 0..zip.len() {
        let mut e = zip.by_index(i).expect("entry");
        let name = e.name().to_string();
        let mut data = Vec::new();
        std::io::Read::read_to_end(&mut e, &mut data).expect("read");
        if let Some((name, data)) = edit(&name, data) {
            out.start_file(name, options).expect("zip");
            out.write_all(&data).expect("zip");
        }
    }
    for (name, data) in extra {
        out.start_file(*name, options).expect("zip");
        out.write_all(data).expect("zip");
    }
    out.finish().expect("zip");
    to.to_path_buf()
}

/// The StateSpace controller table for `fmu` with `more` appended.
fn state_space_table(fmu: &Path, more: &str) -> String {
    format!(
        "[controller]\nkind = \"fmu\"\nfmu = \"{}\"\n\n[controller.variables]\n\
         body_acc_m_per_s2 = \"u[1]\"\nbody_m_per_s = \"u[2]\"\ndeflection_m_per_s = \"u[3]\"\n\
         current_a = \"y[1]\"\n{more}",
        fmu.display()
    )
}

#[test]
fn a_bad_fmu_is_an_input_error_naming_the_file_and_what_is_wrong_and_no_run_starts() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let same = |name: &str, data: Vec<u8>| Some((name.to_string(), data));
    let xml_edit = |from: &'static str, to: &'static str| {
        move |name: &str, data: Vec<u8>| match name {
            "modelDescription.xml" => Some((
                name.to_string(),
                String::from_utf8(data)
                    .expect("text")
                    .replace(from, to)
                    .into_bytes(),
            )),
            _ => Some((name.to_string(), data)),
        }
    };
    std::fs::write(t.join("text.fmu"), "not a zip").expect("write");
    // 1 GiB of zeros in one entry: a small file that unpacks to far more than emsus takes.
    let big = t.join("big.fmu");
    {
        let mut out = zip::ZipWriter::new(std::fs::File::create(&big).expect("create"));
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .compression_level(Some(1))
            .large_file(true);
        out.start_file("resources/zeros", options).expect("zip");
        let block = vec![0u8; 1 << 20];
        for _ in 0..1024 {
            out.write_all(&block).expect("zip");
        }
        out.finish().expect("zip");
    }
    let cases: Vec<(PathBuf, &str, &str)> = vec![
        (t.join("text.fmu"), "", "not a zip file"),
        (
            state_space_edited(
                &t.join("no-xml.fmu"),
                |n, d| (n != "modelDescription.xml").then(|| (n.to_string(), d)),
                &[],
            ),
            "",
            "has no modelDescription.xml",
        ),
        (
            state_space_edited(
                &t.join("html.fmu"),
                |n, d| match n {
                    "modelDescription.xml" => {
                        Some((n.to_string(), b"<html><body/></html>".to_vec()))
                    }
                    _ => Some((n.to_string(), d)),
                },
                &[],
            ),
            "",
            "not an FMI model description",
        ),
        (
            state_space_edited(
                &t.join("me.fmu"),
                |n, d| match n {
                    "modelDescription.xml" => {
                        let x = String::from_utf8(d).expect("text");
                        let (a, rest) = x.split_once("<CoSimulation").expect("CS");
                        let (_, b) = rest.split_once("/>").expect("end");
                        Some((n.to_string(), format!("{a}{b}").into_bytes()))
                    }
                    _ => Some((n.to_string(), d)),
                },
                &[],
            ),
            "",
            "model-exchange FMU only",
        ),
        (
            state_space_edited(
                &t.join("windows.fmu"),
                |n, d| {
                    Some((
                        n.replace("x86_64-linux", "x86_64-windows")
                            .replace(".so", ".dll"),
                        d,
                    ))
                },
                &[],
            ),
            "",
            "it has binaries for x86_64-windows only",
        ),
        (
            state_space_edited(
                &t.join("not-elf.fmu"),
                |n, d| match n.ends_with(".so") {
                    true => Some((n.to_string(), b"#!/bin/sh\n".to_vec())),
                    false => Some((n.to_string(), d)),
                },
                &[],
            ),
            "",
            "cannot be loaded as a shared library",
        ),
        (
            state_space_edited(
                &t.join("token.fmu"),
                xml_edit("{D773325B", "{00000000"),
                &[],
            ),
            "",
            "fmi3InstantiateCoSimulation returned no instance",
        ),
        (
            state_space_edited(&t.join("slip.fmu"), same, &[("../escaped", b"x")]),
            "",
            "its entry `../escaped` points outside the FMU's folder",
        ),
        (big.clone(), "", "unpacks to more than 512 MiB"),
        (
            emsus_reference_fmus::fmu("StateSpace", 3),
            "[controller.parameters]\nE = 1.0\n",
            "has no variable `E`",
        ),
        (
            emsus_reference_fmus::fmu("StateSpace", 3),
            "[controller.parameters]\nD = [1.0, 2.0]\n",
            "expected 9 number(s)",
        ),
        (
            emsus_reference_fmus::fmu("StateSpace", 3),
            "[controller.parameters]\nu = [1.0, 2.0, 3.0]\n",
            "is an input (continuous), not a fixed or tunable parameter",
        ),
    ];
    for (i, (fmu, more, says)) in cases.iter().enumerate() {
        let s = scenario(t, &format!("bad-{i}"), &state_space_table(fmu, more));
        let dir = t.join(format!("run-{i}"));
        let r = emsus(&["run", path_arg(&s), "--out", path_arg(&dir)], DEADLINE);
        assert_eq!(r.code, Some(2), "{}: {}", fmu.display(), r.stderr);
        assert!(
            r.stderr.contains(&fmu.display().to_string()) && r.stderr.contains(says),
            "{}: wanted `{says}` in: {}",
            fmu.display(),
            r.stderr
        );
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert!(!dir.exists(), "{}: a run directory was made", fmu.display());
    }
    // The entry named `../escaped` was written nowhere.
    assert!(!t.join("escaped").exists() && !t.parent().expect("parent").join("escaped").exists());
}

#[test]
fn each_quantity_must_find_a_variable_of_the_right_causality_and_type() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let fmu = emsus_reference_fmus::fmu("StateSpace", 3);
    let shown = fmu.display().to_string();
    let cases = [
        (
            "[controller]\nkind = \"fmu\"\nfmu = \"FMU\"\n",
            vec![
                "has no variable `current_a`",
                "the input `u[1]`, `u[2]`, `u[3]`",
            ],
        ),
        (
            "[controller]\nkind = \"fmu\"\nfmu = \"FMU\"\n[controller.variables]\ncurrent_a = \
             \"u[1]\"\nbody_acc_m_per_s2 = \"y[1]\"\nwheel_m_per_s = \"x[1]\"\n",
            vec![
                "`controller.variables.current_a`",
                "`u` in ",
                "is an input of type Float64; current_a needs an output of type Float64",
                "`controller.variables.body_acc_m_per_s2`",
                "`controller.variables.wheel_m_per_s`",
                "is not one of emsus's controller quantities",
            ],
        ),
        (
            "[controller]\nkind = \"fmu\"\nfmu = \"FMU\"\n[controller.variables]\ncurrent_a = \
             \"y[4]\"\nbody_acc_m_per_s2 = \"u[1]\"\nbody_m_per_s = \"u[2]\"\n\
             deflection_m = \"u[3]\"\n",
            vec!["`y` in", "has 3 element(s); `y[4]` is not one"],
        ),
    ];
    for (i, (table, says)) in cases.iter().enumerate() {
        let s = scenario(t, &format!("v-{i}"), &table.replace("FMU", &shown));
        let dir = t.join(format!("run-{i}"));
        let r = emsus(
            &["run", path_arg(&s), "--in-process", "--out", path_arg(&dir)],
            DEADLINE,
        );
        assert_eq!(r.code, Some(2), "{}", r.stderr);
        for want in says {
            assert!(r.stderr.contains(want), "wanted `{want}` in: {}", r.stderr);
        }
        assert!(r.stderr.contains(&shown), "{}", r.stderr);
        assert!(!dir.exists());
    }
    // kind = "fmu" without a file, and --controller-fmu with a --controller of another kind.
    let s = scenario(t, "none", "[controller]\nkind = \"fmu\"\n");
    let r = emsus(
        &["run", path_arg(&s), "--out", path_arg(&t.join("x"))],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("`controller.fmu` is required with kind = \"fmu\""),
        "{}",
        r.stderr
    );
    let plain = scenario(t, "plain", "[controller]\nkind = \"passive\"\n");
    let r = emsus(
        &[
            "run",
            path_arg(&plain),
            "--controller",
            "pid",
            "--controller-fmu",
            &shown,
            "--out",
            path_arg(&t.join("y")),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(
        r.stderr
            .contains("cannot be combined with --controller pid"),
        "{}",
        r.stderr
    );
}

#[test]
fn tune_searches_a_controller_fmu_s_parameter_as_it_does_the_built_in_one_s() {
    let Some(python) = python() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let built = pythonfmu(&python, "skyhook_fmu.py", "Skyhook", &t.join("built"));
    // pythonfmu writes no bounds; an exporter such as Simulink's does: the tune's box.
    let fmu = t.join("Skyhook.fmu");
    {
        let mut zip =
            zip::ZipArchive::new(std::fs::File::open(&built).expect("open")).expect("zip");
        let mut out = zip::ZipWriter::new(std::fs::File::create(&fmu).expect("create"));
        for i in 0..zip.len() {
            let mut e = zip.by_index(i).expect("entry");
            let name = e.name().to_string();
            let mut data = Vec::new();
            std::io::Read::read_to_end(&mut e, &mut data).expect("read");
            if name == "modelDescription.xml" {
                let text = String::from_utf8(data).expect("text");
                let at = text
                    .find("name=\"skyhook_n_s_per_m\"")
                    .expect("the parameter");
                let real = at + text[at..].find("<Real ").expect("its Real");
                data = format!(
                    "{}<Real min=\"0\" max=\"10000\" {}",
                    &text[..real],
                    &text[real + 6..]
                )
                .into_bytes();
            }
            out.start_file(name, zip::write::SimpleFileOptions::default())
                .expect("zip");
            out.write_all(&data).expect("zip");
        }
        out.finish().expect("zip");
    }
    let with_fmu = scenario(
        t,
        "fmu",
        "[controller]\nkind = \"fmu\"\nfmu = \"Skyhook.fmu\"\n",
    );
    let builtin = scenario(t, "builtin", "[controller]\nkind = \"skyhook\"\n");
    let tune = |s: &Path, kind: &str, key: &str, out: &str| {
        let dir = t.join(out);
        let r = emsus(
            &[
                "tune",
                path_arg(s),
                "--controller",
                kind,
                "--params",
                key,
                "--seeds",
                "1..=2",
                "--test-seeds",
                "3..=3",
                "--iterations",
                "3",
                "--out",
                path_arg(&dir),
            ],
            DEADLINE,
        );
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        // Every evaluation's values and scores, without the header that names the key.
        let history = support::read_text(&dir.join("history.csv"));
        history
            .lines()
            .skip(1)
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    let theirs = tune(&with_fmu, "fmu", "parameters.skyhook_n_s_per_m", "tune-fmu");
    let ours = tune(&builtin, "skyhook", "skyhook_n_s_per_m", "tune-builtin");
    assert!(theirs.len() >= 4, "{theirs:?}");
    assert_eq!(theirs, ours);
    let tuned = support::read_text(&t.join("tune-fmu/tuned.toml"));
    assert!(tuned.contains("[controller.parameters]"), "{tuned}");
    // A parameter without bounds cannot be searched, and says why.
    let r = emsus(
        &[
            "tune",
            path_arg(&with_fmu),
            "--controller",
            "fmu",
            "--params",
            "parameters.max_current_a",
            "--out",
            path_arg(&t.join("nope")),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("has no min and max"), "{}", r.stderr);
}

#[test]
fn the_quantities_docs_fmi_md_lists_are_those_emsus_layout_prints() {
    let r = emsus(&["layout", "--json"], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let doc: serde_json::Value = serde_json::from_str(&r.stdout).expect("JSON");
    let q = &doc["protocol"]["controller_quantities"];
    let page = support::read_text(&root().join("docs/fmi.md"));
    let mut rows = q["inputs"]
        .as_array()
        .expect("inputs")
        .iter()
        .map(|v| (v, "input"))
        .collect::<Vec<_>>();
    rows.push((&q["output"], "output"));
    for (v, causality) in rows {
        let row = format!(
            "| `{}` | {causality} | {} |",
            v["name"].as_str().expect("name"),
            v["unit"].as_str().expect("unit")
        );
        assert!(page.contains(&row), "docs/fmi.md lacks the row {row}");
    }
}
