//! `emsus fault RUN_DIR process:ROLE kill|stop`: a fault injected by hand into a running bus run.

use std::path::Path;
use std::time::Duration;

use anyhow::Context as _;

use crate::input::InputError;
use crate::supervisor;

pub fn run(run: &Path, target: &str, kind: &str, for_s: f64) -> anyhow::Result<()> {
    let bad = |msg: String| anyhow::Error::from(InputError(format!("error: {msg}")));
    let kinds = emsus_bus::faults::table::kinds_for_target(target).map_err(bad)?;
    if !kinds.contains(&kind) {
        return Err(bad(format!(
            "unknown kind `{kind}` for target `{target}`; expected one of {}",
            kinds.join(", ")
        )));
    }
    let Some(role) = target.strip_prefix("process:") else {
        return Err(bad(format!(
            "`{target}` cannot be injected into a running run by this version; only \
             process:ROLE kill and stop can. Schedule it in the scenario ([[fault]])"
        )));
    };
    let limit = supervisor::STOP_LIMIT.as_secs_f64();
    if kind == "stop" && !(for_s > 0.0 && for_s <= limit) {
        return Err(bad(format!(
            "--for-s must be a number of seconds in (0, {limit}], got {for_s}"
        )));
    }
    let path = run.join(supervisor::ROLES_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        bad(format!(
            "{}: {e}; expected the directory of a running bus run",
            path.display()
        ))
    })?;
    let doc: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a roles file: {e}", path.display())))?;
    let run_id = doc["run_id"].as_str().unwrap_or_default();
    let pid = doc["pids"][role].as_i64().ok_or_else(|| {
        bad(format!(
            "{}: no process `{role}` in this run",
            path.display()
        ))
    })?;
    // The pid must still be that role of that run, not a process that reused the number.
    let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let args: Vec<&str> = cmdline.split('\0').collect();
    let same_run = args.windows(2).any(|w| w == ["--run-id", run_id]);
    if !same_run {
        anyhow::bail!("{role} of run {run_id} is not running (the run ended, or the role did)");
    }
    use nix::sys::signal::{Signal, kill};
    let pid = nix::unistd::Pid::from_raw(pid as i32);
    if kind == "kill" {
        kill(pid, Signal::SIGKILL).with_context(|| format!("cannot kill {role} (pid {pid})"))?;
        println!("killed {role} (pid {pid}) of run {run_id}");
        return Ok(());
    }
    kill(pid, Signal::SIGSTOP).with_context(|| format!("cannot stop {role} (pid {pid})"))?;
    println!("stopped {role} (pid {pid}) of run {run_id} for {for_s} s");
    // The fault's own length, not a synchronisation.
    std::thread::sleep(Duration::from_secs_f64(for_s));
    // The run may have ended meanwhile (and the pid gone with it): nothing to continue then.
    if let Err(e) = kill(pid, Signal::SIGCONT) {
        println!("{role} (pid {pid}) was not continued: {e} (the run has ended)");
        return Ok(());
    }
    println!("continued {role} (pid {pid})");
    Ok(())
}
