//! Helpers of the fault tests: scenarios with one fault, runs that return their CSV, and what a
//! summary or a recording says of the faults.

use std::path::{Path, PathBuf};

use super::{Csv, read_csv, summary};

/// `scenarios/actuator-fault-fl.toml` with its `[[fault]]` replaced by `fault` (TOML lines).
pub fn with_fault(dir: &Path, name: &str, fault: &str) -> PathBuf {
    let base = std::fs::read_to_string(super::root().join("scenarios/actuator-fault-fl.toml"))
        .expect("scenario");
    let head = &base[..base.find("[[fault]]").expect("a fault")];
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{head}[[fault]]\n{fault}\n")).expect("write scenario");
    path
}

pub fn run_csv(scenario: &Path, dir: &Path, extra: &[&str]) -> Csv {
    super::run_ok(scenario, dir, extra);
    read_csv(&dir.join("timeseries.csv"))
}

pub fn all_finite(csv: &Csv, except: &[&str]) {
    for (name, column) in &csv.columns {
        if except.contains(&name.as_str()) {
            continue;
        }
        assert!(
            column.iter().all(|x| x.is_finite()),
            "{name} has NaN or inf"
        );
    }
}

/// A bus run of a shipped scenario with its CSV; exits 0.
pub fn bus_run(scenario: &str, dir: &Path) -> (Csv, serde_json::Value) {
    let csv = run_csv(&super::root().join(scenario), dir, &[]);
    (csv, summary(dir))
}

pub fn detected(s: &serde_json::Value) -> usize {
    let f = &s["faults"][0];
    let k = f["detected_step"].as_u64().unwrap_or_else(|| panic!("{s}"));
    assert!(k >= f["injected_step"].as_u64().expect("injected"), "{f}");
    assert_eq!(f["handled_step"], k, "{f}");
    k as usize
}

/// A process that has ended and waits for its parent to collect it.
pub fn zombie(pid: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit(')')
            .next()
            .is_some_and(|r| r.trim_start().starts_with('Z'))
    })
}

/// The fault and health events of a recording, with their levels, in order.
pub fn fault_events(rec: &emsus_logger::Recording) -> Vec<(i64, String, String)> {
    rec.event_levels["events"]
        .iter()
        .filter(|(_, text, _)| text.starts_with("fault ") || text.contains(" actuator: "))
        .cloned()
        .collect()
}
