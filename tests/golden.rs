//! Golden tests: emsus against vectors computed by independent implementations
//! (`tests/golden/README.md`). A failure here is a finding to explain, not a tolerance to widen.

mod support;

use support::{DEADLINE, emsus, golden_dir, path_arg, read_csv};

/// The passive car over the paper's bump (golden conventions: 4 s, bump at 8 m, static start)
/// agrees with the golden run to the precision it was printed with (9 significant digits).
#[test]
fn passive_bump_reproduces_the_golden_run() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("run");
    let run = emsus(
        &[
            "run",
            "scenarios/speed-bump.toml",
            "--in-process",
            "--controller",
            "passive",
            "--set",
            "duration_s=4",
            "--csv",
            "--out",
            path_arg(&out),
        ],
        DEADLINE,
    );
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let golden = read_csv(&golden_dir().join("passive_bump.csv"));
    let ours = read_csv(&out.join("timeseries.csv"));
    assert_eq!(ours.rows, golden.rows, "rows");
    assert_eq!(
        &ours.header[..golden.header.len()],
        &golden.header[..],
        "leading columns"
    );
    for name in &golden.header {
        let g = &golden.columns[name];
        let o = &ours.columns[name];
        let scale = g.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (gv, ov)) in g.iter().zip(o).enumerate() {
            // 9 printed digits: up to 5e-9 relative; 1e-12 absolute for columns that are noise
            // (roll stays at round-off on a symmetric bump).
            let tol = 1e-8 * gv.abs() + 1e-9 * scale + 1e-12;
            assert!(
                (gv - ov).abs() <= tol,
                "{name} at row {k} (t = {} s): golden {gv}, emsus {ov}",
                golden.columns["t"][k]
            );
        }
    }
    // Both axles leave the ground for 6 ms over the bump.
    for name in ["tyre_fl", "tyre_rl"] {
        let lifted = golden.columns[name]
            .iter()
            .filter(|&&x| x < -4900.0)
            .count();
        let ours_lifted = ours.columns[name].iter().filter(|&&x| x < -4900.0).count();
        assert_eq!(ours_lifted, lifted, "{name}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let lift = &summary["metrics"]["lift_off_s"];
    assert!(
        (lift[2].as_f64().expect("number") - 0.006).abs() < 1e-9,
        "{lift}"
    );
}

/// Mamdani inference matches scikit-fuzzy's for the paper's Table 8 and the classic Delta-Ki and
/// Delta-Kd tables (skfuzzy sampled its universe at 0.001, so agreement is about 1e-3).
#[test]
fn fuzzy_inference_matches_the_golden_surfaces() {
    for (file, table) in [
        ("fuzzy_table8.csv", "paper-c"),
        ("fuzzy_ki.csv", "ki"),
        ("fuzzy_kd.csv", "kd"),
    ] {
        let path = golden_dir().join(file);
        let run = emsus(
            &[
                "fuzzy-surface",
                "--table",
                table,
                "--points",
                path_arg(&path),
            ],
            DEADLINE,
        );
        assert_eq!(run.code, Some(0), "{}", run.stderr);
        let golden = read_csv(&path);
        let mut lines = run.stdout.lines();
        assert_eq!(lines.next(), Some("e,ec,u"));
        let ours: Vec<[f64; 3]> = lines
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
                [v[0], v[1], v[2]]
            })
            .collect();
        assert_eq!(ours.len(), golden.rows, "{file}");
        let mut worst: f64 = 0.0;
        for (k, row) in ours.iter().enumerate() {
            assert_eq!(row[0], golden.columns["e"][k]);
            assert_eq!(row[1], golden.columns["ec"][k]);
            let d = (row[2] - golden.columns["u"][k]).abs();
            worst = worst.max(d);
            assert!(
                d <= 2e-3,
                "{file} e {} ec {}: golden {}, emsus {}",
                row[0],
                row[1],
                golden.columns["u"][k],
                row[2]
            );
        }
        eprintln!(
            "{file}: worst |du| = {worst:.2e} over {} points",
            ours.len()
        );
    }
}
