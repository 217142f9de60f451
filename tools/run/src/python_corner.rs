//! What a Python controller at a corner is given of its scenario (the document of its role
//! file, of a replay's and of an in-process run's from Python): its script, class and params, its
//! faults on the step grid and the actuator's limits.

use emsus_types::faults::{Fault, Kind, Target};
use emsus_types::scenario::{ControllerKind, ControllerParams};
use emsus_types::stream;
use emsus_types::{Corner, Scenario};

/// The params table of a Python controller as JSON (what `reset(params)` gets).
pub fn params_json(p: &ControllerParams) -> serde_json::Value {
    p.params
        .as_ref()
        .and_then(|t| serde_json::to_value(t).ok())
        .unwrap_or_else(|| serde_json::json!({}))
}

/// The faults a Python controller at `corner` applies itself (as `ControllerTask` and the Rust
/// role do): its output faults, the drops of its plant states and the delays of its commands.
fn corner_faults(schedule: &[Fault], corner: Corner) -> Vec<serde_json::Value> {
    schedule
        .iter()
        .filter_map(|f| {
            let (kind, value) = match (f.target, f.kind) {
                (Target::Controller(c), Kind::Nan) if c == corner => ("nan", None),
                (Target::Controller(c), Kind::OutOfRange) if c == corner => ("out-of-range", None),
                (Target::Stream(stream::PLANT_STATE), Kind::Drop(x)) => ("drop", Some(x)),
                (Target::Stream(stream::CURRENT_COMMAND), Kind::Delay(ms)) => ("delay", Some(ms)),
                _ => return None,
            };
            Some(serde_json::json!({
                "index": f.index,
                "kind": kind,
                "start_step": f.start_step,
                "end_step": f.end_step,
                "value": value,
            }))
        })
        .collect()
}

/// What a Python controller at `corner` needs of the scenario: its script, class and params, its
/// faults and the actuator's limits.
pub fn corner_doc(s: &Scenario, corner: Corner, kind: Option<ControllerKind>) -> serde_json::Value {
    let p = s.controller.at(corner, kind);
    let a = &s.actuator;
    serde_json::json!({
        "corner": corner.name(),
        "dt_s": s.dt_s,
        "max_current_a": a.max_current_a,
        "force_constant_n_per_a": a.force_constant_n_per_a,
        "script": p.script,
        "class": p.class,
        "params": params_json(&p),
        "faults": corner_faults(&s.fault_schedule(), corner),
    })
}

/// The hash that chooses a drop fault's lost samples, described for the Python controllers
/// (`protocol.drop_hash` of `emsus layout --json`): SplitMix64's constants and the key's shifts.
pub fn drop_hash() -> serde_json::Value {
    use emsus_types::rng;
    let (index_shift, corner_shift) = emsus_types::faults::DROP_KEY_SHIFTS;
    serde_json::json!({
        "splitmix64_gamma": rng::GAMMA,
        "mix_rounds": rng::MIX_ROUNDS.map(|(shift, multiplier)| serde_json::json!([shift, multiplier])),
        "mix_last_shift": rng::MIX_LAST_SHIFT,
        "key_index_shift": index_shift,
        "key_corner_shift": corner_shift,
    })
}

/// What the Python controllers of an in-process run of `s` (with `kind` at every corner) are
/// given: the time step, the drop hash, and per corner its controller's kind and [`corner_doc`].
pub fn run_doc(s: &Scenario, kind: Option<ControllerKind>) -> serde_json::Value {
    let corners: Vec<serde_json::Value> = Corner::ALL
        .iter()
        .map(|&c| {
            let mut doc = corner_doc(s, c, kind);
            doc["kind"] = s.controller.at(c, kind).kind.name().into();
            doc
        })
        .collect();
    serde_json::json!({ "dt_s": s.dt_s, "drop_hash": drop_hash(), "corners": corners })
}
