//! The bus transport: one iceoryx2 prefix per run, typed topics with their publishers
//! ([`Outbox`]) and subscribers ([`Inbox`]), the wait strategies by which a role waits for its
//! next sample, and the progress boards that tell a waiter when it may spin.
//!
//! It sits above the sample layouts ([`crate::samples`]) and below the topic catalogue
//! ([`crate::topics`]) and the roles. The supervisor creates every service (central-daemon style)
//! and roles only open them. Each data topic is paired with an event service of the same name:
//! publishers notify it after a send when a subscriber may be blocked.

use std::fmt::Debug;

use iceoryx2::prelude::*;

mod inbox;
mod outbox;
mod progress;
mod topic;
mod wait;

pub use crate::samples::{RunId, Stamped};
pub use inbox::Inbox;
pub use outbox::Outbox;
pub use progress::{CreatedProgress, Mates, Progress, ProgressWriter};
pub use topic::{CreatedTopic, Topic};
pub use wait::{LIVENESS_SLICE, POLL_INTERVAL, WaitStrategy};

/// Prefix of every iceoryx2 resource emsus creates; a run appends its run id.
pub const PREFIX_FAMILY: &str = "emsus_";

/// The iceoryx2 resource prefix of a run: `emsus_<run id in hex>_`.
pub fn run_prefix(run_id: RunId) -> String {
    format!("{PREFIX_FAMILY}{run_id:016x}_")
}

/// Why the bus could not be set up or used.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The prefix is not a valid iceoryx2 file name.
    #[error("invalid bus prefix `{prefix}`")]
    Prefix {
        /// The prefix.
        prefix: String,
    },
    /// An iceoryx2 call failed.
    #[error("{what}: {message}")]
    Iceoryx {
        /// What was being done, naming the service.
        what: String,
        /// iceoryx2's error.
        message: String,
    },
    /// No sample came within the deadline.
    #[error("no `{topic}` sample for step {step} within {waited_ms} ms")]
    Timeout {
        /// The topic waited on.
        topic: &'static str,
        /// The step that was expected.
        step: u64,
        /// How long was waited.
        waited_ms: u128,
    },
}

/// The error of an iceoryx2 call; `what` is only formatted when the call failed, so the hot
/// path never allocates.
fn ice<E: Debug>(what: impl FnOnce() -> String) -> impl FnOnce(E) -> BusError {
    move |e| BusError::Iceoryx {
        what: what(),
        message: format!("{e:?}"),
    }
}

/// The iceoryx2 configuration of a run: the default one with the run's prefix.
pub fn run_config(prefix: &str) -> Result<Config, BusError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|_| BusError::Prefix {
        prefix: prefix.to_string(),
    })?;
    Ok(config)
}

/// An iceoryx2 node for one process of a run. Signal handling is left to emsus (the supervisor
/// handles Ctrl-C; roles end by the default action of SIGTERM and SIGKILL).
pub fn node(config: &Config, name: &str) -> Result<Node<ipc::Service>, BusError> {
    let node_name = NodeName::new(name).map_err(ice(|| format!("node name `{name}`")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ice(|| format!("create node `{name}`")))
}

/// Whether the run has a live node named `name` (iceoryx2's dead-node detection: a node whose
/// process ended is dead, or gone once cleaned up). For the roles, whose nodes all exist before the
/// first step, `false` while stepping means the process is gone.
///
/// A failed listing is an error, never "not alive": a caller that cannot tell keeps waiting.
pub fn node_alive(config: &Config, name: &str) -> Result<bool, BusError> {
    let mut alive = false;
    Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Alive(view) = &state
            && iceoryx2::node::NodeView::details(view)
                .as_ref()
                .is_some_and(|d| d.name() == name)
        {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .map_err(ice(|| {
        format!("list the nodes of the run (looking for `{name}`)")
    }))?;
    Ok(alive)
}

/// The iceoryx2 name of a service of the run.
fn service_name(name: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(name).map_err(ice(|| format!("service name `{name}`")))
}

/// Removes the run's iceoryx2 domain segment (a node counter iceoryx2 creates per prefix and never
/// removes, as it has no owner). Call it only when no process of the run is alive any more.
#[allow(unsafe_code)]
pub fn remove_domain_segment(config: &Config) -> bool {
    // SAFETY: iceoryx2 requires that no other process uses the domain (the prefix). Every prefix
    // belongs to one run, and the caller has checked that no node of it is alive.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) }
        .unwrap_or(false)
}

#[cfg(test)]
mod tests;
