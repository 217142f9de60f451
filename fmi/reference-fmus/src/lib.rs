//! The Reference FMUs (`vendor/Reference-FMUs`), compiled by this crate's build script with the
//! machine's C compiler and packed as FMUs: one file per model and FMI version.

use std::path::PathBuf;

/// Each model and the FMI versions it is built for (StateSpace has arrays: FMI 3 only).
pub const MODELS: [(&str, &[u8]); 6] = include!("../models.in");

/// The FMU of `model` for FMI `version` (2 or 3), built with this crate.
pub fn fmu(model: &str, version: u8) -> PathBuf {
    PathBuf::from(env!("OUT_DIR"))
        .join("fmus")
        .join(format!("{model}-fmi{version}.fmu"))
}

/// The vendored folder of `model`: its sources, model descriptions and reference results
/// (`MODEL_in.csv`, `MODEL_out.csv`).
pub fn folder(model: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("vendor/Reference-FMUs")
        .join(model)
}
