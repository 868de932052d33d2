//! `hpr solve`, `hpr generate` and `hpr run --in-process` as a user types them: outputs, exit
//! codes, and the golden vectors through the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::{hpr, HPR};

fn vectors_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../vectors")
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("cli", name)
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn solve_json_matches_every_golden_vector() {
    let mut seen = 0;
    for entry in std::fs::read_dir(vectors_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let vector: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let output = hpr(&["solve", path.to_str().unwrap(), "--json"]);
        assert!(output.status.success(), "{}: {}", path.display(), stderr(&output));
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(report["solver"], "jsg", "auto picks JSG where it fits");
        assert_eq!((report["requested"].as_str(), report["optimal"].as_bool()), (Some("auto"), Some(true)));
        assert_eq!(report["cost"].as_f64(), vector["expected"]["optimal_cost"].as_f64(), "{}", path.display());
        assert_eq!(
            report["no_coordination_cost"].as_f64(),
            vector["expected"]["no_coordination_cost"].as_f64(),
            "{}",
            path.display()
        );
        let robots = report["robots"].as_array().unwrap();
        assert_eq!(robots.len(), vector["starts"].as_array().unwrap().len());
        let per_robot: f64 = robots.iter().map(|r| r["cost"].as_f64().unwrap()).sum();
        assert!((per_robot - report["cost"].as_f64().unwrap()).abs() < 1e-9);
        for robot in robots {
            assert!(robot["id"].is_u64() && robot["path"].is_array());
        }
        for support in report["supports"].as_array().unwrap() {
            for key in ["step", "receiver", "supporter", "edge", "support_node"] {
                assert!(!support[key].is_null(), "support without {key}");
            }
        }
        assert!(report["time_ms"].is_number());
        seen += 1;
    }
    assert_eq!(seen, 5, "expected the five shipped vectors");
}

#[test]
fn every_solver_solves_every_shipped_scenario_and_never_beats_jsg_where_jsg_runs() {
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let support = scenarios.join("support-pays.toml");
    let mut costs = Vec::new();
    for solver in ["jsg", "ces", "rhoca"] {
        let output = hpr(&["solve", support.to_str().unwrap(), "--solver", solver, "--json"]);
        assert!(output.status.success(), "{solver}: {}", stderr(&output));
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        costs.push(report["cost"].as_f64().unwrap());
    }
    assert!(costs[0] <= costs[1] && costs[0] <= costs[2], "{costs:?}");
    assert!((costs[0] - 1.72).abs() < 1e-9, "the support pays: {costs:?}");
    for file in ["default.toml", "three-types.toml"] {
        for solver in ["ces", "rhoca"] {
            let output = hpr(&["solve", scenarios.join(file).to_str().unwrap(), "--solver", solver]);
            assert!(output.status.success(), "{file} {solver}: {}", stderr(&output));
            assert!(String::from_utf8_lossy(&output.stdout).contains("cost"));
        }
    }
}

#[test]
fn malformed_input_exits_with_2_and_names_the_place() {
    let dir = scratch("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "nodes = [[0.0, 0.0], [1.0, 0.0]]\nedges = [\n  { u = 0, v = 7 },\n]\nrobots = [{ type = 0, start = 0, goal = 1 }]\n")
        .unwrap();
    for command in [vec!["solve", bad.to_str().unwrap()], vec!["run", bad.to_str().unwrap(), "--in-process"]] {
        let output = hpr(&command);
        assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
        let message = stderr(&output);
        assert!(message.contains("bad.toml:3") && message.contains("edges[0].v"), "{message}");
    }
    let missing = hpr(&["solve", dir.join("nope.toml").to_str().unwrap()]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(stderr(&missing).contains("nope.toml"));
    let flag = hpr(&["generate", "--types", "9"]);
    assert_eq!(flag.status.code(), Some(2), "{}", stderr(&flag));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_radio_options_exit_with_2_naming_the_field() {
    let dir = scratch("radio");
    let base =
        "nodes = [[0.0, 0.0], [1.0, 0.0]]\nedges = [{ u = 0, v = 1 }]\nrobots = [{ start = 0, goal = 1 }]\n[params]\n";
    for (line, field, what) in [
        ("radio_budget_bytes = -100", "params.radio_budget_bytes", "found integer -100"),
        ("radio_delay_steps = 1001", "params.radio_delay_steps", "from 0 to 1000"),
        ("loss_model = \"fading\"", "params.loss_model", "unknown value \"fading\""),
    ] {
        let file = dir.join("radio.toml");
        std::fs::write(&file, format!("{base}{line}\n")).unwrap();
        let output = hpr(&["run", file.to_str().unwrap(), "--in-process", "--out", dir.join("out").to_str().unwrap()]);
        assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
        let message = stderr(&output);
        assert!(message.contains(&format!("radio.toml:5: {field}: ")) && message.contains(what), "{message}");
    }
    for flags in [["--loss-model", "fading"], ["--radio-delay-steps", "5000"]] {
        let output = hpr(&["generate", flags[0], flags[1]]);
        assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_instance_without_coordinates_is_solved_but_not_simulated() {
    let demo = vectors_dir().join("demo6.json");
    assert!(hpr(&["solve", demo.to_str().unwrap()]).status.success());
    let dir = scratch("nocoords");
    let output = hpr(&["run", demo.to_str().unwrap(), "--in-process", "--out", dir.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("coordinates"), "{}", stderr(&output));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_goal_in_another_component_is_bad_input() {
    let dir = scratch("split");
    let path = dir.join("split.json");
    std::fs::write(&path, r#"{"num_nodes": 4, "edges": [{"u": 0, "v": 1, "cost": 1}, {"u": 2, "v": 3, "cost": 1}], "starts": [0], "goals": [3]}"#)
        .unwrap();
    let output = hpr(&["solve", path.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(stderr(&output).contains("split.json") && stderr(&output).contains("goals[0]"), "{}", stderr(&output));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_problem_the_solver_cannot_solve_exits_with_1() {
    let default = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/default.toml");
    let output = hpr(&["solve", default.to_str().unwrap(), "--solver", "jsg", "--max-states", "1000"]);
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(stderr(&output).contains("limit of 1000 joint states"), "{}", stderr(&output));
    assert!(stderr(&output).contains("--solver auto") && stderr(&output).contains("rhoca"), "{}", stderr(&output));
}

#[test]
fn solve_defaults_to_auto_which_answers_the_project_s_own_scenarios_and_says_how() {
    let scenarios = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    for file in ["default.toml", "three-types.toml", "support-pays.toml"] {
        let path = scenarios.join(file);
        let output = hpr(&["solve", path.to_str().unwrap(), "--json"]);
        assert!(output.status.success(), "{file}: {}", stderr(&output));
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        assert_eq!(report["requested"], "auto");
        let n_robots = report["robots"].as_array().unwrap().len();
        let solver = report["solver"].as_str().unwrap();
        let (cost, lower_bound) = (report["cost"].as_f64().unwrap(), report["lower_bound"].as_f64().unwrap());
        if n_robots > 3 {
            assert!(["ces", "rhoca", "exact"].contains(&solver), "{file}: {solver}");
            assert!(report["jsg_skipped"].as_str().unwrap().contains("at most 3 robots"));
            // At least as good as the better of the two, and optimal where the exact search says so.
            for other in ["ces", "rhoca", "exact"] {
                let alone = hpr(&["solve", path.to_str().unwrap(), "--solver", other, "--json"]);
                let alone: serde_json::Value = serde_json::from_slice(&alone.stdout).unwrap();
                assert!(cost <= alone["cost"].as_f64().unwrap(), "{file}: auto worse than {other}");
                if other == "exact" {
                    assert_eq!(report["optimal"], true, "{file}: the exact search finishes on these");
                    assert_eq!(report["cost"], alone["cost"], "{file}");
                }
            }
        } else {
            assert_eq!((solver, report["optimal"].as_bool()), ("jsg", Some(true)), "{file}");
        }
        assert!(lower_bound <= cost, "{file}: bound {lower_bound} above the cost {cost}");
        if report["optimal"] == true {
            assert_eq!(lower_bound, cost, "{file}");
        }
        let text = hpr(&["solve", path.to_str().unwrap()]);
        let text = String::from_utf8_lossy(&text.stdout);
        assert!(text.contains("chosen by auto") && text.contains("optimal"), "{text}");
    }
}

#[test]
fn unknown_json_fields_are_ignored() {
    let dir = scratch("unknown");
    let path = dir.join("extra.json");
    std::fs::write(
        &path,
        r#"{"num_nodes": 3, "edges": [{"u": 0, "v": 1, "cost": 10, "support": [0, 2], "colour": "red"}, {"u": 1, "v": 2, "cost": 10}], "starts": [0, 0], "goals": [2, 2], "comment": "hi", "expected": {"optimal_cost": 30}}"#,
    )
    .unwrap();
    let output = hpr(&["solve", path.to_str().unwrap(), "--json"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(report["cost"].as_f64(), Some(30.0));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn generate_is_byte_for_byte_reproducible_and_loads() {
    let dir = scratch("generate");
    let a = hpr(&["generate", "--seed", "11", "--types", "3"]);
    let b = hpr(&["generate", "--seed", "11", "--types", "3"]);
    let c = hpr(&["generate", "--seed", "12", "--types", "3"]);
    assert!(a.status.success());
    assert_eq!(a.stdout, b.stdout);
    assert_ne!(a.stdout, c.stdout);
    let file = dir.join("g.toml");
    assert!(hpr(&["generate", "--seed", "11", "--types", "3", "-o", file.to_str().unwrap()]).status.success());
    assert_eq!(std::fs::read(&file).unwrap(), a.stdout);
    assert!(hpr(&["solve", file.to_str().unwrap(), "--solver", "rhoca"]).status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_in_process_writes_summary_and_events_and_prints_a_summary() {
    let dir = scratch("run");
    let output = hpr(&["run", "--in-process", "--out", dir.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let printed = String::from_utf8_lossy(&output.stdout);
    for word in ["total cost", "robots home", "steps", "supports", "messages"] {
        assert!(printed.contains(word), "{printed}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "total_cost",
        "robots_at_goal",
        "n_robots",
        "steps",
        "algo",
        "seed",
        "robots",
        "messages",
        "violations",
        "timing",
    ] {
        assert!(!summary[key].is_null(), "summary.json lacks {key}");
    }
    for key in ["id", "type", "start", "goal", "reached", "cost", "path", "supports_given", "supports_received"] {
        assert!(!summary["robots"][0][key].is_null(), "robot lacks {key}");
    }
    for key in ["sent", "delivered", "dropped", "bytes"] {
        assert!(summary["messages"][key].is_u64(), "messages lack {key}");
    }
    for key in ["planning_ms", "wall_ms"] {
        assert!(summary["timing"][key].is_number());
    }
    let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
    assert_eq!(events.lines().count() as u64, summary["steps"].as_u64().unwrap());
    let first: serde_json::Value = serde_json::from_str(events.lines().next().unwrap()).unwrap();
    for key in ["positions", "actions", "costs", "supports", "groups", "messages"] {
        assert!(!first[key].is_null(), "events lack {key}");
    }
    assert!(dir.join("scenario.toml").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn io_failures_exit_with_3_naming_the_path_and_the_cause() {
    // 1 is the answer "unsolvable"; a folder or file that cannot be written is a failure (3).
    let cases: [&[&str]; 3] = [
        &["run", "--in-process", "-q", "--out", "/proc/hpr-cannot-write-here"],
        &["generate", "--nodes", "10", "--robots", "2", "-o", "/proc/hpr-cannot-write-here.toml"],
        &["experiment", "--out", "/proc/hpr-cannot-write-here"],
    ];
    for args in cases {
        let output = hpr(args);
        assert_eq!(output.status.code(), Some(3), "{args:?}: {}", stderr(&output));
        let err = stderr(&output);
        assert!(err.contains("/proc/hpr-cannot-write-here"), "{args:?}: {err}");
        // The source error is kept, not just the path.
        assert!(err.contains("No such file") || err.contains("ermission") || err.contains("denied"), "{args:?}: {err}");
    }
}

#[test]
fn an_out_folder_holding_a_run_is_refused_unless_forced() {
    let dir = scratch("reuse");
    let out = dir.join("run");
    let first = hpr(&["run", "--in-process", "-q", "--out", out.to_str().unwrap()]);
    assert!(first.status.success(), "{}", stderr(&first));
    std::fs::write(out.join("agent-9.log"), "from an earlier run").unwrap();
    let again = hpr(&["run", "--in-process", "-q", "--out", out.to_str().unwrap()]);
    assert_eq!(again.status.code(), Some(2), "{}", stderr(&again));
    assert!(stderr(&again).contains("--force"), "{}", stderr(&again));
    let forced = hpr(&["run", "--in-process", "-q", "--force", "--out", out.to_str().unwrap()]);
    assert!(forced.status.success(), "{}", stderr(&forced));
    assert!(!out.join("agent-9.log").exists(), "--force keeps nothing of the earlier run");
    // A folder that is not a run is never cleared.
    let other = dir.join("notes");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("thesis.tex"), "precious").unwrap();
    let refused = hpr(&["run", "--in-process", "-q", "--force", "--out", other.to_str().unwrap()]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(other.join("thesis.tex").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--force` removes a run's files and nothing else: a folder that holds a run's file and
/// files of the user's is refused, naming them, and keeps every one of them; the current
/// folder likewise.
#[test]
fn force_never_removes_files_a_run_did_not_write() {
    let dir = scratch("force-mixed");
    let out = dir.join("project");
    std::fs::create_dir_all(out.join("data")).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    std::fs::write(out.join("data").join("important.csv"), "1,2").unwrap();
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    let refused = hpr(&["run", "--in-process", "-q", "--force", "--out", out.to_str().unwrap()]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    let said = stderr(&refused);
    assert!(said.contains("data/") && said.contains("notes.txt") && !said.contains("summary.json"), "{said}");
    assert!(out.join("notes.txt").exists() && out.join("data").join("important.csv").exists());
    assert!(out.join("summary.json").exists(), "a refused --force removed the run's file too");
    // `--out .` in that folder: refused the same way, nothing removed.
    let here = std::process::Command::new(env!("CARGO_BIN_EXE_hpr"))
        .args(["run", "--in-process", "-q", "--force", "--out", "."])
        .current_dir(&out)
        .output()
        .unwrap();
    assert_eq!(here.status.code(), Some(2), "{}", stderr(&here));
    assert!(out.join("notes.txt").exists() && out.join("data").join("important.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_step_timeout_too_short_for_heartbeats_is_refused() {
    let dir = scratch("short-timeout");
    let out = dir.join("run");
    let output = hpr(&["run", "-q", "--step-timeout-ms", "10", "--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", stderr(&output));
    assert!(stderr(&output).contains("--step-timeout-ms 10"), "{}", stderr(&output));
    assert!(!out.exists(), "a refused run made its folder");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run in which every robot failed computed nothing: it exits 3, and the terminal says why
/// (the first reasons), not only how many violations there were.
#[test]
fn a_run_whose_every_robot_failed_exits_3_and_says_why() {
    let dir = scratch("all-failed");
    let out = dir.join("run");
    let output =
        hpr(&["run", "--in-process", "--agent-cmd", "no-such-agent-program-here", "--out", out.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    let said = String::from_utf8_lossy(&output.stdout);
    assert!(said.contains("robots home  0/7 (0%), 7 failed"), "{said}");
    assert!(said.contains("robot 0 at step 0: agent fault: \"no-such-agent-program-here\""), "{said}");
    assert!(said.contains("the shell found no such command: is it on the PATH?"), "{said}");
    assert!(said.contains("... 4 more in summary.json"), "{said}");
    assert!(stderr(&output).contains("every robot failed: robot 0:"), "{}", stderr(&output));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["end_reason"], "all_failed");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A run in which some robots got home and the others failed is not "all failed": it ends
/// `some_failed` and exits 0 (the summary has the rest).
#[test]
fn a_run_with_robots_home_and_the_rest_failed_ends_some_failed() {
    let dir = scratch("some-failed");
    let out = dir.join("run");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/support-pays.toml");
    let args = ["run", scenario.to_str().unwrap(), "--in-process", "--algo", "naive", "--agent-cmd", "1=false"];
    let output = hpr(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert!(output.status.success(), "{}", stderr(&output));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!((summary["robots_at_goal"].as_u64(), summary["end_reason"].as_str()), (Some(1), Some("some_failed")));
    let said = String::from_utf8_lossy(&output.stdout);
    assert!(said.contains("robots home  1/2 (50%), 1 failed") && said.contains("robot 1 at step 0:"), "{said}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `hpr` in an agent command is the running binary, also where no `hpr` is on the PATH (as
/// under `cargo run`).
#[test]
fn hpr_in_an_agent_command_is_the_running_binary() {
    let dir = scratch("hpr-on-path");
    let out = dir.join("run");
    let output = Command::new(HPR)
        .args(["run", "--in-process", "--agent-cmd", "hpr agent-json", "--out", out.to_str().unwrap()])
        .env("PATH", "/usr/bin:/bin")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(String::from_utf8_lossy(&output.stdout).contains("robots home  7/7"), "{}", stderr(&output));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A robot's program never sees the run's join token (nor the agent's secret), whatever the
/// environment of `hpr` holds.
#[test]
fn an_agent_program_does_not_get_the_join_token() {
    let dir = scratch("no-token");
    let out = dir.join("run");
    let program = "sh -c 'echo token=${HPR_JOIN_TOKEN-unset} >&2; exec hpr agent-json'";
    let output = Command::new(HPR)
        .args(["run", "--in-process", "-q", "--agent-cmd", program, "--out", out.to_str().unwrap()])
        .env("HPR_JOIN_TOKEN", "0123456789abcdef")
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", stderr(&output));
    let log = std::fs::read_to_string(out.join("agent-0.log")).unwrap();
    assert!(log.contains("token=unset"), "{log}");
    assert!(!log.contains("0123456789abcdef"), "{log}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn generate_to_a_file_says_what_it_wrote() {
    let dir = scratch("generate-says");
    let file = dir.join("g.toml");
    let output = hpr(&["generate", "--types", "3", "--seed", "7", "-o", file.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    let said = String::from_utf8_lossy(&output.stdout);
    assert!(said.starts_with(&format!("wrote {}: ", file.display())), "{said}");
    assert!(said.contains("20 nodes") && said.contains("7 robots of 3 types, seed 7"), "{said}");
    assert!(file.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--maps auto` leaving a big run's maps out says so on the terminal (and the replay's title
/// says so too: viz's tests).
#[test]
fn maps_left_out_by_auto_are_said_on_the_terminal() {
    let dir = scratch("maps-auto");
    let scenario = dir.join("big.toml");
    // 3600 nodes and about 7000 edges times 1000 robots passes auto's ten million; one step is
    // enough to see what the run says.
    let output = hpr(&[
        "generate",
        "--family",
        "grid",
        "--grid-rows",
        "60",
        "--grid-cols",
        "60",
        "--robots",
        "1000",
        "--step-limit",
        "1",
        "-o",
        scenario.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let out = dir.join("run");
    let output =
        hpr(&["run", scenario.to_str().unwrap(), "--in-process", "--algo", "naive", "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(stderr(&output).contains("partial maps will not be recorded: 1000 robots x"), "{}", stderr(&output));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["maps_recorded"], false);
    let _ = std::fs::remove_dir_all(&dir);
}
