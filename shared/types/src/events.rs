//! What happened in a run, typed: the fault watcher and the runners produce [`Event`]s, and the
//! recording, the log and the terminal show them. The level is a property of the kind, so every
//! runner shows an event at the same level.

use crate::Corner;

/// How loud an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
pub enum Level {
    /// Normal course of a run.
    Info,
    /// A fault and what it did.
    Warn,
}

/// What kind of thing happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum EventKind {
    /// The run began stepping.
    RunStarted,
    /// A role reported done.
    RoleDone,
    /// The run stepped to its end.
    RunFinished,
    /// The run stopped before its end.
    RunStopped,
    /// A scheduled fault began.
    FaultInjected,
    /// A scheduled fault's time ran out.
    FaultEnded,
    /// The run showed a fault (a corner's health) and took its fallback.
    FaultDetected,
    /// A corner left the fallback a fault had put it in.
    FaultRecovered,
    /// A corner's actuator health changed.
    HealthChanged,
    /// A comparison's result for one seed (`emsus compare`).
    SeedSummary,
}

impl EventKind {
    /// The level of every event of this kind.
    pub fn level(self) -> Level {
        match self {
            EventKind::FaultInjected
            | EventKind::FaultEnded
            | EventKind::FaultDetected
            | EventKind::FaultRecovered
            | EventKind::RunStopped => Level::Warn,
            EventKind::RunStarted
            | EventKind::RoleDone
            | EventKind::RunFinished
            | EventKind::HealthChanged
            | EventKind::SeedSummary => Level::Info,
        }
    }

    /// Whether it is about a scheduled fault (shown on the terminal too).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            EventKind::FaultInjected
                | EventKind::FaultEnded
                | EventKind::FaultDetected
                | EventKind::FaultRecovered
        )
    }
}

/// One event of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// What happened.
    pub kind: EventKind,
    /// The step it happened at.
    pub step: u64,
    /// The corner it concerns, if one.
    pub corner: Option<Corner>,
    /// The text shown.
    pub text: String,
}

impl Event {
    /// An event of `kind` at `step`.
    pub fn new(kind: EventKind, step: u64, corner: Option<Corner>, text: String) -> Self {
        Self {
            kind,
            step,
            corner,
            text,
        }
    }

    /// The run began stepping.
    pub fn run_started() -> Self {
        Self::new(EventKind::RunStarted, 0, None, "run started".into())
    }

    /// The end of a run of `steps` steps that recorded `recorded` rows: finished when it
    /// recorded every row, else stopped after its last one.
    pub fn run_end(recorded: u64, steps: u64) -> Self {
        let last = recorded.saturating_sub(1);
        if recorded < steps + 1 {
            let text = format!("run stopped after step {last}");
            Self::new(EventKind::RunStopped, last, None, text)
        } else {
            let text = format!("run finished: {recorded} steps recorded");
            Self::new(EventKind::RunFinished, last, None, text)
        }
    }

    /// The event of a role's status sample that says it is done, if it says so.
    pub fn role_done(st: &crate::samples::RoleStatus) -> Option<Self> {
        let role = crate::Role::from_code(st.role)?;
        (st.state == crate::samples::RoleState::Done as u32).then(|| {
            let text = format!("{role} done at step {}", st.step);
            Self::new(EventKind::RoleDone, st.step, None, text)
        })
    }

    /// Its level.
    pub fn level(&self) -> Level {
        self.kind.level()
    }
}
