//! `emsus sweep` with the real binary: the tables do not depend on the number of workers, a sweep
//! resumes, and bad sweeps are refused before anything runs.

mod support;

use std::path::Path;

use support::{DEADLINE, emsus, path_arg, read_text as read};

fn sweep_file(dir: &Path, axes: &str) -> std::path::PathBuf {
    support::sweep_file(dir, "zip = [[\"speed_kmh\", \"duration_s\"]]\n", axes)
}

const AXES: &str = "\"controller.kind\" = [\"passive\", \"skyhook\"]\nspeed_kmh = [20, 40]\nduration_s = [1.0, 0.5]\nseed = \"1..=3\"\n";

fn run(file: &Path, out: &Path, extra: &[&str]) -> support::Run {
    let mut args = vec!["sweep", path_arg(file), "--out", path_arg(out)];
    args.extend(extra);
    emsus(&args, DEADLINE)
}

#[test]
fn a_sweeps_tables_are_the_same_on_one_worker_and_on_two_and_it_resumes() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    let one = t.join("one");
    let two = t.join("two");
    let r = run(&file, &one, &["--workers", "1"]);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    let r = run(&file, &two, &["--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}\n{}", r.stdout, r.stderr);
    assert!(r.stdout.contains("12 runs on 2 workers"), "{}", r.stdout);
    for table in ["runs.csv", "summary.csv", "summary.txt"] {
        assert_eq!(read(&one.join(table)), read(&two.join(table)), "{table}");
    }
    // The plot (body acceleration against speed_kmh, a line per controller): a PNG, the same too.
    let png = std::fs::read(one.join("plot.png")).expect("plot.png");
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
    assert!(png == std::fs::read(two.join("plot.png")).expect("plot.png"));
    let runs = read(&one.join("runs.csv"));
    let lines: Vec<&str> = runs.lines().collect();
    assert_eq!(lines.len(), 13);
    assert!(
        lines[0].starts_with("run,controller.kind,speed_kmh,duration_s,seed,"),
        "{}",
        lines[0]
    );
    // The product's order, the zipped axes together, the last axis fastest.
    assert!(lines[1].starts_with("0,passive,20,1.0,1,"), "{}", lines[1]);
    assert!(lines[4].starts_with("3,passive,40,0.5,1,"), "{}", lines[4]);
    assert!(lines[7].starts_with("6,skyhook,20,1.0,1,"), "{}", lines[7]);
    // Grouped by every axis but the seed: four groups of three runs.
    let summary = read(&one.join("summary.csv"));
    assert_eq!(summary.lines().count(), 5);
    assert!(
        summary
            .lines()
            .nth(1)
            .is_some_and(|l| l.starts_with("passive,20,1.0,3,"))
    );
    // A run matches the same scenario run by itself.
    let single = t.join("single");
    let r = emsus(
        &[
            "run",
            "scenarios/c-grade-road.toml",
            "--in-process",
            "--no-record",
            "--controller",
            "skyhook",
            "--set",
            "speed_kmh=40",
            "--set",
            "duration_s=0.5",
            "--seed",
            "2",
            "--out",
            path_arg(&single),
        ],
        DEADLINE,
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let s = support::summary(&single);
    let row: Vec<&str> = lines[11].split(',').collect();
    assert_eq!(row[..5], ["10", "skyhook", "40", "0.5", "2"]);
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header
        .iter()
        .position(|h| *h == "heave_acc_rms")
        .expect("column");
    assert_eq!(
        row[col].parse::<f64>().expect("number"),
        s["metrics"]["heave_acc_rms"].as_f64().expect("metric")
    );

    // Resumes: a lost result is run again, the others are kept, the tables are the same.
    std::fs::remove_file(two.join("runs/000005.json")).expect("remove a result");
    let kept = std::fs::metadata(two.join("runs/000004.json"))
        .and_then(|m| m.modified())
        .expect("mtime");
    let r = run(&file, &two, &["--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(two.join("runs/000005.json").is_file());
    let after = std::fs::metadata(two.join("runs/000004.json"))
        .and_then(|m| m.modified())
        .expect("mtime");
    assert_eq!(kept, after, "a finished run was run again");
    assert_eq!(read(&one.join("runs.csv")), read(&two.join("runs.csv")));

    // A changed sweep file is refused in the old directory, unless --restart.
    let file = sweep_file(t, &AXES.replace("1..=3", "1..=2"));
    let r = run(&file, &two, &[]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
    assert!(r.stderr.contains("--restart"), "{}", r.stderr);
    let r = run(&file, &two, &["--restart"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(read(&two.join("runs.csv")).lines().count(), 9);
}

#[test]
fn a_sweep_with_record_writes_every_runs_whole_recording_and_without_it_none() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(
        t,
        "\"controller.kind\" = [\"passive\", \"skyhook\"]\nspeed_kmh = [20]\nduration_s = [0.3]\nseed = \"1..=2\"\n",
    );
    let plain = t.join("plain");
    let r = run(&file, &plain, &["--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(!plain.join("recordings").exists());
    let recorded = t.join("recorded");
    let r = run(&file, &recorded, &["--workers", "2", "--record"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // Recording changes no result.
    assert_eq!(
        read(&plain.join("runs.csv")),
        read(&recorded.join("runs.csv"))
    );
    let mut names: Vec<String> = std::fs::read_dir(recorded.join("recordings"))
        .expect("recordings")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["000000.rrd", "000001.rrd", "000002.rrd", "000003.rrd"]
    );
    for name in &names {
        let rec = emsus_logger::read(&recorded.join("recordings").join(name)).expect("decodes");
        assert!(rec.closed, "{name}");
        assert_eq!(rec.frames(), 301, "{name}");
    }
}

#[test]
fn a_bad_sweep_is_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let cases = [
        (
            "\"road.class\" = [\"C\", \"Q\"]\nseed = \"1..=2\"\nspeed_kmh = [20]\nduration_s = [1.0]\n",
            "road.class",
        ),
        (
            "\"controller.kind\" = [\"passive\", \"fuzzy\"]\nspeed_kmh = [20]\nduration_s = [1.0]\n",
            "fuzzy",
        ),
        (
            "speed_kmh = [20, 40]\nduration_s = [1.0]\n",
            "zipped axes need as many",
        ),
        (
            "seed = \"5..=1\"\nspeed_kmh = [20]\nduration_s = [1.0]\n",
            "is empty",
        ),
        (
            "\"vehicle.body_mass_kgg\" = [1.0]\nspeed_kmh = [20]\nduration_s = [1.0]\n",
            "body_mass_kgg",
        ),
    ];
    for (axes, expected) in cases {
        let file = sweep_file(t, axes);
        let out = t.join("out");
        let r = run(&file, &out, &[]);
        assert_eq!(r.code, Some(2), "{axes}: {}\n{}", r.stdout, r.stderr);
        assert!(r.stderr.contains(expected), "{axes}: {}", r.stderr);
        assert!(!out.exists(), "{axes}: the sweep directory was made");
    }
    let file = t.join("unknown.toml");
    std::fs::write(
        &file,
        "scenario = \"x.toml\"\nrepeat = 2\n[axes]\nseed = [1]\n",
    )
    .expect("write");
    let r = run(&file, &t.join("out"), &[]);
    assert_eq!(r.code, Some(2));
    assert!(r.stderr.contains("repeat"), "{}", r.stderr);
    // No worker, no task: refused, not taken as one.
    let file = sweep_file(t, AXES);
    for flags in [
        &["--workers", "0"][..],
        &["--task", "0", "--of", "0"],
        &["--slurm", "--tasks", "0"],
    ] {
        let out = t.join("out");
        let r = run(&file, &out, flags);
        assert_eq!(r.code, Some(2), "{flags:?}: {}\n{}", r.stdout, r.stderr);
        assert!(
            r.stderr
                .contains(&format!("for '{} ", flags[flags.len() - 2]))
                && r.stderr.contains("at least 1, got `0`"),
            "{flags:?}: {}",
            r.stderr
        );
        assert!(!out.exists(), "{flags:?}: the sweep directory was made");
    }
}

#[test]
fn the_shares_of_a_sweeps_tasks_collect_to_the_local_sweeps_tables() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    let local = t.join("local");
    assert_eq!(run(&file, &local, &[]).code, Some(0));
    let tasks = t.join("tasks");
    for task in ["0", "1", "2"] {
        let r = run(
            &file,
            &tasks,
            &["--task", task, "--of", "3", "--workers", "1"],
        );
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        assert!(
            r.stdout
                .contains(&format!("task {task} of 3: its 4 runs done")),
            "{}",
            r.stdout
        );
        assert!(!tasks.join("runs.csv").exists(), "a task made the tables");
    }
    let r = emsus(&["sweep", "collect", path_arg(&tasks)], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    for table in ["runs.csv", "summary.csv"] {
        assert_eq!(
            read(&local.join(table)),
            read(&tasks.join(table)),
            "{table}"
        );
    }
    // A lost result is named, and the tables hold the others.
    std::fs::remove_file(tasks.join("runs/000007.json")).expect("remove");
    let r = emsus(&["sweep", "collect", path_arg(&tasks)], DEADLINE);
    assert_eq!(r.code, Some(1), "{}", r.stderr);
    assert!(
        r.stderr.contains("1 runs are missing (runs 7)"),
        "{}",
        r.stderr
    );
    assert_eq!(read(&tasks.join("runs.csv")).lines().count(), 12);
    // Task 7 mod 3 = 1 does it again.
    assert_eq!(
        run(&file, &tasks, &["--task", "1", "--of", "3"]).code,
        Some(0)
    );
    let r = emsus(&["sweep", "collect", path_arg(&tasks)], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert_eq!(read(&local.join("runs.csv")), read(&tasks.join("runs.csv")));
    let r = run(&file, &tasks, &["--task", "3", "--of", "3"]);
    assert_eq!(r.code, Some(2), "{}", r.stderr);
}

#[test]
fn a_scenario_axis_gives_the_same_tables_wherever_the_sweep_is_started_from() {
    // Base scenarios beside the sweep file, named relative to it, as the shipped sweeps do.
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let studies = t.join("studies");
    std::fs::create_dir_all(studies.join("cases")).expect("mkdir");
    for s in ["c-grade-road.toml", "speed-bump.toml"] {
        std::fs::copy(
            support::root().join("scenarios").join(s),
            studies.join("cases").join(s),
        )
        .expect("copy a scenario");
    }
    std::fs::write(
        studies.join("sweep.toml"),
        "[axes]\nscenario = [\"cases/c-grade-road.toml\", \"cases/speed-bump.toml\"]\n\
         seed = [1, 2]\nduration_s = [0.3]\n",
    )
    .expect("write sweep");
    let sweep_in = |cwd: &Path, file: &str, out: &Path, extra: &[&str]| {
        let mut args = vec!["sweep", file, "--out", path_arg(out)];
        args.extend(extra);
        let r = support::emsus_in(cwd, &args, DEADLINE);
        assert_eq!(r.code, Some(0), "{args:?}\n{}\n{}", r.stdout, r.stderr);
    };
    // From the sweep's own directory; from its parent; by its absolute path (as a Slurm task
    // names it), in two shares collected.
    let (here, above, shares) = (t.join("here"), t.join("above"), t.join("shares"));
    sweep_in(&studies, "sweep.toml", &here, &[]);
    sweep_in(t, "studies/sweep.toml", &above, &[]);
    let absolute = studies.join("sweep.toml");
    for task in ["0", "1"] {
        sweep_in(
            &support::root(),
            path_arg(&absolute),
            &shares,
            &["--task", task, "--of", "2"],
        );
    }
    let r = emsus(&["sweep", "collect", path_arg(&shares)], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let runs = read(&here.join("runs.csv"));
    let rows: Vec<&str> = runs.lines().collect();
    assert_eq!(rows.len(), 5);
    // The value as the sweep file writes it.
    assert!(
        rows[1].starts_with("0,cases/c-grade-road.toml,1,0.3,"),
        "{}",
        rows[1]
    );
    assert!(
        rows[4].starts_with("3,cases/speed-bump.toml,2,0.3,"),
        "{}",
        rows[4]
    );
    // A result made by an older emsus, which wrote the path joined to the sweep file's as given.
    let old = shares.join("runs/000000.json");
    let text = read(&old);
    assert!(text.contains(r#""\"cases/c-grade-road.toml\"""#), "{text}");
    std::fs::write(
        &old,
        text.replace("cases/c-grade-road.toml", "studies/cases/c-grade-road.toml"),
    )
    .expect("rewrite a result");
    let r = emsus(&["sweep", "collect", path_arg(&shares)], DEADLINE);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    for dir in [&above, &shares] {
        for table in ["runs.csv", "summary.csv"] {
            assert_eq!(
                read(&here.join(table)),
                read(&dir.join(table)),
                "{table} of {}",
                dir.display()
            );
        }
    }
}

#[test]
fn the_slurm_script_gives_each_task_its_workers_and_a_share_cannot_be_an_array() {
    // Writing the script needs no cluster (submitting does: tests/slurm.rs).
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    let dir = t.join("array");
    let r = run(&file, &dir, &["--slurm", "--tasks", "3", "--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let script = read(&dir.join("slurm.sbatch"));
    for line in ["#SBATCH --array=0,1,2\n", "#SBATCH --cpus-per-task=2\n"] {
        assert!(script.contains(line), "{line}: {script}");
    }
    assert!(script.contains("--of 3 --out"), "{script}");
    assert!(script.contains(" --workers 2\n"), "{script}");
    // One worker a task unless asked.
    let dir = t.join("default");
    assert_eq!(run(&file, &dir, &["--slurm"]).code, Some(0));
    let script = read(&dir.join("slurm.sbatch"));
    assert!(script.contains("#SBATCH --cpus-per-task=1\n"), "{script}");
    assert!(script.contains(" --workers 1\n"), "{script}");
    // A share of the runs is one task of an array, not an array of its own.
    let dir = t.join("share");
    let r = run(&file, &dir, &["--slurm", "--task", "0", "--of", "2"]);
    assert_eq!(r.code, Some(2), "{}\n{}", r.stdout, r.stderr);
    assert!(
        r.stderr
            .contains("'--slurm' cannot be used with '--task <TASK>'"),
        "{}",
        r.stderr
    );
    assert!(!dir.exists());
}

#[test]
fn a_run_and_a_sweep_are_the_same_bits_with_the_c_librarys_fma_code_turned_off() {
    // glibc chooses its sin, cos, exp, ... by the CPU when a program starts, FMA and AVX2 code
    // where the CPU has them, and their last bits differ from the other code's: this turns that
    // code off, as on a CPU without them (where the variable changes nothing). A run on the C road
    // (its road synthesised, its spectra taken) and a sweep must not notice.
    let off = [("GLIBC_TUNABLES", "glibc.cpu.hwcaps=-AVX2,-FMA")];
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(t, AXES);
    for (name, vars) in [("on", &[][..]), ("off", &off[..])] {
        let run_dir = t.join(format!("run-{name}"));
        let r = support::emsus_with(
            vars,
            &[
                "run",
                "scenarios/c-grade-road.toml",
                "--in-process",
                "--no-record",
                "--set",
                "duration_s=2",
                "--out",
                path_arg(&run_dir),
            ],
            DEADLINE,
        );
        assert_eq!(r.code, Some(0), "{name}: {}", r.stderr);
        let out = t.join(format!("sweep-{name}"));
        let args = ["sweep", path_arg(&file), "--out", path_arg(&out)];
        let r = support::emsus_with(vars, &args, DEADLINE);
        assert_eq!(r.code, Some(0), "{name}: {}", r.stderr);
    }
    let (on, off) = (t.join("run-on"), t.join("run-off"));
    for file in ["psd.csv", "bands.csv", "controller_inputs.bin"] {
        let bytes = |d: &Path| std::fs::read(d.join(file)).expect("a run's file");
        assert!(bytes(&on) == bytes(&off), "{file} differs");
    }
    // The summary but its wall-clock figures.
    let timeless = |d: &Path| {
        let mut s = support::summary(d);
        let o = s.as_object_mut().expect("an object");
        assert!(o.remove("wall_s").is_some() && o.remove("steps_per_s").is_some());
        s
    };
    assert_eq!(timeless(&on), timeless(&off));
    for table in ["runs.csv", "summary.csv", "changes.csv"] {
        let (a, b) = (
            t.join("sweep-on").join(table),
            t.join("sweep-off").join(table),
        );
        assert_eq!(read(&a), read(&b), "{table}");
    }
}

#[test]
fn a_sweep_with_the_passive_car_reports_each_controllers_paired_change_against_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = sweep_file(
        t,
        "\"controller.kind\" = [\"passive\", \"skyhook\", \"lqr\"]\nspeed_kmh = [20]\nduration_s = [0.5]\nseed = \"1..=3\"\n",
    );
    let out = t.join("out");
    let r = run(&file, &out, &["--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    assert!(r.stdout.contains("change against passive"), "{}", r.stdout);
    // The change table from runs.csv, pairing each run with the passive run of its seed.
    let text = read(&out.join("runs.csv"));
    let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    let at = |name: &str| lines[0].iter().position(|h| *h == name).expect(name);
    let (k, sd, h) = (at("controller.kind"), at("seed"), at("heave_acc_rms"));
    let runs: Vec<(&str, &str, f64)> = lines[1..]
        .iter()
        .map(|l| (l[k].trim_matches('"'), l[sd], l[h].parse().expect("number")))
        .collect();
    let changes = read(&out.join("changes.csv"));
    let rows: Vec<Vec<&str>> = changes.lines().map(|l| l.split(',').collect()).collect();
    let col = |name: &str| rows[0].iter().position(|h| *h == name).expect(name);
    assert_eq!(rows.len(), 3, "{changes}");
    for kind in ["skyhook", "lqr"] {
        let pct: Vec<f64> = runs
            .iter()
            .filter(|r| r.0 == kind)
            .map(|r| {
                let p = runs
                    .iter()
                    .find(|q| q.0 == "passive" && q.1 == r.1)
                    .expect("passive twin");
                (r.2 - p.2) / p.2 * 100.0
            })
            .collect();
        assert_eq!(pct.len(), 3);
        let mean = pct.iter().sum::<f64>() / 3.0;
        let row = rows
            .iter()
            .find(|r| r.iter().any(|v| v.trim_matches('"') == kind))
            .expect("row");
        let got: f64 = row[col("heave_acc_rms_change_mean")]
            .parse()
            .expect("number");
        assert!((got - mean).abs() < 1e-9, "{kind}: {got} vs {mean}");
        assert!(got < 0.0, "{kind} takes acceleration off the body: {got}");
        assert_eq!(row[col("runs")], "3");
    }
    // The printed tables: the same quantities in the same order, every group's runs under the
    // header's, the energy headed in its unit, and what "+-" is said under each.
    let printed = |title: &str| -> Vec<String> {
        r.stdout
            .lines()
            .skip_while(|l| !l.starts_with(title))
            .take_while(|l| !l.is_empty())
            .map(str::to_string)
            .collect()
    };
    let groups = printed("group ");
    let changes_txt = read(&out.join("changes.txt"));
    let mut changed = printed("change against passive (%)");
    changed.truncate(changes_txt.lines().count());
    assert_eq!(changes_txt.lines().collect::<Vec<_>>(), changed);
    for table in [&groups, &changed] {
        let head = &table[0];
        let runs_end = head.find(" runs").expect("runs column") + 5;
        let rows: Vec<&String> = table
            .iter()
            .filter(|l| l.contains("controller.kind"))
            .collect();
        assert!(!rows.is_empty(), "{table:?}");
        for row in rows {
            let before = &row[..runs_end];
            assert!(
                before.ends_with(|c: char| c.is_ascii_digit()),
                "{head}\n{row}"
            );
            assert_eq!(row.as_bytes()[runs_end], b' ', "{head}\n{row}");
        }
        assert!(
            table
                .last()
                .expect("note")
                .contains("+- the half-width of its 95 % confidence interval"),
            "{table:?}"
        );
    }
    let quantities = |head: &str| -> Vec<String> {
        head.split_whitespace()
            .filter(|w| w.ends_with("_rms"))
            .map(str::to_string)
            .collect()
    };
    let (g, c) = (quantities(&groups[0]), quantities(&changed[0]));
    assert_eq!(g[..], c[..g.len()], "{}\n{}", groups[0], changed[0]);
    assert!(changed[0].contains("energy_drawn_j (J)"), "{}", changed[0]);
    assert!(!changed[0].contains("not %"), "{}", changed[0]);
}

#[test]
fn gains_zipped_with_the_controller_kind_go_with_the_controller_when_pairing_with_passive() {
    // The paper's fuzzy PID and a tuned one (another k_i) in one sweep: both pair with the
    // passive run of their seed, whatever k_i the passive row carries.
    let tmp = tempfile::tempdir().expect("temp dir");
    let t = tmp.path();
    let file = support::sweep_file(
        t,
        "zip = [[\"controller.kind\", \"controller.ki\"]]\n",
        "\"controller.kind\" = [\"passive\", \"fuzzy-pid\", \"fuzzy-pid\"]\n\"controller.ki\" = [20.0, 20.0, 70.0]\nduration_s = [0.5]\nseed = \"1..=2\"\n",
    );
    let out = t.join("out");
    let r = run(&file, &out, &["--workers", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let changes = read(&out.join("changes.csv"));
    let rows: Vec<Vec<&str>> = changes.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{changes}");
    let col = |name: &str| rows[0].iter().position(|h| *h == name).expect(name);
    let heave: Vec<f64> = rows[1..]
        .iter()
        .map(|row| {
            assert_eq!(row[col("runs")], "2", "{changes}");
            row[col("heave_acc_rms_change_mean")]
                .parse()
                .expect("number")
        })
        .collect();
    assert!(heave.iter().all(|h| *h < 0.0), "{changes}");
    assert_ne!(
        heave[0], heave[1],
        "the two gains are two controllers: {changes}"
    );
}
