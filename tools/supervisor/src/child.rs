//! A helper process of a check before a run (the Python controller's, the controller FMU's): a
//! private scratch folder for it, and its output within a deadline, its process group ended.

use std::path::PathBuf;

use anyhow::Context as _;

/// A private scratch folder for one check (`$TMPDIR/emsus-check-<pid>-<n>`, mode 0700).
pub(crate) fn scratch_dir() -> anyhow::Result<PathBuf> {
    use std::os::unix::fs::DirBuilderExt as _;
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let dir = std::env::temp_dir().join(format!("emsus-check-{}-{n}", std::process::id()));
    std::fs::DirBuilder::new()
        .mode(0o700)
        .create(&dir)
        .with_context(|| format!("cannot create {}", dir.display()))?;
    Ok(dir)
}

/// The output of `child`, or `None` (the child killed) when it runs past `deadline`.
pub(crate) fn wait_with_deadline(
    child: std::process::Child,
    deadline: std::time::Duration,
) -> anyhow::Result<Option<std::process::Output>> {
    let pid = child.id();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let pid = nix::unistd::Pid::from_raw(i32::try_from(pid).unwrap_or(i32::MAX));
    // The child leads a process group of its own (`Python::helper`): whatever it left there ends
    // with it.
    let end_group = || nix::sys::signal::killpg(pid, nix::sys::signal::Signal::SIGKILL);
    match rx.recv_timeout(deadline) {
        Ok(out) => {
            let _ = end_group();
            Ok(Some(out.context("cannot wait for the check")?))
        }
        Err(_) => {
            let _ = end_group();
            // Reaped by the thread once it is gone.
            let _ = rx.recv_timeout(std::time::Duration::from_secs(5));
            Ok(None)
        }
    }
}
