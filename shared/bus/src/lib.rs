//! `emsus-bus`, the bus transport: one iceoryx2 prefix per run, typed topics with their publishers
//! ([`Outbox`]) and subscribers ([`Inbox`]), the wait strategies by which a role waits for its
//! next sample, and the progress boards that tell a waiter when it may spin.
//!
//! It sits above the sample layouts (`emsus_types::samples`); in it, the topic catalogue
//! ([`topics`]), the publisher-side delay fault ([`Delayed`]) and a role's link to the supervisor
//! ([`link`]) sit above the transport. The model crates never depend on it. The supervisor creates every service (central-daemon style)
//! and roles only open them. Each data topic is paired with an event service of the same name:
//! publishers notify it after a send when a subscriber may be blocked.

use std::fmt::Debug;

use iceoryx2::prelude::*;

mod delay;
mod inbox;
pub mod link;
mod outbox;
mod progress;
mod topic;
pub mod topics;
mod wait;

pub use delay::Delayed;
pub use emsus_types::{RunId, Stamped};
pub use inbox::{Inbox, STOP_SLICE};
pub use outbox::Outbox;
pub use progress::PROGRESS_PREFIX;
pub use progress::{CreatedProgress, Mates, Progress, ProgressWriter};
pub use topic::{CreatedTopic, EXPENDABLE, ServiceInfo, Topic};
pub use wait::{HYBRID_YIELD, LIVENESS_SLICE, POLL_INTERVAL, WaitStrategy};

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
    /// The folder of this user's iceoryx2 files cannot be used (see [`iceoryx_root`]).
    #[error("the iceoryx2 folder {path}: {why}")]
    Root {
        /// The folder.
        path: String,
        /// What is wrong with it, and what to do.
        why: String,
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
    /// The plant's state is not finite: it diverged (the message names the quantity and step).
    #[error("{0}")]
    Diverged(String),
    /// The role's own model failed (a controller FMU's call returned Error, Discard or Fatal).
    #[error("{0}")]
    Failed(String),
    /// The supervisor refused this role: it steps another scenario or is another version.
    #[error(
        "the supervisor refused this role: it steps scenario {ours:016x} with emsus {our_version}, \
         the run is scenario {run:016x} with emsus {run_version}; start the role with the \
         command the supervisor printed (its --scenario is the run's own copy)"
    )]
    Refused {
        /// This role's scenario fingerprint.
        ours: u64,
        /// The run's.
        run: u64,
        /// This role's emsus version.
        our_version: String,
        /// The supervisor's.
        run_version: String,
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

/// The folder of this user's iceoryx2 files (its services and nodes): `emsus-iceoryx2-<uid>` in
/// the temporary folder (`TMPDIR`, else /tmp). iceoryx2's own default, `/tmp/iceoryx2`, is one
/// folder for every user of the machine: the first user to make it owns it, and another user's
/// runs then fail, or run inside a folder that user can change.
pub fn iceoryx_root() -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "emsus-iceoryx2-{}",
        nix::unistd::geteuid().as_raw()
    ))
}

/// Makes [`iceoryx_root`] if it is not there (owner-only), and checks one that is: a folder, not a
/// link, owned by this user; one of this user's that others may enter is narrowed to owner-only.
/// Returns its path as iceoryx2 takes it (ending in `/`).
pub fn ensure_iceoryx_root() -> Result<String, BusError> {
    use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _, PermissionsExt as _};
    let path = iceoryx_root();
    let refuse = |why: String| BusError::Root {
        path: path.display().to_string(),
        why,
    };
    let meta = match std::fs::symlink_metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            match std::fs::DirBuilder::new().mode(0o700).create(&path) {
                // Another run of this user may have made it in the meantime: checked below.
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(refuse(format!("cannot create it: {e}"))),
            }
            std::fs::symlink_metadata(&path).map_err(|e| refuse(e.to_string()))?
        }
        Err(e) => return Err(refuse(e.to_string())),
        Ok(meta) => meta,
    };
    let me = nix::unistd::geteuid().as_raw();
    if meta.file_type().is_symlink() || !meta.is_dir() {
        return Err(refuse(format!(
            "is {}, not a folder; remove it, or set TMPDIR to a folder of your own",
            if meta.file_type().is_symlink() {
                "a symbolic link"
            } else {
                "a file"
            }
        )));
    }
    if meta.uid() != me {
        return Err(refuse(format!(
            "belongs to uid {}, not to you (uid {me}): another user made it, and emsus does not \
             run inside a folder another user can change; remove it, or set TMPDIR to a folder of \
             your own",
            meta.uid()
        )));
    }
    if meta.permissions().mode() & 0o077 != 0 {
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o700))
            .map_err(|e| refuse(format!("cannot make it owner-only: {e}")))?;
    }
    let text = format!("{}/", path.display());
    if path.to_str().is_none() {
        return Err(refuse(
            "is not a UTF-8 path; set TMPDIR to one that is".into(),
        ));
    }
    Ok(text)
}

/// The iceoryx2 configuration of a run: the default one with this user's root
/// ([`ensure_iceoryx_root`]) and the run's prefix.
pub fn run_config(prefix: &str) -> Result<Config, BusError> {
    let mut config = Config::default();
    let root = ensure_iceoryx_root()?;
    let root_path = iceoryx2::prelude::Path::new(root.as_bytes()).map_err(|e| BusError::Root {
        path: root.clone(),
        why: format!("iceoryx2 does not take it as a path ({e:?}); set TMPDIR to a shorter one"),
    })?;
    config.global.set_root_path(&root_path);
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

/// Where iceoryx2 keeps POSIX shared memory on Linux.
const SHM_DIR: &str = "/dev/shm";

/// The Rust type iceoryx2 0.10 keeps in its domain segment; its name's SHA-1 is part of the
/// segment's file name (a test checks the name against the file iceoryx2 makes).
const DOMAIN_SEGMENT_TYPE: &str = "iceoryx2::node::global_management_segment::State";

/// The file of a run's iceoryx2 domain segment (its node counter): iceoryx2 names it
/// `<prefix><type hash>_node.<major>_<minor>_<patch>.global_mgmt` in the shared-memory directory.
pub fn domain_segment_path(prefix: &str) -> std::path::PathBuf {
    use iceoryx2_cal::hash::Hash as _;
    let v = iceoryx2_bb_elementary::package_version::PackageVersion::get();
    let hash = iceoryx2_cal::hash::sha1::Sha1::new(DOMAIN_SEGMENT_TYPE.as_bytes()).value();
    let hash = String::from_utf8_lossy(hash.as_base64url().as_bytes()).into_owned();
    std::path::Path::new(SHM_DIR).join(format!(
        "{prefix}{hash}_node.{}_{}_{}.global_mgmt",
        v.major(),
        v.minor(),
        v.patch()
    ))
}

/// Creates the run's iceoryx2 domain segment before iceoryx2 does, readable and writable by its
/// owner only, so that it is never open to other users: iceoryx2 0.10 creates it `rw-rw-rw-`,
/// and for the ~100 ms until a run could narrow it any local user could write into it (a loop
/// writing 0xff made every run fail with "UnableToGenerateUniqueNodeId"). iceoryx2 opens an
/// existing segment that holds its layout: its package version (`u64`), then the node counter
/// (`u32`, zero), padded to 16 bytes. Call it before the run's first node is created.
///
/// The returned guard holds an exclusive lock on the file while the run lives: a clean-up by
/// another run ([`domain_segment_in_use`]) must not take it away in the moment before this run's
/// first node exists (iceoryx2 would then make a new one, open to everyone).
pub fn create_domain_segment(prefix: &str) -> Result<DomainSegment, BusError> {
    use std::io::Write as _;
    use std::os::unix::fs::OpenOptionsExt as _;
    let path = domain_segment_path(prefix);
    let fail = |e: std::io::Error| BusError::Iceoryx {
        what: format!("create the domain segment {}", path.display()),
        message: e.to_string(),
    };
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&path)
        .map_err(fail)?;
    let version = iceoryx2_bb_elementary::package_version::PackageVersion::get().to_u64();
    let mut bytes = [0u8; 16];
    bytes[..8].copy_from_slice(&version.to_ne_bytes());
    file.write_all(&bytes).map_err(fail)?;
    file.lock().map_err(fail)?;
    Ok(DomainSegment { _file: file, path })
}

/// A run's domain segment as its supervisor holds it (locked); dropping it releases the lock.
#[derive(Debug)]
pub struct DomainSegment {
    _file: std::fs::File,
    /// The segment's file.
    pub path: std::path::PathBuf,
}

/// Whether a live supervisor holds the domain segment of `prefix` (see [`create_domain_segment`]).
/// A segment that cannot be opened is not held.
pub fn domain_segment_in_use(prefix: &str) -> bool {
    match std::fs::File::open(domain_segment_path(prefix)) {
        // A shared lock: two clean-ups probing at once must not take each other for the owner.
        Ok(f) => matches!(f.try_lock_shared(), Err(std::fs::TryLockError::WouldBlock)),
        Err(_) => false,
    }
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
