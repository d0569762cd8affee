//! Helpers shared by the tests that run the `trainer` binary.
#![allow(dead_code)]

use std::process::{Command, Output};

/// Runs the binary under test with `args`.
pub fn trainer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(args)
        .output()
        .expect("run trainer")
}

/// Its stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit code 2 and one stderr line containing every string of `must_contain`.
pub fn assert_input_error(o: &Output, must_contain: &[&str]) {
    assert_eq!(o.status.code(), Some(2), "exit code; stderr: {}", stderr(o));
    let err = stderr(o);
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for s in must_contain {
        assert!(err.contains(s), "`{s}` missing from: {err}");
    }
}
