//! Resources of runs in shared memory and the iceoryx2 root: finding them by prefix, and
//! removing what dead processes left through iceoryx2's dead-node clean-up (never by deleting
//! files by hand, which could pull memory from under a live process).

use std::collections::BTreeSet;
use std::path::Path;

use emsus_bus::bus::{self, PREFIX_FAMILY};
use iceoryx2::prelude::*;

/// Where iceoryx2 keeps its shared memory.
const SHM_DIR: &str = "/dev/shm";

fn iceoryx_root() -> String {
    Config::default().global.root_path().to_string()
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
pub fn make_owner_only(prefix: &str) -> Vec<String> {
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

/// The prefixes of every emsus run with files in /dev/shm or the iceoryx2 root.
pub fn run_prefixes() -> BTreeSet<String> {
    let mut names = Vec::new();
    let keep = |name: &str| name.contains(PREFIX_FAMILY);
    walk(Path::new(SHM_DIR), &mut names, &keep);
    walk(Path::new(&iceoryx_root()), &mut names, &keep);
    let len = bus::run_prefix(0).len();
    names
        .iter()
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
    /// Why the nodes could not be listed, if they could not: then nothing counts as "no node
    /// alive", and the domain segment is left alone.
    pub failed: Option<String>,
}

/// Removes the stale resources of every dead node of the run of `prefix`.
pub fn clean_prefix(prefix: &str) -> Cleaned {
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
    match listed {
        // Only a complete listing that found no live node lets the segment go.
        // A run that is starting holds its segment before its first node exists.
        Ok(()) if cleaned.alive_nodes == 0 && !bus::domain_segment_in_use(prefix) => {
            bus::remove_domain_segment(&config);
        }
        Ok(()) => {}
        Err(e) => {
            tracing::warn!(%prefix, "cannot list the nodes of the run: {e:?}; nothing removed");
            cleaned.failed = Some(format!("cannot list the nodes: {e:?}"));
        }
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
