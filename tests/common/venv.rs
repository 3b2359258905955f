//! Where the test virtualenv is (shared by the tests and `benches/peers.rs`).

use std::path::PathBuf;

/// The virtualenv with the independent references: `$ARMCHECK_VENV`, else
/// `~/.cache/armcheck-venv` (made by `.ci/setup-readers`).
pub fn venv() -> PathBuf {
    std::env::var_os("ARMCHECK_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(std::env::var_os("HOME").expect("HOME is set"))
                .join(".cache/armcheck-venv")
        })
}
