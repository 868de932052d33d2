//! Lockstep ticks per second with threads: each tick the world sends every agent 1 KiB and
//! waits for every agent's 1 KiB answer. One iteration is one tick, so criterion's throughput
//! (elements per second) is ticks per second.
//!
//! `cargo bench -p bus --bench lockstep` (filter with e.g. `-- iox/8`).

use std::hint::black_box;
use std::thread;
use std::time::Duration;

use bus::{memory, AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

const PAYLOAD: usize = 1024;
const AGENT_COUNTS: [usize; 4] = [2, 8, 32, 64];
const PATIENCE: Duration = Duration::from_secs(30);

/// Answers every message with one of the same size until the world is gone.
fn echo<A: AgentLink>(agent: &mut A) {
    let mut buf = Vec::new();
    let answer = vec![0xA5u8; PAYLOAD];
    loop {
        match agent.recv_into(&mut buf, PATIENCE) {
            Ok(Some(_)) => agent.send(&answer).expect("agent send"),
            Ok(None) | Err(BusError::WorldGone) => return,
            Err(e) => panic!("agent {}: {e}", agent.agent_idx()),
        }
    }
}

fn tick<W: WorldLink>(world: &mut W, msg: &[u8], buf: &mut Vec<u8>) {
    for agent_idx in 0..world.n_agents() {
        world.send(agent_idx, msg).expect("world send");
    }
    for _ in 0..world.n_agents() {
        world.recv_into(buf, PATIENCE).expect("world recv").expect("an answer");
        black_box(&buf);
    }
}

fn lockstep(c: &mut Criterion) {
    bus::init_iceoryx_logging();
    let mut group = c.benchmark_group("lockstep_1KiB");
    group.throughput(Throughput::Elements(1));
    group.sample_size(20);
    group.warm_up_time(Duration::from_millis(500));
    group.measurement_time(Duration::from_secs(3));
    let msg = vec![0x5Au8; PAYLOAD];

    for n_agents in AGENT_COUNTS {
        let (mut world, agents) = memory::pair(n_agents);
        let handles: Vec<_> = agents.into_iter().map(|mut agent| thread::spawn(move || echo(&mut agent))).collect();
        let mut buf = Vec::new();
        group.bench_function(BenchmarkId::new("memory", n_agents), |b| b.iter(|| tick(&mut world, &msg, &mut buf)));
        drop(world);
        handles.into_iter().for_each(|handle| handle.join().expect("agent thread"));
    }

    for n_agents in AGENT_COUNTS {
        let prefix = bus::unique_prefix("bench");
        let mut world = IoxWorld::create(&prefix, n_agents, BusOptions::default()).expect("world");
        let handles: Vec<_> = (0..n_agents)
            .map(|agent_idx| {
                let prefix = prefix.clone();
                thread::spawn(move || {
                    let mut agent = IoxAgent::open(&prefix, agent_idx, BusOptions::default()).expect("agent");
                    echo(&mut agent);
                })
            })
            .collect();
        world.wait_for_agents(PATIENCE).expect("barrier");
        let mut buf = Vec::new();
        group.bench_function(BenchmarkId::new("iox", n_agents), |b| b.iter(|| tick(&mut world, &msg, &mut buf)));
        drop(world);
        handles.into_iter().for_each(|handle| handle.join().expect("agent thread"));
        bus::remove_prefix_leftovers(&prefix).expect("removing the run's files");
    }
    group.finish();
}

criterion_group!(benches, lockstep);
criterion_main!(benches);
