//! Resources of runs in shared memory and the iceoryx2 root: finding them by prefix, and
//! removing what dead processes left through iceoryx2's dead-node clean-up. Files are deleted by
//! hand only once no process of the run is left ([`run_alive`]), so that nothing is pulled from
//! under a live one: a role killed while it made its node leaves files (a service tag without
//! node details, the node monitor) that iceoryx2 cannot attribute to a node and never removes.

use std::collections::BTreeSet;
use std::path::Path;

use emsus_bus::{self as bus, PREFIX_FAMILY};
use iceoryx2::prelude::*;

/// Where iceoryx2 keeps its shared memory.
const SHM_DIR: &str = "/dev/shm";

fn iceoryx_root() -> String {
    bus::iceoryx_root().display().to_string()
}

fn walk(dir: &Path, found: &mut Vec<String>, keep: &dyn Fn(&str) -> bool) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().into_owned();
        if keep(&name) {
            found.push(path.display().to_string());
        }
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            walk(&path, found, keep);
        }
    }
}

/// Every file in /dev/shm and the iceoryx2 root that belongs to the run of `prefix`.
pub fn resources_of(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    let keep = |name: &str| name.contains(prefix);
    walk(Path::new(SHM_DIR), &mut found, &keep);
    walk(Path::new(&iceoryx_root()), &mut found, &keep);
    found.sort();
    found
}

/// Makes every file of the run of `prefix` owner-only (keeping the owner's bits); returns those
/// it changed. iceoryx2 creates its per-prefix management segment readable and writable by
/// everyone (`rw-rw-rw-`); every process of a run is the same user, so owner-only loses nothing.
pub(crate) fn make_owner_only(prefix: &str) -> Vec<String> {
    use std::os::unix::fs::PermissionsExt as _;
    let mut changed = Vec::new();
    for path in resources_of(prefix) {
        let Ok(meta) = std::fs::metadata(&path) else {
            continue;
        };
        let mode = meta.permissions().mode();
        if meta.is_file() && mode & 0o077 != 0 {
            let owner_only = std::fs::Permissions::from_mode(mode & 0o700);
            if std::fs::set_permissions(&path, owner_only).is_ok() {
                changed.push(path);
            }
        }
    }
    changed
}

/// The prefixes of every emsus run of this user with files in /dev/shm or the iceoryx2 root
/// (another user's runs in /dev/shm are theirs to clean).
pub(crate) fn run_prefixes() -> BTreeSet<String> {
    use std::os::unix::fs::MetadataExt as _;
    let mut names = Vec::new();
    let keep = |name: &str| name.contains(PREFIX_FAMILY);
    walk(Path::new(SHM_DIR), &mut names, &keep);
    walk(Path::new(&iceoryx_root()), &mut names, &keep);
    let me = nix::unistd::geteuid().as_raw();
    let len = bus::run_prefix(0).len();
    names
        .iter()
        .filter(|path| std::fs::symlink_metadata(path).is_ok_and(|m| m.uid() == me))
        .filter_map(|path| {
            let name = path.rsplit('/').next()?;
            let at = name.find(PREFIX_FAMILY)?;
            name.get(at..at + len).map(str::to_string)
        })
        .filter(|p| {
            p.ends_with('_')
                && u64::from_str_radix(&p[PREFIX_FAMILY.len()..p.len() - 1], 16).is_ok()
        })
        .collect()
}

/// What a clean-up of one prefix found.
#[derive(Debug, Default, Clone)]
pub struct Cleaned {
    /// Dead nodes whose resources were removed.
    pub dead_nodes: usize,
    /// Nodes still alive (a running run).
    pub alive_nodes: usize,
    /// Why the nodes could not be listed, if they could not.
    pub failed: Option<String>,
    /// Files removed by hand once no process of the run was left.
    pub removed_files: usize,
}

/// Whether a process of the run of `prefix` may still be there: its supervisor holds the domain
/// segment's lock from before its first node to after its last; its roles carry `--run-id ID`
/// (they end within a second of their supervisor, but one started by hand may linger).
pub(crate) fn run_alive(prefix: &str) -> bool {
    if bus::domain_segment_in_use(prefix) {
        return true;
    }
    let id = &prefix[PREFIX_FAMILY.len()..prefix.len().saturating_sub(1)];
    let Ok(procs) = std::fs::read_dir("/proc") else {
        // Cannot tell: alive, so nothing is removed by hand.
        return true;
    };
    procs
        .flatten()
        .any(|p| is_role_of_run(&p.file_name().to_string_lossy(), id))
}

/// Whether process `pid` is a role of run `run_id` (hex): its command line holds
/// `--run-id RUN_ID` (so that a pid reused by another process is not taken for it).
pub fn is_role_of_run(pid: &str, run_id: &str) -> bool {
    let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let args: Vec<&str> = cmdline.split('\0').collect();
    args.windows(2).any(|w| w == ["--run-id", run_id])
}

/// Removes by hand every file of the run of `prefix` (no process of it may be left), and the
/// iceoryx2 node directories that held only its files; the number of files removed.
fn remove_by_hand(prefix: &str) -> usize {
    let mut removed = 0;
    let mut dirs = BTreeSet::new();
    for path in resources_of(prefix) {
        let path = Path::new(&path);
        // A file or a socket (a listener's `.event`, left by a role killed while it made one),
        // never a directory.
        let not_dir = std::fs::symlink_metadata(path).is_ok_and(|m| !m.is_dir());
        if not_dir && std::fs::remove_file(path).is_ok() {
            removed += 1;
            if let Some(dir) = path.parent() {
                dirs.insert(dir.to_path_buf());
            }
        }
    }
    let root = iceoryx_root();
    for dir in dirs {
        // Only node directories it emptied; never the roots themselves (remove_dir fails on a
        // directory that is not empty).
        if dir.starts_with(&root) && dir != Path::new(&root).join("nodes") {
            let _ = std::fs::remove_dir(&dir);
        }
    }
    removed
}

/// Removes the stale resources of every dead node of the run of `prefix`.
pub(crate) fn clean_prefix(prefix: &str) -> Cleaned {
    let mut cleaned = Cleaned::default();
    let config = match bus::run_config(prefix) {
        Ok(c) => c,
        Err(e) => {
            cleaned.failed = Some(e.to_string());
            return cleaned;
        }
    };
    let listed = Node::<ipc::Service>::list(&config, |state| {
        match state {
            NodeState::Dead(dead) => {
                let removed =
                    dead.blocking_remove_stale_resources(std::time::Duration::from_secs(1));
                cleaned.dead_nodes += usize::from(removed.is_ok());
            }
            NodeState::Alive(_) => cleaned.alive_nodes += 1,
            _ => {}
        }
        CallbackProgression::Continue
    });
    if let Err(e) = listed {
        tracing::warn!(%prefix, "cannot list the nodes of the run: {e:?}");
        cleaned.failed = Some(format!("cannot list the nodes: {e:?}"));
    }
    // A run that is starting holds its segment before its first node exists; one that is over
    // has no process left, whatever its files say.
    if cleaned.alive_nodes == 0 && !run_alive(prefix) {
        bus::remove_domain_segment(&config);
        cleaned.removed_files = remove_by_hand(prefix);
    }
    cleaned
}

/// Cleans every dead run of the family; runs that are still alive are left alone.
pub fn clean_dead_runs() -> Vec<(String, Cleaned)> {
    run_prefixes()
        .into_iter()
        .map(|p| {
            let c = clean_prefix(&p);
            (p, c)
        })
        .collect()
}
