//! Controllers in Python: the interpreter (`EMSUS_PYTHON`, else the project's pinned virtual
//! environment, made by `tools/python-env.sh`), the check of a script before a run, and the role
//! file and command line of a Python controller role (`tools/python/emsus/role.py`).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use anyhow::Context as _;
use emsus_types::scenario::{ControllerKind, ControllerParams};
use emsus_types::{Corner, LoadedScenario, Role, Scenario};

use emsus_run::input::InputError;
use emsus_run::python_corner::{corner_doc, params_json};

mod inprocess;
mod replay;
pub use inprocess::InProcess;
pub use replay::replay;

/// The folder of the `emsus` Python package in the source tree this binary was built from (its
/// parent goes on `PYTHONPATH`); an installed binary looks beside itself first.
pub(crate) const PACKAGE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../python");

/// The environment variable naming the folder that holds the `emsus` Python package.
pub(crate) const PACKAGE_VAR: &str = "EMSUS_PYTHON_PACKAGE";

/// Where the package is looked for, in order: `EMSUS_PYTHON_PACKAGE`; beside the running binary
/// (`BIN/../share/emsus/python`, `BIN/python`, and `BIN/../../tools/python` for a binary in a
/// checkout's target folder); the source tree it was built from.
fn package_candidates() -> Vec<PathBuf> {
    if let Some(p) = std::env::var_os(PACKAGE_VAR) {
        return vec![PathBuf::from(p)];
    }
    let mut out = Vec::new();
    if let Some(bin) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        out.push(bin.join("../share/emsus/python"));
        out.push(bin.join("python"));
        out.push(bin.join("../../tools/python"));
    }
    out.push(PathBuf::from(PACKAGE_DIR));
    out
}

/// The folder holding the `emsus` package: the first candidate that has `emsus/role.py`.
fn package_dir() -> anyhow::Result<PathBuf> {
    let candidates = package_candidates();
    candidates
        .iter()
        .find(|c| c.join("emsus/role.py").is_file())
        .and_then(|c| std::fs::canonicalize(c).ok())
        .ok_or_else(|| {
            let tried: Vec<String> = candidates.iter().map(|c| c.display().to_string()).collect();
            anyhow::anyhow!(
                "cannot find emsus's Python package (a folder holding emsus/role.py); looked in {}; \
                 set {PACKAGE_VAR} to the folder that holds it (tools/python of a checkout)",
                tried.join(", ")
            )
        })
}

/// The script that makes the pinned virtual environment and prints its interpreter.
pub(crate) const ENV_SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../python-env.sh");

/// The environment variable naming a Python of the user's own (with `iceoryx2==0.10.0`).
pub(crate) const PYTHON_VAR: &str = "EMSUS_PYTHON";

/// A Python that can run emsus controllers.
#[derive(Debug, Clone)]
pub struct Python {
    /// The interpreter.
    pub interpreter: PathBuf,
    /// The folder holding the `emsus` package.
    pub path: PathBuf,
}

impl Python {
    /// `EMSUS_PYTHON`, else the pinned virtual environment (made on first use). Found once per
    /// process.
    pub fn find() -> anyhow::Result<&'static Python> {
        static FOUND: OnceLock<Result<Python, String>> = OnceLock::new();
        FOUND
            .get_or_init(|| Self::locate().map_err(|e| format!("{e:#}")))
            .as_ref()
            .map_err(|e| InputError(format!("error: {e}")).into())
    }

    fn locate() -> anyhow::Result<Python> {
        let path = package_dir()?;
        if let Some(p) = std::env::var_os(PYTHON_VAR) {
            return Ok(Python {
                interpreter: PathBuf::from(p),
                path,
            });
        }
        // The environment script beside the package (tools/python-env.sh of its checkout), else
        // the one of the source tree.
        let beside = path.join("../python-env.sh");
        let script = if beside.is_file() {
            beside
        } else {
            PathBuf::from(ENV_SCRIPT)
        };
        let out = Command::new("bash")
            .arg(&script)
            .output()
            .with_context(|| format!("cannot run {}", script.display()))?;
        if !out.status.success() {
            anyhow::bail!(
                "cannot set up the Python of the controllers ({}: {}): {}; or set \
                 {PYTHON_VAR} to a Python with iceoryx2==0.10.0",
                script.display(),
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let interpreter = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
        Ok(Python { interpreter, path })
    }

    /// The interpreter with the package on its path.
    pub fn command(&self) -> Command {
        let mut c = Command::new(&self.interpreter);
        self.set_env(&mut c);
        c
    }

    /// [`Python::command`] for a helper that must not outlive this process (the check of a
    /// script, a replay): it ends when this process does, however this one ends
    /// (`emsus.parent.end_with_parent`), and is in a process group of its own, so that whatever it
    /// starts can be ended with it.
    fn helper(&self) -> Command {
        use std::os::unix::process::CommandExt as _;
        let mut c = self.command();
        c.env("EMSUS_PARENT_PID", std::process::id().to_string())
            .process_group(0);
        c
    }

    /// Puts the package on the path of `c` (a command that runs this interpreter, perhaps
    /// through `chrt`).
    pub(crate) fn set_env(&self, c: &mut Command) {
        let mut paths = vec![self.path.clone()];
        if let Some(old) = std::env::var_os("PYTHONPATH") {
            paths.extend(std::env::split_paths(&old));
        }
        if let Ok(joined) = std::env::join_paths(paths) {
            c.env("PYTHONPATH", joined);
        }
        c.env("PYTHONDONTWRITEBYTECODE", "1");
    }

    /// The shell line that starts a Python controller role with `args` (its role file and run
    /// id; `--external`).
    pub(crate) fn role_line(&self, args: &[String]) -> String {
        format!(
            "PYTHONPATH={} {} -m emsus.role {}",
            self.path.display(),
            self.interpreter.display(),
            args.join(" ")
        )
    }
}

/// Applies `--controller-script FILE` (`flag`: the option as the command names it, `--script`
/// for `emsus replay`): every corner runs that script (the scenario's controller
/// becomes `kind = "python"` with it). Returns the `--controller` kind left to apply at every
/// corner. `--controller python` without a script needs the scenario's `controller.script`.
pub fn apply_script(
    loaded: &mut LoadedScenario,
    kind: Option<ControllerKind>,
    script: Option<&Path>,
    flag: &str,
) -> Result<Option<ControllerKind>, InputError> {
    let Some(script) = script else {
        if kind == Some(ControllerKind::Python) && loaded.scenario.controller.script.is_none() {
            return Err(InputError(format!(
                "error: --controller python needs a script: {flag} FILE, or \
                 `controller.script` in {}",
                loaded.path.display()
            )));
        }
        return Ok(kind);
    };
    if let Some(k) = kind.filter(|k| k.is_builtin()) {
        return Err(InputError(format!(
            "error: {flag} runs a Python controller at every corner; it cannot be combined with \
             --controller {}",
            k.name()
        )));
    }
    let path = std::fs::canonicalize(script)
        .map_err(|e| InputError(format!("error: {flag} {}: {e}", script.display())))?;
    // Every corner runs the script: the scenario's controller becomes it (its class and params
    // kept when it was a Python one already), so the run's scenario.toml says what ran.
    let c = &loaded.scenario.controller;
    let (class, params) = match c.kind {
        ControllerKind::Python => (c.class.clone(), c.params.clone()),
        ControllerKind::FuzzyPid
        | ControllerKind::Pid
        | ControllerKind::Skyhook
        | ControllerKind::SkyhookGroundhook
        | ControllerKind::Lqr
        | ControllerKind::LqrPreview
        | ControllerKind::Oracle
        | ControllerKind::Passive
        | ControllerKind::Fmu => (None, None),
    };
    loaded.scenario.controller = ControllerParams {
        kind: ControllerKind::Python,
        script: Some(path),
        class,
        params,
        ..ControllerParams::default()
    };
    Ok(None)
}

/// The Python controllers of a scenario: each corner whose controller is a script, with the
/// scenario key that names it.
pub fn corners(
    s: &Scenario,
    kind: Option<ControllerKind>,
) -> Vec<(Corner, ControllerParams, String)> {
    corners_of_kind(s, kind, ControllerKind::Python)
}

/// The corners of a scenario whose controller is of kind `of` (with `kind` at every corner if
/// given), each with its controller and the scenario key that names its table.
pub fn corners_of_kind(
    s: &Scenario,
    kind: Option<ControllerKind>,
    of: ControllerKind,
) -> Vec<(Corner, ControllerParams, String)> {
    Corner::ALL
        .into_iter()
        .filter_map(|c| {
            let p = s.controller.at(c, kind);
            let key = match (kind, s.controller.corner_table(c)) {
                (None, Some(_)) => format!("controller.{c}"),
                _ => "controller".to_string(),
            };
            (p.kind == of).then_some((c, p, key))
        })
        .collect()
}

/// How long the check of a script (its import and `reset`) may take.
const CHECK_DEADLINE: std::time::Duration = std::time::Duration::from_secs(10);

/// Checks every Python controller of a run before it starts: the script exists, imports, has
/// its class (or `step`), and `reset` takes its params. A problem is bad input (exit 2) with
/// Python's own message.
pub fn check_scripts(loaded: &LoadedScenario, kind: Option<ControllerKind>) -> anyhow::Result<()> {
    let found = corners(&loaded.scenario, kind);
    if found.is_empty() {
        return Ok(());
    }
    let python = Python::find()?;
    let mut checked: Vec<(PathBuf, Option<String>, String)> = Vec::new();
    for (_, p, key) in found {
        let script = p.script.clone().unwrap_or_default();
        let params = params_json(&p).to_string();
        let this = (script.clone(), p.class.clone(), params.clone());
        if checked.contains(&this) {
            continue;
        }
        // The params go in a file: a large table does not fit on a command line.
        let dir = crate::child::scratch_dir()?;
        let params_file = dir.join("params.json");
        write_private(&params_file, &params_json(&p))?;
        let child = python
            .helper()
            .args(["-m", "emsus.check"])
            .arg(&script)
            .arg(p.class.as_deref().unwrap_or(""))
            .arg(&params_file)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .with_context(|| format!("cannot run {}", python.interpreter.display()))?;
        let out = crate::child::wait_with_deadline(child, CHECK_DEADLINE);
        let _ = std::fs::remove_dir_all(&dir);
        let Some(out) = out? else {
            return Err(InputError(format!(
                "error: {}",
                loaded.diagnostic(
                    &format!("{key}.script"),
                    format!(
                        "{}: importing it and calling reset(params) took longer than {} s",
                        script.display(),
                        CHECK_DEADLINE.as_secs()
                    )
                )
            ))
            .into());
        };
        if !out.status.success() {
            let mut message = String::from_utf8_lossy(&out.stderr).trim().to_string();
            if message.is_empty() {
                message = format!(
                    "checking it with {} failed ({}) and printed nothing; is it a Python with \
                     iceoryx2==0.10.0 ({PYTHON_VAR})?",
                    python.interpreter.display(),
                    out.status
                );
            }
            return Err(InputError(format!(
                "error: {}",
                loaded.diagnostic(&format!("{key}.script"), message)
            ))
            .into());
        }
        checked.push(this);
    }
    Ok(())
}

/// What a Python controller role is given (its role file).
pub(crate) struct RoleSetup<'a> {
    /// The run's resolved scenario.
    pub scenario: &'a Scenario,
    /// The corner.
    pub corner: Corner,
    /// `--controller`, if given.
    pub kind: Option<ControllerKind>,
    /// The run's id and iceoryx2 prefix.
    pub run_id: u64,
    /// The run's iceoryx2 prefix.
    pub prefix: &'a str,
    /// The role arguments a Rust controller would get (wait, timeouts).
    pub args: &'a crate::role::RoleArgs,
    /// The run's scenario fingerprint.
    pub scenario_hash: u64,
}

/// Writes `doc` to `path`, readable by its owner only.
fn write_private(path: &Path, doc: &serde_json::Value) -> anyhow::Result<()> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    writeln!(f, "{doc:#}").with_context(|| format!("cannot write {}", path.display()))
}

/// Writes the role file of a Python controller into `dir` (owner-only); returns its path.
pub(crate) fn write_role_file(dir: &Path, r: &RoleSetup) -> anyhow::Result<PathBuf> {
    let role = Role::Controller(r.corner);
    let mut doc = corner_doc(r.scenario, r.corner, r.kind);
    let more = serde_json::json!({
        "role": role.to_string(),
        "role_code": role.code(),
        "run_id": r.run_id,
        "prefix": r.prefix,
        "iceoryx_root": emsus_bus::ensure_iceoryx_root()?,
        "wait": r.args.wait.name(),
        "sample_timeout_ms": r.args.sample_timeout_ms,
        "control_timeout_ms": r.args.control_timeout_ms,
        "scenario_hash": r.scenario_hash,
        "version": emsus_types::version::CODE,
        "supervisor_pid": r.args.supervisor_pid,
        "cpu": r.args.cpu,
        "steps": r.scenario.steps(),
        "layout": crate::protocol::document(),
    });
    if let (Some(d), serde_json::Value::Object(m)) = (doc.as_object_mut(), more) {
        d.extend(m);
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = dir.join(format!("{}.json", role.node_name()));
    write_private(&path, &doc)?;
    Ok(path)
}
