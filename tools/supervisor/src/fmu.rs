//! Controller FMUs before a run: `--controller-fmu FILE` at every corner, and each corner's FMU
//! checked against its model description (bad input, exit 2, before any run directory exists).

use std::path::Path;
use std::time::Duration;

use anyhow::Context as _;

use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};

use emsus_types::LoadedScenario;
use emsus_types::scenario::{ControllerKind, ControllerParams};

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

/// Checks every FMU controller of a run before it starts: the file is an FMU with a binary for
/// this machine, each quantity's variable exists with the right causality and type, every input
/// is fed, each parameter is one of the FMU's of a type emsus sets (every problem listed); then
/// it is instantiated and initialised once in a child process ([`probe`]), so that a library that
/// does not load, an instantiate that returns nothing or a crash is bad input too, never the
/// supervisor's crash.
pub fn check_fmus(loaded: &LoadedScenario, kind: Option<ControllerKind>) -> anyhow::Result<()> {
    let mut lines: Vec<String> = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    for (_, p, key) in crate::python::corners_of_kind(&loaded.scenario, kind, ControllerKind::Fmu) {
        if seen.contains(&key) {
            continue;
        }
        seen.push(key.clone());
        match emsus_controller::fmu::bind(&p, &key) {
            Err(problems) => lines.extend(
                problems
                    .into_iter()
                    .map(|(k, m)| loaded.diagnostic(&k, m).to_string()),
            ),
            Ok(_) => {
                if let Some(m) = probe_in_child(&p)? {
                    lines.push(loaded.diagnostic(&format!("{key}.fmu"), m).to_string());
                }
            }
        }
    }
    match lines.is_empty() {
        true => Ok(()),
        false => Err(InputError(format!("error: {}", lines.join("\nerror: "))).into()),
    }
}

/// How long the check may take to instantiate and initialise an FMU.
const PROBE_DEADLINE: Duration = Duration::from_secs(30);

/// Runs `emsus fmu probe` on controller table `p` in a child process: `None` when the FMU
/// instantiates and initialises, else what went wrong.
fn probe_in_child(p: &ControllerParams) -> anyhow::Result<Option<String>> {
    let dir = crate::child::scratch_dir()?;
    let table = dir.join("controller.toml");
    let text = toml::to_string(p).context("cannot write the controller table")?;
    std::fs::write(&table, text).with_context(|| format!("cannot write {}", table.display()))?;
    let exe = std::env::current_exe().context("cannot find the emsus executable")?;
    let child = std::process::Command::new(exe)
        .args(["fmu", "probe", "--controller"])
        .arg(&table)
        .arg("--unpack")
        .arg(dir.join("fmu"))
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .process_group(0)
        .spawn()
        .context("cannot run emsus fmu probe")?;
    let out = crate::child::wait_with_deadline(child, PROBE_DEADLINE);
    let _ = std::fs::remove_dir_all(&dir);
    let shown = p.fmu.as_deref().unwrap_or(Path::new("")).display();
    Ok(match out? {
        None => Some(format!(
            "{shown}: instantiating and initialising it took longer than {} s",
            PROBE_DEADLINE.as_secs()
        )),
        Some(o) if o.status.success() => None,
        Some(o) => {
            let said = String::from_utf8_lossy(&o.stderr).trim().to_string();
            Some(match (said.is_empty(), o.status.signal()) {
                (_, Some(sig)) => format!(
                    "{shown}: the FMU crashed (signal {sig}) when instantiated and initialised"
                ),
                (true, None) => format!("{shown}: checking it failed ({})", o.status),
                (false, None) => said.trim_start_matches("error: ").to_string(),
            })
        }
    })
}

/// `emsus fmu probe`: instantiates and initialises the FMU of the controller table in
/// `controller` (TOML), unpacked into `unpack`, then frees it.
pub fn probe(controller: &Path, unpack: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(controller)
        .with_context(|| format!("cannot read {}", controller.display()))?;
    let p: ControllerParams =
        toml::from_str(&text).with_context(|| format!("{}", controller.display()))?;
    let binding = emsus_controller::fmu::bind(&p, "controller").map_err(|problems| {
        let lines: Vec<String> = problems
            .into_iter()
            .map(|(k, m)| format!("{k}: {m}"))
            .collect();
        InputError(lines.join("; "))
    })?;
    emsus_controller::fmu::unpack_into(unpack);
    emsus_controller::fmu::FmuController::new(std::sync::Arc::new(binding), "probe")
        .map_err(InputError)?;
    Ok(())
}
