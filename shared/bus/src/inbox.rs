//! The receiving end of a topic, and how it waits for the sample of a step.

use std::rc::Rc;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::wait::{HYBRID_YIELD, POLL_INTERVAL, PollClock, SPINS_PER_YIELD};
use crate::{BusError, LIVENESS_SLICE, Mates, RunId, Stamped, WaitStrategy, ice, node_alive};

/// The receiving end of a topic.
pub struct Inbox<T: Stamped> {
    pub(super) subscriber: Subscriber<ipc::Service, T, ()>,
    pub(super) listener: Option<iceoryx2::port::listener::Listener<ipc::Service>>,
    pub(super) wait: WaitStrategy,
    pub(super) run_id: RunId,
    pub(super) label: &'static str,
    pub(super) rejected: u64,
    /// Take the first sample of the step asked for or later (an expendable subscriber).
    pub(super) catch_up: bool,
    /// The boards that tell when nobody else on this role's CPU needs it: while they do, the
    /// yield strategy and hybrid's yielding phase spin instead (see [`Progress`]). No boards:
    /// never.
    pub(super) mates: Rc<Mates>,
    /// Polls while spinning, for the occasional yield.
    pub(super) spins: u32,
}

/// How long [`Inbox::next_unless_stopped`] waits before it looks at its stop flag again.
pub const STOP_SLICE: Duration = Duration::from_millis(50);

impl<T: Stamped> Inbox<T> {
    /// Spins instead of yielding while waiting for a step `mates` are ready for
    /// ([`Mates::ready`]).
    pub fn spin_when(&mut self, mates: Rc<Mates>) {
        self.mates = mates;
    }

    /// Samples rejected so far for a wrong run id or step, or a value that is not finite.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// The next sample if one is there, of any step of this run.
    pub fn try_next(&mut self) -> Result<Option<T>, BusError> {
        loop {
            let got = self
                .subscriber
                .receive()
                .map_err(ice(|| format!("receive on `{}`", self.label)))?;
            match got {
                None => return Ok(None),
                Some(s) if s.run_id() == self.run_id && s.finite() => return Ok(Some(*s)),
                Some(_) => self.rejected += 1,
            }
        }
    }

    /// Waits up to `timeout` for the next sample of this run, whatever its step; `None` when
    /// none came.
    pub fn next_any(&mut self, timeout: Duration) -> Result<Option<T>, BusError> {
        let mut clock = PollClock::new(self.wait);
        loop {
            if let Some(s) = self.try_next()? {
                return Ok(Some(s));
            }
            let waited = clock.waited(timeout);
            if waited >= timeout {
                return Ok(None);
            }
            self.pause(waited, timeout, None)?;
        }
    }

    /// One wait of the strategy between two polls, waiting for `step` if known.
    fn pause(
        &mut self,
        waited: Duration,
        timeout: Duration,
        step: Option<u64>,
    ) -> Result<(), BusError> {
        // Hybrid spins only in its yielding phase: a paced run still sleeps between steps.
        let may_spin = match self.wait {
            WaitStrategy::Yield => true,
            WaitStrategy::Hybrid => waited < HYBRID_YIELD,
            _ => false,
        };
        if may_spin && step.is_some_and(|k| self.mates.ready(k)) {
            self.spins = self.spins.wrapping_add(1);
            if self.spins.is_multiple_of(SPINS_PER_YIELD) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
            return Ok(());
        }
        match self.wait {
            WaitStrategy::Spin => std::hint::spin_loop(),
            WaitStrategy::Yield => std::thread::yield_now(),
            WaitStrategy::Hybrid if waited < HYBRID_YIELD => std::thread::yield_now(),
            WaitStrategy::Block | WaitStrategy::Hybrid => self.block(timeout - waited)?,
            // A timed pause, not a synchronisation: the samples wait in the buffer meanwhile.
            WaitStrategy::Interval => std::thread::sleep(POLL_INTERVAL.min(timeout - waited)),
        }
        Ok(())
    }

    /// Waits for the sample of `step`, until `timeout`. Samples of another run or step are
    /// counted in [`Inbox::rejected`] and dropped, never returned. An expendable subscriber takes
    /// a later step too, and drops only older ones.
    pub fn next(&mut self, step: u64, timeout: Duration) -> Result<T, BusError> {
        let mut clock = PollClock::new(self.wait);
        loop {
            if let Some(s) = self.try_next()? {
                if s.step() == step || (self.catch_up && s.step() > step) {
                    return Ok(s);
                }
                self.rejected += 1;
                continue;
            }
            let waited = clock.waited(timeout);
            if waited >= timeout {
                return Err(BusError::Timeout {
                    topic: self.label,
                    step,
                    waited_ms: waited.as_millis(),
                });
            }
            self.pause(waited, timeout, Some(step))?;
        }
    }

    /// Waits for the sample of `step` in slices of `slice`, asking `go_on` after every empty
    /// slice whether to keep waiting (an error or `false` ends the wait: `false` gives `None`),
    /// and failing after `timeout` in all.
    pub fn next_watched<E: From<BusError>>(
        &mut self,
        step: u64,
        slice: Duration,
        timeout: Duration,
        mut go_on: impl FnMut() -> Result<bool, E>,
    ) -> Result<Option<T>, E> {
        let start = Instant::now();
        loop {
            match self.next(step, slice) {
                Ok(s) => return Ok(Some(s)),
                Err(BusError::Timeout { .. }) => {}
                Err(e) => return Err(e.into()),
            }
            if !go_on()? {
                return Ok(None);
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(BusError::Timeout {
                    topic: self.label,
                    step,
                    waited_ms: waited.as_millis(),
                }
                .into());
            }
        }
    }

    /// Waits for the sample of `step` until `stop` is set (looked at every [`STOP_SLICE`]): `None`
    /// once it is, failing after `timeout` in all.
    pub fn next_unless_stopped(
        &mut self,
        step: u64,
        timeout: Duration,
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<Option<T>, BusError> {
        self.next_watched(step, STOP_SLICE, timeout, || {
            Ok::<_, BusError>(!stop.load(std::sync::atomic::Ordering::SeqCst))
        })
    }

    /// Waits for the sample of `step` while the node `sender` lives: `None` once it is gone
    /// (asked after every [`LIVENESS_SLICE`] without a sample), failing after `timeout` in all.
    pub fn next_while_alive(
        &mut self,
        step: u64,
        timeout: Duration,
        config: &Config,
        sender: &str,
    ) -> Result<Option<T>, BusError> {
        self.next_watched(step, LIVENESS_SLICE, timeout, || {
            // A listing that fails says nothing of the sender: keep waiting (the deadline holds).
            Ok::<_, BusError>(node_alive(config, sender).unwrap_or_else(|e| {
                tracing::warn!(%sender, "cannot tell whether the sender lives: {e}");
                true
            }))
        })
    }

    fn block(&self, remaining: Duration) -> Result<(), BusError> {
        if let Some(l) = &self.listener {
            // A notification that arrived since the last poll returns at once, so no wake-up is
            // lost; a stale one only costs one more poll. The slice bounds the wait so that the
            // caller's deadline is honoured.
            match l.timed_wait(|_| {}, remaining.min(Duration::from_millis(50))) {
                // A signal (a stop and continue, say) cut the wait short: poll again.
                Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(ice(|| format!("wait on `{}`", self.label))(e)),
            }
        }
        Ok(())
    }
}
