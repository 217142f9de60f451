//! The watchdog: a thread that continues any role it finds stopped that the injector does not
//! hold. Every stop fault of a run (scheduled or asked for by hand) goes through the injector, so
//! such a stop is nobody's fault of this run: a `kill -STOP` by hand, or a fault command of an
//! older version that was interrupted. Left alone it would hold the run until the roles' sample
//! deadline and then end it, blaming another role. What it continued is reported.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Sender, bounded};
use emsus_types::Role;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use super::inject::Held;

/// How long a role may be found stopped, not held by the injector, before it is continued.
pub(super) const GRACE: Duration = Duration::from_secs(1);

/// How often the roles are looked at.
const LOOK: Duration = Duration::from_millis(100);

/// The running watchdog of a run.
pub(super) struct Watchdog {
    quit: Option<Sender<()>>,
    found: Arc<Mutex<Vec<String>>>,
    thread: Option<JoinHandle<()>>,
}

/// The state letter of process `pid` in `/proc/PID/stat` (`R`, `S`, `T` stopped, `Z` ...), if it
/// is there.
fn state(pid: Pid) -> Option<char> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The state follows the command name, which is in parentheses and may hold anything.
    stat.rfind(')')
        .and_then(|i| stat[i + 1..].split_whitespace().next())
        .and_then(|s| s.chars().next())
}

/// Whether process `pid` is stopped by a signal.
fn stopped(pid: Pid) -> bool {
    state(pid) == Some('T')
}

/// Whether process `pid` runs no more: stopped, a zombie, or gone.
pub(super) fn halted(pid: Pid) -> bool {
    !matches!(state(pid), Some('R' | 'S' | 'D' | 'I' | 'W' | 'P'))
}

impl Watchdog {
    /// Watches `roles`, leaving alone the processes in `held`.
    pub(super) fn spawn(roles: Vec<(Role, Pid)>, held: Held) -> Self {
        let (quit, quit_rx) = bounded::<()>(0);
        let found = Arc::new(Mutex::new(Vec::new()));
        let out = found.clone();
        let thread = std::thread::spawn(move || {
            let mut since: BTreeMap<i32, Instant> = BTreeMap::new();
            // Ends when the sender is dropped.
            while let Err(crossbeam_channel::RecvTimeoutError::Timeout) = quit_rx.recv_timeout(LOOK)
            {
                for &(role, pid) in &roles {
                    let ours = held.lock().is_ok_and(|h| h.contains(&pid.as_raw()));
                    if ours || !stopped(pid) {
                        since.remove(&pid.as_raw());
                        continue;
                    }
                    let first = *since.entry(pid.as_raw()).or_insert_with(Instant::now);
                    if first.elapsed() < GRACE {
                        continue;
                    }
                    since.remove(&pid.as_raw());
                    let text = match kill(pid, Signal::SIGCONT) {
                        Ok(()) => format!(
                            "{role} (pid {pid}) was stopped by another process; continued after \
                             {:.1} s",
                            first.elapsed().as_secs_f64()
                        ),
                        Err(e) => {
                            format!("{role} (pid {pid}) is stopped and cannot be continued: {e}")
                        }
                    };
                    tracing::warn!("{text}");
                    eprintln!("warning: {text}");
                    if let Ok(mut f) = out.lock() {
                        f.push(text);
                    }
                }
            }
        });
        Self {
            quit: Some(quit),
            found,
            thread: Some(thread),
        }
    }

    /// Stops watching; what it continued.
    pub(super) fn finish(mut self) -> Vec<String> {
        drop(self.quit.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.found.lock().map(|f| f.clone()).unwrap_or_default()
    }
}
