//! A sweep's directory: claimed for one sweep file, by its hash, and while a whole sweep runs
//! there for that process alone.

#[allow(unused_imports)]
use super::*;

/// The file that holds the pid of the sweep running in a directory.
pub const SWEEP_LOCK: &str = ".emsus-sweep";

/// Held while a sweep runs in its directory; dropping it releases the directory.
#[derive(Debug)]
pub struct DirLock(Option<PathBuf>);

impl Drop for DirLock {
    fn drop(&mut self) {
        if let Some(path) = self.0.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// Takes `dir` for this process: refused while another live process holds it; the lock of one
/// that ended is taken over.
fn lock(dir: &Path) -> anyhow::Result<DirLock> {
    let path = dir.join(SWEEP_LOCK);
    for _ in 0..2 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                use std::io::Write as _;
                writeln!(f, "{}", std::process::id())
                    .with_context(|| format!("cannot write {}", path.display()))?;
                return Ok(DirLock(Some(path)));
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                if let Some(pid) = emsus_run::output::live_pid_in(&path) {
                    bail!(InputError(format!(
                        "error: {} is in use by the sweep of pid {pid} (its {SWEEP_LOCK}); wait for \
                         it, or choose another --out",
                        dir.display()
                    )));
                }
                // Left by a sweep that ended: taken over.
                let _ = std::fs::remove_file(&path);
            }
            Err(e) => {
                return Err(
                    anyhow::Error::from(e).context(format!("cannot lock {}", dir.display()))
                );
            }
        }
    }
    bail!(
        "cannot lock {}: another sweep keeps taking it",
        dir.display()
    )
}

/// Checks (or records) the sweep's hash in `dir`: a directory of another sweep file is refused
/// unless `restart`, which empties its results (of this sweep too: it starts again), and so is a
/// run's directory (it holds a run's reservation). With `whole` (a sweep run here in full, not
/// one task of an array), `dir` is this process's until the returned lock is dropped.
pub fn claim_dir(sweep: &Sweep, dir: &Path, restart: bool, whole: bool) -> anyhow::Result<DirLock> {
    if std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink()) {
        bail!(InputError(format!(
            "error: --out {} is a symbolic link; give the directory itself",
            dir.display()
        )));
    }
    if dir.join(emsus_run::output::RESERVATION).exists() {
        bail!(InputError(format!(
            "error: {} is the directory of a run (it holds {}); a sweep's results would mix \
             with its files: choose another --out",
            dir.display(),
            emsus_run::output::RESERVATION
        )));
    }
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let held = if whole { lock(dir)? } else { DirLock(None) };
    let stamp = dir.join("sweep.hash");
    let ours = format!("{:016x}\n", sweep.hash);
    // Which sweep file the directory is of, for `emsus sweep collect DIR`.
    let file = std::fs::canonicalize(&sweep.file).unwrap_or_else(|_| sweep.file.clone());
    std::fs::write(dir.join("sweep.file"), format!("{}\n", file.display()))
        .with_context(|| format!("cannot write {}", dir.display()))?;
    match std::fs::read_to_string(&stamp) {
        Ok(theirs) if theirs == ours && !restart => {}
        Ok(theirs) if !restart => bail!(InputError(format!(
            "error: {} holds the results of another version of the sweep (hash {}, this file's is {}); \
             use --restart to start it again there, or another --out",
            dir.display(),
            theirs.trim(),
            ours.trim()
        ))),
        _ => {
            let _ = std::fs::remove_dir_all(dir.join("runs"));
            let _ = std::fs::remove_dir_all(dir.join("recordings"));
            std::fs::write(&stamp, ours)
                .with_context(|| format!("cannot write {}", stamp.display()))?;
        }
    }
    Ok(held)
}
