//! The emsus Python package (`tools/python`: the compiled core by maturin, the bus controller
//! modules), installed into the project's Python environment by `tools/python-package.sh`, passes
//! its own tests (pytest, `tools/python/tests`) against this emsus binary.

mod support;

use std::process::Command;

use support::root;

#[test]
fn the_python_package_installs_and_passes_its_own_tests() {
    let Some(python) = support::tool(
        "EMSUS_PACKAGE_PYTHON",
        "python-package.sh",
        &["-c", "import emsus._core"],
        "EMSUS_REQUIRE_PYTHON",
        "Python with the emsus package",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = Command::new(&python)
        .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
        .arg(root().join("tools/python/tests"))
        .env("EMSUS_BIN", env!("CARGO_BIN_EXE_emsus"))
        .current_dir(tmp.path())
        .output()
        .expect("run pytest");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains(" passed"), "{stdout}");
    assert!(!stdout.contains("skipped"), "{stdout}");
}
