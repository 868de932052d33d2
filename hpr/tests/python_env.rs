//! The Python package (`python/`, `import hpr_sim`): built and installed as a user installs it
//! (`pip install ./python`, maturin) into a virtual environment of its own, and its tests
//! (`python/tests`, pytest: PettingZoo's API and seed tests, Gymnasium's checker, runs through
//! the environment equal to this binary's `hpr run --in-process`) run there, by
//! `scripts/python-test.sh`. Without python3 or a reachable package registry it prints
//! `SKIPPED ...` and passes, as the browser checks do.

use std::path::Path;
use std::process::Command;

#[test]
fn the_python_package_builds_and_passes_its_tests() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("python-venv");
    let output = Command::new("bash")
        .arg(root.join("scripts/python-test.sh"))
        .arg(&venv)
        .env("HPR_BIN", env!("CARGO_BIN_EXE_hpr"))
        // The extension is built while other suites run: one compiler job leaves them a core.
        .env("CARGO_BUILD_JOBS", "1")
        .output()
        .expect("bash runs");
    let text = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    match output.status.code() {
        Some(0) => eprintln!("{}", text.lines().last().unwrap_or_default()),
        Some(77) => eprintln!("{}", text.trim()),
        _ => panic!("the Python package's tests failed ({}):\n{text}", output.status),
    }
}
