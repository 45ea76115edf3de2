//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

/// `../shared` beside the repository, or `None` with a loud message (a user's fresh clone has none).
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("FCL_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    if dir.join("data/train").is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "\n*** SKIPPED: {} not found: this test needs the shared training meshes (set FCL_SHARED) ***\n",
            dir.display()
        );
        None
    }
}

/// A fresh temporary folder for one test.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("temp dir")
}

/// The built `fcl-gpu` binary.
pub fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_fcl-gpu"))
}
