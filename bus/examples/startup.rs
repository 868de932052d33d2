//! How long the iceoryx2 bus takes to come up and go down with N agent threads: world creation,
//! until every agent passed the HELLO/START barrier, and the shutdown handshake.
//!
//! `cargo run --release -p bus --example startup -- 2 8 32 64`

use std::thread;
use std::time::{Duration, Instant};

use bus::{AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};

const PATIENCE: Duration = Duration::from_secs(60);

fn main() -> Result<(), BusError> {
    bus::init_iceoryx_logging();
    let agent_counts: Vec<usize> =
        std::env::args().skip(1).map(|arg| arg.parse().expect("agent counts are numbers")).collect();
    let agent_counts = if agent_counts.is_empty() { vec![2, 8, 32, 64] } else { agent_counts };

    println!("agents  create     ready      shutdown   shm files");
    for n_agents in agent_counts {
        let prefix = bus::unique_prefix("startup");
        let started = Instant::now();
        let mut world = IoxWorld::create(&prefix, n_agents, BusOptions::default())?;
        let created = started.elapsed();
        let agents: Vec<_> = (0..n_agents)
            .map(|agent_idx| {
                let prefix = prefix.clone();
                thread::spawn(move || -> Result<(), BusError> {
                    let mut agent = IoxAgent::open(&prefix, agent_idx, BusOptions::default())?;
                    match agent.recv(PATIENCE) {
                        Err(BusError::WorldGone) => Ok(()),
                        other => panic!("agent {agent_idx}: expected the shutdown, got {other:?}"),
                    }
                })
            })
            .collect();
        world.wait_for_agents(PATIENCE)?;
        let ready = started.elapsed();
        let shm_files = std::fs::read_dir("/dev/shm")
            .map(|entries| entries.flatten().filter(|e| e.file_name().to_string_lossy().starts_with(&prefix)).count())
            .unwrap_or(0);
        let shutdown_started = Instant::now();
        world.shutdown(PATIENCE)?;
        let shutdown = shutdown_started.elapsed();
        for agent in agents {
            agent.join().expect("agent thread")?;
        }
        bus::remove_prefix_leftovers(&prefix)?;
        println!("{n_agents:6}  {created:9.1?}  {ready:9.1?}  {shutdown:9.1?}  {shm_files}");
    }
    Ok(())
}
