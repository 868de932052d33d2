//! External agents (`--agent-cmd`) that go wrong, as a user meets them: a program that exits,
//! hangs, writes what is not JSON, speaks another protocol version, or answers out of turn.
//! Each fails its robot (or has its answer rejected) with the reason in `violations`, the other
//! robots finish, and no process is left behind, in one process and as processes. The programs
//! are shell one-liners, so these tests need no interpreter.

use std::path::{Path, PathBuf};

mod common;
use common::{hpr, text};

fn scratch(name: &str) -> PathBuf {
    common::scratch("external", name)
}

/// A small generated scenario on which every robot gets home with the built-in agents.
fn scenario(dir: &Path) -> String {
    let path = dir.join("scenario.toml");
    let out = hpr(&[
        "generate",
        "--seed",
        "3",
        "--robots",
        "4",
        "--nodes",
        "12",
        "--edge-prob",
        "0.4",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    path.display().to_string()
}

fn summary(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap()
}

/// Processes whose command line holds `marker`.
fn processes_with(marker: &str) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
            let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
            if cmdline.contains(marker) && !cmdline.contains("cargo") {
                found.push(format!("{name}: {cmdline}"));
            }
        }
    }
    found
}

/// Runs the scenario with robot 1 driven by `program`, in one process and as processes, and
/// checks: robot 1 failed with a violation containing `reason` (or, with `failed: false`, only
/// had answers rejected), every other robot got home, and nothing of `marker` is left running.
fn robot_1_fails(name: &str, program: &str, reason: &str, failed: bool, marker: &str) {
    let dir = scratch(name);
    let scenario = scenario(&dir);
    for in_process in [true, false] {
        let run = dir.join(if in_process { "in-process" } else { "processes" });
        let cmd = format!("1={program}");
        let mut args = vec!["run", &scenario, "--algo", "naive", "--agent-cmd", &cmd, "--step-timeout-ms", "600"];
        args.extend(["--out", run.to_str().unwrap(), "-q"]);
        if in_process {
            args.push("--in-process");
        }
        let out = hpr(&args);
        assert!(out.status.success(), "{name} (in-process {in_process}): {}", text(&out));
        let summary = summary(&run);
        let robots = summary["robots"].as_array().unwrap();
        assert_eq!(robots[1]["failed"].as_bool(), Some(failed), "{name} (in-process {in_process}): {summary}");
        for (i, robot) in robots.iter().enumerate().filter(|(i, _)| *i != 1) {
            assert_eq!(robot["reached"].as_bool(), Some(true), "{name}: robot {i} must get home: {summary}");
        }
        let violations = summary["violations"].as_array().unwrap();
        assert!(
            violations.iter().any(|v| v["robot"] == 1 && v["what"].as_str().unwrap().contains(reason)),
            "{name} (in-process {in_process}): no violation of robot 1 saying {reason:?}: {violations:?}"
        );
        assert!(violations.iter().all(|v| v["robot"] == 1), "{name}: only robot 1 misbehaved: {violations:?}");
        let left = processes_with(marker);
        assert!(left.is_empty(), "{name} (in-process {in_process}): left running: {left:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_program_that_exits_fails_its_robot_alone() {
    robot_1_fails("exits", "sh -c 'exit 7' exits-marker", "exited: exit status: 7", true, "exits-marker");
}

#[test]
fn a_program_that_is_not_there_fails_its_robot() {
    robot_1_fails("missing", "/no/such/program-marker", "exit status: 127", true, "/no/such/program-marker");
}

#[test]
fn a_program_that_hangs_fails_its_robot_after_the_step_timeout() {
    robot_1_fails("hangs", "sleep 1000.25", "no answer to Setup within 600 ms", true, "sleep 1000.25");
}

#[test]
fn a_program_that_writes_what_is_not_json_fails_its_robot() {
    let program = "sh -c 'read line; echo hello world; sleep 1000.5' malformed-marker";
    robot_1_fails("malformed", program, "line 1 of its stdout is not a message", true, "malformed-marker");
}

#[test]
fn a_program_of_another_protocol_version_fails_its_robot() {
    let program = r#"sh -c 'read line; echo "{\"Ready\":{\"version\":1,\"robot\":1}}"; sleep 1000.75' version-marker"#;
    robot_1_fails("version", program, "protocol version 1", true, "version-marker");
}

/// Answers of the wrong kind are the world's to reject, as from any agent: the robot stays in
/// the run (it never moves) and each answer is a violation.
#[test]
fn answers_of_the_wrong_kind_are_rejected_and_the_robot_stays() {
    let action = r#"{\"Action\":{\"step\":99,\"action\":{\"move_to\":null,\"supports\":null}}}"#;
    let program = format!(r#"sh -c 'while read line; do echo "{action}"; done' wrongkind-marker"#);
    robot_1_fails("wrong-kind", &program, "expected Ready, got Action", false, "wrongkind-marker");
}

#[test]
fn agent_cmd_values_are_checked_before_anything_runs() {
    let dir = scratch("bad-flags");
    let scenario = scenario(&dir);
    let run = dir.join("run");
    for (value, says) in [("9=true", "no robot 9"), ("1=", "the command after '=' is empty"), ("  ", "empty")] {
        let out = hpr(&["run", &scenario, "--in-process", "--agent-cmd", value, "--out", run.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{value:?}: {}", text(&out));
        assert!(text(&out).contains(says), "{value:?}: {}", text(&out));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
