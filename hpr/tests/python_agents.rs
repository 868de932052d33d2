//! The example Python agents of `examples/agents/python`, driven by `hpr run --agent-cmd`:
//!
//! - `naive_agent.py` is Alg. 1 with the built-in agent's rules and tie-breaks: a team of them
//!   gives byte for byte the run of `--algo naive` (summary without `timing`, events), in one
//!   process and as processes;
//! - `talking_agent.py` speaks the built-in exchange: in a team with built-in agents it changes
//!   nothing where it never leads, it supports and is supported, built-in agents follow its
//!   simple leader's joint steps, and nothing a peer says crashes it;
//! - `minimal_agent.py`, the tutorial's agent, brings every robot home.
//!
//! Every test needs `python3`; without it a test says "skipped: python3 not found" and passes.
//! Each test works in its own scratch folder (removed when it passes) and checks that no
//! program it started is left running.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{deterministic_part, hpr, summary, text};

fn python_found() -> bool {
    let found = Command::new("python3")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !found {
        eprintln!("skipped: python3 not found");
    }
    found
}

/// The absolute path of an example agent.
fn agent(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/agents/python").join(name);
    path.canonicalize().unwrap_or_else(|e| panic!("{}: {e}", path.display())).display().to_string()
}

/// A test's folder: removed when the test passes (kept for a look when it fails). Every
/// program a test starts names its folder on its command line, so that what is left of them
/// can be found.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Scratch {
        Scratch(common::scratch("python", name))
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// The command that runs an example agent, marked with this folder (the agents ignore
    /// arguments they do not know).
    fn command(&self, agent_file: &str, args: &str) -> String {
        format!("python3 {} {args} --marker {}", agent(agent_file), self.0.display())
    }

    /// Waits (up to ten seconds) until no process mentioning this folder is left, and says
    /// which are.
    fn assert_nothing_left(&self) {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let left = processes_mentioning(&self.0);
            if left.is_empty() {
                return;
            }
            assert!(Instant::now() < deadline, "left running: {left:?}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Live processes (not zombies) whose command line mentions `dir`.
fn processes_mentioning(dir: &Path) -> Vec<String> {
    let needle = dir.display().to_string();
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !name.bytes().all(|b| b.is_ascii_digit()) || name == std::process::id().to_string() {
            continue;
        }
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        let zombie = std::fs::read_to_string(entry.path().join("stat"))
            .map(|s| s.rsplit_once(')').is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')))
            .unwrap_or(true);
        if cmdline.contains(&needle) && !zombie {
            found.push(format!("{name}: {cmdline}"));
        }
    }
    found
}

/// `hpr generate ARGS` into a file of the scratch folder.
fn generate(scratch: &Scratch, name: &str, args: &[&str]) -> String {
    let path = scratch.path(&format!("{name}.toml"));
    let mut all = vec!["generate"];
    all.extend_from_slice(args);
    all.extend(["-o", path.to_str().unwrap()]);
    let out = hpr(&all);
    assert!(out.status.success(), "generate {args:?}: {}", text(&out));
    path.display().to_string()
}

/// A 5 x 5 grid, spacing 0.25 (exact in binary), every edge the same cost: shortest paths and
/// candidate scores tie everywhere, so only the exact tie-breaks give the built-in bytes.
fn grid(scratch: &Scratch, name: &str, sensing_factor: f64) -> String {
    let n = 5;
    let mut text = format!("format = 1\nname = \"{name}\"\nside = 1.0\nnodes = [\n");
    for j in 0..n {
        for i in 0..n {
            text.push_str(&format!("  [{}, {}],\n", i as f64 * 0.25, j as f64 * 0.25));
        }
    }
    text.push_str("]\nedges = [\n");
    for j in 0..n {
        for i in 0..n {
            let k = j * n + i;
            if i + 1 < n {
                text.push_str(&format!("  {{ u = {k}, v = {} }},\n", k + 1));
            }
            if j + 1 < n {
                text.push_str(&format!("  {{ u = {k}, v = {} }},\n", k + n));
            }
        }
    }
    text.push_str("]\nrobots = [\n");
    for (start, goal) in [(0, 24), (24, 0), (4, 20), (12, 2)] {
        text.push_str(&format!("  {{ type = 0, start = {start}, goal = {goal} }},\n"));
    }
    text.push_str(&format!("]\n[params]\nsensing_factor = {sensing_factor}\ncomm_factor = 0.3\nstep_limit = 100\n"));
    let path = scratch.path(&format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// `hpr run SCENARIO ARGS --out <scratch>/<name> -q`, which must succeed; the run folder. The
/// step timeout is a minute: these tests are about what agents decide, not how fast (a loaded
/// machine starting dozens of interpreters at once can take seconds to answer `Setup`).
fn run(scratch: &Scratch, name: &str, scenario: &str, args: &[&str]) -> PathBuf {
    let dir = scratch.path(name);
    let mut all = vec!["run", scenario];
    all.extend_from_slice(args);
    all.extend(["--step-timeout-ms", "60000", "--out", dir.to_str().unwrap(), "-q"]);
    let out = hpr(&all);
    assert!(out.status.success(), "run {name} {args:?}: {}", text(&out));
    dir
}

fn events(run_dir: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(run_dir.join("events.jsonl")).unwrap();
    text.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// Asserts two runs are the same bytes, naming the first field or step that differs.
fn assert_same_run(built_in: &Path, external: &Path, what: &str) {
    let (a, a_events) = deterministic_part(built_in);
    let (b, b_events) = deterministic_part(external);
    if a != b {
        let robots = |s: &serde_json::Value| s["robots"].as_array().cloned().unwrap_or_default();
        for (ra, rb) in robots(&a).iter().zip(&robots(&b)) {
            assert_eq!(ra, rb, "{what}: robot {} differs", ra["id"]);
        }
        for key in a.as_object().unwrap().keys() {
            assert_eq!(a[key], b[key], "{what}: summary field {key} differs");
        }
        panic!("{what}: summaries differ");
    }
    for (i, (la, lb)) in a_events.lines().zip(b_events.lines()).enumerate() {
        assert_eq!(la, lb, "{what}: events of step {i} differ");
    }
    assert_eq!(a_events, b_events, "{what}: events differ");
}

/// Every robot of a run got home.
fn assert_all_home(run_dir: &Path, what: &str) -> serde_json::Value {
    let s = summary(run_dir);
    assert_eq!(s["robots_at_goal"], s["n_robots"], "{what}: not every robot got home: {s}");
    assert_eq!(s["end_reason"], "all_home", "{what}");
    assert_eq!(s["violations"].as_array().map(Vec::len), Some(0), "{what}: violations: {}", s["violations"]);
    s
}

/// The supports of a run: (step, receiver, supporter, [u, v], support node).
fn supports(run_dir: &Path) -> Vec<(u64, u64, u64, Vec<u64>, u64)> {
    let mut found = Vec::new();
    for event in events(run_dir) {
        for s in event["supports"].as_array().unwrap() {
            let edge = s["edge"].as_array().unwrap().iter().map(|n| n.as_u64().unwrap()).collect();
            let u = |key: &str| s[key].as_u64().unwrap();
            found.push((u("step"), u("receiver"), u("supporter"), edge, u("support_node")));
        }
    }
    found
}

// --------------------------------------------------------------------------------------------
// naive_agent.py

#[test]
fn a_team_of_python_naive_agents_gives_the_bytes_of_algo_naive() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("naive");
    let command = scratch.command("naive_agent.py", "");
    let mut scenarios: Vec<String> = [
        ("g1", "1", "3", "20", "1", &[][..]),
        ("g2", "2", "7", "20", "2", &[]),
        ("g5", "5", "7", "40", "3", &[]),
        ("g11", "11", "4", "15", "1", &[]),
        ("g13", "13", "7", "20", "3", &["--sensing-factor", "0.1"]),
        ("g17", "17", "6", "50", "2", &["--edge-prob", "0.1"]),
        ("g19", "19", "8", "80", "3", &["--edge-prob", "0.08", "--sensing-factor", "0.12"]),
    ]
    .iter()
    .map(|(name, seed, robots, nodes, types, extra)| {
        let mut args = vec!["--seed", seed, "--robots", robots, "--nodes", nodes, "--types", types];
        args.extend_from_slice(extra);
        generate(&scratch, name, &args)
    })
    .collect();
    // Ties everywhere: one-edge paths to neighbouring frontier nodes (sensing 0.2), and longer
    // paths with many equal-cost predecessors (sensing 0.55).
    scenarios.push(grid(&scratch, "grid-near", 0.2));
    scenarios.push(grid(&scratch, "grid-far", 0.55));
    let mut most_replans = 0;
    for (i, scenario) in scenarios.iter().enumerate() {
        let built_in = run(&scratch, &format!("built-in-{i}"), scenario, &["--in-process", "--algo", "naive"]);
        let python = run(
            &scratch,
            &format!("python-{i}"),
            scenario,
            &["--in-process", "--algo", "naive", "--agent-cmd", &command],
        );
        assert_same_run(&built_in, &python, scenario);
        let s = summary(&python);
        assert_eq!(s["robots_at_goal"], s["n_robots"], "{scenario}: the comparison should be of whole runs");
        for robot in s["robots"].as_array().unwrap() {
            assert!(robot["map_sensed"].as_u64().unwrap() > 0, "{scenario}: the agents report their maps");
            most_replans = most_replans.max(robot["replans_individual"].as_u64().unwrap());
        }
    }
    assert!(most_replans >= 10, "some robot must re-plan many times (most: {most_replans})");
    scratch.assert_nothing_left();
}

#[test]
fn python_naive_agents_as_processes_give_the_same_bytes() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("naive-processes");
    let command = scratch.command("naive_agent.py", "");
    let scenario = generate(&scratch, "s", &["--seed", "17", "--robots", "6", "--nodes", "50", "--edge-prob", "0.1"]);
    let built_in = run(&scratch, "built-in", &scenario, &["--in-process", "--algo", "naive"]);
    let python = run(&scratch, "python", &scenario, &["--algo", "naive", "--agent-cmd", &command]);
    assert_same_run(&built_in, &python, "as processes");
    for robot in 0..6 {
        assert!(python.join(format!("agent-{robot}.log")).exists());
    }
    scratch.assert_nothing_left();
}

// --------------------------------------------------------------------------------------------
// talking_agent.py

/// With the highest id, the Python robot is never the lowest id of a group of two or more, so
/// it never leads: it only shakes hands, relays maps and rosters, and follows joint steps. A
/// run is then the built-in run byte for byte, which only an exact exchange gives (the bytes on
/// the radio, every member's merged map, the supports of the joint steps).
#[test]
fn a_talking_python_robot_that_never_leads_changes_nothing() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("member");
    let cases: [(&str, &[&str]); 7] = [
        ("one-support", &["--seed", "1", "--robots", "7", "--nodes", "20", "--types", "2"]),
        // Seed 4: robot 6 supports robots 5 and 3 (steps 1 and 2); seed 8: robot 2 supports 6.
        ("python-supports", &["--seed", "4", "--robots", "7", "--nodes", "20", "--types", "2"]),
        ("python-is-supported", &["--seed", "8", "--robots", "7", "--nodes", "20", "--types", "3"]),
        ("three-types", &["--seed", "5", "--robots", "7", "--nodes", "40", "--types", "3"]),
        (
            "deep-trees",
            &[
                "--seed",
                "31",
                "--robots",
                "10",
                "--nodes",
                "100",
                "--types",
                "3",
                "--comm-factor",
                "0.3",
                "--edge-prob",
                "0.06",
                "--sensing-factor",
                "0.1",
            ],
        ),
        (
            "finished-support",
            &["--seed", "41", "--robots", "7", "--nodes", "30", "--finished-robots-support", "--comm-factor", "0.3"],
        ),
        (
            "late-messages",
            &[
                "--seed",
                "47",
                "--robots",
                "7",
                "--nodes",
                "30",
                "--radio-budget-bytes",
                "200",
                "--radio-delay-steps",
                "1",
            ],
        ),
    ];
    let (mut given, mut received, mut stale_seen) = (0, 0, 0);
    for (name, args) in cases {
        let scenario = generate(&scratch, name, args);
        let n: usize = args[args.iter().position(|a| *a == "--robots").unwrap() + 1].parse().unwrap();
        let last = n - 1;
        let command = format!("{last}={}", scratch.command("talking_agent.py", ""));
        let built_in = run(&scratch, &format!("{name}-built-in"), &scenario, &["--in-process", "--algo", "hpr"]);
        let mixed = run(
            &scratch,
            &format!("{name}-mixed"),
            &scenario,
            &["--in-process", "--algo", "hpr", "--agent-cmd", &command],
        );
        assert_same_run(&built_in, &mixed, name);
        let s = summary(&mixed);
        given += s["robots"][last]["supports_given"].as_u64().unwrap();
        received += s["robots"][last]["supports_received"].as_u64().unwrap();
        stale_seen += s["robots"][last]["stale_messages"].as_u64().unwrap_or(0); // left out when 0
        let groups_with_python = events(&mixed)
            .iter()
            .flat_map(|e| e["groups"].as_array().unwrap().clone())
            .filter(|g| g.as_array().unwrap().len() > 1 && g.as_array().unwrap().contains(&last.into()))
            .count();
        assert!(groups_with_python > 0, "{name}: the Python robot must have been in a group");
    }
    assert!(given >= 2 && received >= 1, "the Python robot supported {given} times, was supported {received} times");
    assert!(stale_seen > 0, "the delayed radio must have brought the Python robot late messages");
    scratch.assert_nothing_left();
}

/// Robots 1 and 3 in Python among built-in robots: the built-in leader's joint steps include
/// them as receiver and as supporter.
#[test]
fn talking_python_robots_support_built_in_ones_and_are_supported() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("mixed");
    let command = format!("1,3={}", scratch.command("talking_agent.py", ""));
    // Seed 30 (one type): in step 1 Python robot 1 waits on node 12 and supports built-in robot
    // 2 across the risky edge 0-7. Seed 11 (three types): in step 0 Python robot 1 crosses 7-16
    // supported by built-in robot 5 from node 13. Built-in robot 0 leads both groups.
    /// (step, receiver, supporter, edge, support node) of the support each case must show.
    type Support = (u64, u64, u64, Vec<u64>, u64);
    let cases: [(&str, &[&str], Support); 2] = [
        (
            "python-supports",
            &["--seed", "30", "--robots", "7", "--nodes", "20", "--types", "1"],
            (1, 2, 1, vec![0, 7], 12),
        ),
        (
            "python-is-supported",
            &["--seed", "11", "--robots", "7", "--nodes", "20", "--types", "3"],
            (0, 1, 5, vec![7, 16], 13),
        ),
    ];
    for (name, args, expected) in cases {
        let scenario = generate(&scratch, name, args);
        let mixed = run(&scratch, name, &scenario, &["--in-process", "--algo", "hpr", "--agent-cmd", &command]);
        let s = assert_all_home(&mixed, name);
        let found = supports(&mixed);
        assert!(found.contains(&expected), "{name}: no support {expected:?} in {found:?}");
        let step = &events(&mixed)[expected.0 as usize];
        let group = step["groups"]
            .as_array()
            .unwrap()
            .iter()
            .find(|g| g.as_array().unwrap().contains(&expected.1.into()))
            .unwrap()
            .clone();
        assert_eq!(group[0], 0, "{name}: the built-in robot 0 leads that group: {group}");
        for python in [1, 3] {
            let robot = &s["robots"][python];
            assert_eq!(robot["bad_messages"], 0, "{name}: robot {python} found something senseless: {robot}");
            assert!(robot["map_sensed"].as_u64().unwrap() > 0);
        }
    }
    scratch.assert_nothing_left();
}

/// Python robot 0 leads with its simple leader: built-in robots follow its joint steps, and a
/// support between two built-in robots comes from its decision. Without leading (`--no-lead`)
/// the same team has no support and every member falls back to Alg. 1.
#[test]
fn built_in_robots_follow_a_python_leader() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("leader");
    let scenario = generate(&scratch, "s", &["--seed", "63", "--robots", "7", "--nodes", "20", "--types", "1"]);
    let leading = format!("0,1,3={}", scratch.command("talking_agent.py", ""));
    let led = run(&scratch, "led", &scenario, &["--in-process", "--algo", "hpr", "--agent-cmd", &leading]);
    let s = assert_all_home(&led, "led");
    // Step 1: robot 0's group is everyone but robot 2; built-in robot 6 stays on node 9 and
    // supports built-in robot 5 across 8-18.
    assert_eq!(supports(&led), vec![(1, 5, 6, vec![8, 18], 9)]);
    let groups = events(&led)[1]["groups"].clone();
    assert!(groups.as_array().unwrap().contains(&serde_json::json!([0, 1, 3, 4, 5, 6])), "{groups}");
    assert!(s["robots"][0]["replans_group"].as_u64().unwrap() > 0, "the Python leader decided");
    for robot in s["robots"].as_array().unwrap() {
        assert_eq!(robot["fallbacks"], 0, "every member had the leader's joint step: {robot}");
    }

    let silent = format!("0,1,3={}", scratch.command("talking_agent.py", "--no-lead"));
    let unled = run(&scratch, "unled", &scenario, &["--in-process", "--algo", "hpr", "--agent-cmd", &silent]);
    let s = assert_all_home(&unled, "unled");
    assert_eq!(supports(&unled), vec![]);
    for robot in [4, 5, 6] {
        assert!(s["robots"][robot]["fallbacks"].as_u64().unwrap() > 0, "built-in robot {robot} fell back");
    }
    scratch.assert_nothing_left();
}

/// A talking team of processes (not in-process): the same bytes as in one process.
#[test]
fn a_mixed_team_as_processes_gives_the_same_bytes() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("mixed-processes");
    let command = format!("1,3={}", scratch.command("talking_agent.py", ""));
    let scenario = generate(&scratch, "s", &["--seed", "30", "--robots", "7", "--nodes", "20", "--types", "1"]);
    let args = ["--algo", "hpr", "--agent-cmd", &command];
    let one = run(&scratch, "in-process", &scenario, &[&["--in-process"][..], &args].concat());
    let many = run(&scratch, "processes", &scenario, &args);
    assert_same_run(&one, &many, "processes");
    assert_all_home(&many, "processes");
    scratch.assert_nothing_left();
}

/// Messages that make no sense, from the world or from peers, are counted and answered; the
/// agent never stops. Spoken to directly, without hpr.
#[test]
fn the_talking_agent_counts_what_makes_no_sense_and_goes_on() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("senseless");
    let setup = serde_json::json!({"Setup": {
        "version": protocol::PROTOCOL_VERSION, "robot": 1, "robot_type": 0, "n_types": 1, "n_robots": 3,
        "start": {"id": 0, "x": 0.0, "y": 0.0}, "goal": {"id": 2, "x": 1.0, "y": 0.0},
        "algo": "hpr", "solver": "rhoca", "alpha": 1.0, "candidate_cap": 3, "epsilon": 0.8,
        "horizon": 3, "seed": 5, "finished_robots_support": false, "script": []}});
    // Two malformed observations: an edge with its endpoints reversed, a sensed node not known.
    let observe = serde_json::json!({"Observe": {"step": 0, "node": 0, "view": {
        "nodes": [{"id": 0, "x": 0.0, "y": 0.0}, {"id": 1, "x": 0.5, "y": 0.0}],
        "sensed": [0, 7],
        "edges": [{"u": 0, "v": 1, "cost": [500000], "support": [], "c_hat": []},
                  {"u": 1, "v": 0, "cost": [500000], "support": [], "c_hat": []}]}}});
    let hello = |version: u32| serde_json::json!({"Hello": {"version": version, "robot_type": 0, "base": {"sensed": 0, "hash": 0}}});
    let heard = |from: u32, sent_step: u32, body: serde_json::Value| serde_json::json!({"from": from, "sent_step": sent_step, "body": body});
    // Eight senseless radio messages.
    let inbox = vec![
        heard(9, 0, "Reply".into()),                  // no robot 9
        heard(0, 0, serde_json::json!({"Bogus": 1})), // no such message
        heard(0, 0, serde_json::json!({"Tree": {"root": 2, "hops": 0, "parent": null}})), // root above itself
        heard(2, 0, serde_json::json!({"Want": [5]})), // not linked
        heard(2, 5, "Reply".into()),                  // from a later step
        heard(0, 0, hello(99)),                       // another version
        "garbage".into(),                             // not a message
        heard(
            0,
            0,
            serde_json::json!({"MapDelta": {"nodes": [{"id": 1, "x": "a", "y": 0}], "sensed": [], "edges": []}}),
        ),
        heard(0, 0, hello(protocol::PROTOCOL_VERSION)), // fine: a lower id, answered
    ];
    let round = serde_json::json!({"Round": {"step": 0, "phase": "Exchange", "round": 0, "inbox": inbox}});
    // Three senseless lines: not JSON, a round without its fields (answered all the same), a list.
    let lines = [
        setup.to_string(),
        observe.to_string(),
        round.to_string(),
        "not json".into(),
        r#"{"Round":{"step":0,"phase":"Exchange"}}"#.into(),
        "[1,2]".into(),
        r#"{"Act":{"step":0}}"#.into(),
        r#""Finish""#.into(),
    ];
    let mut child = Command::new("python3")
        .arg(agent("talking_agent.py"))
        .arg("--marker")
        .arg(&scratch.0)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all((lines.join("\n") + "\n").as_bytes()).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let answers: Vec<serde_json::Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    let kinds: Vec<&str> = answers.iter().map(|a| a.as_object().unwrap().keys().next().unwrap().as_str()).collect();
    assert_eq!(kinds, ["Ready", "Outbox", "Outbox", "Action", "Done"], "{answers:?}");
    let radio = answers[1]["Outbox"]["radio"].as_array().unwrap();
    assert!(radio.iter().any(|m| m["body"] == "Reply" && m["to"] == serde_json::json!([0])), "{radio:?}");
    assert_eq!(answers[2]["Outbox"], serde_json::json!({"step": 0, "round": 0, "radio": []}));
    assert_eq!(answers[3]["Action"]["action"]["move_to"], 1, "it still plans on what it accepted");
    let done = &answers[4]["Done"];
    assert_eq!(done["stats"]["bad_messages"], 2 + 8 + 3, "{done}");
    assert_eq!(done["map"], serde_json::json!({"nodes": 2, "sensed": 1, "edges": 1}));
    scratch.assert_nothing_left();
}

// --------------------------------------------------------------------------------------------
// minimal_agent.py, the tutorial's

#[test]
fn the_minimal_agent_brings_every_robot_home() {
    if !python_found() {
        return;
    }
    let scratch = Scratch::new("minimal");
    let source = std::fs::read_to_string(agent("minimal_agent.py")).unwrap();
    assert!(source.lines().count() <= 50, "the tutorial promises 50 lines at most");
    let tutorial =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/agent-tutorial.md")).unwrap();
    assert!(tutorial.contains(&source), "docs/agent-tutorial.md shows minimal_agent.py as it is");
    let command = scratch.command("minimal_agent.py", "");
    let scenario =
        generate(&scratch, "s", &["--seed", "4", "--robots", "4", "--nodes", "25", "--sensing-factor", "0.15"]);
    for algo in ["naive", "hpr"] {
        let dir = run(&scratch, algo, &scenario, &["--in-process", "--algo", algo, "--agent-cmd", &command]);
        assert_all_home(&dir, algo);
    }
    let dir = run(&scratch, "grid", &grid(&scratch, "grid", 0.2), &["--algo", "naive", "--agent-cmd", &command]);
    assert_all_home(&dir, "grid, as processes");
    scratch.assert_nothing_left();
}
