//! Model faults through the real binary: a failed actuator leaves a passive strut, an invalid
//! command gets zero current, dropped samples hit the same steps in both runners, and every fault
//! is reported in the summary and the recording at the same level by both runners.

mod support;

use support::faults::*;
use support::{DEADLINE, emsus, path_arg, summary};

#[test]
fn an_open_circuit_leaves_a_passive_strut_at_that_corner() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let open = run_csv(
        &support::root().join("scenarios/actuator-fault-fl.toml"),
        &tmp.path().join("open"),
        &["--in-process"],
    );
    // The reference: the same run with the FL actuator giving no force from the same step by
    // another route (its force scaled by zero while its coil keeps being driven).
    let zero = with_fault(
        tmp.path(),
        "zero",
        "at_s = 2.0\ntarget = \"actuator:FL\"\nkind = \"derate\"\nfactor = 0.0",
    );
    let reference = run_csv(&zero, &tmp.path().join("ref"), &["--in-process"]);
    let k0 = 2000;
    for col in ["defl_fl", "tyre_fl", "defl_rr", "heave_acc"] {
        let (a, b) = (&open.columns[col], &reference.columns[col]);
        for k in k0..open.rows {
            assert_eq!(a[k].to_bits(), b[k].to_bits(), "{col} at step {k}");
        }
    }
    for k in k0..open.rows {
        assert_eq!(open.columns["force_fl"][k], 0.0, "force at step {k}");
        assert_eq!(open.columns["current_fl"][k], 0.0, "current at step {k}");
    }
    assert!(reference.columns["current_fl"][k0 + 100].abs() > 0.0);
    // Before the fault the FL actuator pushed; the other corners keep pushing after it.
    assert!(
        open.columns["force_fl"][..k0]
            .iter()
            .any(|f| f.abs() > 10.0)
    );
    assert!(
        open.columns["force_fr"][k0..]
            .iter()
            .any(|f| f.abs() > 10.0)
    );
    all_finite(&open, &[]);
    assert!(open.columns["defl_fl"].iter().all(|d| d.abs() < 0.1));
}

#[test]
fn faults_are_reported_in_the_summary_and_the_recording_of_a_bus_run() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/actuator-fault-fl.toml",
            "--out",
            path_arg(&dir),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let s = summary(&dir);
    let f = &s["faults"][0];
    assert_eq!(f["target"], "actuator:FL", "{s}");
    assert_eq!(f["kind"], "open-circuit");
    assert_eq!(f["injected_step"], 2000);
    assert_eq!(f["detected_step"], 2000);
    assert_eq!(f["handled_step"], 2000);
    let before = s["metrics_before_fault"]["heave_acc_rms"]
        .as_f64()
        .expect("before");
    let after = s["metrics_after_fault"]["heave_acc_rms"]
        .as_f64()
        .expect("after");
    assert!(before > 0.0 && after > 0.0, "{s}");
    // The printed table has the fault, its times, and the RMS before and after it.
    let row = run
        .stdout
        .lines()
        .find(|l| l.starts_with("0 actuator:FL open-circuit"))
        .unwrap_or_else(|| panic!("no fault row:\n{}", run.stdout));
    let cols: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(
        &cols[3..9],
        ["2.000", "s", "2.000", "s", "2.000", "s"],
        "{row}"
    );
    assert!(row.ends_with("FL: no force (passive strut)"), "{row}");
    let heave = run
        .stdout
        .lines()
        .skip_while(|l| !l.starts_with("RMS before / from 2.000 s"))
        .find(|l| l.starts_with("body heave acceleration"))
        .unwrap_or_else(|| panic!("no before/after block:\n{}", run.stdout));
    let printed: Vec<f64> = heave
        .split_whitespace()
        .filter_map(|w| w.parse().ok())
        .collect();
    assert_eq!(printed.len(), 2, "{heave}");
    assert!(
        (printed[0] - before).abs() < 1e-5 && (printed[1] - after).abs() < 1e-5,
        "{heave}"
    );
    let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording");
    let events = &rec.events["events"];
    let at = |prefix: &str| {
        events
            .iter()
            .find(|(_, t)| t.starts_with(prefix))
            .map(|(k, _)| *k)
    };
    assert_eq!(at("fault 0 injected"), Some(2000), "{events:?}");
    assert_eq!(at("fault 0 detected and handled"), Some(2000), "{events:?}");
}

#[test]
fn an_in_process_run_and_a_bus_run_show_the_same_fault_events_at_the_same_levels() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut seen = Vec::new();
    for (name, extra) in [("in-process", vec!["--in-process"]), ("bus", vec![])] {
        let dir = tmp.path().join(name);
        let mut args = vec![
            "run",
            "scenarios/actuator-fault-fl.toml",
            "--out",
            path_arg(&dir),
        ];
        args.extend(extra);
        let run = emsus(&args, DEADLINE);
        assert_eq!(run.code, Some(0), "{name}: {}", run.stderr);
        let rec = emsus_logger::read(&dir.join("recording.rrd")).expect("recording");
        seen.push(fault_events(&rec));
    }
    assert!(
        seen[0]
            .iter()
            .any(|(_, t, l)| t.starts_with("fault 0 injected") && l == "WARN"),
        "{:?}",
        seen[0]
    );
    assert!(
        seen[0]
            .iter()
            .any(|(_, t, l)| t.contains("FL actuator: healthy -> open circuit") && l == "INFO"),
        "{:?}",
        seen[0]
    );
    assert_eq!(seen[0], seen[1], "in process against the bus");
}

#[test]
fn a_controller_sending_nan_or_out_of_range_gets_zero_current_within_five_steps() {
    let tmp = tempfile::tempdir().expect("temp dir");
    for (name, kind) in [("nan", "nan"), ("range", "out-of-range")] {
        let scenario = with_fault(
            tmp.path(),
            name,
            &format!("at_s = 1.0\nuntil_s = 3.0\ntarget = \"controller:RR\"\nkind = \"{kind}\""),
        );
        let dir = tmp.path().join(name);
        let csv = run_csv(&scenario, &dir, &[]);
        for k in 1005..3000 {
            assert!(
                csv.columns["current_rr"][k].abs() < 1e-6,
                "{kind}: current {} at step {k}",
                csv.columns["current_rr"][k]
            );
        }
        // The corner comes back when the controller does.
        assert!(
            csv.columns["current_rr"][3100..]
                .iter()
                .any(|i| i.abs() > 0.1)
        );
        all_finite(&csv, &["command_rr"]);
        let f = &summary(&dir)["faults"][0];
        assert_eq!(f["detected_step"], 1000, "{f}");
        assert_eq!(f["ended_step"], 3000, "{f}");
    }
}

#[test]
fn dropped_commands_and_states_hit_the_same_steps_in_both_runners() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let plain = run_csv(
        &with_fault(
            tmp.path(),
            "none",
            "at_s = 4.9\ntarget = \"actuator:FL\"\nkind = \"derate\"\nfactor = 1.0",
        ),
        &tmp.path().join("none"),
        &["--in-process"],
    );
    for stream in ["current-command", "plant-state"] {
        let scenario = with_fault(
            tmp.path(),
            stream,
            &format!(
                "at_s = 1.0\nuntil_s = 3.0\ntarget = \"stream:{stream}\"\nkind = \"drop\"\n\
                 fraction = 0.2"
            ),
        );
        let bus_dir = tmp.path().join(format!("{stream}-bus"));
        let bus = run_csv(&scenario, &bus_dir, &[]);
        let ip = run_csv(
            &scenario,
            &tmp.path().join(format!("{stream}-ip")),
            &["--in-process"],
        );
        for (col, values) in &ip.columns {
            assert!(
                values
                    .iter()
                    .zip(&bus.columns[col])
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{stream}: {col} differs between the runners"
            );
        }
        // Nothing changes before the fault; after it, the run is another one.
        let fl = &bus.columns["current_fl"];
        assert!((0..1000).all(|k| fl[k].to_bits() == plain.columns["current_fl"][k].to_bits()));
        assert!((1000..3000).any(|k| fl[k].to_bits() != plain.columns["current_fl"][k].to_bits()));
        all_finite(&bus, &[]);
        let s = summary(&bus_dir);
        assert_eq!(s["faults_not_applied"], serde_json::json!([]), "{s}");
        if stream == "current-command" {
            // A lost command is a passive step at its corner (the step's mean current far below
            // what was sent): about a fifth of the steps inside the fault, none outside.
            let sent = &bus.columns["command_fl"];
            let share = |from: usize, to: usize| {
                let driven: Vec<usize> = (from..to).filter(|&k| sent[k].abs() > 0.1).collect();
                let lost = driven
                    .iter()
                    .filter(|&&k| fl[k].abs() < 0.25 * sent[k].abs())
                    .count();
                lost as f64 / driven.len() as f64
            };
            assert!(
                (0.14..0.26).contains(&share(1000, 3000)),
                "{}",
                share(1000, 3000)
            );
            assert_eq!(share(0, 1000), 0.0);
            assert_eq!(share(3000, 5000), 0.0);
            assert!(detected(&s) >= 1000, "{s}");
        }
    }
}
