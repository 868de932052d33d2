//! `hpr soak`: many multi-process runs with random faults, each checked from outside.
//!
//! Every run is a generated scenario (radio loss 0.3) run by a child `hpr run`; while it runs,
//! random agents are killed (`SIGKILL`) or stopped (`SIGSTOP`) at random moments, and now and
//! then the world is killed. After each run: a `summary.json` exists; every robot the faults
//! did not touch got home (unless the world was killed, when the summary must say
//! `world_lost`); no process of the run is left; nothing of its prefix is left in /dev/shm.
//! The faults are drawn from `--seed`, so a soak can be repeated; what the processes make of
//! them depends on timing, which is the point.
//!
//! With network faults (`hpr soak --network-faults`) each run is served instead (`hpr serve`
//! and one `hpr join` per robot over Zenoh on loopback) while a stranger without the token
//! attacks the port: a hostile Zenoh session ([`bus::zenoh::hostile`]) that replays, alters
//! and forges frames on every key it sees and floods HELLOs, and idle TCP connections opened
//! before the joins. Such a run must end as the same scenario run in one process does: the
//! same `events.jsonl`, byte for byte, every joiner exiting 0, and the stranger must have seen
//! no frame holding the token.

use crate::ProcsError;
use protocol::rng::Stream;
use scenarios::generate::{try_generate, GeneratorConfig};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// What to soak.
#[derive(Clone, Debug)]
pub struct SoakOptions {
    pub runs: usize,
    pub seed: u64,
    pub out: PathBuf,
    pub exe: PathBuf,
    /// Kill a run still going after this long (counted as a failure).
    pub run_timeout: Duration,
    /// Serve each run under a hostile session and idle connections instead of killing and
    /// stopping its processes.
    pub network_faults: bool,
}

/// One run's outcome.
#[derive(Clone, Debug, Default)]
pub struct SoakRun {
    pub index: usize,
    pub robots: usize,
    pub killed: Vec<usize>,
    pub stopped: Vec<usize>,
    pub world_killed: bool,
    pub exit_code: Option<i32>,
    pub summary: bool,
    pub end_reason: String,
    /// Robots untouched by the faults that did not get home (world alive).
    pub stranded: Vec<usize>,
    pub orphans: usize,
    pub leftovers: usize,
    pub timed_out: bool,
    /// Network faults: what the hostile session did, and whether the run was unchanged.
    pub network: Option<NetworkFaults>,
}

/// A served run's network faults and what they changed.
#[derive(Clone, Debug, Default)]
pub struct NetworkFaults {
    /// Idle TCP connections opened before the joins.
    pub idle_connections: usize,
    /// Frames the hostile session saw, and put (replays, altered copies, forgeries, HELLOs).
    pub frames_seen: usize,
    pub frames_put: usize,
    /// Frames it saw that held the token (must be none).
    pub token_seen: usize,
    /// Joiners that did not exit 0.
    pub joiners_failed: usize,
    /// Whether `events.jsonl` is the in-process run's, byte for byte.
    pub same_events: bool,
}

impl SoakRun {
    pub fn ok(&self) -> bool {
        let network_ok =
            self.network.as_ref().is_none_or(|n| n.token_seen == 0 && n.joiners_failed == 0 && n.same_events);
        self.summary
            && self.stranded.is_empty()
            && self.orphans == 0
            && self.leftovers == 0
            && !self.timed_out
            && network_ok
    }
}

/// The totals a soak prints.
#[derive(Clone, Debug, Default)]
pub struct SoakTotals {
    pub runs: usize,
    pub accounted: usize,
    pub agents_killed: usize,
    pub agents_stopped: usize,
    pub worlds_killed: usize,
    pub summaries: usize,
    pub stranded: usize,
    pub orphans: usize,
    pub leftovers: usize,
    pub timeouts: usize,
}

pub fn soak(options: &SoakOptions, mut report: impl FnMut(&SoakRun)) -> Result<SoakTotals, ProcsError> {
    let io = |what: &Path| {
        let what = what.display().to_string();
        move |e: std::io::Error| ProcsError::failed(format!("{what}: {e}"))
    };
    std::fs::create_dir_all(&options.out).map_err(io(&options.out))?;
    let mut totals = SoakTotals::default();
    for index in 0..options.runs {
        let run = if options.network_faults { soak_served_one(options, index)? } else { soak_one(options, index)? };
        totals.runs += 1;
        totals.accounted += usize::from(run.ok());
        totals.agents_killed += run.killed.len();
        totals.agents_stopped += run.stopped.len();
        totals.worlds_killed += usize::from(run.world_killed);
        totals.summaries += usize::from(run.summary);
        totals.stranded += run.stranded.len();
        totals.orphans += run.orphans;
        totals.leftovers += run.leftovers;
        totals.timeouts += usize::from(run.timed_out);
        report(&run);
    }
    Ok(totals)
}

/// Run `index`'s scenario, written to its folder: the folder, the scenario file and the robots.
fn soak_scenario(
    options: &SoakOptions,
    index: usize,
    rng: &mut Stream,
) -> Result<(PathBuf, PathBuf, usize), ProcsError> {
    let n_robots = 3 + rng.below(6) as usize;
    let n_nodes = 60 + rng.below(140) as usize;
    // Sparse: long paths, so a run lasts long enough to be hit mid-way.
    let mut config = GeneratorConfig {
        n_nodes,
        n_robots,
        edge_prob: (1.3 + 0.7 * rng.unit()) * (n_nodes as f64).ln() / n_nodes as f64,
        n_types: 1 + rng.below(3) as usize,
        seed: rng.below(1 << 32),
        ..GeneratorConfig::default()
    };
    config.params.loss_probability = 0.3;
    let scenario = try_generate(&config).map_err(|e| ProcsError::failed(format!("soak run {index}: {e}")))?;
    let dir = options.out.join(format!("run-{index:03}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| ProcsError::failed(format!("{}: {e}", dir.display())))?;
    let file = dir.join("scenario.toml");
    std::fs::write(&file, scenarios::to_toml(&scenario))
        .map_err(|e| ProcsError::failed(format!("{}: {e}", file.display())))?;
    Ok((dir, file, n_robots))
}

fn soak_one(options: &SoakOptions, index: usize) -> Result<SoakRun, ProcsError> {
    let mut rng = Stream::new(protocol::rng::stream_seed(options.seed, 0x50a4, index as u64));
    let (dir, file, n_robots) = soak_scenario(options, index, &mut rng)?;
    let run_dir = dir.join("run");
    let mut child = Command::new(&options.exe)
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&run_dir)
        .arg("-q")
        .args(["--step-timeout-ms", "400", "--startup-timeout-ms", "2000"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| ProcsError::failed(format!("running hpr run: {e}")))?;
    let launcher = child.id();
    let mut run = SoakRun { index, robots: n_robots, ..SoakRun::default() };
    // The faults: when (during the start-up, or after a number of completed steps) and to whom.
    let mut faults: Vec<(When, Fault)> = Vec::new();
    let when = |rng: &mut Stream| {
        if rng.below(3) == 0 {
            When::After(Duration::from_millis(rng.below(40)))
        } else {
            When::Step(rng.below(12) as usize)
        }
    };
    for _ in 0..1 + rng.below(3) {
        let at = when(&mut rng);
        let robot = rng.below(n_robots as u64) as usize;
        let fault = if rng.below(2) == 0 { Fault::Kill(robot) } else { Fault::Stop(robot) };
        faults.push((at, fault));
    }
    if rng.below(8) == 0 {
        faults.push((when(&mut rng), Fault::World));
    }
    let started = Instant::now();
    let events = run_dir.join("events.jsonl");
    let steps_done = || std::fs::read_to_string(&events).map_or(0, |t| t.lines().count());
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| ProcsError::failed(format!("waiting for hpr run: {e}")))? {
            break Some(status);
        }
        if started.elapsed() > options.run_timeout {
            let _ = child.kill();
            let _ = child.wait();
            run.timed_out = true;
            break None;
        }
        // events.jsonl is read only while a fault waits for a step.
        let done = if faults.iter().any(|(at, _)| matches!(at, When::Step(_))) { steps_done() } else { 0 };
        let due: Vec<Fault> = faults
            .iter()
            .filter(|(at, _)| match at {
                When::After(t) => started.elapsed() >= *t,
                When::Step(k) => done >= *k,
            })
            .map(|(_, f)| *f)
            .collect();
        faults.retain(|(at, _)| match at {
            When::After(t) => started.elapsed() < *t,
            When::Step(k) => done < *k,
        });
        for fault in due {
            let target = match fault {
                Fault::Kill(robot) | Fault::Stop(robot) => child_process(launcher, "agent", Some(robot)),
                Fault::World => child_process(launcher, "world", None),
            };
            let Some(pid) = target else { continue };
            let signal = if matches!(fault, Fault::Stop(_)) { libc::SIGSTOP } else { libc::SIGKILL };
            // SAFETY: signals a process this soak's child started.
            unsafe { libc::kill(pid as i32, signal) };
            match fault {
                Fault::Kill(robot) if !run.killed.contains(&robot) && !run.stopped.contains(&robot) => {
                    run.killed.push(robot)
                }
                Fault::Stop(robot) if !run.killed.contains(&robot) && !run.stopped.contains(&robot) => {
                    run.stopped.push(robot)
                }
                Fault::World => run.world_killed = true,
                _ => {}
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    run.exit_code = status.and_then(|s| s.code());
    let summary = read_summary(&run_dir);
    run.summary = summary.is_some();
    if let Some(summary) = &summary {
        run.end_reason = summary["end_reason"].as_str().unwrap_or_default().to_string();
        if run.end_reason != "world_lost" {
            let robots = summary["robots"].as_array().cloned().unwrap_or_default();
            for (i, robot) in robots.iter().enumerate() {
                let touched = run.killed.contains(&i) || run.stopped.contains(&i);
                if !touched && robot["reached"] != true {
                    run.stranded.push(i);
                }
            }
        }
    }
    // Whatever the run did, nothing of it may be left: give the kernel a moment to reap.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        run.orphans = processes_mentioning(&run_dir).len();
        if run.orphans == 0 || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for pid in processes_mentioning(&run_dir) {
        // SAFETY: an orphan of this soak's run; counted above, now removed.
        unsafe { libc::kill(pid as i32, libc::SIGKILL) };
    }
    run.leftovers = prefix_of(&run_dir).map_or(0, |prefix| files_with_prefix(&prefix));
    Ok(run)
}

/// One served run under network faults (see the module's documentation).
#[cfg(feature = "zenoh")]
fn soak_served_one(options: &SoakOptions, index: usize) -> Result<SoakRun, ProcsError> {
    use bus::zenoh::hostile::{Hostile, HostileOptions};
    let mut rng = Stream::new(protocol::rng::stream_seed(options.seed, 0x50a5, index as u64));
    let (dir, file, n_robots) = soak_scenario(options, index, &mut rng)?;
    let fail =
        |what: &'static str| move |e: std::io::Error| ProcsError::failed(format!("soak run {index}: {what}: {e}"));
    let quiet = |command: &mut Command| {
        command.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    };
    // The reference: the same scenario in one process.
    let reference = dir.join("in-process");
    let mut command = Command::new(&options.exe);
    command.arg("run").arg(&file).arg("--in-process").arg("--out").arg(&reference).arg("-q");
    quiet(&mut command);
    command.status().map_err(fail("running hpr run --in-process"))?;
    let port = bus::zenoh::free_local_port().map_err(fail("finding a free port"))?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let token = bus::iox::random_u64() | 1;
    let token_hex = format!("{token:016x}");
    let run_dir = dir.join("run");
    let mut command = Command::new(&options.exe);
    command.arg("serve").arg(&file).args(["--listen", &endpoint]).arg("--out").arg(&run_dir);
    command.args(["--join-timeout-s", "30", "-q"]).env("HPR_JOIN_TOKEN", &token_hex);
    quiet(&mut command);
    let mut server = command.spawn().map_err(fail("running hpr serve"))?;
    let mut run = SoakRun { index, robots: n_robots, ..SoakRun::default() };
    let mut network = NetworkFaults::default();
    let hostile =
        Hostile::attach(&endpoint, HostileOptions { n_robots, ..HostileOptions::default() }, Duration::from_secs(20))
            .map_err(|e| ProcsError::failed(format!("soak run {index}: {e}")))?;
    // Idle connections: opened, never a word said.
    let idle: Vec<std::net::TcpStream> =
        (0..20 + rng.below(100)).filter_map(|_| std::net::TcpStream::connect(("127.0.0.1", port)).ok()).collect();
    network.idle_connections = idle.len();
    let mut joiners = Vec::new();
    for robot in 0..n_robots {
        let mut command = Command::new(&options.exe);
        command.args(["join", &endpoint, "--robot", &robot.to_string(), "--timeout-s", "30"]);
        command.env("HPR_JOIN_TOKEN", &token_hex);
        quiet(&mut command);
        joiners.push(command.spawn().map_err(fail("running hpr join"))?);
    }
    let started = Instant::now();
    let wait = |child: &mut std::process::Child, timed_out: &mut bool| loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if started.elapsed() > options.run_timeout => {
                let _ = child.kill();
                let _ = child.wait();
                *timed_out = true;
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(_) => break None,
        }
    };
    let status = wait(&mut server, &mut run.timed_out);
    for joiner in &mut joiners {
        let status = wait(joiner, &mut run.timed_out);
        network.joiners_failed += usize::from(status.is_none_or(|s| !s.success()));
    }
    drop(idle);
    let report = hostile.finish();
    network.frames_seen = report.frames_seen;
    network.frames_put = report.replayed + report.altered + report.forged + report.hellos;
    network.token_seen = report.frames_holding(token);
    run.exit_code = status.and_then(|s| s.code());
    let summary = read_summary(&run_dir);
    run.summary = summary.is_some();
    if let Some(summary) = &summary {
        run.end_reason = summary["end_reason"].as_str().unwrap_or_default().to_string();
        let robots = summary["robots"].as_array().cloned().unwrap_or_default();
        run.stranded = (0..robots.len()).filter(|&i| robots[i]["reached"] != true).collect();
    }
    let events = |dir: &Path| std::fs::read(dir.join("events.jsonl")).ok();
    network.same_events = events(&run_dir).is_some() && events(&run_dir) == events(&reference);
    // The joiners were waited for (or killed) above; the world names the run's folder.
    run.orphans = processes_mentioning(&run_dir).len();
    run.network = Some(network);
    Ok(run)
}

#[cfg(not(feature = "zenoh"))]
fn soak_served_one(_: &SoakOptions, _: usize) -> Result<SoakRun, ProcsError> {
    Err(ProcsError::refused("network faults need the Zenoh transport (feature `zenoh`)"))
}

#[derive(Clone, Copy, Debug)]
enum When {
    After(Duration),
    Step(usize),
}

#[derive(Clone, Copy, Debug)]
enum Fault {
    Kill(usize),
    Stop(usize),
    World,
}

/// A run folder's `summary.json`, if there is one that parses.
fn read_summary(run_dir: &Path) -> Option<serde_json::Value> {
    std::fs::read_to_string(run_dir.join("summary.json")).ok().and_then(|t| serde_json::from_str(&t).ok())
}

/// The pid of the launcher's child running `role` (`agent` with `--id robot`, or `world`).
fn child_process(launcher: u32, role: &str, robot: Option<usize>) -> Option<u32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else { continue };
        let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        if ppid != Some(launcher) {
            continue;
        }
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let args: Vec<String> = cmdline.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
        if args.get(1).map(String::as_str) != Some(role) {
            continue;
        }
        let id = args.iter().position(|a| a == "--id").and_then(|i| args.get(i + 1)?.parse::<usize>().ok());
        if robot.is_none() || id == robot {
            return Some(pid);
        }
    }
    None
}

/// Live processes whose command line names `dir` (a run's launcher, world and agents do).
fn processes_mentioning(dir: &Path) -> Vec<u32> {
    let needle = dir.to_string_lossy().into_owned();
    crate::os::command_lines()
        .into_iter()
        .filter(|(pid, line)| line.contains(&needle) && crate::os::process_alive(*pid))
        .map(|(pid, _)| pid)
        .collect()
}

/// The run's prefix, from the launcher's "launching" line.
fn prefix_of(run_dir: &Path) -> Option<String> {
    let log = std::fs::read_to_string(run_dir.join("launcher.log")).ok()?;
    log.lines().find_map(|line| {
        let value: serde_json::Value = serde_json::from_str(line).ok()?;
        (value.get("message")?.as_str()? == "launching").then(|| value.get("prefix")?.as_str().map(str::to_string))?
    })
}

fn files_with_prefix(prefix: &str) -> usize {
    fn walk(dir: &Path, prefix: &str) -> usize {
        let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
        entries
            .flatten()
            .map(|entry| {
                let path = entry.path();
                if entry.file_type().is_ok_and(|t| t.is_dir()) {
                    walk(&path, prefix)
                } else {
                    usize::from(entry.file_name().to_string_lossy().starts_with(prefix))
                }
            })
            .sum()
    }
    walk(Path::new("/dev/shm"), prefix)
}
