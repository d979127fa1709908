//! What the integration tests share: the binary, fresh folders, the repository's files.
//! Each test file compiles this module on its own and uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A file or folder of the repository.
pub fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A fresh folder `grainlaw_NAME_PID` in the system's temporary folder (the PID keeps
/// the test binaries, which run side by side, apart).
pub fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("grainlaw_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `grainlaw ARGS…`, run to its end.
pub fn grainlaw(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_grainlaw"))
        .args(args)
        .output()
        .expect("the binary runs")
}
