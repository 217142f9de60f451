//! Several users of one machine: each has an iceoryx2 folder of their own, owner-only, and a
//! folder another user made in its place is refused (what a new user and an attacker broke).
//! Runs as root (CI does) and switches to `nobody` for the second user.

mod support;

use std::os::unix::fs::{MetadataExt as _, PermissionsExt as _};
use std::path::{Path, PathBuf};
use std::process::Command;

use support::{Run, path_arg};

const NOBODY: u32 = 65534;

fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// A folder like /tmp (everyone may make entries in it, each keeps its own), holding a copy of the
/// binary and a short flat scenario that every user may read.
struct Machine {
    _dir: tempfile::TempDir,
    tmp: PathBuf,
    bin: PathBuf,
    scenario: PathBuf,
}

impl Machine {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("temp dir");
        let tmp = dir.path().join("tmp");
        let shared = dir.path().join("shared");
        for d in [&tmp, &shared] {
            std::fs::create_dir(d).expect("folder");
        }
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o755)).expect("mode");
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o1777)).expect("mode");
        std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o755)).expect("mode");
        let bin = shared.join("emsus");
        {
            // No child is forked while the copy is open for writing (see support::EXEC).
            let _alone = support::EXEC.write().unwrap_or_else(|e| e.into_inner());
            std::fs::copy(env!("CARGO_BIN_EXE_emsus"), &bin).expect("copy of the binary");
        }
        let scenario = support::flat_scenario(&shared, "flat.toml", 0.5);
        Self {
            _dir: dir,
            tmp,
            bin,
            scenario,
        }
    }

    /// `emsus run` of the flat scenario as `uid` (root or nobody) with this machine's TMPDIR, into
    /// a run folder of its own.
    fn run(&self, uid: u32, name: &str) -> Run {
        let out = self.tmp.join(name);
        let mut command = if uid == 0 {
            Command::new(&self.bin)
        } else {
            let mut c = Command::new("setpriv");
            c.args([
                &format!("--reuid={uid}"),
                &format!("--regid={uid}"),
                "--clear-groups",
                "--",
            ])
            .arg(&self.bin);
            c
        };
        command
            .args(["run", path_arg(&self.scenario), "--controller", "skyhook"])
            .args(["--no-record", "--out"])
            .arg(&out)
            .env("TMPDIR", &self.tmp)
            .current_dir(&self.tmp);
        support::run_command(command, support::DEADLINE)
    }

    fn root_of(&self, uid: u32) -> PathBuf {
        self.tmp.join(format!("emsus-iceoryx2-{uid}"))
    }
}

fn skipped() -> bool {
    if is_root() {
        return false;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI runs as root and must switch to a second user"
    );
    eprintln!("skipped: switching to a second user needs root");
    true
}

fn owner_only_folder_of(path: &Path, uid: u32) {
    let meta = std::fs::symlink_metadata(path).expect("the user's iceoryx2 folder");
    assert!(meta.is_dir(), "{}", path.display());
    assert_eq!(meta.uid(), uid, "{}", path.display());
    assert_eq!(meta.mode() & 0o777, 0o700, "{}", path.display());
}

#[test]
fn a_second_user_runs_on_the_bus_after_root_each_in_a_folder_of_their_own() {
    if skipped() {
        return;
    }
    let m = Machine::new();
    let first = m.run(0, "root-run");
    assert_eq!(first.code, Some(0), "{}", first.stderr);
    owner_only_folder_of(&m.root_of(0), 0);
    let second = m.run(NOBODY, "nobody-run");
    assert_eq!(second.code, Some(0), "{}", second.stderr);
    owner_only_folder_of(&m.root_of(NOBODY), NOBODY);
    for (user, dir) in [(0, "root-run"), (NOBODY, "nobody-run")] {
        let s = support::summary(&m.tmp.join(dir));
        assert_eq!(s["mode"], "multi-process", "user {user}: {s}");
        assert_eq!(s["controller"], "skyhook", "user {user}: {s}");
        assert_eq!(s["bus"]["rows"], 501, "user {user}: {s}");
        assert_eq!(
            s["bus"]["lost_roles"],
            serde_json::json!({}),
            "user {user}: {s}"
        );
    }
}

#[test]
fn a_folder_another_user_made_in_the_place_of_ones_own_is_refused_and_left_alone() {
    if skipped() {
        return;
    }
    let m = Machine::new();
    // Nobody makes root's folder first, open to everyone, as a user who wanted to watch or
    // break root's runs would.
    let planted = m.root_of(0);
    let made = Command::new("setpriv")
        .args([
            &format!("--reuid={NOBODY}"),
            &format!("--regid={NOBODY}"),
            "--clear-groups",
            "--",
            "mkdir",
            "-m",
            "777",
        ])
        .arg(&planted)
        .status()
        .expect("setpriv");
    assert!(made.success());
    let run = m.run(0, "root-run");
    let err = &run.stderr;
    assert_eq!(run.code, Some(1), "{err}");
    assert!(err.contains(&planted.display().to_string()), "{err}");
    assert!(err.contains("belongs to uid 65534"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        std::fs::read_dir(&planted).expect("planted").count(),
        0,
        "emsus wrote into the other user's folder"
    );
    // A link in its place is refused as well, whoever made it.
    std::fs::remove_dir(&planted).expect("remove");
    let elsewhere = m.tmp.join("elsewhere");
    std::fs::create_dir(&elsewhere).expect("folder");
    std::os::unix::fs::symlink(&elsewhere, &planted).expect("link");
    let run = m.run(0, "root-run-2");
    let err = &run.stderr;
    assert_eq!(run.code, Some(1), "{err}");
    assert!(err.contains("symbolic link"), "{err}");
    assert_eq!(std::fs::read_dir(&elsewhere).expect("dir").count(), 0);
}
