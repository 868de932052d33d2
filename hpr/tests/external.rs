//! External agents (`--agent-cmd`) that go wrong, as a user meets them: a program that exits,
//! hangs, writes what is not JSON, speaks another protocol version, or answers out of turn.
//! Each fails its robot (or has its answer rejected) with the reason in `violations`, the other
//! robots finish, and no process is left behind, in one process and as processes. The programs
//! are shell one-liners, so these tests need no interpreter.

use std::path::{Path, PathBuf};

mod common;
use common::{hpr, outcome, summary, text};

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
    let version = protocol::PROTOCOL_VERSION;
    let program = format!(
        r#"sh -c 'read line; echo "{{\"Ready\":{{\"version\":{version},\"robot\":1}}}}"; sleep 1000.25' hang-marker"#
    );
    robot_1_fails("hangs", &program, "no answer to Act (step 0) within 600 ms", true, "hang-marker");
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
    robot_1_fails(
        "wrong-kind",
        &program,
        "expected Action for step 0, got Action for step 99",
        false,
        "wrongkind-marker",
    );
}

/// A program for robot 1 of an `hpr` run that never moves and, with `SEND` in its environment,
/// sends in the first exchange round of every step a `Sensed` of `ids` ids, far more than the
/// map has nodes; without it, it sends nothing. A shell script: no interpreter needed.
fn sensed_flooder(dir: &Path, ids: u32) -> PathBuf {
    let script = dir.join("flood.sh");
    let version = protocol::PROTOCOL_VERSION;
    let last = ids - 1;
    let program = format!(
        r#"ids=$(seq -s, 0 {last})
while IFS= read -r line; do
  case "$line" in
    '{{"Setup"'*) echo '{{"Ready":{{"version":{version},"robot":1}}}}' ;;
    '{{"Round"'*)
      set -- $(printf '%s\n' "$line" | head -c 200 | sed -n 's/^{{"Round":{{"step":\([0-9]*\),"phase":"\([A-Za-z]*\)","round":\([0-9]*\),.*/\1 \2 \3/p')
      if [ -n "$SEND" ] && [ "$2" = Exchange ] && [ "$3" = 0 ]; then
        echo "{{\"Outbox\":{{\"step\":$1,\"round\":$3,\"radio\":[{{\"to\":[],\"body\":{{\"Sensed\":{{\"relative\":false,\"ids\":[$ids]}}}}}}]}}}}"
      else
        echo "{{\"Outbox\":{{\"step\":$1,\"round\":$3,\"radio\":[]}}}}"
      fi ;;
    '{{"Act"'*)
      step=$(printf '%s\n' "$line" | sed -n 's/^{{"Act":{{"step":\([0-9]*\)}}}}.*/\1/p')
      echo "{{\"Action\":{{\"step\":$step,\"action\":{{\"move_to\":null,\"supports\":null}}}}}}" ;;
    '"Finish"'*) echo '{{"Done":{{}}}}'; exit 0 ;;
  esac
done
"#
    );
    std::fs::write(&script, program).unwrap();
    script
}

/// A `Sensed` of 300,000 ids on a map of 12 nodes is longer than anything it can mean: the
/// world drops it, a bad message and a violation of its robot, and the run goes on. Its robot
/// stays in the run (it never moves) and the others get home exactly as beside a robot that
/// says nothing, in one process and as processes.
#[test]
fn a_sensed_list_longer_than_the_map_is_dropped_and_the_others_are_unaffected() {
    let dir = scratch("sensed-flood");
    let scenario = scenario(&dir);
    let script = sensed_flooder(&dir, 300_000);
    for in_process in [true, false] {
        let run = |name: &str, env: &str| {
            let run = dir.join(format!("{name}-{in_process}"));
            let cmd = format!("1={env}sh {} sensed-flood-marker", script.display());
            let mut args = vec!["run", &scenario, "--algo", "hpr", "--agent-cmd", &cmd, "--step-timeout-ms", "5000"];
            args.extend(["--out", run.to_str().unwrap(), "-q"]);
            if in_process {
                args.push("--in-process");
            }
            let out = hpr(&args);
            assert!(out.status.success(), "{name} (in-process {in_process}): {}", text(&out));
            summary(&run)
        };
        let quiet = run("quiet", "");
        let flooded = run("flooded", "env SEND=1 ");
        let robots = flooded["robots"].as_array().unwrap();
        assert_eq!(robots[1]["failed"], false, "in-process {in_process}: {flooded}");
        for (i, robot) in robots.iter().enumerate().filter(|(i, _)| *i != 1) {
            assert_eq!(robot["reached"], true, "robot {i} must get home: {flooded}");
            for field in ["path", "cost", "supports_given", "supports_received", "bad_messages"] {
                assert_eq!(robot[field], quiet["robots"][i][field], "robot {i}'s {field} (in-process {in_process})");
            }
        }
        let violations = flooded["violations"].as_array().unwrap();
        let says = "radio message dropped: a Sensed of 300000 ids, more than the map's 12 nodes";
        assert!(
            violations.iter().any(|v| v["robot"] == 1 && v["what"] == says),
            "in-process {in_process}: no violation of robot 1 saying {says:?}: {violations:?}"
        );
        assert!(violations.iter().all(|v| v["robot"] == 1), "only robot 1 misbehaved: {violations:?}");
        let dropped = flooded["bad_messages"].as_u64().unwrap();
        assert!(dropped >= 1 && dropped as usize == violations.len(), "one a step: {flooded}");
        assert!(quiet["violations"].as_array().unwrap().is_empty(), "{quiet}");
        let left = processes_with("sensed-flood-marker");
        assert!(left.is_empty(), "in-process {in_process}: left running: {left:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A line longer than anything an answer can mean in the run (here 60 MiB on a map of 12
/// nodes) is read no further than the run's limit, and fails its robot alone.
#[test]
fn a_line_longer_than_the_run_can_mean_fails_its_robot_alone() {
    let version = protocol::PROTOCOL_VERSION;
    let program = format!(
        r#"sh -c 'read line; echo "{{\"Ready\":{{\"version\":{version},\"robot\":1}}}}"; head -c 62914560 /dev/zero | tr "\0" 7; sleep 1000.125' longline-marker"#
    );
    robot_1_fails("long-line", &program, "the most an answer can mean in this run", true, "longline-marker");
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

/// `hpr agent-json` is the built-in agent behind the JSON lines: driving every robot with it
/// through the bridge gives the built-in run's bytes, for every built-in algorithm, in one
/// process and as processes. So nothing a built-in agent needs is lost on the way.
#[test]
fn the_built_in_agent_behind_the_bridge_gives_the_built_in_results() {
    let dir = scratch("json-identity");
    let generated = dir.join("generated.toml");
    let out = hpr(&[
        "generate",
        "--seed",
        "11",
        "--robots",
        "6",
        "--nodes",
        "24",
        "--types",
        "3",
        "-o",
        generated.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let bridge = format!("{} agent-json", common::HPR);
    for scenario in [None, Some(generated.to_str().unwrap())] {
        for algo in ["naive", "no-c3", "eps", "hpr", "hpr-stay", "hpr-plus", "oracle"] {
            let run = |name: &str, extra: &[&str]| {
                let folder = dir.join(format!("{name}-{algo}-{}", scenario.is_some()));
                let mut args = vec!["run"];
                args.extend(scenario);
                args.extend(["--algo", algo, "--out", folder.to_str().unwrap(), "-q"]);
                args.extend(extra);
                let out = hpr(&args);
                assert!(out.status.success(), "{name} {algo}: {}", text(&out));
                outcome(&folder)
            };
            let built_in = run("built-in", &["--in-process"]);
            assert_eq!(run("bridged", &["--in-process", "--agent-cmd", &bridge]), built_in, "{algo} in one process");
            if algo == "hpr" || scenario.is_none() {
                assert_eq!(run("bridged-processes", &["--agent-cmd", &bridge]), built_in, "{algo} as processes");
            }
            // A mixed team: every other robot through the bridge.
            assert_eq!(
                run("mixed", &["--in-process", "--agent-cmd", &format!("1,3={bridge}")]),
                built_in,
                "{algo} mixed"
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// docs/agent-protocol.md walks through these lines: a run still gives exactly them.
#[test]
fn the_documented_transcript_is_what_a_run_gives() {
    let dir = scratch("transcript");
    let (input, output) = (dir.join("in.jsonl"), dir.join("out.jsonl"));
    let cmd = format!("1=sh -c 'tee {} | {} agent-json | tee {}'", input.display(), common::HPR, output.display());
    let run = dir.join("run");
    let out = hpr(&["run", "--in-process", "--agent-cmd", &cmd, "--out", run.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", text(&out));
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/agent-protocol");
    for (got, committed) in [(&input, "robot-1.in.jsonl"), (&output, "robot-1.out.jsonl")] {
        let got = std::fs::read_to_string(got).unwrap();
        let want = std::fs::read_to_string(docs.join(committed)).unwrap();
        // planning_us is wall clock; everything else must be the same.
        let strip = |t: &str| {
            t.lines().map(|l| if l.starts_with("{\"Done\"") { "Done" } else { l }).collect::<Vec<_>>().join("\n")
        };
        assert_eq!(strip(&got), strip(&want), "docs/agent-protocol/{committed} is out of date");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A sweep whose algorithm is a program: `{ name, agent_cmd, like }` in `algos`. Its rows carry
/// its name and, since the program here is the built-in agent, the built-in algorithm's costs.
#[test]
fn a_sweep_runs_an_external_algorithm_beside_built_in_ones() {
    let dir = scratch("sweep");
    let config = dir.join("mine.toml");
    std::fs::write(
        &config,
        format!(
            "name = \"mine\"\nalgos = [\"hpr\", {{ name = \"bridged\", agent_cmd = \"{} agent-json --algo hpr\" }}, \
             {{ name = \"bridged-naive\", agent_cmd = \"{} agent-json --algo naive\", like = \"naive\" }}, \"naive\"]\n\
             graphs = 2\n[scenario]\nn_nodes = 12\nn_robots = 3\n",
            common::HPR,
            common::HPR
        ),
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = hpr(&["experiment", config.to_str().unwrap(), "--out", out_dir.to_str().unwrap(), "--jobs", "2"]);
    assert!(out.status.success(), "{}", text(&out));
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(out_dir.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let cost = |algo: &str, seed: u64| {
        rows.iter().find(|r| r["algo"] == algo && r["seed"] == seed).unwrap_or_else(|| panic!("no {algo} row")).clone()
            ["total_cost"]
            .clone()
    };
    for seed in [1, 2] {
        assert_eq!(cost("bridged", seed), cost("hpr", seed), "seed {seed}");
        assert_eq!(cost("bridged-naive", seed), cost("naive", seed), "seed {seed}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_external_algorithm_entries_name_the_line_and_the_field() {
    let dir = scratch("bad-entries");
    for (entry, says) in [
        ("{ name = \"x\" }", "agent_cmd is missing"),
        ("{ name = \"x\", agent_cmd = \"a\", like = \"nope\" }", "like: unknown algorithm \"nope\""),
        ("{ name = \"x\", agent_cmd = \"a\", like = \"oracle\" }", "central algorithm"),
        ("{ name = \"x y\", agent_cmd = \"a\" }", "only letters, digits"),
        ("{ name = \"x\", agent_cmd = \"a\", colour = 1 }", "unknown key \"colour\""),
        ("3", "a name or a table"),
    ] {
        let config = dir.join("bad.toml");
        std::fs::write(&config, format!("graphs = 1\nalgos = [\n  {entry},\n]\n")).unwrap();
        let out = hpr(&["experiment", config.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{entry}: {}", text(&out));
        assert!(text(&out).contains("bad.toml:3: algos:") && text(&out).contains(says), "{entry}: {}", text(&out));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Robot 2 moves for two steps, then its program fails: the robot stops where it is, with the
/// reason in `violations`, and the others finish; nothing is left running.
#[test]
fn a_program_that_fails_mid_run_fails_its_robot_there_and_the_others_finish() {
    if !common::python3() {
        eprintln!("skipped: python3 not found (the mid-run fault agents are Python)");
        return;
    }
    let dir = scratch("mid-run");
    let script = dir.join("fail_later.py");
    std::fs::write(&script, common::PROXY_AGENT).unwrap();
    let scenario = common::long_walk(&dir);
    let reference = dir.join("reference");
    let out = hpr(&[
        "run",
        scenario.to_str().unwrap(),
        "--in-process",
        "--algo",
        "naive",
        "--out",
        reference.to_str().unwrap(),
        "-q",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let reference = summary(&reference);
    let path_2: Vec<u64> =
        reference["robots"][2]["path"].as_array().unwrap().iter().map(|n| n.as_u64().unwrap()).collect();
    assert!(path_2.len() > 4 && path_2[1] != path_2[2], "robot 2 must move in steps 0 and 1: {path_2:?}");
    for (mode, says) in
        [("exit", "exit status: 5"), ("hang", "no answer to Act (step 2)"), ("garbage", "is not a message")]
    {
        for in_process in [true, false] {
            let run = dir.join(format!("{mode}-{in_process}"));
            let cmd = format!("2=python3 {} {} {mode} 2", script.display(), common::HPR);
            let mut args = vec!["run", scenario.to_str().unwrap(), "--algo", "naive", "--agent-cmd", &cmd];
            args.extend(["--step-timeout-ms", "800", "--out", run.to_str().unwrap(), "-q"]);
            if in_process {
                args.push("--in-process");
            }
            let out = hpr(&args);
            assert!(out.status.success(), "{mode}: {}", text(&out));
            let s = summary(&run);
            let robot = &s["robots"][2];
            assert_eq!(robot["failed"], true, "{mode} (in-process {in_process}): {s}");
            let path: Vec<u64> = robot["path"].as_array().unwrap().iter().map(|n| n.as_u64().unwrap()).collect();
            assert_eq!(&path[..3], &path_2[..3], "{mode}: robot 2 moved as the built-in one for two steps");
            assert!(path[2..].iter().all(|&n| n == path_2[2]), "{mode}: then it stays: {path:?}");
            let violations = s["violations"].as_array().unwrap();
            assert!(
                violations
                    .iter()
                    .any(|v| v["robot"] == 2 && v["step"] == 2 && v["what"].as_str().unwrap().contains(says)),
                "{mode} (in-process {in_process}): {violations:?}"
            );
            for i in [0, 1, 3] {
                assert_eq!(s["robots"][i]["reached"], true, "{mode}: robot {i}: {s}");
                assert_eq!(s["robots"][i]["cost"], reference["robots"][i]["cost"], "{mode}: robot {i} is not affected");
            }
            let left = processes_with(script.to_str().unwrap());
            assert!(left.is_empty(), "{mode} (in-process {in_process}): left running: {left:?}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `examples/rust/share_only.rs`: an algorithm added in one file. Its binary is all of hpr with
/// `share-only` in the registry: the help lists it, and it runs in one process and as
/// processes (its agent processes are the example binary too) with the same bytes: robots
/// talk and share maps as in `hpr` but never plan jointly.
#[test]
fn an_algorithm_added_in_one_file_runs_everywhere_the_built_in_ones_do() {
    let example = Path::new(common::HPR).parent().unwrap().join("examples/share_only");
    assert!(
        example.exists(),
        "{} is missing: `cargo test --workspace` builds examples; alone, run \
         `cargo build --release -p hpr --example share_only` first",
        example.display()
    );
    let example = example.to_str().unwrap();
    let help = std::process::Command::new(example).args(["run", "--help"]).output().unwrap();
    assert!(text(&help).contains("share-only: example: maps shared"), "{}", text(&help));
    let dir = scratch("share-only");
    let scenario = dir.join("scenario.toml");
    let out = hpr(&[
        "generate",
        "--seed",
        "4",
        "--robots",
        "5",
        "--nodes",
        "25",
        "--edge-prob",
        "0.2",
        "-o",
        scenario.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let run = |name: &str, bin: &str, algo: &str, in_process: bool| {
        let folder = dir.join(name);
        let mut args = vec!["run", scenario.to_str().unwrap(), "--algo", algo, "--out", folder.to_str().unwrap(), "-q"];
        if in_process {
            args.push("--in-process");
        }
        let out = std::process::Command::new(bin).args(&args).env("CI", "1").output().unwrap();
        assert!(out.status.success(), "{name}: {}", text(&out));
        folder
    };
    let one = run("one", example, "share-only", true);
    let many = run("many", example, "share-only", false);
    assert_eq!(outcome(&one), outcome(&many));
    let s = summary(&one);
    assert_eq!(s["algo"], "share-only");
    assert!(s["messages"]["sent"].as_u64().unwrap() > 0, "share-only robots talk: {s}");
    assert_eq!(s["supports"], 0, "no joint plans, so no supports");
    // No joint step ever comes: group members fall back to Alg. 1 (each counts it).
    for robot in s["robots"].as_array().unwrap() {
        assert!(robot["fallbacks"].as_u64().unwrap() > 0, "every robot was in a group and fell back: {s}");
    }
    // Shared maps: bigger than what naive robots (who never talk) end with.
    let naive = summary(&run("naive", common::HPR, "naive", true));
    let map_sum = |s: &serde_json::Value| {
        s["robots"].as_array().unwrap().iter().map(|r| r["map_nodes"].as_u64().unwrap()).sum::<u64>()
    };
    assert!(map_sum(&s) > map_sum(&naive), "maps: share-only {} vs naive {}", map_sum(&s), map_sum(&naive));
    // The plain hpr binary does not know it, and says which it knows.
    let out = hpr(&["run", scenario.to_str().unwrap(), "--algo", "share-only", "--in-process"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out).contains("hpr-plus"), "{}", text(&out));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What a program writes on stderr is in its robot's log, in one process and as processes,
/// and `hpr logs --agent` shows it.
#[test]
fn a_program_s_stderr_goes_to_its_robot_s_log() {
    let dir = scratch("stderr");
    let scenario = scenario(&dir);
    let program = format!("1=sh -c 'echo robot $HPR_ROBOT says hi >&2; exec {} agent-json'", common::HPR);
    for in_process in [true, false] {
        let run = dir.join(format!("run-{in_process}"));
        let mut args = vec!["run", &scenario, "--agent-cmd", &program, "--out", run.to_str().unwrap(), "-q"];
        if in_process {
            args.push("--in-process");
        }
        let out = hpr(&args);
        assert!(out.status.success(), "{}", text(&out));
        let log = std::fs::read_to_string(run.join("agent-1.log")).unwrap();
        assert!(log.contains("robot 1 says hi"), "in-process {in_process}: {log}");
        let logs = hpr(&["logs", run.to_str().unwrap(), "--agent", "1"]);
        assert!(text(&logs).contains("robot 1 says hi"), "{}", text(&logs));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The help of `run` and `experiment` lists every registered algorithm and solver with its
/// line.
#[test]
fn the_help_lists_the_registries() {
    let run = text(&hpr(&["run", "--help"]));
    let experiment = text(&hpr(&["experiment", "--help"]));
    for (name, line) in [
        ("naive", "no communication"),
        ("hpr", "the paper's Alg. 1-3: handshake"),
        ("hpr-stay", "hpr with finished robots staying"),
        ("hpr-plus", "this project's algorithm"),
        ("oracle", "full knowledge"),
        ("rhoca", "receding-horizon"),
        ("jsg", "A* over the joint state graph"),
        ("exact", "A* over serial plans"),
    ] {
        for (which, help) in [("run", &run), ("experiment", &experiment)] {
            assert!(help.lines().any(|l| l.contains(name) && l.contains(line)), "{which} --help lacks {name}: {help}");
        }
    }
    assert!(experiment.contains("agent_cmd"), "{experiment}");
}

/// A program that floods its stderr, with one endless line and with a great many lines, costs
/// its robot's log at most a bounded size and works on: the long line is cut with a note, the
/// flood is dropped past the cap with one note, and every robot gets home, in one process and
/// as processes.
#[test]
fn a_program_flooding_its_stderr_fills_a_bounded_log() {
    let dir = scratch("stderr-flood");
    let scenario = scenario(&dir);
    // 20 MB without a newline, then 20 MB of short lines, then the built-in agent's answers.
    let program = "1=sh -c 'head -c 20000000 /dev/zero | tr \"\\000\" x >&2; echo >&2; \
                   yes flood | head -c 20000000 >&2; exec hpr agent-json' flood-marker";
    for in_process in [true, false] {
        let run = dir.join(if in_process { "one" } else { "procs" });
        let mut args = vec!["run", scenario.as_str(), "-q", "--agent-cmd", program, "--out", run.to_str().unwrap()];
        if in_process {
            args.push("--in-process");
        }
        args.extend(["--step-timeout-ms", "30000"]);
        let out = hpr(&args);
        assert!(out.status.success(), "{}", text(&out));
        let s = summary(&run);
        assert_eq!(s["robots_at_goal"], s["n_robots"], "in process: {in_process}: {s}");
        let log = std::fs::read_to_string(run.join("agent-1.log")).unwrap();
        assert!(log.len() < 10 << 20, "in process: {in_process}: agent-1.log has {} bytes", log.len());
        assert!(log.contains("more bytes of this line cut"), "the long line was not cut");
        assert!(log.contains("dropped from here on"), "the flood was not capped");
    }
    assert!(processes_with("flood-marker").is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
