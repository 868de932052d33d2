//! The supervisor of a multi-process run: it starts the world, then one agent per robot,
//! watches them, reports agents that die to the world, turns a signal into a stop, and cleans
//! up; a world that is lost still leaves a summary, rebuilt from its events.

use crate::os::signalled;
use crate::{ProcsError, PREFIX_TAG};
use sim::external::AGENT_SECRET_ENV;
use sim::output::write_summary;
use sim::RunOptions;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};
use world::report::Summary;

/// Knobs of a multi-process run.
#[derive(Clone, Debug)]
pub struct LaunchOptions {
    /// An agent that neither answers nor sends a heartbeat for this long is declared failed.
    pub step_timeout: Duration,
    /// How long the world waits for every agent to say hello.
    pub startup_timeout: Duration,
    /// The binary to run as world and agents (default: this one).
    pub exe: Option<PathBuf>,
    /// The bus between them.
    pub transport: Transport,
}

/// The bus between a run's processes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory (one host).
    #[default]
    Iox,
    /// Zenoh over TCP on this machine's loopback (what `hpr serve` and `hpr join` do across
    /// hosts).
    Zenoh,
}

impl Transport {
    pub fn name(self) -> &'static str {
        match self {
            Transport::Iox => "iox",
            Transport::Zenoh => "zenoh",
        }
    }
}

impl Default for LaunchOptions {
    fn default() -> Self {
        LaunchOptions {
            step_timeout: Duration::from_secs(2),
            startup_timeout: Duration::from_secs(30),
            exe: None,
            transport: Transport::Iox,
        }
    }
}

/// The shortest step timeout a run accepts: agents' heartbeats come every quarter of it, and
/// more often than every 10 ms would be load for nothing.
pub const MIN_STEP_TIMEOUT_MS: u64 = 40;

impl LaunchOptions {
    /// The agents' heartbeat period: a quarter of the step timeout, at most 250 ms, so a
    /// computing agent is never silent for a step timeout.
    pub fn heartbeat(&self) -> Duration {
        (self.step_timeout / 4).clamp(Duration::from_millis(10), Duration::from_millis(250))
    }

    /// The start-up timeout for `n_agents`: the set one, plus 60 ms per agent (a thousand agent
    /// processes take about 15 s to say hello on two cores).
    pub fn startup_for(&self, n_agents: usize) -> Duration {
        self.startup_timeout + Duration::from_millis(60) * n_agents as u32
    }
}

/// What the launcher saw of a run besides the summary.
#[derive(Clone, Debug)]
pub struct LaunchReport {
    pub summary: Summary,
    /// From the first spawn until every agent had said hello.
    pub startup: Duration,
}

/// A loopback endpoint nothing listens on now, for a world started here over Zenoh.
#[cfg(feature = "zenoh")]
fn local_endpoint() -> Result<String, ProcsError> {
    let port = bus::zenoh::free_local_port()
        .map_err(|e| ProcsError::failed(format!("finding a free port for the world: {e}")))?;
    Ok(format!("tcp/127.0.0.1:{port}"))
}

#[cfg(not(feature = "zenoh"))]
fn local_endpoint() -> Result<String, ProcsError> {
    Err(ProcsError::refused(
        "--transport zenoh: this hpr was built without the zenoh feature (cargo build --release --features zenoh)",
    ))
}

/// Runs a scenario as one world and N agent processes; the run folder gets the scenario, the
/// logs, `events.jsonl` and `summary.json`.
pub fn launch(
    scenario_path: &Path,
    n_robots: usize,
    options: &RunOptions,
    dir: &Path,
    launch: &LaunchOptions,
) -> Result<LaunchReport, ProcsError> {
    let exe = match &launch.exe {
        Some(exe) => exe.clone(),
        None => std::env::current_exe().map_err(io("finding the hpr binary".into()))?,
    };
    crate::cleanup::clean_stale_runs();
    let prefix = bus::unique_prefix(PREFIX_TAG);
    tracing::info!(prefix, n_robots, "launching");
    crate::logs::flush();
    let started = Instant::now();
    let endpoint = match launch.transport {
        Transport::Iox => None,
        Transport::Zenoh => Some(local_endpoint()?),
    };
    let run = Run { exe: &exe, prefix: &prefix, endpoint: endpoint.as_deref(), dir, options, launch, n_robots };
    let mut world = run.start_world(scenario_path)?;
    let mut agents: Vec<Option<Child>> = Vec::with_capacity(n_robots);
    // The world must have created every service before an agent opens one.
    let outcome =
        world.wait_for("ready", launch.startup_for(n_robots)).and_then(|()| run.start_agents(&world, &mut agents));
    let (world_status, startup) = supervise(&mut world, &mut agents, outcome.is_err(), started);
    reap(&mut agents);
    // Every process of the run is reaped: its files go without asking iceoryx2 (whose cleanup
    // of hundreds of dead nodes takes a minute).
    match bus::remove_dead_prefix(&prefix) {
        Ok(removed) => tracing::info!(removed, "removed the run's shared memory"),
        Err(e) => tracing::warn!(error = %e, "could not remove all of the run's shared memory"),
    }
    conclude(scenario_path, options, dir, world_status, outcome, startup)
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> ProcsError {
    move |e| ProcsError::failed(format!("{what}: {e}"))
}

/// What a run's processes are started with.
struct Run<'a> {
    exe: &'a Path,
    prefix: &'a str,
    /// Zenoh's loopback endpoint; `None` over iceoryx2.
    endpoint: Option<&'a str>,
    dir: &'a Path,
    options: &'a RunOptions,
    launch: &'a LaunchOptions,
    n_robots: usize,
}

/// The world process as the launcher holds it: its stdin (control lines), the lines it prints
/// (read by a thread), and every agent's secret.
struct WorldChild {
    child: Child,
    stdin: Option<std::process::ChildStdin>,
    lines: mpsc::Receiver<String>,
    secrets: Vec<u64>,
}

impl WorldChild {
    fn tell(&mut self, line: &str) {
        if let Some(stdin) = self.stdin.as_mut() {
            let _ = writeln!(stdin, "{line}");
        }
    }

    /// Waits for the world to print `expected`.
    fn wait_for(&mut self, expected: &str, timeout: Duration) -> Result<(), ProcsError> {
        let deadline = Instant::now() + timeout;
        loop {
            match self.lines.recv_timeout(Duration::from_millis(20)) {
                Ok(line) if line == expected => return Ok(()),
                Ok(_) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) | Err(mpsc::RecvTimeoutError::Timeout)
                    if matches!(self.child.try_wait(), Ok(Some(_))) =>
                {
                    return Err(ProcsError::failed("the world process exited before it was ready (see world.log)"));
                }
                Err(_) if Instant::now() >= deadline => {
                    return Err(ProcsError::failed(format!("the world was not ready within {timeout:?}")));
                }
                Err(_) => {}
            }
        }
    }
}

impl Run<'_> {
    /// Starts `hpr world` and hands it the agents' secrets: the agent gets its own in its
    /// environment, the world all of them on its stdin; a HELLO without the right one is not
    /// believed.
    fn start_world(&self, scenario_path: &Path) -> Result<WorldChild, ProcsError> {
        let (options, launch) = (self.options, self.launch);
        let mut command = crate::os::child_command(self.exe, &self.dir.join("world.log"))?;
        command.arg("world");
        if let Some(endpoint) = self.endpoint {
            command.arg("--transport").arg("zenoh").arg("--listen").arg(endpoint);
        }
        let spec = serde_json::to_string(&options.algo)
            .map_err(|e| ProcsError::failed(format!("the algorithm's spec: {e}")))?;
        command
            .arg("--prefix")
            .arg(self.prefix)
            .arg("--scenario")
            .arg(scenario_path)
            .arg("--out")
            .arg(self.dir)
            .arg("--algo-spec")
            .arg(spec)
            .arg("--solver")
            .arg(&options.solver)
            .arg("--step-timeout-ms")
            .arg(launch.step_timeout.as_millis().to_string())
            .arg("--startup-timeout-ms")
            .arg(launch.startup_for(self.n_robots).as_millis().to_string())
            .arg("--maps")
            .arg(options.maps.name())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped());
        if let Some(seed) = options.seed {
            command.arg("--seed").arg(seed.to_string());
        }
        let mut child = command.spawn().map_err(io("spawning the world".into()))?;
        let (line_tx, lines) = mpsc::channel::<String>();
        let stdout = child.stdout.take().expect("piped");
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if line_tx.send(line).is_err() {
                    break;
                }
            }
        });
        let secrets: Vec<u64> = (0..self.n_robots).map(|_| bus::iox::random_u64() | 1).collect();
        let mut world = WorldChild { stdin: child.stdin.take(), child, lines, secrets };
        let list: Vec<String> = world.secrets.iter().map(|s| format!("{s:016x}")).collect();
        world.tell(&format!("secrets {}", list.join(",")));
        Ok(world)
    }

    /// Starts one `hpr agent` per robot; stops at the first that cannot be started.
    fn start_agents(&self, world: &WorldChild, agents: &mut Vec<Option<Child>>) -> Result<(), ProcsError> {
        for (agent_idx, secret) in world.secrets.iter().enumerate() {
            let log = self.dir.join(format!("agent-{agent_idx}.log"));
            let mut command = crate::os::child_command(self.exe, &log)?;
            command.arg("agent");
            if let Some(endpoint) = self.endpoint {
                command.arg("--transport").arg("zenoh").arg("--connect").arg(endpoint);
            }
            command
                .arg("--prefix")
                .arg(self.prefix)
                .arg("--id")
                .arg(agent_idx.to_string())
                .arg("--world-pid")
                .arg(world.child.id().to_string())
                .arg("--log")
                .arg(&log)
                .arg("--heartbeat-ms")
                .arg(self.launch.heartbeat().as_millis().to_string());
            if let Some(program) = self.options.agents.for_robot(agent_idx) {
                command
                    .arg("--agent-cmd")
                    .arg(program)
                    .arg("--reply-timeout-ms")
                    .arg(self.launch.step_timeout.as_millis().to_string());
            }
            let child = command
                .env(AGENT_SECRET_ENV, format!("{secret:016x}"))
                .spawn()
                .map_err(io(format!("spawning agent {agent_idx}")))?;
            tracing::info!(robot = agent_idx, pid = child.id(), "spawned agent");
            agents.push(Some(child));
        }
        Ok(())
    }
}

/// Watches the run until the world exits (killing it at once when starting the run failed):
/// agents that exit before the world's goodbye are reported to it, and a signal becomes
/// `stop`. Returns the world's status and the start-up time, if every agent said hello.
fn supervise(
    world: &mut WorldChild,
    agents: &mut [Option<Child>],
    failed_to_start: bool,
    started: Instant,
) -> (std::process::ExitStatus, Duration) {
    let mut startup = None;
    let mut stop_sent = false;
    let mut finishing = false;
    let mut reported_dead = vec![false; agents.len()];
    // Exits as events (O(1) per exit); where the kernel cannot, every child is polled.
    const WORLD_KEY: u64 = u64::MAX;
    let mut watch = crate::os::ExitWatch::new().filter(|_| !failed_to_start);
    if let Some(w) = watch.as_mut() {
        let all_watched = w.add(world.child.id(), WORLD_KEY)
            && agents.iter().enumerate().all(|(i, slot)| slot.as_ref().is_none_or(|c| w.add(c.id(), i as u64)));
        if !all_watched {
            tracing::warn!("no pidfd for every child: polling each one every 5 ms");
            watch = None;
        }
    }
    let mut exited = Vec::new();
    // Children whose pidfd said "exited" before they could be reaped (a process's pidfd can
    // become readable when its main thread ends, while its other threads are still ending):
    // looked at again every turn, since their pidfd is no longer watched.
    let mut unreaped: Vec<u64> = Vec::new();
    let status = loop {
        if failed_to_start {
            let _ = world.child.kill();
        }
        while let Ok(line) = world.lines.try_recv() {
            if line == "finishing" {
                finishing = true;
            }
            if line == "agents-ready" && startup.is_none() {
                startup = Some(started.elapsed());
                tracing::info!(startup_ms = started.elapsed().as_secs_f64() * 1e3, "every agent said hello");
                crate::logs::flush();
            }
        }
        if signalled() && !stop_sent {
            stop_sent = true;
            tracing::warn!("signal received: stopping the run");
            world.tell("stop");
        }
        exited.clear();
        match watch.as_mut() {
            Some(w) => w.wait(Duration::from_millis(5), &mut exited),
            None => {
                std::thread::sleep(Duration::from_millis(5));
                exited.push(WORLD_KEY);
                exited.extend(0..agents.len() as u64);
            }
        }
        exited.append(&mut unreaped);
        exited.sort_unstable();
        exited.dedup();
        if exited.contains(&WORLD_KEY) {
            match world.child.try_wait() {
                Ok(Some(status)) => break status,
                _ if watch.is_some() => unreaped.push(WORLD_KEY),
                _ => {}
            }
        }
        for &key in exited.iter().filter(|&&k| k != WORLD_KEY) {
            let agent_idx = key as usize;
            let Some(child) = agents.get_mut(agent_idx).and_then(Option::as_mut) else { continue };
            let reaped = child.try_wait();
            if watch.is_some() && !matches!(reaped, Ok(Some(_))) {
                unreaped.push(key);
            }
            if let Ok(Some(status)) = reaped {
                if finishing {
                    tracing::debug!(robot = agent_idx, %status, "agent exited after the goodbye");
                } else if !reported_dead[agent_idx] {
                    reported_dead[agent_idx] = true;
                    tracing::warn!(robot = agent_idx, %status, "agent exited during the run");
                    world.tell(&format!("dead {agent_idx}"));
                }
                agents[agent_idx] = None;
            }
        }
    };
    world.stdin = None;
    tracing::info!(%status, "world exited");
    (status, startup.unwrap_or_default())
}

/// Agents leave after the world's goodbye; a hung or stopped one is killed (after half a
/// second once a signal stopped the run, which must end within seconds).
fn reap(agents: &mut [Option<Child>]) {
    let patience = if signalled() { Duration::from_millis(500) } else { Duration::from_secs(3) };
    let deadline = Instant::now() + patience;
    for (agent_idx, slot) in agents.iter_mut().enumerate() {
        let Some(child) = slot else { continue };
        loop {
            match child.try_wait() {
                Ok(Some(_)) => break,
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
                _ => {
                    tracing::warn!(robot = agent_idx, "agent still running after the world ended: killing it");
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
            }
        }
    }
}

/// The run's result from the world's status: its summary (with the start-up time), or why
/// there is none. A lost world (killed, crashed; not one that refused its input) still leaves
/// a summary, rebuilt from the steps it wrote, whether it was lost during the run or before it
/// began.
fn conclude(
    scenario_path: &Path,
    options: &RunOptions,
    dir: &Path,
    world_status: std::process::ExitStatus,
    outcome: Result<(), ProcsError>,
    startup: Duration,
) -> Result<LaunchReport, ProcsError> {
    let summary_path = dir.join("summary.json");
    let lost = !world_status.success() && world_status.code() != Some(crate::EXIT_REFUSED);
    let world_lost = |why: String| {
        let what = if summary_path.exists() {
            String::new()
        } else {
            match summary_from_events(scenario_path, options, dir, &why) {
                Ok(steps) => format!("; summary.json rebuilt from the {steps} steps in events.jsonl"),
                Err(e) => format!("; no summary could be rebuilt: {e}"),
            }
        };
        ProcsError::failed(format!("{why}{what}"))
    };
    if let Err(error) = outcome {
        return Err(if lost {
            world_lost(format!("the world process was lost ({world_status}): {error}"))
        } else {
            error
        });
    }
    if !world_status.success() {
        let detail = std::fs::read_to_string(dir.join("world.log"))
            .ok()
            .and_then(|log| log.lines().rev().find(|l| l.contains("ERROR") || l.starts_with("hpr")).map(str::to_string))
            .unwrap_or_default();
        if !lost {
            return Err(ProcsError::refused(format!("the world process failed ({world_status}); {detail}")));
        }
        return Err(world_lost(format!("the world process was lost ({world_status}); {detail}")));
    }
    let text = std::fs::read_to_string(&summary_path).map_err(io(format!("reading {}", summary_path.display())))?;
    let mut summary: Summary = serde_json::from_str(&text)
        .map_err(|e| ProcsError::failed(format!("reading {}: {e}", summary_path.display())))?;
    summary.timing.startup_ms = startup.as_secs_f64() * 1e3;
    write_summary(dir, &summary).map_err(io(format!("writing {}", summary_path.display())))?;
    Ok(LaunchReport { summary, startup })
}

/// Writes `summary.json` for a run whose world was lost, from the scenario and the events the
/// world flushed after every step (`sim::output::rebuild_summary`, which `hpr recover` shares);
/// returns the number of steps it covers.
fn summary_from_events(scenario_path: &Path, options: &RunOptions, dir: &Path, why: &str) -> Result<usize, String> {
    let scenario = scenarios::load(scenario_path).map_err(|e| e.to_string())?;
    let info = sim::output::RunInfo::new(&scenario, options, "processes");
    let rebuilt =
        sim::output::rebuild_summary(dir, &scenario, &info, |_| why.to_string()).map_err(|e| e.to_string())?;
    Ok(rebuilt.steps)
}
