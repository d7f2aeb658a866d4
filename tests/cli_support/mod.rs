//! Helpers shared by the command-line test files (`tests/cli*.rs`): run the `peregrine` binary, check the error
//! policy (one `error: …` line on stderr, the expected exit code, never a panic), make a fresh temp folder.
//! Each test file uses a subset, hence the `dead_code` allowance.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::Command;

/// The binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_peregrine");

/// What one run printed and returned.
pub struct Out {
    pub code: i32,
    pub stdout: String,
    pub stderr: String,
}

/// Runs `peregrine ARGS`.
pub fn run(args: &[&str]) -> Out {
    let o = Command::new(BIN).args(args).output().expect("run peregrine");
    Out {
        code: o.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
    }
}

/// Runs a command that must fail with `code`, printing exactly one `error: ` line and no panic.
pub fn fails(args: &[&str], code: i32) -> String {
    let o = run(args);
    assert_eq!(o.code, code, "peregrine {args:?}: exit {} (stderr {:?})", o.code, o.stderr);
    assert!(!o.stderr.contains("panicked") && !o.stderr.contains("internal error"), "{args:?}: {}", o.stderr);
    let lines: Vec<&str> = o.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "peregrine {args:?} must print one line, got {:?}", o.stderr);
    assert!(lines[0].starts_with("error: "), "{:?}", lines[0]);
    lines[0].to_string()
}

/// A fresh temp folder per test file (`group`) and test (`name`).
pub fn tmp(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("peregrine-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
