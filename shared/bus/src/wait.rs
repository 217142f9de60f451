//! The wait strategies and how a wait keeps its deadline.

use std::time::{Duration, Instant};

/// How a role waits for its next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block on the topic's event service (a syscall per hop, lowest CPU).
    Block,
    /// Busy-poll (fastest with a core per process; starves others on a small machine).
    Spin,
    /// Poll and yield the core between polls.
    Yield,
    /// Yield for a while, then block.
    Hybrid,
    /// Off the critical path (the road, the supervisor, the logger): drain what is there, then
    /// wait a fixed interval. No listener, so publishers never pay to wake it.
    Interval,
}

impl WaitStrategy {
    /// Every strategy.
    pub const ALL: [WaitStrategy; 4] = [
        WaitStrategy::Block,
        WaitStrategy::Spin,
        WaitStrategy::Yield,
        WaitStrategy::Hybrid,
    ];

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WaitStrategy::Block => "block",
            WaitStrategy::Spin => "spin",
            WaitStrategy::Yield => "yield",
            WaitStrategy::Hybrid => "hybrid",
            WaitStrategy::Interval => "interval",
        }
    }

    /// The strategy of a name.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Whether a waiter may sleep on the event service, so that publishers must notify.
    pub fn may_block(self) -> bool {
        matches!(self, WaitStrategy::Block | WaitStrategy::Hybrid)
    }
}

/// How long the hybrid strategy yields before it blocks.
pub const HYBRID_YIELD: Duration = Duration::from_micros(200);

/// The poll interval of [`WaitStrategy::Interval`]: at 50 000 steps/s, 250 steps, far inside the
/// road's window and the collectors' buffers.
pub const POLL_INTERVAL: Duration = Duration::from_millis(5);

/// How long a sample may be late before its receiver asks iceoryx2's dead-node detection whether
/// the sender's node still lives.
pub const LIVENESS_SLICE: Duration = Duration::from_millis(5);

/// How many empty polls pass between two readings of the clock while waiting by polling alone
/// (spin, yield).
///
/// A process switch on this kind of virtual machine flushes the TLB (no PCID), so every page a
/// poll touches costs a page walk on each turn: reading the clock (the vDSO's code and data
/// pages) on every poll made each turn measurably slower. Timeouts are milliseconds and those
/// polls microseconds apart, so reading the clock every 64th poll is still far finer than any
/// deadline. A strategy that may sleep between polls reads it on every poll.
const POLLS_PER_CLOCK_READ: u32 = 64;

/// The time a wait has taken. Polling alone, it is read only every [`POLLS_PER_CLOCK_READ`]
/// polls and starts at the first reading, so a sample found in the first polls never reads the
/// clock at all. A zero timeout is over at once.
#[derive(Debug)]
pub(super) struct PollClock {
    start: Option<Instant>,
    every: u32,
    polls: u32,
    waited: Duration,
}

impl PollClock {
    pub(super) fn new(wait: WaitStrategy) -> Self {
        let polling = matches!(wait, WaitStrategy::Spin | WaitStrategy::Yield);
        Self {
            start: (!polling).then(Instant::now),
            every: if polling { POLLS_PER_CLOCK_READ } else { 1 },
            polls: 0,
            waited: Duration::ZERO,
        }
    }

    pub(super) fn waited(&mut self, timeout: Duration) -> Duration {
        if timeout.is_zero() {
            return Duration::ZERO;
        }
        self.polls += 1;
        if self.polls.is_multiple_of(self.every) {
            let start = *self.start.get_or_insert_with(Instant::now);
            self.waited = start.elapsed();
        }
        self.waited
    }
}

/// How many polls a spinning wait makes between two yields: a safety valve for anything off the
/// critical path that wants the CPU, not part of the step's hand-offs.
pub(super) const SPINS_PER_YIELD: u32 = 256;

impl std::str::FromStr for WaitStrategy {
    type Err = String;

    /// `block`, `spin`, `yield` or `hybrid` (the command line's names).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s).ok_or_else(|| {
            format!("unknown wait strategy `{s}`; expected block, spin, yield or hybrid")
        })
    }
}
