//! The process faults the supervisor carries out (`process:ROLE kill` and `stop`), at the step it
//! collects. A signal that fails is logged and reported, never ignored.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use emsus_types::faults::{Fault, Kind, Target, table};
use emsus_types::{Role, Scenario};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use super::requests::{Pending, say_continued};
use super::watch::Watch;
use super::watchdog::halted;
use super::{STOP_LIMIT, stop_duration};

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

/// The processes the injector holds stopped, shared with the threads that end wall-time stops and
/// with the watchdog (which leaves these alone).
pub(super) type Held = Arc<Mutex<BTreeSet<i32>>>;

/// Stops `pid` and holds it.
fn hold(pid: Pid, role: Role, held: &Held, failures: &Failures) {
    if let Ok(mut h) = held.lock() {
        h.insert(pid.as_raw());
    }
    send(pid, Signal::SIGSTOP, role, failures);
}

/// Continues `pid` if it is still held; whether it was.
fn release(pid: Pid, role: Role, held: &Held, failures: &Failures) -> bool {
    let was = held.lock().is_ok_and(|mut h| h.remove(&pid.as_raw()));
    if was {
        send(pid, Signal::SIGCONT, role, failures);
    }
    was
}

/// Holds `pid` stopped for `wall` of wall time, then continues it (unless the run released it
/// first) and says so in `told`, if given.
fn stop_for(
    pid: Pid,
    role: Role,
    wall: Duration,
    held: &Held,
    failures: &Failures,
    told: Option<PathBuf>,
) {
    hold(pid, role, held, failures);
    let (held, failures) = (held.clone(), failures.clone());
    std::thread::spawn(move || {
        // The fault's own duration, not a synchronisation: the bus waits for the stopped role
        // meanwhile (back-pressure) and goes on when it is back.
        std::thread::sleep(wall);
        let text = if release(pid, role, &held, &failures) {
            format!("continued {role} (pid {pid})")
        } else {
            format!("{role} (pid {pid}) was continued when the run ended")
        };
        if let Some(file) = told {
            say_continued(&file, text);
        }
    });
}

/// The scheduled process faults of a run, those asked for by hand, and the roles it holds
/// stopped.
pub(super) struct Injector {
    faults: Vec<Fault>,
    /// Controllers stopped by the schedule, and the step each is continued at.
    stopped: Vec<(Pid, Role, Option<u64>)>,
    held: Held,
    failures: Failures,
    dt_s: f64,
    /// How long the roles wait for a sample: a stop of a role the bus waits for must be shorter.
    sample_timeout: Duration,
    /// The index the next fault asked for by hand gets (after the scenario's).
    next_index: usize,
}

impl Injector {
    /// The process faults of `scenario`, for roles that wait `sample_timeout` for a sample.
    pub(super) fn new(scenario: &Scenario, sample_timeout: Duration) -> Self {
        let schedule = scenario.fault_schedule();
        Self {
            next_index: schedule.len(),
            faults: schedule
                .into_iter()
                .filter(|f| {
                    matches!(
                        (f.target, f.kind),
                        (Target::Process(_), Kind::Kill | Kind::Stop)
                    )
                })
                .collect(),
            stopped: Vec::new(),
            held: Held::default(),
            failures: Failures::default(),
            dt_s: scenario.dt_s,
            sample_timeout,
        }
    }

    /// The processes held stopped.
    pub(super) fn held(&self) -> Held {
        self.held.clone()
    }

    /// Carries out what is due once step `k` is collected.
    pub(super) fn at_step(&mut self, k: u64, watch: &Watch) {
        let (held, failures) = (&self.held, &self.failures);
        self.stopped.retain(|&(pid, role, end)| {
            let ends = end == Some(k);
            if ends {
                eprintln!("continuing the stopped {role} at step {k}");
                release(pid, role, held, failures);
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
                hold(pid, role, held, failures);
                self.stopped.push((pid, role, f.end_step));
            } else {
                let wall = stop_duration(f, self.dt_s);
                eprintln!(
                    "fault {}: stopping {role} at step {k} for {:.3} s of wall time",
                    f.index,
                    wall.as_secs_f64()
                );
                stop_for(pid, role, wall, held, failures, None);
            }
        }
    }

    /// Carries out a fault asked for by hand once step `k` is collected and answers it; the
    /// fault, active from the next step, when it was injected.
    pub(super) fn manual(&mut self, p: &Pending, k: u64, watch: &Watch) -> Option<Fault> {
        match self.try_manual(p, k, watch) {
            Ok((fault, text)) => {
                eprintln!("fault {} (by hand): {text}", fault.index);
                p.answer(true, text);
                Some(fault)
            }
            Err(text) => {
                p.answer(false, text);
                None
            }
        }
    }

    fn try_manual(
        &mut self,
        p: &Pending,
        k: u64,
        watch: &Watch,
    ) -> Result<(Fault, String), String> {
        let r = p.request.as_ref().map_err(Clone::clone)?;
        let role: Role = r.role.parse()?;
        let kind_name = table::kinds_for_target(&format!("process:{role}"))?
            .iter()
            .copied()
            .find(|k| *k == r.kind)
            .ok_or_else(|| format!("`{}` cannot be injected into a running run", r.kind))?;
        if watch.lost.borrow().contains_key(&role) {
            return Err(format!("the {role} has already ended"));
        }
        let pid = watch.pid_of(role).ok_or_else(|| {
            format!("the {role} was started by hand (--external): this supervisor cannot signal it")
        })?;
        let kind = if kind_name == "kill" {
            Kind::Kill
        } else {
            Kind::Stop
        };
        let text = if kind == Kind::Kill {
            send(pid, Signal::SIGKILL, role, &self.failures);
            format!("killed {role} (pid {pid}) at step {k}")
        } else {
            // The bus goes on without a stalled controller; the others it waits for, and the
            // roles give up on a sample after `sample_timeout`.
            let limit = match role {
                Role::Controller(_) => STOP_LIMIT,
                _ => self.sample_timeout.saturating_sub(STOP_MARGIN),
            };
            if !(r.for_s > 0.0 && r.for_s <= limit.as_secs_f64()) {
                return Err(format!(
                    "a stop of the {role} must last more than 0 and at most {} s in this run                      (the roles wait {} s for a sample), got {} s",
                    limit.as_secs_f64(),
                    self.sample_timeout.as_secs_f64(),
                    r.for_s
                ));
            }
            let wall = Duration::from_secs_f64(r.for_s);
            let told = Some(p.continued_file());
            stop_for(pid, role, wall, &self.held, &self.failures, told);
            format!("stopped {role} (pid {pid}) at step {k} for {} s", r.for_s)
        };
        let fault = Fault {
            index: self.next_index,
            target_name: format!("process:{role}"),
            kind_name,
            target: Target::Process(role),
            kind,
            start_step: k + 1,
            end_step: None,
        };
        self.next_index += 1;
        Ok((fault, text))
    }

    /// Holds every stepping role stopped (a run that ends early) and waits, a second at most,
    /// until each is: what they sent stays readable and nothing new comes, so the rows the
    /// supervisor takes and the frames the logger takes end at the same step.
    pub(super) fn freeze(&self, watch: &Watch) {
        let roles: Vec<(Pid, Role)> = watch
            .stepping()
            .into_iter()
            .filter_map(|r| watch.pid_of(r).map(|p| (p, r)))
            .collect();
        for &(pid, role) in &roles {
            hold(pid, role, &self.held, &self.failures);
        }
        let until = Instant::now() + FREEZE_LIMIT;
        while roles.iter().any(|&(pid, _)| !halted(pid)) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Continues `role` (`pid`) if it is held stopped.
    pub(super) fn release(&self, pid: Pid, role: Role) {
        release(pid, role, &self.held, &self.failures);
    }

    /// Continues every process still held stopped (a stop that lasts to the end of the run ends
    /// with it) and returns the signals that failed so far.
    pub(super) fn finish(&mut self) -> Vec<String> {
        self.stopped.clear();
        let held: Vec<i32> = self
            .held
            .lock()
            .map(|mut h| std::mem::take(&mut *h).into_iter().collect())
            .unwrap_or_default();
        for pid in held {
            let _ = kill(Pid::from_raw(pid), Signal::SIGCONT);
        }
        self.failures.lock().map(|f| f.clone()).unwrap_or_default()
    }
}

/// The longest wait for the stepping roles to stop when a run ends early.
const FREEZE_LIMIT: Duration = Duration::from_secs(1);

/// A stop of a role the bus waits for ends this much before the roles' sample deadline.
const STOP_MARGIN: Duration = Duration::from_secs(1);
