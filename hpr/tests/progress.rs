//! The progress line of `hpr run`: drawn on a terminal (a pseudo-terminal made by util-linux's
//! `script`), in one process and as processes; never in a pipe, never with `-q`. The delay
//! before it shows is set to 0 here (`HPR_PROGRESS_AFTER_MS`) so a short run shows it.

mod common;

use common::{Scratch, HPR};
use std::process::Command;

/// Runs `hpr ARGS` on a pseudo-terminal and returns what it printed there, or `None` (with a
/// message) where `script` is missing.
fn on_a_terminal(args: &str, dir: &Scratch) -> Option<String> {
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("skipped: util-linux `script` is not installed, no pseudo-terminal to draw on");
        return None;
    }
    let typescript = dir.path("typescript");
    let output = Command::new("script")
        .args(["-q", "-e", "-c", &format!("{HPR} {args}")])
        .arg(&typescript)
        .env("HPR_PROGRESS_AFTER_MS", "0")
        .output()
        .unwrap();
    assert!(output.status.success(), "hpr {args}: {}", String::from_utf8_lossy(&output.stderr));
    Some(String::from_utf8_lossy(&output.stdout).into_owned())
}

#[test]
fn a_run_on_a_terminal_shows_step_home_messages_and_elapsed_time_in_one_process_and_as_processes() {
    let dir = Scratch::new("progress", "terminal");
    for (mode, flag) in [("in-process", "--in-process"), ("processes", "")] {
        let out = dir.path(mode);
        let Some(screen) = on_a_terminal(&format!("run {flag} --out {}", out.display()), &dir) else { return };
        let line = screen
            .split(['\r', '\n'])
            .find(|l| l.contains(" elapsed"))
            .unwrap_or_else(|| panic!("{mode}: no progress line in {screen:?}"));
        for part in ["step ", "home ", "/7", "messages ", " elapsed"] {
            assert!(line.contains(part), "{mode}: {part:?} missing from {line:?}");
        }
        assert!(screen.contains("robots home"), "{mode}: the summary still follows: {screen:?}");
    }
}

#[test]
fn nothing_is_drawn_in_a_pipe_or_with_q() {
    let dir = Scratch::new("progress", "pipe");
    let piped = Command::new(HPR)
        .args(["run", "--in-process", "--out"])
        .arg(dir.path("piped"))
        .env("HPR_PROGRESS_AFTER_MS", "0")
        .output()
        .unwrap();
    assert!(piped.status.success());
    let both = format!("{}{}", String::from_utf8_lossy(&piped.stdout), String::from_utf8_lossy(&piped.stderr));
    assert!(!both.contains(" elapsed"), "a pipe got a progress line: {both:?}");
    let quiet = dir.path("quiet");
    let Some(screen) = on_a_terminal(&format!("run --in-process -q --out {}", quiet.display()), &dir) else { return };
    assert!(!screen.contains(" elapsed"), "-q drew a progress line: {screen:?}");
}
