//! Multi-process runs of the real binary: one world and one process per robot over iceoryx2.
//!
//! Every test gets its own run folder (and so its own iceoryx2 prefix, chosen by the
//! launcher), a watchdog that kills what it started if it hangs, and a final check that no
//! process it started is left and that nothing of its prefix is left in shared memory. No test
//! asserts a wall-clock limit.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

mod common;
use common::{deterministic_part, summary, HPR};

const WATCHDOG: Duration = Duration::from_secs(120);

fn scenario_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios").join(name)
}

/// Every launcher removes the shared memory of crashed runs when it starts. The test that
/// crashes a run on purpose takes this lock exclusively so that no other test's launcher
/// cleans up before it has looked; every other test takes it shared.
static EXCLUSIVE: std::sync::RwLock<()> = std::sync::RwLock::new(());

/// A fresh folder for one test's runs, removed when the test passes.
struct Scratch {
    dir: PathBuf,
    _shared: Option<std::sync::RwLockReadGuard<'static, ()>>,
}

impl Scratch {
    fn new(test: &str) -> Scratch {
        let mut scratch = Scratch::unlocked(test);
        scratch._shared = Some(EXCLUSIVE.read().unwrap_or_else(|p| p.into_inner()));
        scratch
    }

    fn unlocked(test: &str) -> Scratch {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "hpr-test-{test}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch { dir, _shared: None }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        // Whatever happened, nothing this test started may outlive it.
        for pid in processes_mentioning(&self.dir) {
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Pids of live processes whose command line mentions `dir` (the launcher, world and agents of
/// runs in that folder all do).
fn processes_mentioning(dir: &Path) -> Vec<u32> {
    let needle = dir.to_string_lossy().into_owned();
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else { continue };
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        let zombie = std::fs::read_to_string(entry.path().join("stat"))
            .map(|s| s.rsplit_once(')').is_some_and(|(_, r)| r.trim_start().starts_with('Z')))
            .unwrap_or(true);
        if cmdline.contains(&needle) && !zombie && pid != std::process::id() {
            pids.push(pid);
        }
    }
    pids
}

/// Pids of the agent processes of the run in `run_dir`, by robot id.
fn agent_pid(run_dir: &Path, id: usize) -> Option<u32> {
    processes_mentioning(run_dir).into_iter().find(|&pid| is_agent(pid, run_dir, id))
}

/// Whether process `pid` is agent `id` of the run in `run_dir` (its command line names the
/// agent's log).
fn is_agent(pid: u32, run_dir: &Path, id: usize) -> bool {
    let needle = run_dir.join(format!("agent-{id}.log")).to_string_lossy().into_owned();
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " ").contains(&needle))
        .unwrap_or(false)
}

/// [`agent_pid`] among the direct children of process `parent` (Linux's
/// `/proc/PID/task/TID/children`), if that file can be read.
fn child_agent_pid(parent: u32, run_dir: &Path, id: usize) -> Option<u32> {
    let tasks = std::fs::read_dir(format!("/proc/{parent}/task")).ok()?;
    tasks
        .flatten()
        .filter_map(|task| std::fs::read_to_string(task.path().join("children")).ok())
        .flat_map(|children| children.split_whitespace().filter_map(|p| p.parse::<u32>().ok()).collect::<Vec<_>>())
        .find(|&pid| is_agent(pid, run_dir, id))
}

fn world_pid(run_dir: &Path) -> Option<u32> {
    processes_mentioning(run_dir).into_iter().find(|&pid| {
        std::fs::read(format!("/proc/{pid}/cmdline"))
            .map(|c| String::from_utf8_lossy(&c).split('\0').nth(1) == Some("world"))
            .unwrap_or(false)
    })
}

/// Waits for a child with a watchdog; a hung child is killed and the test fails.
fn wait_with_watchdog(child: &mut Child, what: &str) -> ExitStatus {
    let deadline = Instant::now() + WATCHDOG;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what}: watchdog fired");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn hpr(args: &[&str]) -> Command {
    let mut command = Command::new(HPR);
    command.args(args).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    command
}

fn run_hpr(args: &[&str]) -> (ExitStatus, String, String) {
    let mut child = hpr(args).spawn().unwrap();
    let status = wait_with_watchdog(&mut child, &args.join(" "));
    let output = child.wait_with_output().unwrap();
    (status, String::from_utf8_lossy(&output.stdout).into_owned(), String::from_utf8_lossy(&output.stderr).into_owned())
}

/// The run's iceoryx2 prefix, from the launcher's log.
/// The prefix of this run: the one the launcher announced as its own ("launching"), not the
/// prefix of some crashed run it cleaned up first.
fn prefix_of(run_dir: &Path) -> Option<String> {
    let log = std::fs::read_to_string(run_dir.join("launcher.log")).ok()?;
    log.lines().find_map(|line| {
        let value: serde_json::Value = serde_json::from_str(line).ok()?;
        if value.get("message")?.as_str()? != "launching" {
            return None;
        }
        value.get("prefix")?.as_str().map(str::to_string)
    })
}

fn shm_files_of(prefix: &str) -> Vec<String> {
    let mut found = Vec::new();
    fn walk(dir: &Path, prefix: &str, found: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                walk(&path, prefix, found);
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.push(path.display().to_string());
            }
        }
    }
    walk(Path::new("/dev/shm"), prefix, &mut found);
    found
}

/// Waits (at most 10 s) until no process of this test's runs is left.
fn wait_until_its_processes_are_gone(scratch: &Scratch) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !processes_mentioning(&scratch.dir).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Starts a run on a long line and SIGKILLs its launcher after three steps: its children die
/// with it and nobody cleans up. Returns the crashed run's prefix.
fn crash_a_run(scratch: &Scratch) -> String {
    let scenario = long_scenario(scratch, 2);
    let crashed = scratch.path("crashed");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", crashed.to_str().unwrap(), "-q"]).spawn().unwrap();
    wait_for_steps(&crashed, 3, &mut child);
    let prefix = prefix_of(&crashed).unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    wait_until_its_processes_are_gone(scratch);
    prefix
}

/// After a run: no process of it is alive and none of its shared memory is left.
fn assert_clean(scratch: &Scratch, run_dir: &Path) {
    wait_until_its_processes_are_gone(scratch);
    assert_eq!(processes_mentioning(&scratch.dir), Vec::<u32>::new(), "processes left behind");
    let prefix = prefix_of(run_dir).expect("the launcher logs its prefix");
    assert_eq!(shm_files_of(&prefix), Vec::<String>::new(), "shared memory left behind");
}

#[test]
fn processes_give_the_same_bytes_as_in_process() {
    let scratch = Scratch::new("same");
    let scenarios = [None, Some(scenario_file("support-pays.toml")), Some(scenario_file("three-types.toml"))];
    for (i, scenario) in scenarios.iter().enumerate() {
        for algo in ["hpr", "naive"] {
            let one = scratch.path(&format!("in-{i}-{algo}"));
            let many = scratch.path(&format!("proc-{i}-{algo}"));
            let mut common: Vec<String> = Vec::new();
            if let Some(path) = scenario {
                common.push(path.display().to_string());
            }
            common.extend(["--algo".into(), algo.into(), "-q".into()]);
            let mut a: Vec<String> =
                vec!["run".into(), "--in-process".into(), "--out".into(), one.display().to_string()];
            a.extend(common.iter().cloned());
            let mut b: Vec<String> = vec!["run".into(), "--out".into(), many.display().to_string()];
            b.extend(common.iter().cloned());
            let (status, _, err) = run_hpr(&a.iter().map(String::as_str).collect::<Vec<_>>());
            assert!(status.success(), "{err}");
            let (status, _, err) = run_hpr(&b.iter().map(String::as_str).collect::<Vec<_>>());
            assert!(status.success(), "{err}");
            assert_eq!(deterministic_part(&one), deterministic_part(&many), "scenario {i}, {algo}");
            for robot in 0..summary(&many)["n_robots"].as_u64().unwrap() {
                assert!(many.join(format!("agent-{robot}.log")).exists());
            }
            assert!(many.join("world.log").exists() && many.join("launcher.log").exists());
            assert_clean(&scratch, &many);
        }
    }
}

#[test]
fn radio_options_give_the_same_bytes_in_process_and_as_processes() {
    // A byte budget, a delay and distance loss: backlogs, delayed deliveries and late messages
    // must come out the same whether the agents share the launcher's process or not.
    let scratch = Scratch::new("radio");
    let shipped = std::fs::read_to_string(scenario_file("default.toml")).unwrap();
    let cases = [
        ("budget", "radio_budget_bytes = 120\nloss_model = \"distance\"\nloss_probability = 0.5\n"),
        ("all", "radio_budget_bytes = 16\nradio_delay_steps = 1\nloss_model = \"distance\"\nloss_probability = 0.5\n"),
    ];
    for (name, params) in cases {
        let text: String =
            shipped.lines().filter(|l| !l.starts_with("loss_probability")).map(|l| format!("{l}\n")).collect();
        let file = scratch.path(&format!("{name}.toml"));
        std::fs::write(&file, format!("{text}{params}")).unwrap();
        let file = file.display().to_string();
        for algo in ["hpr", "eps"] {
            let one = scratch.path(&format!("in-{name}-{algo}"));
            let many = scratch.path(&format!("proc-{name}-{algo}"));
            let (status, _, err) =
                run_hpr(&["run", &file, "--in-process", "--algo", algo, "--out", one.to_str().unwrap(), "-q"]);
            assert!(status.success(), "{err}");
            let (status, _, err) = run_hpr(&["run", &file, "--algo", algo, "--out", many.to_str().unwrap(), "-q"]);
            assert!(status.success(), "{err}");
            let (summary, events) = deterministic_part(&many);
            assert_eq!(deterministic_part(&one), (summary.clone(), events), "{name}, {algo}");
            assert!(summary["messages"]["deferred"].as_u64().unwrap_or(0) > 0, "{name}, {algo}: nothing deferred");
            if name == "all" {
                let stale: u64 =
                    summary["robots"].as_array().unwrap().iter().filter_map(|r| r["stale_messages"].as_u64()).sum();
                assert!(stale > 0, "{algo}: a delay makes stale messages");
            }
            assert_clean(&scratch, &many);
        }
    }
}

/// A long line graph so that a run lasts long enough to be interfered with: every robot walks
/// from one end to the other, one edge per step.
fn long_scenario(scratch: &Scratch, n_robots: usize) -> PathBuf {
    let n_nodes = 400;
    let mut text = String::from("format = 1\nname = \"long-line\"\nside = 1.0\nnodes = [\n");
    for i in 0..n_nodes {
        text.push_str(&format!("  [{}, {}],\n", i as f64 / n_nodes as f64, (i % 2) as f64 * 0.001));
    }
    text.push_str("]\nedges = [\n");
    for i in 0..n_nodes - 1 {
        text.push_str(&format!("  {{ u = {i}, v = {} }},\n", i + 1));
    }
    text.push_str("]\nrobots = [\n");
    for r in 0..n_robots {
        text.push_str(&format!("  {{ type = 0, start = {r}, goal = {} }},\n", n_nodes - 1 - r));
    }
    text.push_str("]\n[params]\nsensing_factor = 0.01\ncomm_factor = 0.05\nstep_limit = 2000\n");
    let path = scratch.path("long.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn wait_for_steps(run_dir: &Path, steps: usize, child: &mut Child) {
    let deadline = Instant::now() + WATCHDOG;
    loop {
        let done = std::fs::read_to_string(run_dir.join("events.jsonl")).map(|t| t.lines().count()).unwrap_or(0);
        if done >= steps {
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before step {steps}");
        }
        assert!(Instant::now() < deadline, "the run never reached step {steps}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_killed_agent_is_marked_failed_and_the_others_finish() {
    let scratch = Scratch::new("kill");
    let scenario = long_scenario(&scratch, 3);
    let run_dir = scratch.path("run");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
    wait_for_steps(&run_dir, 5, &mut child);
    let victim = agent_pid(&run_dir, 1).expect("agent 1 is running");
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let status = wait_with_watchdog(&mut child, "run with a killed agent");
    assert!(status.success(), "{status}");
    let s = summary(&run_dir);
    assert_eq!(s["robots"][1]["failed"], true);
    assert_eq!(s["robots"][1]["reached"], false);
    assert_eq!(s["robots"][0]["reached"], true);
    assert_eq!(s["robots"][2]["reached"], true);
    assert_eq!(s["robots_at_goal"], 2);
    // The failed robot stayed where it was from the step it died on.
    let path = s["robots"][1]["path"].as_array().unwrap();
    assert_eq!(path.last(), path.get(path.len() - 2));
    assert_clean(&scratch, &run_dir);
}

/// Waits for agent `id` of the run to exist and sends it `signal` at once, most likely before
/// it has opened the bus (an agent takes milliseconds to start, this looks every 200 µs).
fn signal_agent_at_birth(run_dir: &Path, id: usize, signal: i32, child: &mut Child) {
    let deadline = Instant::now() + WATCHDOG;
    loop {
        // The launcher's children first (a few files): scanning all of /proc on a machine busy
        // with other tests' processes can take longer than an agent takes to say hello.
        if let Some(pid) = child_agent_pid(child.id(), run_dir, id).or_else(|| agent_pid(run_dir, id)) {
            unsafe { libc::kill(pid as i32, signal) };
            return;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before agent {id} started");
        }
        assert!(Instant::now() < deadline, "agent {id} never started");
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn failure_reasons(summary: &serde_json::Value, robot: u64) -> Vec<String> {
    summary["violations"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v["robot"] == robot)
        .map(|v| v["what"].as_str().unwrap_or_default().to_string())
        .collect()
}

#[test]
fn an_agent_killed_before_its_hello_fails_alone() {
    // Killed at birth: before its hello (the case that used to end the whole run at the start-up
    // barrier) or, if it was quick, just after; either way only its robot fails.
    let scratch = Scratch::new("birth");
    let scenario = long_scenario(&scratch, 3);
    let mut before_hello = 0;
    for attempt in 0..4 {
        let run_dir = scratch.path(&format!("run-{attempt}"));
        let mut child =
            hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
        signal_agent_at_birth(&run_dir, 1, libc::SIGKILL, &mut child);
        let status = wait_with_watchdog(&mut child, "run with an agent killed at birth");
        assert!(status.success(), "attempt {attempt}: {status}");
        let s = summary(&run_dir);
        assert_eq!(s["robots"][1]["failed"], true, "attempt {attempt}");
        assert_eq!(s["robots"][0]["reached"], true, "attempt {attempt}");
        assert_eq!(s["robots"][2]["reached"], true, "attempt {attempt}");
        assert_eq!(s["robots_at_goal"], 2);
        if failure_reasons(&s, 1).iter().any(|r| r.contains("before its hello")) {
            before_hello += 1;
            // It never moved: its path is its start, repeated.
            let path = s["robots"][1]["path"].as_array().unwrap();
            assert!(path.iter().all(|n| n == &path[0]), "{path:?}");
        }
        assert_clean(&scratch, &run_dir);
        if before_hello >= 2 {
            break;
        }
    }
    assert!(before_hello >= 1, "no attempt killed the agent before its hello");
}

#[test]
fn an_agent_stopped_before_its_hello_is_failed_after_the_startup_timeout() {
    let scratch = Scratch::new("birthstop");
    let scenario = long_scenario(&scratch, 2);
    let run_dir = scratch.path("run");
    let args = [
        "run",
        scenario.to_str().unwrap(),
        "--out",
        run_dir.to_str().unwrap(),
        "-q",
        "--startup-timeout-ms",
        "300",
        "--step-timeout-ms",
        "300",
    ];
    let mut child = hpr(&args).spawn().unwrap();
    signal_agent_at_birth(&run_dir, 0, libc::SIGSTOP, &mut child);
    let status = wait_with_watchdog(&mut child, "run with an agent stopped at birth");
    assert!(status.success(), "{status}");
    let s = summary(&run_dir);
    assert_eq!(s["robots"][0]["failed"], true);
    assert_eq!(s["robots"][1]["reached"], true);
    assert_eq!(failure_reasons(&s, 0).len(), 1, "{:?}", failure_reasons(&s, 0));
    assert_clean(&scratch, &run_dir);
}

#[test]
fn a_stopped_agent_is_declared_failed_after_the_step_timeout() {
    let scratch = Scratch::new("stop");
    let scenario = long_scenario(&scratch, 2);
    let run_dir = scratch.path("run");
    let args =
        ["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q", "--step-timeout-ms", "300"];
    let mut child = hpr(&args).spawn().unwrap();
    wait_for_steps(&run_dir, 5, &mut child);
    let victim = agent_pid(&run_dir, 0).expect("agent 0 is running");
    unsafe { libc::kill(victim as i32, libc::SIGSTOP) };
    let status = wait_with_watchdog(&mut child, "run with a stopped agent");
    assert!(status.success(), "{status}");
    let s = summary(&run_dir);
    assert_eq!(s["robots"][0]["failed"], true);
    assert_eq!(s["robots"][1]["reached"], true);
    assert_clean(&scratch, &run_dir);
}

/// Agent processes that wait for a message do not wake, before START and during a run while
/// nothing comes: each wait ends on a message, the world's death or a safety timeout of
/// seconds (agents used to wake every 20 ms). Counts wake-ups (context switches), not time.
#[test]
fn idle_agents_do_not_wake() {
    let _scratch = Scratch::new("idle");
    let (status, out, err) = run_hpr(&["bench", "idle", "--agents", "4", "--seconds", "3", "--json"]);
    assert!(status.success(), "{err}");
    let rows: Vec<serde_json::Value> = out.lines().map(|line| serde_json::from_str(line).unwrap()).collect();
    let phases: Vec<&str> = rows.iter().map(|r| r["phase"].as_str().unwrap()).collect();
    assert_eq!(phases, ["before-start", "in-run"], "{out}");
    for row in &rows {
        let per_agent = row["switches_per_s"].as_f64().unwrap() / 4.0;
        // In a run: the heartbeat thread's four looks before it parks, and the 2 s safety wait.
        let most = if row["phase"] == "before-start" { 0.5 } else { 3.0 };
        assert!(per_agent <= most, "{} context switches per agent per second: {row}", per_agent);
    }
}

#[test]
fn agents_exit_when_the_world_dies() {
    let scratch = Scratch::new("world");
    let scenario = long_scenario(&scratch, 3);
    let run_dir = scratch.path("run");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
    wait_for_steps(&run_dir, 5, &mut child);
    let world = world_pid(&run_dir).expect("the world is running");
    let agents: Vec<u32> = (0..3).map(|i| agent_pid(&run_dir, i).unwrap()).collect();
    unsafe { libc::kill(world as i32, libc::SIGKILL) };
    let status = wait_with_watchdog(&mut child, "run whose world died");
    assert_eq!(status.code(), Some(3), "the launcher must report a dead world");
    // The launcher wrote what it knew: every step the world completed, from events.jsonl.
    let s = summary(&run_dir);
    assert_eq!(s["end_reason"], "world_lost");
    let steps = std::fs::read_to_string(run_dir.join("events.jsonl")).unwrap().lines().count();
    assert!(steps >= 5);
    assert_eq!(s["steps"], steps as u64);
    assert_eq!(s["robots"][0]["path"].as_array().unwrap().len(), steps + 1);
    assert!(s["violations"][0]["what"].as_str().unwrap().contains("world process was lost"), "{s}");
    for pid in agents {
        assert!(
            !Path::new(&format!("/proc/{pid}/cmdline")).exists()
                || std::fs::read(format!("/proc/{pid}/cmdline")).unwrap().is_empty()
        );
    }
    // Agents noticed by themselves: their logs say so.
    let noticed = (0..3)
        .filter(|i| {
            std::fs::read_to_string(run_dir.join(format!("agent-{i}.log"))).unwrap().contains("the world is gone")
        })
        .count();
    assert!(noticed > 0, "no agent noticed the world's death on its own");
    assert_clean(&scratch, &run_dir);
}

/// A run whose launcher, world and agents are all SIGKILLed part-way (its process group) leaves
/// no summary; `hpr recover` rebuilds it from the folder, and the run renders.
#[test]
fn a_run_killed_part_way_is_recovered_and_renders() {
    use std::os::unix::process::CommandExt;
    let scratch = Scratch::new("recover");
    let scenario = long_scenario(&scratch, 3);
    let run_dir = scratch.path("run");
    let mut child = hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"])
        .process_group(0)
        .spawn()
        .unwrap();
    wait_for_steps(&run_dir, 5, &mut child);
    let prefix = prefix_of(&run_dir).expect("the launcher logs its prefix");
    unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
    child.wait().unwrap();
    wait_until_its_processes_are_gone(&scratch);
    // Nobody cleans up after a killed launcher but the next one: this test does it itself.
    let _ = bus::remove_dead_prefix(&prefix);
    assert!(!run_dir.join("summary.json").exists(), "a killed run wrote a summary");
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["mode"], "processes");

    let events = std::fs::read_to_string(run_dir.join("events.jsonl")).unwrap();
    let whole = events.lines().count() - usize::from(!events.ends_with('\n'));
    let (status, out, err) = run_hpr(&["recover", run_dir.to_str().unwrap()]);
    assert!(status.success(), "{out}{err}");
    assert!(out.contains(&format!("from the {whole} steps in events.jsonl")), "{out}");
    let s = summary(&run_dir);
    assert_eq!(s["end_reason"], "world_lost");
    assert_eq!(s["steps"], whole as u64);
    assert!(whole >= 5, "{whole} steps");
    assert_eq!(s["robots"][0]["path"].as_array().unwrap().len(), whole + 1);
    assert!(s["violations"][0]["what"].as_str().unwrap().contains("recovered"), "{s}");
    let (status, out, err) = run_hpr(&["render", run_dir.to_str().unwrap()]);
    assert!(status.success(), "{out}{err}");
    assert!(run_dir.join("replay.html").exists());
    assert_clean(&scratch, &run_dir);
}

#[test]
fn sigint_to_the_launcher_stops_everything_and_keeps_what_was_computed() {
    let scratch = Scratch::new("sigint");
    let scenario = long_scenario(&scratch, 3);
    let run_dir = scratch.path("run");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
    wait_for_steps(&run_dir, 5, &mut child);
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = wait_with_watchdog(&mut child, "interrupted run");
    assert!(status.success(), "{status}");
    let s = summary(&run_dir);
    assert_eq!(s["end_reason"], "interrupted");
    let steps = s["steps"].as_u64().unwrap();
    assert!((5..2000).contains(&steps));
    let events = std::fs::read_to_string(run_dir.join("events.jsonl")).unwrap();
    assert_eq!(events.lines().count() as u64, steps);
    assert_clean(&scratch, &run_dir);
}

/// A robot's program that answers `Ready` and then says `Working` for ever cannot keep a
/// stopped run going: SIGINT ends it, as processes and in one process, with an interrupted
/// summary (it used to run on for good, as processes, and leave no summary in one process).
#[test]
fn a_stop_ends_the_run_whatever_a_program_says() {
    let scratch = Scratch::new("stop-working");
    let version = protocol::PROTOCOL_VERSION;
    let program = format!(
        r#"1=sh -c 'read line; echo "{{\"Ready\":{{\"version\":{version},\"robot\":1}}}}"; while :; do echo "{{\"Working\":{{\"step\":0}}}}"; sleep 0.2; done' working-marker"#
    );
    for in_process in [false, true] {
        let run_dir = scratch.path(if in_process { "one" } else { "procs" });
        let mut args = vec!["run", "--out", run_dir.to_str().unwrap(), "-q", "--agent-cmd", &program];
        if in_process {
            args.push("--in-process");
        }
        let mut child = hpr(&args).spawn().unwrap();
        // By then the program has answered Ready and works on step 0 for ever (a stop that came
        // earlier, during the start-up, must end the run the same way).
        std::thread::sleep(Duration::from_secs(2));
        unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
        let stopped = Instant::now();
        let status = wait_with_watchdog(&mut child, "a stopped run with a program that works for ever");
        eprintln!("in process: {in_process}: ended {:?} after the signal", stopped.elapsed());
        let s = summary(&run_dir);
        assert_eq!(s["end_reason"], "interrupted", "in process: {in_process}: {s}");
        assert!(status.code().is_some(), "{status}");
    }
    assert_clean(&scratch, &scratch.path("procs"));
}

/// A full disk under the run folder (a small tmpfs in a private mount namespace, where this
/// machine allows one): exit 3 naming the file, no panic, no half-written summary.json.
#[test]
fn a_full_disk_is_exit_3_naming_the_file_and_leaves_no_half_summary() {
    let scratch = Scratch::new("full-disk");
    let mount = scratch.path("disk");
    std::fs::create_dir_all(&mount).unwrap();
    let probe = Command::new("unshare")
        .args(["-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs \"$0\"", mount.to_str().unwrap()])
        .output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        eprintln!("SKIPPED a_full_disk_is_exit_3_naming_the_file_and_leaves_no_half_summary: no private mount namespace here (unshare -m needs root)");
        return;
    }
    // 600 KB with 570 KB taken: the run's folder and logs fit, its events and summary do not.
    let script =
        "mount -t tmpfs -o size=600k tmpfs \"$1\" && dd if=/dev/zero of=\"$1/fill\" bs=1k count=570 2>/dev/null \
        && \"$0\" run -q --out \"$1/run\"; code=$?; ls -a \"$1/run\"; \
        [ -f \"$1/run/summary.json\" ] && wc -c < \"$1/run/summary.json\"; exit $code";
    let output =
        Command::new("unshare").args(["-m", "sh", "-c", script, HPR, mount.to_str().unwrap()]).output().unwrap();
    let said = format!("{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert_eq!(output.status.code(), Some(3), "{said}");
    assert!(!said.contains("panicked"), "{said}");
    assert!(said.contains("No space left on device") && said.contains("/run/"), "the file is not named: {said}");
    assert!(!said.lines().any(|l| l.trim() == "0"), "a zero-byte summary.json was left: {said}");
    assert!(!said.contains(".tmp"), "a temporary file was left: {said}");
}

#[test]
fn sigterm_to_the_launcher_stops_everything_too() {
    let scratch = Scratch::new("sigterm");
    let scenario = long_scenario(&scratch, 2);
    let run_dir = scratch.path("run");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
    wait_for_steps(&run_dir, 3, &mut child);
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = wait_with_watchdog(&mut child, "terminated run");
    assert!(status.success(), "{status}");
    assert_eq!(summary(&run_dir)["end_reason"], "interrupted");
    assert_clean(&scratch, &run_dir);
}

#[test]
fn stale_shared_memory_of_a_crashed_run_is_cleaned_at_the_next_start() {
    let _alone = EXCLUSIVE.write().unwrap_or_else(|p| p.into_inner());
    let scratch = Scratch::unlocked("stale");
    let prefix = crash_a_run(&scratch);
    assert!(!shm_files_of(&prefix).is_empty(), "a crash should leave shared memory behind");
    let next = scratch.path("next");
    let (status, _, err) = run_hpr(&["run", "--out", next.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    assert_eq!(shm_files_of(&prefix), Vec::<String>::new(), "the next run did not clean the crashed one");
    assert_clean(&scratch, &next);
}

#[test]
fn a_launcher_killed_while_the_world_builds_its_services_leaves_nothing_that_blocks() {
    let _alone = EXCLUSIVE.write().unwrap_or_else(|p| p.into_inner());
    let scratch = Scratch::unlocked("early");
    // Many robots: the world creates four services per robot, so there is a window to hit.
    let scenario = scratch.path("many.toml");
    let (status, _, err) =
        run_hpr(&["generate", "--nodes", "80", "--robots", "64", "--seed", "5", "-o", scenario.to_str().unwrap()]);
    assert!(status.success(), "{err}");
    let mut crashed = Vec::new();
    for (attempt, delay_ms) in [20u64, 35, 50, 80].into_iter().enumerate() {
        let run_dir = scratch.path(&format!("crashed-{attempt}"));
        let mut child =
            hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(delay_ms));
        child.kill().unwrap();
        child.wait().unwrap();
        wait_until_its_processes_are_gone(&scratch);
        if let Some(prefix) = prefix_of(&run_dir) {
            crashed.push(prefix);
        }
    }
    let left: usize = crashed.iter().map(|p| shm_files_of(p).len()).sum();
    eprintln!("{} crashed runs left {left} files", crashed.len());
    assert!(left > 0, "no crash left shared memory behind: the test tests nothing");
    let next = scratch.path("next");
    let (status, _, err) = run_hpr(&["run", "--out", next.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    for prefix in &crashed {
        assert_eq!(shm_files_of(prefix), Vec::<String>::new(), "the next run left {prefix} ({left} files before)");
    }
    let log = std::fs::read_to_string(next.join("launcher.log")).unwrap();
    assert!(!log.contains("could not remove"), "{log}");
    assert_clean(&scratch, &next);
}

/// A stale prefix planted by hand, as a crash of any earlier hpr build leaves it: files in
/// /dev/shm and a node folder, for a launcher pid that is not alive. The next run removes it
/// all, and its own prefix is still the one the tests find.
#[test]
fn a_planted_stale_prefix_is_removed_and_does_not_confuse_the_run() {
    let _alone = EXCLUSIVE.write().unwrap_or_else(|p| p.into_inner());
    let scratch = Scratch::unlocked("planted");
    let prefix = format!("hprrun_{:x}_0_{:x}_", u32::MAX - 7, 0x18f1_9b69_4b3c_e9edu64);
    let planted = [
        format!("/dev/shm/{prefix}9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt"),
        format!("/dev/shm/{prefix}0354a20900000000000000000000000000000000.data"),
    ];
    for file in &planted {
        std::fs::write(file, b"stale").unwrap();
    }
    let run_dir = scratch.path("run");
    let (status, _, err) = run_hpr(&["run", "--out", run_dir.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    for file in &planted {
        assert!(!Path::new(file).exists(), "{file} left");
    }
    assert_ne!(prefix_of(&run_dir).as_deref(), Some(prefix.as_str()));
    assert_eq!(summary(&run_dir)["end_reason"], "all_home");
    assert_clean(&scratch, &run_dir);
}

/// A crashed run whose cleanup stopped half-way (the files in its node folders gone, the node
/// monitors left): iceoryx2 then reports its nodes dead but cannot clean them
/// (`ResourcesAlreadyCleanedUp`), and the cleanup used to count them alive and keep every file
/// of the prefix forever. The next run removes them all.
#[test]
fn a_half_cleaned_crashed_run_is_removed_whole() {
    let _alone = EXCLUSIVE.write().unwrap_or_else(|p| p.into_inner());
    let scratch = Scratch::unlocked("half");
    let prefix = crash_a_run(&scratch);
    let nodes = Path::new("/dev/shm/hpr_iceoryx2/nodes");
    let mut emptied = 0;
    let mut folders = Vec::new();
    for file in shm_files_of(&prefix) {
        let path = Path::new(&file);
        if let Some(dir) = path.parent().filter(|dir| *dir != nodes && dir.starts_with(nodes)) {
            std::fs::remove_file(path).unwrap();
            folders.push(dir.to_path_buf());
            emptied += 1;
        }
    }
    assert!(emptied > 0 && !shm_files_of(&prefix).is_empty(), "the crash left no node files to tamper with");
    let next = scratch.path("next");
    let (status, _, err) = run_hpr(&["run", "--out", next.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    assert_eq!(shm_files_of(&prefix), Vec::<String>::new(), "the next run left the half-cleaned run");
    assert_clean(&scratch, &next);
    // The folders this test emptied are a minute from being anybody's to remove: not ours to leave.
    for folder in folders {
        let _ = std::fs::remove_dir(folder);
    }
}

#[test]
fn two_runs_at_once_are_each_correct() {
    let scratch = Scratch::new("two");
    let reference = scratch.path("reference");
    let (status, _, err) = run_hpr(&["run", "--in-process", "--out", reference.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    let dirs = [scratch.path("a"), scratch.path("b")];
    let mut children: Vec<Child> =
        dirs.iter().map(|d| hpr(&["run", "--out", d.to_str().unwrap(), "-q"]).spawn().unwrap()).collect();
    for child in &mut children {
        assert!(wait_with_watchdog(child, "concurrent run").success());
    }
    for dir in &dirs {
        assert_eq!(deterministic_part(dir), deterministic_part(&reference));
        assert_clean(&scratch, dir);
    }
    assert_ne!(prefix_of(&dirs[0]), prefix_of(&dirs[1]));
}

#[test]
fn thirty_two_agents_on_a_sixty_node_graph_complete() {
    let scratch = Scratch::new("many");
    let scenario = scratch.path("big.toml");
    let (status, _, err) = run_hpr(&[
        "generate",
        "--nodes",
        "60",
        "--edge-prob",
        "0.1",
        "--robots",
        "32",
        "--types",
        "3",
        "--seed",
        "5",
        "--step-limit",
        "1000",
        "-o",
        scenario.to_str().unwrap(),
    ]);
    assert!(status.success(), "{err}");
    let run_dir = scratch.path("run");
    let (status, _, err) = run_hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    let s = summary(&run_dir);
    assert_eq!(s["n_robots"], 32);
    assert_eq!(s["robots_at_goal"], 32, "{}", s["end_reason"]);
    assert!(s["robots"].as_array().unwrap().iter().all(|r| r["failed"] == false));
    // The launcher learnt the 33 exits from pidfds, not by polling each child.
    let launcher = std::fs::read_to_string(run_dir.join("launcher.log")).unwrap();
    assert!(!launcher.contains("no pidfd"), "{launcher}");
    assert_clean(&scratch, &run_dir);
}

#[test]
fn a_world_and_an_agent_of_different_protocol_versions_refuse_each_other() {
    let scratch = Scratch::new("version");
    // One robot, so one agent decides the outcome.
    let scenario = scratch.path("one.toml");
    let (status, _, err) =
        run_hpr(&["generate", "--nodes", "6", "--robots", "1", "--types", "1", "-o", scenario.to_str().unwrap()]);
    assert!(status.success(), "{err}");
    let out = scratch.path("run");
    std::fs::create_dir_all(&out).unwrap();
    let prefix = format!("hprrun_{:x}_ver_{:x}_", std::process::id(), Instant::now().elapsed().as_nanos());
    let mut world = Command::new(HPR)
        .args(["world", "--prefix", &prefix, "--scenario", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for "ready" before the agent opens the services.
    let mut stdout = std::io::BufReader::new(world.stdout.take().unwrap());
    let mut line = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut line).unwrap();
    assert_eq!(line.trim(), "ready");
    let mut agent = Command::new(HPR)
        .args(["agent", "--prefix", &prefix, "--id", "0", "--protocol-version", "999"])
        .arg("--log")
        .arg(out.join("agent-0.log"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let agent_status = wait_with_watchdog(&mut agent, "agent of another version");
    let world_status = wait_with_watchdog(&mut world, "world facing another version");
    let agent_err = String::from_utf8_lossy(&agent.wait_with_output().unwrap().stderr).into_owned();
    let world_err = String::from_utf8_lossy(&world.wait_with_output().unwrap().stderr).into_owned();
    assert_eq!(agent_status.code(), Some(2), "{agent_err}");
    assert_eq!(world_status.code(), Some(2), "{world_err}");
    assert!(agent_err.contains("protocol version") && agent_err.contains("999"), "{agent_err}");
    assert!(world_err.contains("protocol version") && world_err.contains("999"), "{world_err}");
    let _ = Command::new(HPR).arg("--version").output();
    // Nothing of that prefix may stay.
    let deadline = Instant::now() + Duration::from_secs(5);
    while !shm_files_of(&prefix).is_empty() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = prefix_cleanup(&prefix);
    assert_eq!(shm_files_of(&prefix), Vec::<String>::new());
}

/// Runs without a launcher (as above) leave the per-prefix global file; a next launcher would
/// remove it as stale once this test process is gone, but the test removes it itself.
fn prefix_cleanup(prefix: &str) -> usize {
    let mut removed = 0;
    for dir in ["/dev/shm", "/dev/shm/hpr_iceoryx2"] {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix) && std::fs::remove_file(entry.path()).is_ok() {
                removed += 1;
            }
        }
    }
    removed
}

#[test]
fn logs_are_merged_in_step_order_and_filtered() {
    let scratch = Scratch::new("logs");
    let run_dir = scratch.path("run");
    let (status, _, err) = run_hpr(&["run", "--out", run_dir.to_str().unwrap(), "-q"]);
    assert!(status.success(), "{err}");
    let (status, all, err) = run_hpr(&["logs", run_dir.to_str().unwrap()]);
    assert!(status.success(), "{err}");
    let steps: Vec<i64> =
        all.lines().map(|l| l.split_whitespace().next().unwrap().parse::<i64>().unwrap_or(-1)).collect();
    let mut sorted = steps.clone();
    sorted.sort();
    assert_eq!(steps, sorted, "lines are not in step order");
    let (_, agent2, _) = run_hpr(&["logs", run_dir.to_str().unwrap(), "--agent", "2"]);
    assert!(!agent2.is_empty());
    assert!(agent2.lines().all(|l| l.contains("agent-2") || l.contains("robot=2")), "{agent2}");
    let (_, step1, _) = run_hpr(&["logs", run_dir.to_str().unwrap(), "--step", "1"]);
    assert!(!step1.is_empty() && step1.lines().all(|l| l.trim_start().starts_with("1 ")), "{step1}");
    let (_, grep, _) = run_hpr(&["logs", run_dir.to_str().unwrap(), "--grep", "hello"]);
    assert!(!grep.is_empty() && grep.lines().all(|l| l.contains("hello")));
    // Fields are JSON values, not Rust's Debug text; no iceoryx2 noise opens the logs.
    let mut moves = 0;
    for name in ["launcher.log", "world.log", "agent-0.log", "agent-1.log"] {
        let text = std::fs::read_to_string(run_dir.join(name)).unwrap();
        assert!(!text.contains("No config file was loaded"), "{name}: {text}");
        for line in text.lines() {
            assert!(!line.contains("Some(") && !line.contains("None"), "{name}: {line}");
            let value: serde_json::Value = serde_json::from_str(line).unwrap();
            if let Some(to) = value.get("move_to") {
                assert!(to.is_u64(), "{line}");
                moves += 1;
            }
            if let Some(groups) = value.get("groups").and_then(|g| g.as_str()) {
                assert!(serde_json::from_str::<Vec<Vec<u32>>>(groups).is_ok(), "{line}");
            }
        }
    }
    assert!(moves > 0, "no action with a move was logged");
    // Every agent closed the file system to itself once its bus was open (Landlock): its
    // launcher's command line, which names the scenario, was out of its reach.
    for robot in 0..7 {
        let log = std::fs::read_to_string(run_dir.join(format!("agent-{robot}.log"))).unwrap();
        let closed =
            log.lines().find(|l| l.contains("file system closed")).unwrap_or_else(|| panic!("agent {robot}: {log}"));
        assert!(closed.contains("\"parent_cmdline_readable\":false"), "{closed}");
    }
    assert_clean(&scratch, &run_dir);
}

#[test]
fn a_short_soak_accounts_for_every_run() {
    let scratch = Scratch::new("soak");
    let out = scratch.path("soak");
    let (status, stdout, err) = run_hpr(&["soak", "--runs", "4", "--seed", "3", "--out", out.to_str().unwrap()]);
    assert!(status.success(), "{stdout}\n{err}");
    assert!(stdout.contains("4 runs, 4 accounted for"), "{stdout}");
    assert!(stdout.contains("0 orphan processes, 0 files left in /dev/shm"), "{stdout}");
}

#[test]
fn a_world_killed_at_birth_still_leaves_a_summary() {
    let scratch = Scratch::new("worldbirth");
    let scenario = long_scenario(&scratch, 3);
    let run_dir = scratch.path("run");
    let mut child =
        hpr(&["run", scenario.to_str().unwrap(), "--out", run_dir.to_str().unwrap(), "-q"]).spawn().unwrap();
    let deadline = Instant::now() + WATCHDOG;
    loop {
        if let Some(pid) = world_pid(&run_dir) {
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before its world started");
        assert!(Instant::now() < deadline, "the world never started");
        std::thread::sleep(Duration::from_micros(200));
    }
    let status = wait_with_watchdog(&mut child, "run whose world was killed at birth");
    assert_eq!(status.code(), Some(3));
    let s = summary(&run_dir);
    assert_eq!(s["end_reason"], "world_lost");
    let steps = s["steps"].as_u64().unwrap() as usize;
    for robot in s["robots"].as_array().unwrap() {
        assert_eq!(robot["path"].as_array().unwrap().len(), steps + 1);
        assert_eq!(robot["path"][0], robot["start"]);
    }
    assert_clean(&scratch, &run_dir);
}
