//! What the bus tests share: a harness per implementation that runs a world body on the test's
//! thread and one agent body per agent on its own thread, each end built on the thread that
//! uses it (iceoryx2 ports are `!Send`), and the shared-memory leftover checks.

#![allow(dead_code)]

use std::path::Path;
use std::thread;
use std::time::Duration;

use bus::{memory, AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};

/// Generous bound for waits that should end quickly. It is a watchdog that turns a hang into a
/// failure, not a speed requirement.
pub const WATCHDOG: Duration = Duration::from_secs(60);

/// What an agent does after its test body.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Then {
    /// Keep the end open and wait for the world's shutdown; no message may arrive meanwhile.
    AwaitShutdown,
    /// Drop the end at once: the agent departs.
    Leave,
}

/// Waits for the world's shutdown, failing on any message that arrives first.
pub fn await_shutdown<A: AgentLink>(agent: &mut A) {
    match agent.recv(WATCHDOG) {
        Err(BusError::WorldGone) => {}
        Ok(Some(msg)) => panic!("agent {} got a stray message of {} bytes", agent.agent_idx(), msg.len()),
        Ok(None) => panic!("agent {} never saw the world go", agent.agent_idx()),
        Err(e) => panic!("agent {} failed while awaiting shutdown: {e}", agent.agent_idx()),
    }
}

pub trait Harness {
    type World: WorldLink;
    type Agent: AgentLink;

    /// Builds a bus of `n_agents`, runs `world_body` here and `agent_body` on one thread per
    /// agent, then shuts the world down and joins the agents.
    fn run<W, A>(&self, n_agents: usize, options: BusOptions, world_body: W, agent_body: A)
    where
        W: FnOnce(&mut Self::World),
        A: Fn(&mut Self::Agent) -> Then + Sync;
}

pub struct MemoryHarness;

impl Harness for MemoryHarness {
    type World = memory::MemoryWorld;
    type Agent = memory::MemoryAgent;

    fn run<W, A>(&self, n_agents: usize, options: BusOptions, world_body: W, agent_body: A)
    where
        W: FnOnce(&mut Self::World),
        A: Fn(&mut Self::Agent) -> Then + Sync,
    {
        let (mut world, agents) = memory::pair_with(n_agents, options);
        let agent_body = &agent_body;
        thread::scope(|scope| {
            for (agent_idx, mut agent) in agents.into_iter().enumerate() {
                thread::Builder::new()
                    .name(format!("agent-{agent_idx}"))
                    .spawn_scoped(scope, move || {
                        if agent_body(&mut agent) == Then::AwaitShutdown {
                            await_shutdown(&mut agent);
                        }
                    })
                    .expect("spawning an agent thread");
            }
            world_body(&mut world);
            world.shutdown(WATCHDOG).expect("shutting the world down");
        });
    }
}

pub struct IoxHarness;

impl Harness for IoxHarness {
    type World = IoxWorld;
    type Agent = IoxAgent;

    fn run<W, A>(&self, n_agents: usize, options: BusOptions, world_body: W, agent_body: A)
    where
        W: FnOnce(&mut Self::World),
        A: Fn(&mut Self::Agent) -> Then + Sync,
    {
        bus::init_iceoryx_logging();
        let prefix = bus::unique_prefix("bust");
        let _guard = PrefixGuard(prefix.clone());
        let mut world = IoxWorld::create(&prefix, n_agents, options.clone()).expect("creating the world");
        let agent_body = &agent_body;
        let prefix_ref = &prefix;
        thread::scope(|scope| {
            for agent_idx in 0..n_agents {
                let options = options.clone();
                thread::Builder::new()
                    .name(format!("agent-{agent_idx}"))
                    .spawn_scoped(scope, move || {
                        let mut agent = IoxAgent::open(prefix_ref, agent_idx, options)
                            .unwrap_or_else(|e| panic!("opening agent {agent_idx}: {e}"));
                        if agent_body(&mut agent) == Then::AwaitShutdown {
                            await_shutdown(&mut agent);
                        }
                    })
                    .expect("spawning an agent thread");
            }
            world.wait_for_agents(WATCHDOG).expect("waiting for the agents");
            world_body(&mut world);
            world.shutdown(WATCHDOG).expect("shutting the world down");
        });
        assert_clean_after_run(&prefix);
    }
}

/// The Zenoh bus over loopback TCP: the world listens on a free port, every agent joins from
/// its own thread with its own session.
#[cfg(feature = "zenoh")]
pub struct ZenohHarness;

#[cfg(feature = "zenoh")]
impl Harness for ZenohHarness {
    type World = bus::zenoh::ZenohWorld;
    type Agent = bus::zenoh::ZenohAgent;

    fn run<W, A>(&self, n_agents: usize, options: BusOptions, world_body: W, agent_body: A)
    where
        W: FnOnce(&mut Self::World),
        A: Fn(&mut Self::Agent) -> Then + Sync,
    {
        use bus::zenoh::{Admission, ZenohAgent, ZenohWorld};
        let port = bus::zenoh::free_local_port().expect("a free port");
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let mut world = ZenohWorld::listen(std::slice::from_ref(&endpoint), n_agents, options.clone(), Admission::Open)
            .expect("opening the world");
        let agent_body = &agent_body;
        let endpoint = &endpoint;
        thread::scope(|scope| {
            for agent_idx in 0..n_agents {
                let options = options.clone();
                thread::Builder::new()
                    .name(format!("agent-{agent_idx}"))
                    .spawn_scoped(scope, move || {
                        let mut agent = ZenohAgent::join(endpoint, agent_idx, options)
                            .unwrap_or_else(|e| panic!("joining agent {agent_idx}: {e}"));
                        if agent_body(&mut agent) == Then::AwaitShutdown {
                            await_shutdown(&mut agent);
                        }
                    })
                    .expect("spawning an agent thread");
            }
            world.wait_for_agents(WATCHDOG).expect("waiting for the agents");
            world_body(&mut world);
            world.shutdown(WATCHDOG).expect("shutting the world down");
        });
    }
}

/// Removes the prefix's files when dropped, so a failing test leaves nothing behind either.
/// Declare it before the bus ends so it is dropped after them.
pub struct PrefixGuard(pub String);

impl Drop for PrefixGuard {
    fn drop(&mut self) {
        let _ = bus::remove_prefix_leftovers(&self.0);
    }
}

/// Every file of the prefix in /dev/shm and under iceoryx2's root directory, as paths.
pub fn prefix_files(prefix: &str) -> Vec<String> {
    fn walk(dir: &Path, prefix: &str, recursive: bool, found: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.is_dir() {
                if recursive {
                    walk(&path, prefix, true, found);
                }
            } else if entry.file_name().to_string_lossy().starts_with(prefix) {
                found.push(path.display().to_string());
            }
        }
    }
    let mut found = Vec::new();
    walk(Path::new("/dev/shm"), prefix, false, &mut found);
    walk(Path::new(bus::iox::ROOT_DIR), prefix, true, &mut found);
    found.sort();
    found
}

/// After every end of a run was dropped, iceoryx2 must have removed everything of the prefix
/// but its one global management segment; `remove_prefix_leftovers` removes that too.
pub fn assert_clean_after_run(prefix: &str) {
    let left: Vec<String> = prefix_files(prefix).into_iter().filter(|path| !path.ends_with("global_mgmt")).collect();
    assert!(left.is_empty(), "iceoryx2 left files of {prefix} behind: {left:#?}");
    bus::remove_prefix_leftovers(prefix).expect("removing the prefix's leftovers");
    let left = prefix_files(prefix);
    assert!(left.is_empty(), "files of {prefix} remain after remove_prefix_leftovers: {left:#?}");
}

/// A recognisable payload: `len` bytes that depend on `seed` and on their position.
pub fn pattern(seed: u32, len: usize) -> Vec<u8> {
    (0..len).map(|i| (seed as usize).wrapping_mul(31).wrapping_add(i * 7) as u8).collect()
}
