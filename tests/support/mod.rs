//! Shared helpers of the workspace-level tests: launch the real `emsus` binary with a hard
//! deadline, find the golden vectors, read CSV files.

#![allow(dead_code)] // each test binary uses its own subset

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `../shared/golden` beside the checkout, or `EMSUS_GOLDEN_DIR`.
pub fn golden_dir() -> PathBuf {
    let dir = std::env::var_os("EMSUS_GOLDEN_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/golden"));
    assert!(
        dir.join("passive_bump.csv").is_file(),
        "golden vectors not found in {}: put ../shared beside the checkout or set EMSUS_GOLDEN_DIR",
        dir.display()
    );
    dir
}

/// Result of one run of the binary.
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `emsus ARGS` in the workspace root; kills it and fails the test past `deadline`.
pub fn emsus(args: &[&str], deadline: Duration) -> Run {
    let child = Command::new(env!("CARGO_BIN_EXE_emsus"))
        .args(args)
        .current_dir(root())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start emsus");
    let pid = child.id();
    let (tx, rx) = mpsc::channel::<std::io::Result<Output>>();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(deadline) {
        Ok(out) => {
            let out = out.expect("wait for emsus");
            Run {
                code: out.status.code(),
                stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            }
        }
        Err(_) => {
            let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
            panic!("emsus {args:?} did not finish within {deadline:?}");
        }
    }
}

/// The `.toml` files of a folder under the workspace root, sorted.
pub fn toml_files(dir: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap_or_else(|e| panic!("read {dir}: {e}"))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// The usual deadline of one command.
pub const DEADLINE: Duration = Duration::from_secs(120);

/// A CSV file as its header and numeric columns.
pub struct Csv {
    pub header: Vec<String>,
    pub columns: BTreeMap<String, Vec<f64>>,
    pub rows: usize,
}

pub fn read_csv(path: &Path) -> Csv {
    let text =
        std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(str::to_string)
        .collect();
    let mut columns: BTreeMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    let mut rows = 0;
    for line in lines.filter(|l| !l.is_empty()) {
        rows += 1;
        for (h, v) in header.iter().zip(line.split(',')) {
            let x: f64 = v
                .parse()
                .unwrap_or_else(|_| panic!("{}: `{v}` in column {h}", path.display()));
            columns.get_mut(h).expect("column").push(x);
        }
    }
    Csv {
        header,
        columns,
        rows,
    }
}
