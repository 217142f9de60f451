//! The layouts of every sample type on the bus, from the Rust definitions: type name (as iceoryx2
//! checks it), size, alignment and each field's name, offset, size and type. `emsus layout
//! --json` prints them, so that a role in another language (Python's `ctypes`) can check its
//! own structures against them instead of copying numbers by hand.
//!
//! Each field is listed with its type, and the listing does not compile unless the struct has a
//! field of that name and type; a test checks that the fields cover every byte of the struct, so
//! a field added to a sample and not here fails it.

use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::Serialize;

use crate::samples::{
    ActuatorCorner, ActuatorOutput, Control, CurrentCommand, PlantCorner, PlantState, RoadPreview,
    RoadSample, RoleStatus, StepsDone,
};

/// One field of a sample type.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct FieldLayout {
    /// Its name in the Rust struct.
    pub name: &'static str,
    /// Bytes from the start of the struct.
    pub offset: usize,
    /// Its size (bytes).
    pub size: usize,
    /// Its Rust type: `u32`, `u64`, `f64`, `[f64; 4]`, or another sample type (`[PlantCorner; 4]`).
    pub ty: &'static str,
}

/// One sample type.
#[derive(Debug, Clone, Serialize, PartialEq, Eq)]
pub struct TypeLayout {
    /// The Rust name.
    pub rust: &'static str,
    /// The name iceoryx2 checks (`#[type_name]`), equal in every language.
    pub type_name: &'static str,
    /// Size (bytes).
    pub size: usize,
    /// Alignment (bytes).
    pub align: usize,
    /// Every field in offset order.
    pub fields: Vec<FieldLayout>,
}

macro_rules! layout {
    ($t:ident { $($f:ident : $ft:ty),* $(,)? }) => {{
        // Compiles only if `$t` has exactly these fields with these types.
        let _check = |s: &$t| { let $t { $($f: _),* } = *s; $(let _: &$ft = &s.$f;)* };
        TypeLayout {
            rust: stringify!($t),
            type_name: type_name::<$t>(),
            size: std::mem::size_of::<$t>(),
            align: std::mem::align_of::<$t>(),
            fields: vec![$(FieldLayout {
                name: stringify!($f),
                offset: std::mem::offset_of!($t, $f),
                size: std::mem::size_of::<$ft>(),
                ty: stringify!($ft),
            }),*],
        }
    }};
}

/// The name iceoryx2 checks for `T`.
#[allow(unsafe_code)]
fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: reading the name has no precondition; the trait's safety clause is about other
    // languages' definitions having the same layout, which is what this table is for.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// Every sample type of the bus, nested types before the types that hold them.
pub fn all() -> Vec<TypeLayout> {
    vec![
        layout!(RoadSample {
            run_id: u64,
            step: u64,
            start_m: [f64; 4],
            mid_m: [f64; 4],
            end_m: [f64; 4]
        }),
        layout!(PlantCorner {
            deflection_m: f64,
            deflection_m_per_s: f64,
            body_acc_m_per_s2: f64,
            body_m_per_s: f64,
            tyre_load_n: f64,
            in_contact: u32,
            reserved: u32,
        }),
        layout!(PlantState {
            run_id: u64,
            step: u64,
            heave_acc_m_per_s2: f64,
            pitch_acc_rad_per_s2: f64,
            roll_acc_rad_per_s2: f64,
            heave_m: f64,
            pitch_rad: f64,
            roll_rad: f64,
            corners: [PlantCorner; 4],
            road_m: [f64; 4],
        }),
        layout!(CurrentCommand {
            run_id: u64,
            step: u64,
            corner: u32,
            reserved: u32,
            current_a: f64
        }),
        layout!(RoadPreview {
            run_id: u64,
            step: u64,
            corner: u32,
            reserved: u32,
            road_m_per_s: f64,
            road_m: f64
        }),
        layout!(StepsDone {
            run_id: u64,
            steps: u64
        }),
        layout!(ActuatorCorner {
            command_a: f64,
            force_n: f64,
            current_a: f64,
            voltage_v: f64,
            power_w: f64,
            copper_w: f64,
            mechanical_w: f64,
            saturated: u32,
            health: u32,
        }),
        layout!(ActuatorOutput {
            run_id: u64,
            step: u64,
            corners: [ActuatorCorner; 4]
        }),
        layout!(RoleStatus {
            run_id: u64,
            step: u64,
            role: u32,
            state: u32,
            rejected: u64,
            deadline_misses: u64,
            latency_p99_ns: u64,
            latency_max_ns: u64,
            dropped: u64,
            handled: u64,
            stepping_ns: u64,
            scenario_hash: u64,
            version: u64,
        }),
        layout!(Control {
            run_id: u64,
            step: u64,
            command: u32,
            reserved: u32,
            realtime_start_ns: u64,
            scenario_hash: u64,
            version: u64,
        }),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fields_of_every_sample_cover_it_byte_for_byte_in_order() {
        for t in all() {
            let mut at = 0;
            for f in &t.fields {
                assert_eq!(
                    f.offset, at,
                    "{}.{}: a gap or an overlap before it",
                    t.rust, f.name
                );
                at += f.size;
            }
            assert_eq!(at, t.size, "{}: bytes not covered by its fields", t.rust);
            assert!(t.type_name.starts_with("emsus."), "{}", t.type_name);
        }
    }
}
