//! `emsus fault RUN_DIR process:ROLE kill|stop`: a fault injected by hand into a running bus run.

use std::path::Path;
use std::time::Duration;

use emsus_run::input::InputError;
use emsus_supervisor as supervisor;

pub fn run(run: &Path, target: &str, kind: &str, for_s: f64) -> anyhow::Result<()> {
    let bad = |msg: String| anyhow::Error::from(InputError(format!("error: {msg}")));
    let kinds = emsus_types::faults::table::kinds_for_target(target).map_err(bad)?;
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
    if !emsus_supervisor::clean::is_role_of_run(&pid.to_string(), run_id) {
        anyhow::bail!("{role} of run {run_id} is not running (the run ended, or the role did)");
    }
    // The supervisor carries the fault out (and ends a stop, whatever becomes of this command).
    let supervisor = doc["supervisor_pid"].as_i64().unwrap_or(0);
    let alive = || supervisor > 0 && std::path::Path::new(&format!("/proc/{supervisor}")).exists();
    let request = supervisor::Request {
        role: role.to_string(),
        kind: kind.to_string(),
        for_s,
    };
    let (answer, continued) = supervisor::ask(run, &request, ANSWER_WITHIN, alive)?;
    if !answer.ok {
        anyhow::bail!("{} of run {run_id}: {}", role, answer.text);
    }
    println!("{} of run {run_id}", answer.text);
    if kind == "stop" {
        // Only to say so: the supervisor continues the role at the end of the stop.
        let within = Duration::from_secs_f64(for_s) + ANSWER_WITHIN;
        match supervisor::wait_for(&continued, within, &alive) {
            Ok(done) => println!("{}", done.text),
            Err(e) => println!("{role} was continued with the end of the run ({e})"),
        }
    }
    Ok(())
}

/// How long the supervisor may take to answer: it reads its mailbox between steps, and a role
/// the bus waits for can hold the steps back for up to the roles' sample deadline.
const ANSWER_WITHIN: Duration = Duration::from_secs(30);
