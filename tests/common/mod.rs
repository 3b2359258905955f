//! Helpers shared by the integration tests: the binary, temporary directories, the test
//! virtualenv.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// Runs the `armcheck` binary: (exit code, or -1 for a signal; stdout; stderr).
pub fn armcheck(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A fresh, empty temporary directory named after `tag` and this process.
pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("armcheck-test-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `script` (a path from the repository root) with `args` under the test virtualenv's
/// Python, which must exist (`.ci/setup-readers` makes it), with Rerun's usage reporting off.
pub fn python(script: &str, args: &[&str]) -> std::process::Output {
    let python = venv().join("bin/python");
    assert!(
        python.exists(),
        "the test virtualenv is missing: run `bash .ci/setup-readers` (looked for {})",
        python.display()
    );
    Command::new(&python)
        .arg(script)
        .args(args)
        .env("RERUN_ANALYTICS", "false")
        .output()
        .expect("python runs")
}

/// [`python`] that must succeed: prints and returns its stdout (the reference's report), and
/// fails the test with both streams otherwise.
pub fn python_ok(script: &str, args: &[&str]) -> String {
    let out = python(script, args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{script}: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

pub mod clarabel_qp;
mod venv;
pub use venv::venv;
