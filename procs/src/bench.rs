//! `hpr bench`: speed figures that tests must not assert.
//!
//! - `bus`: lockstep ticks per second with idle robots (the world sends one payload to every
//!   agent, every agent answers with one payload), over iceoryx2 with one process per agent
//!   and over the in-memory bus with one thread per agent, plus the start-up time of the
//!   agent processes.
//! - `run`: the same scenario in one process and in processes, wall time without start-up.

use crate::os::child_command_plain;
use crate::ProcsError;
use crate::PREFIX_TAG;
use bus::{AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};
use std::time::{Duration, Instant};

/// One row of the bus benchmark.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BusRow {
    pub transport: &'static str,
    pub n_agents: usize,
    pub ticks: usize,
    pub ticks_per_second: f64,
    /// Processes only: spawn of the first agent until every agent said hello.
    pub startup_ms: Option<f64>,
}

fn lockstep<L: WorldLink>(link: &mut L, ticks: usize, payload: &[u8]) -> Result<f64, BusError> {
    let n = link.n_agents();
    let mut buffer = Vec::new();
    // One warm-up tick so that segments are mapped before timing starts.
    let mut run_ticks = |count: usize, link: &mut L| -> Result<(), BusError> {
        for _ in 0..count {
            for agent_idx in 0..n {
                link.send(agent_idx, payload)?;
            }
            let mut answered = 0;
            while answered < n {
                if link.recv_into(&mut buffer, Duration::from_secs(5))?.is_some() {
                    answered += 1;
                } else {
                    return Err(BusError::NotReady("an agent stopped answering during the benchmark"));
                }
            }
        }
        Ok(())
    };
    run_ticks(10, link)?;
    let t0 = Instant::now();
    run_ticks(ticks, link)?;
    Ok(ticks as f64 / t0.elapsed().as_secs_f64())
}

/// Echoes every message back with a payload of the same size until the world says goodbye.
pub fn echo_agent<L: AgentLink>(link: &mut L) -> Result<(), BusError> {
    let mut buffer = Vec::new();
    loop {
        match link.recv_into(&mut buffer, Duration::from_millis(100)) {
            Ok(Some(_)) => link.send(&buffer)?,
            Ok(None) => {}
            Err(BusError::WorldGone) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}

/// The hidden `hpr bench-agent`: one echoing agent process, over iceoryx2 under `prefix`, or
/// over Zenoh to the world at `prefix` when it is an endpoint (`tcp/...`).
pub fn bench_agent_process(prefix: &str, id: usize) -> Result<(), ProcsError> {
    bus::init_iceoryx_logging();
    let fail = |e: BusError| ProcsError::failed(format!("bench agent {id}: {e}"));
    #[cfg(feature = "zenoh")]
    if prefix.starts_with("tcp/") {
        let mut link = bus::zenoh::ZenohAgent::join(prefix, id, BusOptions::default()).map_err(fail)?;
        return echo_agent(&mut link).map_err(fail);
    }
    let mut link = IoxAgent::open(prefix, id, BusOptions::default()).map_err(fail)?;
    echo_agent(&mut link).map_err(fail)
}

/// Lockstep over Zenoh on loopback TCP with `n_agents` echo processes.
#[cfg(feature = "zenoh")]
pub fn bench_zenoh(n_agents: usize, ticks: usize, payload: usize) -> Result<BusRow, ProcsError> {
    use bus::zenoh::{Admission, ZenohWorld};
    let exe = std::env::current_exe().map_err(|e| ProcsError::failed(e.to_string()))?;
    let fail = |e: BusError| ProcsError::failed(format!("bench over zenoh: {e}"));
    let port = bus::zenoh::free_local_port().map_err(|e| ProcsError::failed(format!("a free port: {e}")))?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut link =
        ZenohWorld::listen(std::slice::from_ref(&endpoint), n_agents, BusOptions::default(), Admission::Open)
            .map_err(fail)?;
    let t0 = Instant::now();
    let mut children = Vec::new();
    for id in 0..n_agents {
        let mut command = child_command_plain(&exe);
        command.arg("bench-agent").arg("--prefix").arg(&endpoint).arg("--id").arg(id.to_string());
        children.push(command.spawn().map_err(|e| ProcsError::failed(format!("spawning: {e}")))?);
    }
    let barrier = link.wait_for_agents(Duration::from_secs(60)).map(|()| t0.elapsed());
    let result = barrier.and_then(|startup| Ok((startup, lockstep(&mut link, ticks, &vec![7u8; payload])?)));
    let _ = link.shutdown(Duration::from_secs(3));
    for mut child in children {
        let _ = child.wait();
    }
    let (startup, rate) = result.map_err(fail)?;
    Ok(BusRow {
        transport: "zenoh processes",
        n_agents,
        ticks,
        ticks_per_second: rate,
        startup_ms: Some(startup.as_secs_f64() * 1e3),
    })
}

/// Lockstep over iceoryx2 with `n_agents` echo processes.
pub fn bench_iox(n_agents: usize, ticks: usize, payload: usize) -> Result<BusRow, ProcsError> {
    let exe = std::env::current_exe().map_err(|e| ProcsError::failed(e.to_string()))?;
    let prefix = bus::unique_prefix(PREFIX_TAG);
    let fail = |e: BusError| ProcsError::failed(format!("bench over iceoryx2: {e}"));
    let mut link = IoxWorld::create(&prefix, n_agents, BusOptions::default()).map_err(fail)?;
    let t0 = Instant::now();
    let mut children = Vec::new();
    for id in 0..n_agents {
        let mut command = child_command_plain(&exe);
        command.arg("bench-agent").arg("--prefix").arg(&prefix).arg("--id").arg(id.to_string());
        children.push(command.spawn().map_err(|e| ProcsError::failed(format!("spawning: {e}")))?);
    }
    let barrier = link.wait_for_agents(Duration::from_secs(30)).map(|()| t0.elapsed());
    let result = barrier.and_then(|startup| Ok((startup, lockstep(&mut link, ticks, &vec![7u8; payload])?)));
    let _ = link.shutdown(Duration::from_secs(3));
    for mut child in children {
        let _ = child.wait();
    }
    let _ = bus::remove_prefix_leftovers(&prefix);
    let (startup, rate) = result.map_err(fail)?;
    Ok(BusRow {
        transport: "iceoryx2 processes",
        n_agents,
        ticks,
        ticks_per_second: rate,
        startup_ms: Some(startup.as_secs_f64() * 1e3),
    })
}

/// Lockstep over the in-memory bus with `n_agents` echo threads.
pub fn bench_memory(n_agents: usize, ticks: usize, payload: usize) -> Result<BusRow, ProcsError> {
    let (mut link, agents) = bus::memory::pair(n_agents);
    let rate = std::thread::scope(|scope| {
        for mut agent in agents {
            scope.spawn(move || echo_agent(&mut agent));
        }
        let rate = lockstep(&mut link, ticks, &vec![7u8; payload]);
        let _ = link.shutdown(Duration::from_secs(3));
        rate
    })
    .map_err(|e| ProcsError::failed(format!("bench over memory: {e}")))?;
    Ok(BusRow { transport: "memory threads", n_agents, ticks, ticks_per_second: rate, startup_ms: None })
}

/// One row of the idle-agents benchmark: what `n_agents` agent processes cost while they wait.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IdleRow {
    pub n_agents: usize,
    /// `before-start`: every agent opened its bus and said HELLO, the world has not answered;
    /// `in-run`: after START, no message comes (as while a leader plans).
    pub phase: &'static str,
    pub seconds: f64,
    /// CPU time of all agent processes (every thread), per second of waiting.
    pub cpu_ms_per_s: f64,
    /// Context switches of all agent processes per second of waiting.
    pub switches_per_s: f64,
}

/// CPU nanoseconds and context switches of every thread of `pid`, from `/proc`.
fn process_cpu(pid: u32) -> (u64, u64) {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return (0, 0) };
    let mut cpu_ns = 0;
    let mut switches = 0;
    for task in tasks.flatten() {
        if let Ok(stat) = std::fs::read_to_string(task.path().join("schedstat")) {
            cpu_ns += stat.split_whitespace().next().and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
        }
        if let Ok(status) = std::fs::read_to_string(task.path().join("status")) {
            for line in status.lines() {
                if let Some(v) = line
                    .strip_prefix("voluntary_ctxt_switches:")
                    .or_else(|| line.strip_prefix("nonvoluntary_ctxt_switches:"))
                {
                    switches += v.trim().parse::<u64>().unwrap_or(0);
                }
            }
        }
    }
    (cpu_ns, switches)
}

fn measure_idle(children: &[std::process::Child], n_agents: usize, phase: &'static str, seconds: f64) -> IdleRow {
    let total = |children: &[std::process::Child]| {
        children.iter().map(|c| process_cpu(c.id())).fold((0, 0), |(a, b), (c, d)| (a + c, b + d))
    };
    let (cpu0, sw0) = total(children);
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let (cpu1, sw1) = total(children);
    let elapsed = t0.elapsed().as_secs_f64();
    IdleRow {
        n_agents,
        phase,
        seconds: elapsed,
        cpu_ms_per_s: (cpu1.saturating_sub(cpu0)) as f64 / 1e6 / elapsed,
        switches_per_s: (sw1.saturating_sub(sw0)) as f64 / elapsed,
    }
}

/// `hpr bench idle`: `n_agents` real agent processes (`hpr agent`, of `agent_exe`: this binary
/// or another build, for before and after) that wait, first for START (the world holds back
/// its answer to their HELLOs), then, for agents of this build, after START with no message
/// coming. Measures their CPU and context switches per second of waiting; an agent that truly
/// blocks costs about nothing.
pub fn bench_idle(
    n_agents: usize,
    seconds: f64,
    agent_exe: Option<&std::path::Path>,
) -> Result<Vec<IdleRow>, ProcsError> {
    use sim::external::AGENT_SECRET_ENV;
    let own = std::env::current_exe().map_err(|e| ProcsError::failed(e.to_string()))?;
    let exe = agent_exe.unwrap_or(&own);
    let prefix = bus::unique_prefix(PREFIX_TAG);
    let logs = std::env::temp_dir().join(format!("hpr-bench-idle-{}", std::process::id()));
    std::fs::create_dir_all(&logs).map_err(|e| ProcsError::failed(format!("{}: {e}", logs.display())))?;
    let fail = |e: BusError| ProcsError::failed(format!("bench idle: {e}"));
    let secrets: Vec<u64> = (0..n_agents).map(|_| bus::iox::random_u64() | 1).collect();
    let mut link =
        IoxWorld::create_with_secrets(&prefix, n_agents, BusOptions::default(), Some(secrets.clone())).map_err(fail)?;
    let mut children = Vec::new();
    let mut result = (|| {
        for (id, secret) in secrets.iter().enumerate() {
            let mut command = child_command_plain(exe);
            command
                .arg("agent")
                .arg("--prefix")
                .arg(&prefix)
                .arg("--id")
                .arg(id.to_string())
                .arg("--world-pid")
                .arg(std::process::id().to_string())
                .arg("--log")
                .arg(logs.join(format!("agent-{id}.log")))
                .env(AGENT_SECRET_ENV, format!("{secret:016x}"))
                .stderr(std::process::Stdio::null());
            children.push(command.spawn().map_err(|e| ProcsError::failed(format!("spawning agent {id}: {e}")))?);
        }
        // Every agent has said HELLO once its log says so; waiting a while is simpler and enough.
        std::thread::sleep(Duration::from_millis(500 + 5 * n_agents as u64));
        let mut rows = vec![measure_idle(&children, n_agents, "before-start", seconds)];
        if agent_exe.is_none() {
            link.wait_for_agents(Duration::from_secs(60)).map_err(fail)?;
            std::thread::sleep(Duration::from_millis(200));
            rows.push(measure_idle(&children, n_agents, "in-run", seconds));
        }
        Ok(rows)
    })();
    if agent_exe.is_none() && result.is_ok() {
        if let Err(e) = link.shutdown(Duration::from_secs(10)) {
            result = Err(fail(e));
        }
    } else {
        drop(link);
    }
    for child in &mut children {
        let _ = child.kill();
        let _ = child.wait();
    }
    let _ = bus::remove_prefix_leftovers(&prefix);
    let _ = std::fs::remove_dir_all(&logs);
    result
}
