//! From a scenario file to the parts of a run, with every input problem reported as an
//! [`InputError`] (exit code 2) that names the file, the line and the key.

use std::path::Path;

use emsus_road::{Profile, Road};
use emsus_types::scenario::RoadKind;
use emsus_types::{LoadedScenario, ScenarioError, load_scenario_as};

pub use emsus_types::load::MAX_PROFILE_BYTES;

/// Bad input from the user: the message is complete (file, line, key) and the exit code is 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Loads and validates a scenario, with `--set` overrides and an optional seed override.
pub fn load(
    path: &Path,
    overrides: &[String],
    seed: Option<u64>,
) -> Result<LoadedScenario, InputError> {
    load_as(path, overrides, seed, None)
}

/// As [`load`], with the controller of kind `kind` at every corner when given (`--controller`):
/// the kind is decided first and the overrides are checked against it
/// ([`emsus_types::parse_scenario_as`]).
pub fn load_as(
    path: &Path,
    overrides: &[String],
    seed: Option<u64>,
    kind: Option<emsus_types::scenario::ControllerKind>,
) -> Result<LoadedScenario, InputError> {
    let mut loaded = load_scenario_as(path, overrides, kind).map_err(|e| match e {
        ScenarioError::Invalid { .. } => InputError(e.to_string()),
        other => InputError(format!("error: {other}")),
    })?;
    if let Some(seed) = seed {
        loaded.scenario.seed = seed;
    }
    Ok(loaded)
}

/// Checks everything about the road that can fail (the profile file and its coverage) without
/// generating an ISO 8608 road, which cannot fail once the scenario is valid: the supervisor and
/// the commands that build their roads later need no road of their own.
pub fn check_road(loaded: &LoadedScenario) -> Result<(), InputError> {
    match loaded.scenario.road.kind {
        RoadKind::Iso8608 => Ok(()),
        RoadKind::Bump | RoadKind::Profile | RoadKind::Sine | RoadKind::Flat => {
            road(loaded).map(|_| ())
        }
    }
}

/// The files a run of `loaded` reads: its scenario, its road profile and its controllers' scripts
/// and FMUs.
pub fn files_read(loaded: &LoadedScenario) -> Vec<std::path::PathBuf> {
    let s = &loaded.scenario;
    let mut files = vec![loaded.path.clone()];
    files.extend(s.road.file.clone());
    for c in emsus_types::Corner::ALL {
        let p = s.controller.at(c, None);
        files.extend(p.script);
        files.extend(p.fmu);
    }
    files.sort();
    files.dedup();
    files
}

/// Builds the scenario's road, reading its profile file when it has one.
pub fn road(loaded: &LoadedScenario) -> Result<Road, InputError> {
    road_with_progress(loaded, &mut |_| {})
}

/// The measured road profile of a scenario whose road is one (`road.file`), read and parsed.
pub fn profile(loaded: &LoadedScenario) -> Result<Option<Profile>, InputError> {
    let s = &loaded.scenario;
    let fail = |msg: String| InputError(format!("error: {}", loaded.diagnostic("road.file", msg)));
    Ok(match (&s.road.kind, &s.road.file) {
        (RoadKind::Profile, Some(file)) => {
            let text = emsus_types::load::read_text_file(file, MAX_PROFILE_BYTES)
                .map_err(|e| fail(format!("cannot read profile {}: {e}", file.display())))?;
            Some(Profile::parse(&text).map_err(|e| fail(format!("{}: {e}", file.display())))?)
        }
        _ => None,
    })
}

/// [`road`], telling `progress` the fraction done while a random road is synthesised.
pub fn road_with_progress(
    loaded: &LoadedScenario,
    progress: &mut dyn FnMut(f64),
) -> Result<Road, InputError> {
    let s = &loaded.scenario;
    let fail = |msg: String| InputError(format!("error: {}", loaded.diagnostic("road.file", msg)));
    let profile = profile(loaded)?;
    Road::of_scenario(s, profile, progress).map_err(|e| fail(e.to_string()))
}
