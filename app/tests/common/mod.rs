//! What the command-line tests share: the binary, a fresh temporary folder, and the
//! checks on a finished command.
#![allow(dead_code)] // each test file uses its own part of it

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub mod fmus;

/// The `qlmpvic` binary under test.
pub fn qlmpvic() -> Command {
    Command::new(env!("CARGO_BIN_EXE_qlmpvic"))
}

/// An empty (absent) folder for one test of this process: `qlmpvic-<group>-<pid>-<name>`.
pub fn tmpdir(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("qlmpvic-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Fails with the command's stderr unless it succeeded.
pub fn assert_ok(st: &Output) {
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
}

/// The JSON file at `path`.
pub fn read_json(path: &Path) -> serde_json::Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
