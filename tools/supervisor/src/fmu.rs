//! Controller FMUs before a run: `--controller-fmu FILE` at every corner, and each corner's FMU
//! checked against its model description (bad input, exit 2, before any run directory exists).

use std::path::Path;

use emsus_types::LoadedScenario;
use emsus_types::scenario::{ControllerKind, ControllerParams};
use emsus_types::{Corner, Scenario};

use emsus_run::input::InputError;

/// Applies `--controller-fmu FILE` (`flag`: the option as the command names it): every corner runs
/// that FMU (the scenario's controller becomes `kind = "fmu"` with it, its `variables` and
/// `parameters` kept when it was an FMU already). Returns the `--controller` kind left to apply at
/// every corner.
pub fn apply_fmu(
    loaded: &mut LoadedScenario,
    kind: Option<ControllerKind>,
    fmu: Option<&Path>,
    flag: &str,
) -> Result<Option<ControllerKind>, InputError> {
    let Some(fmu) = fmu else {
        if kind == Some(ControllerKind::Fmu) && loaded.scenario.controller.fmu.is_none() {
            return Err(InputError(format!(
                "error: --controller fmu needs an FMU: {flag} FILE, or `controller.fmu` in {}",
                loaded.path.display()
            )));
        }
        return Ok(kind);
    };
    if let Some(k) = kind.filter(|&k| k != ControllerKind::Fmu) {
        return Err(InputError(format!(
            "error: {flag} runs an FMU controller at every corner; it cannot be combined with \
             --controller {}",
            k.name()
        )));
    }
    let path = std::fs::canonicalize(fmu)
        .map_err(|e| InputError(format!("error: {flag} {}: {e}", fmu.display())))?;
    let c = &loaded.scenario.controller;
    let (variables, parameters) = match c.kind {
        ControllerKind::Fmu => (c.variables.clone(), c.parameters.clone()),
        _ => (None, None),
    };
    loaded.scenario.controller = ControllerParams {
        kind: ControllerKind::Fmu,
        fmu: Some(path),
        variables,
        parameters,
        ..ControllerParams::default()
    };
    Ok(None)
}

/// The FMU controllers of a scenario: each corner whose controller is an FMU, with the scenario
/// key that names its table.
fn corners(s: &Scenario, kind: Option<ControllerKind>) -> Vec<(Corner, ControllerParams, String)> {
    Corner::ALL
        .into_iter()
        .filter_map(|c| {
            let p = s.controller.at(c, kind);
            let key = match (kind, s.controller.corner_table(c)) {
                (None, Some(_)) => format!("controller.{c}"),
                _ => "controller".to_string(),
            };
            (p.kind == ControllerKind::Fmu).then_some((c, p, key))
        })
        .collect()
}

/// Checks every FMU controller of a run before it starts: the file is an FMU with a binary for
/// this machine, each quantity's variable exists with the right causality and type, every input
/// is fed, each parameter is one of the FMU's of a type emsus sets. Every problem is listed.
pub fn check_fmus(loaded: &LoadedScenario, kind: Option<ControllerKind>) -> Result<(), InputError> {
    let mut lines: Vec<String> = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    for (_, p, key) in corners(&loaded.scenario, kind) {
        if seen.contains(&key) {
            continue;
        }
        seen.push(key.clone());
        if let Err(problems) = emsus_controller::fmu::bind(&p, &key) {
            lines.extend(
                problems
                    .into_iter()
                    .map(|(k, m)| loaded.diagnostic(&k, m).to_string()),
            );
        }
    }
    match lines.is_empty() {
        true => Ok(()),
        false => Err(InputError(format!("error: {}", lines.join("\nerror: ")))),
    }
}
