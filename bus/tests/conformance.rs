//! The bus conformance suite: every test is written once, generic over a [`Harness`], and run
//! against the in-memory bus, the iceoryx2 bus and the Zenoh bus over loopback TCP (the
//! `conformance!` macro at the bottom).

mod common;

use std::sync::Barrier;
use std::time::Duration;

use bus::{AgentLink, BusError, BusOptions, WorldLink};
#[cfg(feature = "zenoh")]
use common::ZenohHarness;
use common::{pattern, Harness, IoxHarness, MemoryHarness, Then, WATCHDOG};

fn encode(a: u32, b: u32) -> Vec<u8> {
    let mut bytes = a.to_le_bytes().to_vec();
    bytes.extend_from_slice(&b.to_le_bytes());
    bytes
}

fn decode(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(bytes.len(), 8, "a message of the wrong length");
    (u32::from_le_bytes(bytes[0..4].try_into().unwrap()), u32::from_le_bytes(bytes[4..8].try_into().unwrap()))
}

fn world_recv<W: WorldLink>(world: &mut W) -> (usize, Vec<u8>) {
    world.recv(WATCHDOG).expect("world recv").expect("no message within the watchdog")
}

fn agent_recv<A: AgentLink>(agent: &mut A) -> Vec<u8> {
    agent.recv(WATCHDOG).expect("agent recv").expect("no message within the watchdog")
}

/// Messages from each agent arrive in the order sent, interleaved arbitrarily; the world's
/// messages to each agent arrive in order too.
fn ordering_per_sender<H: Harness>(harness: &H) {
    const N: usize = 4;
    const COUNT: u32 = 300;
    harness.run(
        N,
        BusOptions::default(),
        |world| {
            let mut next = [0u32; N];
            for _ in 0..N as u32 * COUNT {
                let (from, msg) = world_recv(world);
                let (sender, seq) = decode(&msg);
                assert_eq!(sender as usize, from, "the bus named the wrong sender");
                assert_eq!(seq, next[from], "agent {from}'s messages out of order");
                next[from] += 1;
            }
            for seq in 0..COUNT {
                for agent_idx in 0..N {
                    world.send(agent_idx, &encode(agent_idx as u32, seq)).unwrap();
                }
            }
            // Wait for each agent to confirm, so the world outlives their reads.
            for _ in 0..N {
                let (_, msg) = world_recv(world);
                assert_eq!(decode(&msg).1, u32::MAX);
            }
        },
        |agent| {
            let me = agent.agent_idx() as u32;
            for seq in 0..COUNT {
                agent.send(&encode(me, seq)).unwrap();
            }
            for seq in 0..COUNT {
                assert_eq!(decode(&agent_recv(agent)), (me, seq), "the world's messages out of order");
            }
            agent.send(&encode(me, u32::MAX)).unwrap();
            Then::AwaitShutdown
        },
    );
}

/// Empty to 1 MiB messages arrive intact both ways; the sizes grow and shrink again.
fn variable_sizes<H: Harness>(harness: &H) {
    const SIZES: [usize; 9] = [0, 1, 1024, 65536, 1 << 20, 3, 1 << 20, 100_000, 8];
    harness.run(
        2,
        BusOptions::default(),
        |world| {
            for (round, &len) in SIZES.iter().enumerate() {
                for agent_idx in 0..2 {
                    world.send(agent_idx, &pattern(round as u32 + agent_idx as u32, len)).unwrap();
                }
                for _ in 0..2 {
                    let (from, msg) = world_recv(world);
                    assert_eq!(msg.len(), len, "echo of the wrong length from agent {from}");
                    assert!(msg == pattern(round as u32 + from as u32 + 100, len), "echo corrupted");
                }
            }
        },
        |agent| {
            let me = agent.agent_idx() as u32;
            let mut buf = Vec::new();
            for (round, &len) in SIZES.iter().enumerate() {
                let got = agent.recv_into(&mut buf, WATCHDOG).unwrap().expect("a message");
                assert_eq!(got, len);
                assert!(buf == pattern(round as u32 + me, len), "message of {len} bytes corrupted");
                agent.send(&pattern(round as u32 + me + 100, len)).unwrap();
            }
            Then::AwaitShutdown
        },
    );
}

/// A message sent in parts arrives as their concatenation, and an agent reading it where it
/// lies (`recv_with`) sees the same bytes; long and short messages alternate, so that slots a
/// long one used carry short ones after it. The agent answers by `send` and by `send_with`
/// (written where it goes out) in turn, and a `send_with` written short or long is not sent.
fn messages_in_parts_and_lent_bytes<H: Harness>(harness: &H) {
    const SIZES: [usize; 8] = [1 << 20, 5, 300_000, 0, 2 << 20, 17, 70_000, 1];
    harness.run(
        1,
        BusOptions::default(),
        |world| {
            let mut buffer = Vec::new();
            for (round, &len) in SIZES.iter().enumerate() {
                let whole = pattern(round as u32, len);
                // Uneven parts, one of them empty.
                let (a, rest) = whole.split_at(len / 3);
                let (b, c) = rest.split_at(rest.len() / 2);
                world.send_parts(0, &[a, &[], b, c], &mut buffer).unwrap();
                let (_, echo) = world_recv(world);
                assert!(echo == whole, "round {round}: the echo of {len} bytes in parts differs");
            }
            let too_long = vec![0u8; BusOptions::default().max_message_len / 2 + 1];
            let refused = world.send_parts(0, &[&too_long[..], &too_long[..]], &mut buffer);
            assert!(matches!(refused, Err(BusError::MessageTooLarge { .. })), "{refused:?}");
        },
        |agent| {
            let mut buf = Vec::new();
            for (round, &len) in SIZES.iter().enumerate() {
                let same = agent
                    .recv_with(&mut buf, WATCHDOG, |bytes| bytes == pattern(round as u32, len).as_slice())
                    .unwrap()
                    .expect("a message");
                assert!(same, "round {round}: {len} bytes read where they lie differ");
                let echo = pattern(round as u32, len);
                if round % 2 == 0 {
                    agent.send(&echo).unwrap();
                } else {
                    // Written where it goes out; first a writer that falls one byte short (and
                    // one that would write past the end): neither is sent.
                    for wrong in [len.wrapping_sub(1), len + 1] {
                        let refused = agent.send_with(len, |_| wrong);
                        assert!(matches!(refused, Err(BusError::WrongLength { .. })), "{refused:?}");
                    }
                    agent
                        .send_with(len, |into| {
                            into.copy_from_slice(&echo);
                            echo.len()
                        })
                        .unwrap();
                }
            }
            Then::AwaitShutdown
        },
    );
}

/// 32 agents in lockstep: each tick the world broadcasts and every agent answers.
fn many_agents<H: Harness>(harness: &H) {
    const N: usize = 32;
    const TICKS: u32 = 20;
    harness.run(
        N,
        BusOptions::default(),
        |world| {
            for tick in 0..TICKS {
                world.broadcast(&encode(tick, 0)).unwrap();
                let mut answered = [false; N];
                for _ in 0..N {
                    let (from, msg) = world_recv(world);
                    assert_eq!(decode(&msg), (tick, from as u32));
                    assert!(!answered[from], "agent {from} answered twice");
                    answered[from] = true;
                }
            }
        },
        |agent| {
            for tick in 0..TICKS {
                assert_eq!(decode(&agent_recv(agent)), (tick, 0));
                agent.send(&encode(tick, agent.agent_idx() as u32)).unwrap();
            }
            Then::AwaitShutdown
        },
    );
}

/// A sender far faster than its receiver, with tiny buffers, loses nothing: it blocks.
fn no_loss_under_burst<H: Harness>(harness: &H) {
    const COUNT: u32 = 3000;
    let options = BusOptions { buffer_size: 4, ..BusOptions::default() };
    harness.run(
        1,
        options,
        |world| {
            for seq in 0..COUNT {
                let (_, msg) = world_recv(world);
                assert_eq!(decode(&msg), (0, seq), "uplink burst lost or reordered a message");
                if seq % 500 == 0 {
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            for seq in 0..COUNT {
                world.send(0, &encode(1, seq)).unwrap();
            }
            assert_eq!(decode(&world_recv(world).1), (2, 0));
        },
        |agent| {
            for seq in 0..COUNT {
                agent.send(&encode(0, seq)).unwrap();
            }
            for seq in 0..COUNT {
                assert_eq!(decode(&agent_recv(agent)), (1, seq), "downlink burst lost or reordered");
                if seq % 500 == 0 {
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
            agent.send(&encode(2, 0)).unwrap();
            Then::AwaitShutdown
        },
    );
}

/// With nothing sent, a receive returns `None` once its timeout passed.
fn recv_timeout_returns_none<H: Harness>(harness: &H) {
    let barrier = Barrier::new(2);
    harness.run(
        1,
        BusOptions::default(),
        |world| {
            assert!(world.recv(Duration::ZERO).unwrap().is_none());
            assert!(world.recv(Duration::from_millis(30)).unwrap().is_none());
            barrier.wait();
            world.send(0, b"go").unwrap();
            assert_eq!(world_recv(world).1, b"done");
        },
        |agent| {
            assert!(agent.recv(Duration::ZERO).unwrap().is_none());
            assert!(agent.recv(Duration::from_millis(30)).unwrap().is_none());
            barrier.wait();
            assert_eq!(agent_recv(agent), b"go");
            agent.send(b"done").unwrap();
            Then::AwaitShutdown
        },
    );
}

/// The lockstep the project runs: the world sends each agent its own message, each agent
/// answers with a value computed from it, for many ticks.
fn round_trip_lockstep<H: Harness>(harness: &H) {
    const N: usize = 3;
    const TICKS: u32 = 200;
    harness.run(
        N,
        BusOptions::default(),
        |world| {
            for tick in 0..TICKS {
                for agent_idx in 0..N {
                    world.send(agent_idx, &encode(tick, agent_idx as u32 * 1000)).unwrap();
                }
                let mut sum = 0;
                for _ in 0..N {
                    let (from, msg) = world_recv(world);
                    let (answer_tick, value) = decode(&msg);
                    assert_eq!(answer_tick, tick, "agent {from} answered another tick");
                    assert_eq!(value, from as u32 * 1000 + tick);
                    sum += value;
                }
                assert_eq!(sum, 3000 + 3 * tick);
            }
        },
        |agent| {
            for tick in 0..TICKS {
                let (got_tick, base) = decode(&agent_recv(agent));
                assert_eq!(got_tick, tick);
                agent.send(&encode(tick, base + tick)).unwrap();
            }
            Then::AwaitShutdown
        },
    );
}

/// A receiver that does not read makes the sender block and then fail with `SendTimeout`,
/// after exactly `buffer_size` messages went through; nothing was overwritten.
fn full_buffer_times_out<H: Harness>(harness: &H) {
    const BUFFER: usize = 3;
    let options = BusOptions { buffer_size: BUFFER, send_timeout: Duration::from_millis(100), ..BusOptions::default() };
    let stalled = Barrier::new(2);
    harness.run(
        1,
        options,
        |world| {
            let mut sent = 0u32;
            let error = loop {
                match world.send(0, &encode(7, sent)) {
                    Ok(()) => sent += 1,
                    Err(error) => break error,
                }
                assert!(sent < 1000, "sends never blocked: the buffer is not bounded");
            };
            assert!(matches!(error, BusError::SendTimeout { .. }), "unexpected error {error}");
            assert_eq!(sent as usize, BUFFER, "the buffer held a different number of messages");
            assert!(!world.is_gone(0));
            stalled.wait();
            // The agent now drains; the link works again, in order.
            world.send(0, &encode(7, sent)).unwrap();
            assert_eq!(world_recv(world).1, b"drained");
        },
        |agent| {
            stalled.wait();
            for seq in 0..=BUFFER as u32 {
                assert_eq!(decode(&agent_recv(agent)), (7, seq));
            }
            agent.send(b"drained").unwrap();
            Then::AwaitShutdown
        },
    );
}

/// `try_send` never blocks: with the world's buffer full it reports the message dropped, and
/// the link goes on without a gap once the world reads.
fn try_send_drops_instead_of_blocking<H: Harness>(harness: &H) {
    const BUFFER: usize = 3;
    let options = BusOptions { buffer_size: BUFFER, send_timeout: Duration::from_secs(30), ..BusOptions::default() };
    let filled = Barrier::new(2);
    harness.run(
        1,
        options,
        |world| {
            filled.wait();
            for seq in 0..BUFFER as u32 {
                assert_eq!(decode(&world_recv(world).1), (1, seq));
            }
            assert_eq!(world_recv(world).1, b"after");
        },
        |agent| {
            let mut sent = 0u32;
            let started = std::time::Instant::now();
            while agent.try_send(&encode(1, sent)).unwrap() {
                sent += 1;
                assert!(sent < 1000, "try_send never refused: the buffer is not bounded");
            }
            assert_eq!(sent as usize, BUFFER, "try_send stopped at another count");
            assert!(!agent.try_send(&encode(1, 99)).unwrap(), "a full buffer refuses again");
            assert!(started.elapsed() < Duration::from_secs(20), "try_send waited for room");
            filled.wait();
            agent.send(b"after").unwrap();
            Then::AwaitShutdown
        },
    );
}

/// An agent that sends and then drops its end: the world still receives what it sent, then
/// learns it is gone, and sending to it fails at once while the others still work.
fn departed_agent_is_detected<H: Harness>(harness: &H) {
    let departed = Barrier::new(2);
    harness.run(
        2,
        BusOptions::default(),
        |world| {
            let mut dead = Vec::new();
            for _ in 0..3000 {
                dead = world.dead_agents().unwrap();
                if !dead.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            assert_eq!(dead, vec![1]);
            assert!(world.is_gone(1));
            assert!(!world.is_gone(0));
            departed.wait();
            // Agent 1's last message was sent before its end was dropped; it must still arrive.
            let mut got = vec![world_recv(world), world_recv(world)];
            got.sort();
            assert_eq!(got, vec![(0, b"still here".to_vec()), (1, b"last words".to_vec())]);
            assert!(matches!(world.send(1, b"hello?"), Err(BusError::AgentGone(1))));
            world.broadcast(b"bye").unwrap();
        },
        |agent| {
            if agent.agent_idx() == 1 {
                agent.send(b"last words").unwrap();
                // The end is dropped when this body returns; the world waits until it sees that.
                return Then::Leave;
            }
            departed.wait();
            agent.send(b"still here").unwrap();
            assert_eq!(agent_recv(agent), b"bye");
            Then::AwaitShutdown
        },
    );
}

/// Sending to an index the bus was not built for, or an oversized message, is a clear error.
fn bad_sends_are_errors<H: Harness>(harness: &H) {
    let options = BusOptions { max_message_len: 100, ..BusOptions::default() };
    harness.run(
        1,
        options,
        |world| {
            assert!(matches!(world.send(1, b"x"), Err(BusError::AgentOutOfRange { agent_idx: 1, n_agents: 1 })));
            assert!(matches!(world.send(0, &[0; 101]), Err(BusError::MessageTooLarge { len: 101, max: 100 })));
            world.send(0, &[0; 100]).unwrap();
            assert_eq!(world_recv(world).1, b"ok");
        },
        |agent| {
            assert!(matches!(agent.send(&[0; 101]), Err(BusError::MessageTooLarge { .. })));
            assert_eq!(agent_recv(agent).len(), 100);
            agent.send(b"ok").unwrap();
            Then::AwaitShutdown
        },
    );
}

/// When the world shuts down, a waiting agent gets `WorldGone` instead of waiting forever, and
/// keeps getting it.
fn world_gone_is_seen_by_agents<H: Harness>(harness: &H) {
    harness.run(
        2,
        BusOptions::default(),
        |_world| {},
        |agent| {
            for _ in 0..3000 {
                match agent.recv(Duration::from_millis(20)) {
                    Ok(None) => continue,
                    Err(BusError::WorldGone) => return Then::AwaitShutdown,
                    other => panic!("expected WorldGone, got {other:?}"),
                }
            }
            panic!("the agent never noticed that the world is gone");
        },
    );
}

/// Heartbeats sent from another thread than the link's ([`AgentLink::heartbeats`]) reach the
/// world out of band, each agent's under its own index; a bus without them says so.
fn heartbeats_from_another_thread<H: Harness>(harness: &H) {
    const N: usize = 3;
    harness.run(
        N,
        BusOptions::default(),
        |world| {
            let mut with_beats = Vec::new();
            for _ in 0..N {
                let (from, msg) = world_recv(world);
                if decode(&msg).1 == 1 {
                    with_beats.push(from);
                }
            }
            let mut beats = Vec::new();
            let deadline = std::time::Instant::now() + WATCHDOG;
            loop {
                world.take_heartbeats(&mut beats);
                let mut heard: Vec<usize> = beats.clone();
                heard.sort_unstable();
                heard.dedup();
                with_beats.sort_unstable();
                if heard == with_beats {
                    break;
                }
                assert!(heard.iter().all(|i| with_beats.contains(i)), "heartbeats of agents that sent none: {heard:?}");
                assert!(std::time::Instant::now() < deadline, "heartbeats heard from {heard:?} of {with_beats:?}");
                let _ = world.recv(Duration::from_millis(20)).unwrap();
            }
        },
        |agent| {
            let me = agent.agent_idx() as u32;
            // Agent 1 sends none: the world must not hear any from it.
            let source = agent.heartbeats().filter(|_| me != 1);
            let sent = source.is_some();
            if let Some(source) = source {
                std::thread::scope(|scope| {
                    scope
                        .spawn(move || {
                            let mut port = source.open().expect("opening a heartbeat port");
                            for _ in 0..3 {
                                port.beat().expect("a heartbeat");
                            }
                        })
                        .join()
                        .unwrap();
                });
            }
            agent.send(&encode(me, sent as u32)).unwrap();
            Then::AwaitShutdown
        },
    );
}

macro_rules! conformance {
    ($module:ident, $harness:expr) => {
        mod $module {
            use super::*;

            #[test]
            fn ordering_per_sender() {
                super::ordering_per_sender(&$harness);
            }
            #[test]
            fn variable_sizes() {
                super::variable_sizes(&$harness);
            }
            #[test]
            fn messages_in_parts_and_lent_bytes() {
                super::messages_in_parts_and_lent_bytes(&$harness);
            }
            #[test]
            fn many_agents() {
                super::many_agents(&$harness);
            }
            #[test]
            fn no_loss_under_burst() {
                super::no_loss_under_burst(&$harness);
            }
            #[test]
            fn recv_timeout_returns_none() {
                super::recv_timeout_returns_none(&$harness);
            }
            #[test]
            fn round_trip_lockstep() {
                super::round_trip_lockstep(&$harness);
            }
            #[test]
            fn full_buffer_times_out() {
                super::full_buffer_times_out(&$harness);
            }
            #[test]
            fn try_send_drops_instead_of_blocking() {
                super::try_send_drops_instead_of_blocking(&$harness);
            }
            #[test]
            fn departed_agent_is_detected() {
                super::departed_agent_is_detected(&$harness);
            }
            #[test]
            fn bad_sends_are_errors() {
                super::bad_sends_are_errors(&$harness);
            }
            #[test]
            fn world_gone_is_seen_by_agents() {
                super::world_gone_is_seen_by_agents(&$harness);
            }
            #[test]
            fn heartbeats_from_another_thread() {
                super::heartbeats_from_another_thread(&$harness);
            }
        }
    };
}

conformance!(memory, MemoryHarness);
conformance!(iox, IoxHarness);
#[cfg(feature = "zenoh")]
conformance!(zenoh, ZenohHarness);
