//! Helpers shared by the tests that run the `hpr` binary.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};

pub const HPR: &str = env!("CARGO_BIN_EXE_hpr");

/// A fresh folder `hpr-<suite>-<name>-<pid>` under the temporary directory.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hpr-{suite}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `hpr ARGS` as in CI (no progress bar), without stdin.
pub fn hpr(args: &[&str]) -> Output {
    Command::new(HPR).args(args).env("CI", "1").stdin(Stdio::null()).output().unwrap()
}

/// Starts `hpr ARGS` as [`hpr`] does, with its output piped, for tests that signal or wait on it.
pub fn spawn_hpr(args: &[&str]) -> Child {
    Command::new(HPR)
        .args(args)
        .env("CI", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// What a command printed, stdout then stderr.
pub fn text(output: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr))
}
