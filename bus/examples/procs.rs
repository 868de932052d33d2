//! Lockstep ticks per second over iceoryx2 with one agent PROCESS per agent, the way
//! `hpr bench bus` measures it, but without the launcher: each tick the world sends every agent
//! one payload and receives one answer from each. Also prints the start-up time (spawn of the
//! first agent until every agent said hello).
//!
//! `cargo run --release -p bus --example procs -- [--ticks T] [--payload BYTES] N...`

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bus::{AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};

const AGENT_ARG: &str = "--agent";

fn main() -> Result<(), BusError> {
    bus::init_iceoryx_logging();
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some(AGENT_ARG) {
        return agent(&args[1], args[2].parse().expect("an agent index"));
    }
    let (mut ticks, mut payload, mut agent_counts) = (2000, 1024, Vec::new());
    let mut args = args.into_iter();
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--ticks" => ticks = args.next().and_then(|v| v.parse().ok()).expect("--ticks T"),
            "--payload" => payload = args.next().and_then(|v| v.parse().ok()).expect("--payload BYTES"),
            n => agent_counts.push(n.parse().expect("agent counts are numbers")),
        }
    }
    if agent_counts.is_empty() {
        agent_counts = vec![2, 8, 32, 64];
    }
    println!("agents    ticks    ticks/s  startup ms");
    for n_agents in agent_counts {
        let (rate, startup) = world(n_agents, ticks, payload)?;
        println!("{n_agents:6}  {ticks:7}  {rate:9.0}  {:10.1}", startup.as_secs_f64() * 1e3);
    }
    Ok(())
}

fn world(n_agents: usize, ticks: usize, payload: usize) -> Result<(f64, Duration), BusError> {
    let exe = std::env::current_exe().expect("the example's path");
    let prefix = bus::unique_prefix("busprocs");
    let mut world = IoxWorld::create(&prefix, n_agents, BusOptions::default())?;
    let started = Instant::now();
    let mut children: Vec<_> = (0..n_agents)
        .map(|agent_idx| {
            Command::new(&exe)
                .args([AGENT_ARG, &prefix, &agent_idx.to_string()])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .spawn()
                .expect("spawning an agent process")
        })
        .collect();
    let result = world.wait_for_agents(Duration::from_secs(30)).map(|()| started.elapsed()).and_then(|startup| {
        let msg = vec![7u8; payload];
        let mut buf = Vec::new();
        let mut run = |count: usize| -> Result<(), BusError> {
            for _ in 0..count {
                for agent_idx in 0..n_agents {
                    world.send(agent_idx, &msg)?;
                }
                for _ in 0..n_agents {
                    if world.recv_into(&mut buf, Duration::from_secs(5))?.is_none() {
                        return Err(BusError::NotReady("an agent stopped answering"));
                    }
                }
            }
            Ok(())
        };
        run(10)?;
        let timed = Instant::now();
        run(ticks)?;
        Ok((ticks as f64 / timed.elapsed().as_secs_f64(), startup))
    });
    let shutdown = world.shutdown(Duration::from_secs(3));
    for child in &mut children {
        let _ = child.wait();
    }
    bus::remove_prefix_leftovers(&prefix)?;
    let result = result?;
    shutdown?;
    Ok(result)
}

/// Echoes every message back until the world says goodbye.
fn agent(prefix: &str, agent_idx: usize) -> Result<(), BusError> {
    let mut link = IoxAgent::open(prefix, agent_idx, BusOptions::default())?;
    let mut buf = Vec::new();
    loop {
        match link.recv_into(&mut buf, Duration::from_millis(100)) {
            Ok(Some(_)) => link.send(&buf)?,
            Ok(None) => {}
            Err(BusError::WorldGone) => return Ok(()),
            Err(e) => return Err(e),
        }
    }
}
