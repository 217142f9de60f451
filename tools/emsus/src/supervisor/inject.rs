//! The process faults the supervisor carries out (`process:ROLE kill` and `stop`), at the step it
//! collects. A signal that fails is logged and reported, never ignored.

use std::sync::{Arc, Mutex};

use emsus_bus::faults::{Fault, Kind, Target};
use emsus_bus::{Role, Scenario};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use super::stop_duration;
use super::watch::Watch;

/// Failed signals, shared with the threads that end wall-time stops.
type Failures = Arc<Mutex<Vec<String>>>;

/// Sends `signal` to `pid` (`role`); a failure is logged and kept in `failures`.
fn send(pid: Pid, signal: Signal, role: Role, failures: &Failures) {
    if let Err(e) = kill(pid, signal) {
        let text = format!("{signal} to {role} (pid {pid}) failed: {e}");
        tracing::warn!("{text}");
        eprintln!("warning: {text}");
        if let Ok(mut f) = failures.lock() {
            f.push(text);
        }
    }
}

/// The scheduled process faults of a run and the controllers it holds stopped.
pub(super) struct Injector {
    faults: Vec<Fault>,
    /// Stopped controllers, and the step each is continued at.
    stopped: Vec<(Pid, Role, Option<u64>)>,
    failures: Failures,
    dt_s: f64,
}

impl Injector {
    /// The process faults of `scenario`.
    pub(super) fn new(scenario: &Scenario) -> Self {
        Self {
            faults: scenario
                .fault_schedule()
                .into_iter()
                .filter(|f| {
                    matches!(
                        (f.target, f.kind),
                        (Target::Process(_), Kind::Kill | Kind::Stop)
                    )
                })
                .collect(),
            stopped: Vec::new(),
            failures: Failures::default(),
            dt_s: scenario.dt_s,
        }
    }

    /// Carries out what is due once step `k` is collected.
    pub(super) fn at_step(&mut self, k: u64, watch: &Watch) {
        let failures = &self.failures;
        self.stopped.retain(|&(pid, role, end)| {
            let ends = end == Some(k);
            if ends {
                eprintln!("continuing the stopped {role} at step {k}");
                send(pid, Signal::SIGCONT, role, failures);
            }
            !ends
        });
        for f in self.faults.iter().filter(|f| f.start_step == k) {
            let Target::Process(role) = f.target else {
                continue;
            };
            let Some(pid) = watch.pid_of(role) else {
                eprintln!(
                    "warning: fault {}: {role} is not a process of this supervisor",
                    f.index
                );
                continue;
            };
            if f.kind == Kind::Kill {
                tracing::info!(%role, step = k, "fault {}: killing", f.index);
                eprintln!("fault {}: killing {role} at step {k}", f.index);
                send(pid, Signal::SIGKILL, role, failures);
            } else if matches!(role, Role::Controller(_)) {
                // The bus goes on without a stalled controller, so sim time runs during the
                // stop and times it: continued at the step the fault ends.
                eprintln!("fault {}: stopping {role} at step {k}", f.index);
                send(pid, Signal::SIGSTOP, role, failures);
                self.stopped.push((pid, role, f.end_step));
            } else {
                let wall = stop_duration(f, self.dt_s);
                eprintln!(
                    "fault {}: stopping {role} at step {k} for {:.3} s of wall time",
                    f.index,
                    wall.as_secs_f64()
                );
                send(pid, Signal::SIGSTOP, role, failures);
                // The fault's own duration, not a synchronisation: the bus waits for the
                // stopped role meanwhile (back-pressure) and goes on when it is back.
                let failures = failures.clone();
                std::thread::spawn(move || {
                    std::thread::sleep(wall);
                    send(pid, Signal::SIGCONT, role, &failures);
                });
            }
        }
    }

    /// Continues every controller still stopped (a stop that lasts to the end of the run ends
    /// with it) and returns the signals that failed so far.
    pub(super) fn finish(&mut self) -> Vec<String> {
        for (pid, role, _) in self.stopped.drain(..) {
            send(pid, Signal::SIGCONT, role, &self.failures);
        }
        self.failures.lock().map(|f| f.clone()).unwrap_or_default()
    }
}
