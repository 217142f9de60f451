//! The bus protocol as data, for roles in other languages: `emsus layout --json` prints it beside
//! the sample layouts, and a Python role reads it from its role file instead of copying names and
//! numbers by hand. Every value comes from the definition the Rust roles use.

use emsus_bus::link::CONTROL_SLICE;
use emsus_bus::topics;
use emsus_bus::{
    EXPENDABLE, HYBRID_YIELD, LIVENESS_SLICE, POLL_INTERVAL, PROGRESS_PREFIX, STOP_SLICE,
};
use emsus_types::Corner;
use emsus_types::samples::{ControlCommand, RoleState};
use serde_json::{Value, json};

/// The sample layouts and the protocol: what `emsus layout --json` prints and a Python role gets
/// in its role file (`layout`).
pub fn document() -> Value {
    json!({
        "types": emsus_types::layout::all(),
        "protocol": protocol(),
    })
}

/// Service names and settings, state and command codes, waits, the drop hash and the replay
/// record format.
pub fn protocol() -> Value {
    let services: serde_json::Map<String, Value> = topics::catalogue()
        .into_iter()
        .map(|(key, s)| {
            let info = json!({
                "name": s.name,
                "label": s.label,
                "max_buffer": s.max_buffer,
                "max_publishers": s.max_publishers,
                "max_subscribers": s.max_subscribers,
            });
            (key.to_string(), info)
        })
        .collect();
    json!({
        "version": emsus_types::version::CODE,
        "corners": Corner::ALL.map(|c| c.name()),
        // What a controller gets and gives, by the names a controller FMU's variables have.
        "controller_quantities": {
            "inputs": emsus_controller::fmu::MEASUREMENTS
                .map(|(name, unit, what)| json!({"name": name, "unit": unit, "what": what})),
            "output": {
                "name": emsus_controller::fmu::COMMAND.0,
                "unit": emsus_controller::fmu::COMMAND.1,
                "what": emsus_controller::fmu::COMMAND.2,
            },
        },
        "services": services,
        "progress_prefix": PROGRESS_PREFIX,
        "expendable_port": EXPENDABLE,
        "buffers": {
            "step": topics::STEP_BUFFER,
            "control": topics::CONTROL_BUFFER,
            "status": topics::STATUS_BUFFER,
            "collector": topics::COLLECTOR_BUFFER,
            "preview": topics::PREVIEW_BUFFER,
            "road_window": topics::ROAD_WINDOW,
        },
        "role_states": {
            "ready": RoleState::Ready as u32,
            "done": RoleState::Done as u32,
            "preparing": RoleState::Preparing as u32,
        },
        "control_commands": {
            "start": ControlCommand::Start as u32,
            "finish": ControlCommand::Finish as u32,
            "refuse": ControlCommand::Refuse as u32,
        },
        "waits": {
            "liveness_slice_s": LIVENESS_SLICE.as_secs_f64(),
            "poll_interval_s": POLL_INTERVAL.as_secs_f64(),
            "hybrid_yield_s": HYBRID_YIELD.as_secs_f64(),
            "control_slice_s": CONTROL_SLICE.as_secs_f64(),
            "stop_slice_s": STOP_SLICE.as_secs_f64(),
        },
        "drop_hash": emsus_run::python_corner::drop_hash(),
        "replay": {
            "file": emsus_run::replay::FILE,
            "magic": String::from_utf8_lossy(emsus_run::replay::MAGIC),
            "version": emsus_run::replay::VERSION,
            "header_bytes": emsus_run::replay::HEADER,
            "record_bytes": emsus_run::replay::RECORD,
            "record_struct": "<Q16d4d",
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use emsus_types::rng;

    #[test]
    fn the_protocol_names_every_topic_and_the_codes_the_samples_carry() {
        let p = protocol();
        let names: Vec<&str> = p["services"]
            .as_object()
            .expect("services")
            .values()
            .filter_map(|s| s["name"].as_str())
            .collect();
        assert!(
            names.contains(&"emsus/current-command/{corner}"),
            "{names:?}"
        );
        assert!(names.contains(&"emsus/plant-state"), "{names:?}");
        assert_eq!(p["role_states"]["done"], RoleState::Done as u32);
        assert_eq!(p["replay"]["record_bytes"], 168);
        // The record's struct format is as long as the record.
        assert_eq!(8 + 16 * 8 + 4 * 8, emsus_run::replay::RECORD);
    }

    #[test]
    fn the_drop_hash_it_describes_is_the_one_the_faults_use() {
        let p = protocol();
        let gamma = p["drop_hash"]["splitmix64_gamma"].as_u64().expect("gamma");
        let rounds: Vec<(u32, u64)> = p["drop_hash"]["mix_rounds"]
            .as_array()
            .expect("rounds")
            .iter()
            .map(|r| {
                (
                    r[0].as_u64().expect("shift") as u32,
                    r[1].as_u64().expect("multiplier"),
                )
            })
            .collect();
        let last = p["drop_hash"]["mix_last_shift"].as_u64().expect("last") as u32;
        // SplitMix64's first output from a state, as a role in another language computes it.
        let mine = |state: u64| {
            let mut z = state.wrapping_add(gamma);
            for (shift, m) in &rounds {
                z = (z ^ (z >> shift)).wrapping_mul(*m);
            }
            z ^ (z >> last)
        };
        for state in [0, 1, 12345, u64::MAX] {
            assert_eq!(mine(state), rng::SplitMix64::at(state).next_u64());
        }
    }
}
