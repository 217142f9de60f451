//! Faults asked for by hand (`emsus fault`). The supervisor owns every signal to its roles: the
//! fault command leaves a request in the run directory's `requests/` (owner-only), the supervisor
//! carries it out at the step it has collected, lists it in the summary like a scheduled fault
//! (marked manual), and answers with an `.ack` file, then with a `.cont` file when it continues a
//! stopped role. Whatever becomes of the fault command (Ctrl-C, a kill), the supervisor continues
//! the role when the stop is over.
//!
//! Every file is written under a temporary name and renamed, so that a reader never sees half
//! of one.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context as _;
use serde::{Deserialize, Serialize};

/// The mailbox directory in a run directory.
pub const REQUESTS_DIR: &str = "requests";

/// How often the supervisor looks into its mailbox while stepping.
pub(super) const LOOK_EVERY: Duration = Duration::from_millis(20);

/// A fault asked for by hand.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Request {
    /// The role, e.g. `plant` or `controller:FL`.
    pub role: String,
    /// `kill` or `stop`.
    pub kind: String,
    /// How long a stop lasts (s of wall time).
    pub for_s: f64,
}

/// The supervisor's answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Answer {
    /// The fault was injected.
    pub ok: bool,
    /// What was done, or why not.
    pub text: String,
}

/// Writes `value` as JSON to `path` atomically.
fn write_atomic(path: &Path, value: &impl Serialize) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    let text = serde_json::to_string(value).context("cannot encode")?;
    std::fs::write(&tmp, text).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

/// A request waiting in the mailbox.
pub(super) struct Pending {
    /// Where its answers go, without extension.
    stem: PathBuf,
    /// The request, or why it does not read.
    pub(super) request: Result<Request, String>,
}

impl Pending {
    /// Answers it.
    pub(super) fn answer(&self, ok: bool, text: String) {
        if ok {
            tracing::info!("manual fault: {text}");
        } else {
            tracing::warn!("manual fault refused: {text}");
        }
        if let Err(e) = write_atomic(&self.stem.with_extension("ack"), &Answer { ok, text }) {
            tracing::warn!("cannot answer a manual fault: {e:#}");
        }
    }

    /// Where the supervisor says that it continued the role of a stop.
    pub(super) fn continued_file(&self) -> PathBuf {
        self.stem.with_extension("cont")
    }
}

/// Tells the fault command of a stop that its role was continued.
pub(super) fn say_continued(file: &Path, text: String) {
    if let Err(e) = write_atomic(file, &Answer { ok: true, text }) {
        tracing::warn!("cannot answer a manual fault: {e:#}");
    }
}

/// The supervisor's side: the mailbox of one run.
pub(super) struct Mailbox {
    dir: PathBuf,
    last_look: Instant,
}

impl Mailbox {
    /// Makes `requests/` in the run directory, owner-only.
    pub(super) fn create(run_dir: &Path) -> anyhow::Result<Self> {
        use std::os::unix::fs::DirBuilderExt as _;
        let dir = run_dir.join(REQUESTS_DIR);
        std::fs::DirBuilder::new()
            .mode(0o700)
            .create(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Self {
            dir,
            last_look: Instant::now(),
        })
    }

    /// The requests left since the last look, at most every [`LOOK_EVERY`] unless `now`.
    pub(super) fn take(&mut self, now: bool) -> Vec<Pending> {
        if !now && self.last_look.elapsed() < LOOK_EVERY {
            return Vec::new();
        }
        self.last_look = Instant::now();
        let Ok(entries) = std::fs::read_dir(&self.dir) else {
            return Vec::new();
        };
        let mut paths: Vec<PathBuf> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "req"))
            .collect();
        // Names begin with the time of the request: oldest first.
        paths.sort();
        paths
            .into_iter()
            .map(|path| {
                let request = std::fs::read_to_string(&path)
                    .map_err(|e| e.to_string())
                    .and_then(|t| serde_json::from_str(&t).map_err(|e| e.to_string()))
                    .map_err(|e| format!("{}: not a fault request: {e}", path.display()));
                let _ = std::fs::remove_file(&path);
                Pending {
                    stem: path.with_extension(""),
                    request,
                }
            })
            .collect()
    }
}

/// The fault command's side: leaves `request` in the mailbox of the run in `run_dir` and waits
/// for the answer while `alive()` (the supervisor is there), at most `deadline`.
pub fn ask(
    run_dir: &Path,
    request: &Request,
    deadline: Duration,
    alive: impl Fn() -> bool,
) -> anyhow::Result<(Answer, PathBuf)> {
    let dir = run_dir.join(REQUESTS_DIR);
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let stem = dir.join(format!("{nanos:020}-{}", std::process::id()));
    write_atomic(&stem.with_extension("req"), request)?;
    let ack = stem.with_extension("ack");
    let answer = wait_for(&ack, deadline, &alive).with_context(|| {
        format!(
            "no answer from the supervisor of {} within {} s",
            run_dir.display(),
            deadline.as_secs_f64()
        )
    })?;
    Ok((answer, stem.with_extension("cont")))
}

/// Waits for an answer file, polling; `Err` when `alive()` fails or past `deadline`.
pub fn wait_for(
    path: &Path,
    deadline: Duration,
    alive: &dyn Fn() -> bool,
) -> anyhow::Result<Answer> {
    let until = Instant::now() + deadline;
    loop {
        if let Ok(text) = std::fs::read_to_string(path) {
            let _ = std::fs::remove_file(path);
            return serde_json::from_str(&text)
                .with_context(|| format!("{}: not an answer", path.display()));
        }
        if !alive() {
            anyhow::bail!("the run has ended");
        }
        if Instant::now() >= until {
            anyhow::bail!("timed out");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}
