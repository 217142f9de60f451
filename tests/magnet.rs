//! The actuator's design tools and coil model through the real binary: `emsus magnet field`,
//! `force` and `orthogonal`, and a run with the RL coil.

mod support;

use support::{DEADLINE, emsus, path_arg, read_csv, summary};

fn ok(args: &[&str]) -> String {
    let r = emsus(args, DEADLINE);
    assert_eq!(r.code, Some(0), "{args:?}: {}", r.stderr);
    r.stdout
}

/// The first two columns of the first CSV block of `text`, after its header.
fn pairs(text: &str, header: &str) -> Vec<(f64, f64)> {
    let mut lines = text.lines();
    assert!(
        lines.next().is_some_and(|h| h.starts_with(header)),
        "header of {text:.80}"
    );
    lines
        .take_while(|l| !l.is_empty())
        .map(|l| {
            let mut f = l.split(',').map(|v| v.parse::<f64>().expect("number"));
            (f.next().expect("x"), f.next().expect("y"))
        })
        .collect()
}

#[test]
fn the_force_characteristic_passes_the_papers_points_within_one_percent() {
    let curve = pairs(&ok(&["magnet", "force", "--csv"]), "current_a,force_n");
    assert_eq!(curve.first().map(|p| p.0), Some(-1.8));
    assert_eq!(curve.last().map(|p| p.0), Some(1.8));
    let at = |i: f64| {
        curve
            .iter()
            .find(|p| (p.0 - i).abs() < 1e-9)
            .expect("current")
            .1
    };
    for (i, want) in [(1.0, 122.2), (-1.0, -122.0), (1.8, 220.0), (-1.8, -220.0)] {
        assert!(((at(i) - want) / want).abs() < 0.01, "{i} A: {}", at(i));
    }
    // The displacement curves of Figure 9: the force falls by the paper's N/mm.
    let text = ok(&["magnet", "force", "--csv"]);
    let block = text.split("\n\n").nth(1).expect("stroke curves");
    let rows: Vec<Vec<f64>> = block
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    let row = |mm: f64| rows.iter().find(|r| r[0] == mm).expect("stroke");
    for (col, slope) in [(1, 0.187), (2, 0.376), (3, 0.618)] {
        let got = (row(0.0)[col] - row(10.0)[col]) / 10.0;
        assert!(((got - slope) / slope).abs() < 0.01, "{got} N/mm");
    }
}

#[test]
fn the_field_has_six_peaks_a_ring_pitch_apart_and_scales_with_the_remanence() {
    let low = pairs(
        &ok(&["magnet", "field", "--csv", "--remanence-t", "1.38"]),
        "x_mm,b_t",
    );
    let high = pairs(
        &ok(&["magnet", "field", "--csv", "--remanence-t", "1.44"]),
        "x_mm,b_t",
    );
    assert_eq!(low.len(), high.len());
    let peaks: Vec<f64> = low
        .windows(3)
        .filter(|w| w[1].1 > w[0].1 && w[1].1 >= w[2].1)
        .map(|w| w[1].0)
        .collect();
    assert_eq!(peaks.len(), 6, "{peaks:?}");
    // On the rings' 15.5 mm grid, each leaning outward by at most about a millimetre (the end
    // rings have a neighbour on one side only).
    for (j, x) in peaks.iter().enumerate() {
        assert!((x - 15.5 * j as f64).abs() < 1.1, "{peaks:?}");
    }
    // The 90 mm of the six rings.
    assert!((low.last().expect("end").0 - low[0].0 - 90.0).abs() < 1e-9);
    for (a, b) in low.iter().zip(&high) {
        assert_eq!(a.0, b.0);
        assert!((b.1 - a.1 * 1.44 / 1.38).abs() < 1e-12, "x = {}", a.0);
    }
    let text = ok(&["magnet", "field"]);
    assert!(text.contains("51.73 ... 788.49 mT"), "{text}");
    for bad in [
        vec!["magnet", "field", "--remanence-t=-1"],
        vec!["magnet", "field", "--radius-mm", "50"],
    ] {
        let r = emsus(&bad, DEADLINE);
        assert_eq!(r.code, Some(2), "{bad:?}: {}", r.stderr);
        assert!(r.stderr.contains("--r"), "{}", r.stderr);
    }
}

#[test]
fn the_orthogonal_analysis_gives_a3_b3_c2_and_b_before_a_before_c() {
    let text = ok(&["magnet", "orthogonal"]);
    assert!(text.contains("optimum: A3B3C2"), "{text}");
    assert!(text.contains("order: B > A > C"), "{text}");
    assert!(text.contains("60 N above"), "{text}");
}

#[test]
fn the_rl_coil_runs_the_same_over_the_bus_and_in_process_and_accounts_its_energy() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let scenario = support::root().join("scenarios/examples/c-grade-rl-coil.toml");
    let mut csvs = Vec::new();
    for (name, extra) in [("bus", None), ("ip", Some("--in-process"))] {
        let dir = tmp.path().join(name);
        let mut args = vec![
            "run",
            path_arg(&scenario),
            "--csv",
            "--no-record",
            "--out",
            path_arg(&dir),
        ];
        args.extend(extra);
        ok(&args);
        csvs.push((
            std::fs::read(dir.join("timeseries.csv")).expect("csv"),
            summary(&dir),
        ));
    }
    assert!(csvs[0].0 == csvs[1].0, "the runners differ");
    let m = &csvs[0].1["metrics"];
    let drawn = m["energy_drawn_j"].as_f64().expect("drawn");
    let regenerated = m["energy_regenerated_j"].as_f64().expect("regenerated");
    let copper = m["copper_loss_j"].as_f64().expect("copper");
    let work = m["mechanical_work_j"].as_f64().expect("work");
    // Over the run, what came in is lost in copper, done as work, or left in the coils (at most
    // L (1.8 A)^2 / 2 = 5 mJ each).
    let stored = drawn - regenerated - copper - work;
    assert!(
        stored.abs() < 0.02,
        "{drawn} - {regenerated} - {copper} - {work} = {stored}"
    );
    assert!(copper > 1.0);
    let csv = read_csv(&tmp.path().join("bus/timeseries.csv"));
    assert!(csv.columns["current_fl"].iter().any(|i| i.abs() > 1.0));
}
