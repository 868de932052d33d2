//! Behaviour only the iceoryx2 bus has: the start-up barrier, prefixes, a second world, and an
//! agent process killed with SIGKILL.

mod common;

use std::process::{Child, Command, Stdio};
use std::thread;
use std::time::Duration;

use bus::{AgentLink, BusError, BusOptions, IoxAgent, IoxWorld, WorldLink};
use common::{assert_clean_after_run, pattern, prefix_files, PrefixGuard, WATCHDOG};

fn short_open(timeout_ms: u64) -> BusOptions {
    BusOptions { open_timeout: Duration::from_millis(timeout_ms), ..BusOptions::default() }
}

/// Echoes every message back until the world is gone or nothing came for a watchdog period.
fn echo_until_world_gone(agent: &mut IoxAgent) {
    let mut buf = Vec::new();
    loop {
        match agent.recv_into(&mut buf, WATCHDOG) {
            Ok(Some(_)) => agent.send(&buf).expect("echoing"),
            Ok(None) | Err(BusError::WorldGone) => return,
            Err(e) => panic!("agent {} failed: {e}", agent.agent_idx()),
        }
    }
}

#[test]
fn second_world_on_the_same_prefix_fails() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let world = IoxWorld::create(&prefix, 2, BusOptions::default()).unwrap();
    let second = IoxWorld::create(&prefix, 2, BusOptions::default());
    assert!(matches!(second, Err(BusError::Iceoryx { .. })), "a second world was created");
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn nothing_moves_before_the_barrier() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 1, BusOptions::default()).unwrap();
    assert!(matches!(world.send(0, b"early"), Err(BusError::NotReady(_))));
    assert!(matches!(world.recv(Duration::ZERO), Err(BusError::NotReady(_))));
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn barrier_timeout_names_the_missing_agents() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 3, BusOptions::default()).unwrap();
    thread::scope(|scope| {
        for agent_idx in [0, 2] {
            let prefix = &prefix;
            scope.spawn(move || {
                // START never comes, since agent 1 never says hello.
                let opened = IoxAgent::open(prefix, agent_idx, short_open(1500));
                assert!(matches!(opened, Err(BusError::NoWorld { .. })), "got {opened:?}");
            });
        }
        let error = world.wait_for_agents(Duration::from_millis(500)).unwrap_err();
        match error {
            BusError::BarrierTimeout { arrived, n_agents, missing, .. } => {
                assert_eq!((arrived, n_agents, missing), (2, 3, vec![1]));
            }
            other => panic!("expected a barrier timeout, got {other}"),
        }
    });
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn a_hello_without_the_agent_s_secret_is_not_believed() {
    // A world whose services have plain names but that requires secrets: a process that opens
    // agent 0's end (it can: the names are plain) is not believed, and agent 0 stays missing.
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 1, BusOptions::default()).unwrap();
    world.require_secrets(vec![0x5eed]);
    thread::scope(|scope| {
        let prefix = &prefix;
        scope.spawn(move || {
            let stray = IoxAgent::open(prefix, 0, short_open(1500));
            assert!(stray.is_err(), "the stray process was let in");
        });
        let missing = world.wait_for_agents_or_give_up(Duration::from_millis(800), Vec::new).unwrap();
        assert_eq!(missing, vec![0]);
        assert_eq!(world.rejected_hellos(), 1);
    });
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn without_its_secret_a_process_cannot_take_an_agent_s_slot() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let secrets: Vec<u64> = vec![0x5eed_1234_9abc_def0, 0x6eed_4321_0fed_cba9];
    let mut world = IoxWorld::create_with_secrets(&prefix, 2, BusOptions::default(), Some(secrets.clone())).unwrap();
    thread::scope(|scope| {
        let prefix = &prefix;
        // A stray process tries agent 0's end first: without the secret there is nothing to open,
        // so it cannot occupy the slot the real agent 0 needs.
        let stray = IoxAgent::open(prefix, 0, BusOptions { secret: 1, ..short_open(300) });
        assert!(stray.is_err(), "a stray process opened agent 0's end");
        let stray_plain = IoxAgent::open(prefix, 0, short_open(300));
        assert!(stray_plain.is_err(), "a stray process opened agent 0's end by its plain name");
        // iceoryx2 writes every service's name into a file anyone of the user can read: the
        // names must not give the secrets away.
        let services = std::path::Path::new(bus::iox::ROOT_DIR).join("services");
        let mut names = 0;
        for entry in std::fs::read_dir(&services).unwrap().flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix.as_str()) {
                let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
                names += text.matches("service_name").count();
                for secret in &secrets {
                    assert!(
                        !text.contains(&format!("{secret:x}")),
                        "a service's file shows secret {secret:x}:\n{text}"
                    );
                }
            }
        }
        assert_eq!(names, 2 * 3 + 1, "the run's service files were not found where iceoryx2 keeps them");
        for (agent_idx, secret) in secrets.iter().copied().enumerate() {
            scope.spawn(move || {
                let mut real = IoxAgent::open(prefix, agent_idx, BusOptions { secret, ..short_open(5000) }).unwrap();
                assert_eq!(real.n_agents(), 2);
                echo_until_world_gone(&mut real);
            });
        }
        world.wait_for_agents(WATCHDOG).unwrap();
        world.broadcast(b"ping").unwrap();
        let mut echoes = vec![world.recv(WATCHDOG).unwrap().unwrap(), world.recv(WATCHDOG).unwrap().unwrap()];
        echoes.sort();
        assert_eq!(echoes, vec![(0, b"ping".to_vec()), (1, b"ping".to_vec())]);
        world.shutdown(WATCHDOG).unwrap();
    });
    assert_clean_after_run(&prefix);
}

/// iceoryx2 builds its resource names from the prefix: a prefix 17 characters longer once made
/// a world of more than about 200 agents fail to create its listener. The longest prefix
/// `unique_prefix` makes (an 8-digit pid) must carry a world of 600 agents.
#[test]
fn a_world_of_hundreds_of_agents_is_built_on_the_longest_prefix() {
    let made = bus::unique_prefix("hprrun");
    let first = made.split('_').nth(1).unwrap().to_string();
    let prefix = made.replacen(&format!("_{first}_"), "_ffffffff_", 1);
    assert!(prefix.len() >= made.len());
    let _guard = PrefixGuard(prefix.clone());
    let world = IoxWorld::create(&prefix, 600, BusOptions::default());
    assert!(world.is_ok(), "prefix {prefix} ({} characters): {:?}", prefix.len(), world.err());
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn an_agent_without_a_world_gives_up() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let opened = IoxAgent::open(&prefix, 0, short_open(100));
    assert!(matches!(opened, Err(BusError::NoWorld { .. })), "got {opened:?}");
    assert_clean_after_run(&prefix);
}

#[test]
fn agent_index_out_of_range_and_duplicates_fail_to_open() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 1, BusOptions::default()).unwrap();
    let out_of_range = IoxAgent::open(&prefix, 1, short_open(1000));
    assert!(matches!(out_of_range, Err(BusError::AgentOutOfRange { agent_idx: 1, n_agents: 1 })));
    thread::scope(|scope| {
        let prefix = &prefix;
        let (opened_tx, opened_rx) = std::sync::mpsc::channel::<()>();
        let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
        scope.spawn(move || {
            let mut agent = IoxAgent::open(prefix, 0, BusOptions::default()).unwrap();
            opened_tx.send(()).unwrap();
            done_rx.recv().unwrap();
            agent.send(b"bye").unwrap();
        });
        world.wait_for_agents(WATCHDOG).unwrap();
        opened_rx.recv().unwrap();
        // Agent 0's downlink allows one subscriber: a second agent 0 cannot attach.
        let duplicate = IoxAgent::open(prefix, 0, short_open(1000));
        assert!(matches!(duplicate, Err(BusError::Iceoryx { .. })), "got {duplicate:?}");
        done_tx.send(()).unwrap();
        assert_eq!(world.recv(WATCHDOG).unwrap().unwrap(), (0, b"bye".to_vec()));
    });
    drop(world);
    assert_clean_after_run(&prefix);
}

#[test]
fn bad_prefixes_are_rejected_and_fresh_ones_are_clean() {
    for prefix in ["", "has/slash", "has space", &"x".repeat(65)] {
        assert!(
            matches!(IoxWorld::create(prefix, 1, BusOptions::default()), Err(BusError::InvalidPrefix { .. })),
            "prefix {prefix:?} accepted"
        );
    }
    let first = bus::unique_prefix("bust");
    let second = bus::unique_prefix("bust");
    assert_ne!(first, second);
    assert_eq!(bus::cleanup_stale(&first).unwrap(), 0);
    assert_eq!(bus::remove_prefix_leftovers(&first).unwrap(), 0);
}

/// Dropping the world without a shutdown is abrupt: messages not yet read may be lost (even
/// START), but no agent hangs: each one ends with `WorldGone`.
#[test]
fn an_abrupt_world_drop_does_not_hang_agents() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 2, BusOptions::default()).unwrap();
    thread::scope(|scope| {
        for agent_idx in 0..2 {
            let prefix = &prefix;
            scope.spawn(move || {
                let mut agent = match IoxAgent::open(prefix, agent_idx, BusOptions::default()) {
                    Ok(agent) => agent,
                    Err(BusError::WorldGone) => return,
                    Err(e) => panic!("opening agent {agent_idx}: {e}"),
                };
                loop {
                    match agent.recv(WATCHDOG) {
                        Ok(Some(_)) => continue,
                        Err(BusError::WorldGone) => return,
                        other => panic!("agent {agent_idx}: expected WorldGone, got {other:?}"),
                    }
                }
            });
        }
        world.wait_for_agents(WATCHDOG).unwrap();
        world.broadcast(b"last").unwrap();
        drop(world);
    });
    assert_clean_after_run(&prefix);
}

/// Environment variable that turns [`child_agent_process`] into a real agent: `prefix,idx`.
const CHILD_AGENT: &str = "BUS_TEST_CHILD_AGENT";

/// Not a test on its own: when run by [`killed_agent_process_is_detected_and_cleaned`] with
/// [`CHILD_AGENT`] set, it is the agent process that gets killed. Otherwise it does nothing.
#[test]
fn child_agent_process() {
    let Ok(spec) = std::env::var(CHILD_AGENT) else {
        return;
    };
    let (prefix, agent_idx) = spec.split_once(',').expect("prefix,idx");
    let mut agent =
        IoxAgent::open(prefix, agent_idx.parse().unwrap(), BusOptions::default()).expect("opening the child agent");
    echo_until_world_gone(&mut agent);
}

/// Kills the child on drop, so a failing test leaves no process behind.
struct ChildGuard(Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn killed_agent_process_is_detected_and_cleaned() {
    bus::init_iceoryx_logging();
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let options = BusOptions { buffer_size: 4, send_timeout: Duration::from_millis(200), ..BusOptions::default() };
    let mut world = IoxWorld::create(&prefix, 2, options.clone()).unwrap();
    let mut child = ChildGuard(
        Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "child_agent_process", "--nocapture", "--test-threads=1"])
            .env(CHILD_AGENT, format!("{prefix},1"))
            .stdout(Stdio::null())
            .spawn()
            .expect("spawning the child agent"),
    );
    thread::scope(|scope| {
        let prefix = &prefix;
        let agent_options = options.clone();
        scope.spawn(move || {
            let mut agent = IoxAgent::open(prefix, 0, agent_options).unwrap();
            echo_until_world_gone(&mut agent);
        });
        world.wait_for_agents(WATCHDOG).unwrap();
        world.broadcast(b"ping").unwrap();
        let mut echoes = vec![world.recv(WATCHDOG).unwrap().unwrap(), world.recv(WATCHDOG).unwrap().unwrap()];
        echoes.sort();
        assert_eq!(echoes, vec![(0, b"ping".to_vec()), (1, b"ping".to_vec())]);
        let child_files = prefix_files(prefix).len();

        child.0.kill().expect("killing the child agent");
        child.0.wait().expect("reaping the child agent");

        // The dead agent's subscriber is still registered: sends fill its buffer, then block
        // for the send timeout, after which the bus finds the dead node instead of hanging.
        let mut sent = 0;
        let error = loop {
            match world.send(1, b"anyone?") {
                Ok(()) => sent += 1,
                Err(error) => break error,
            }
            assert!(sent <= 4, "more sends than the buffer holds went to a dead agent");
        };
        assert!(matches!(error, BusError::AgentGone(1)), "expected AgentGone, got {error}");
        assert_eq!(world.dead_agents().unwrap(), vec![1]);
        assert!(matches!(world.send(1, b"x"), Err(BusError::AgentGone(1))));
        // Its files stay until the run's end (removing a dead node mid-run can wait without end
        // on one killed while being built); the cleanup after the run removes them.
        assert!(prefix_files(prefix).len() <= child_files);

        // The survivor is unaffected, and the shutdown does not wait for the dead.
        world.broadcast(b"still there?").unwrap();
        assert_eq!(world.recv(WATCHDOG).unwrap().unwrap(), (0, b"still there?".to_vec()));
        world.shutdown(WATCHDOG).unwrap();
    });
    assert_clean_after_run(&prefix);
}

#[test]
fn empty_node_folders_a_crash_left_are_removed_once_a_minute_old() {
    let nodes = std::path::Path::new(bus::iox::ROOT_DIR).join("nodes");
    std::fs::create_dir_all(&nodes).unwrap();
    let tag = bus::iox::random_u64();
    let old_empty = nodes.join(format!("hprtest_{tag:x}_old"));
    let fresh_empty = nodes.join(format!("hprtest_{tag:x}_fresh"));
    let old_full = nodes.join(format!("hprtest_{tag:x}_full"));
    for dir in [&old_empty, &fresh_empty, &old_full] {
        std::fs::create_dir(dir).unwrap();
    }
    std::fs::write(old_full.join("node"), b"a live node's file").unwrap();
    for dir in [&old_empty, &old_full] {
        let c = std::ffi::CString::new(dir.to_str().unwrap()).unwrap();
        let two_minutes_ago = libc::timespec { tv_sec: now_secs() - 120, tv_nsec: 0 };
        let times = [two_minutes_ago, two_minutes_ago];
        assert_eq!(unsafe { libc::utimensat(libc::AT_FDCWD, c.as_ptr(), times.as_ptr(), 0) }, 0);
    }
    bus::iox::remove_abandoned_node_dirs(Duration::from_secs(60));
    let (a, b, c) = (old_empty.exists(), fresh_empty.exists(), old_full.exists());
    let _ = std::fs::remove_dir(&fresh_empty);
    let _ = std::fs::remove_dir_all(&old_full);
    let _ = std::fs::remove_dir(&old_empty);
    assert!(!a, "an empty folder two minutes old was kept");
    assert!(b, "a folder just made (a node being built) was removed");
    assert!(c, "a folder holding a file was removed");
}

fn now_secs() -> libc::time_t {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs() as libc::time_t
}

/// Bytes of memory the run's shared-memory files hold (their allocated blocks).
fn shared_memory_held(prefix: &str) -> u64 {
    use std::os::unix::fs::MetadataExt as _;
    prefix_files(prefix).iter().filter_map(|path| std::fs::metadata(path).ok()).map(|m| m.blocks() * 512).sum()
}

#[test]
fn a_long_frame_leaves_no_memory_behind_once_shorter_ones_follow() {
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 1, BusOptions::default()).unwrap();
    let long = vec![7u8; 4 << 20];
    let (after_long, after_short, after_staircase) = thread::scope(|scope| {
        let prefix = &prefix;
        scope.spawn(move || {
            let mut agent = IoxAgent::open(prefix, 0, BusOptions::default()).expect("opening the agent");
            echo_until_world_gone(&mut agent);
        });
        world.wait_for_agents(WATCHDOG).unwrap();
        let mut round_trip = |msg: &[u8]| {
            world.send(0, msg).unwrap();
            let (from, echoed) = world.recv(WATCHDOG).unwrap().expect("an echo");
            assert_eq!((from, echoed.len()), (0, msg.len()));
            assert!(echoed == msg, "the echo differs from what was sent");
        };
        round_trip(&long);
        let after_long = shared_memory_held(prefix);
        // Enough round trips that every slot the long frames used carries a short one.
        for _ in 0..16 {
            round_trip(b"short");
        }
        let after_short = shared_memory_held(prefix);
        // The long frame again, in slots that gave its pages back: it reads back whole.
        round_trip(&long);
        // Frames that shrink a little at a time (each by less than what is given back at once),
        // then short ones: the pages of the longest are still given back.
        for step in 1..=20 {
            round_trip(&long[..long.len() - step * (60 << 10)]);
        }
        for _ in 0..16 {
            round_trip(b"short");
        }
        let after_staircase = shared_memory_held(prefix);
        drop(world);
        (after_long, after_short, after_staircase)
    });
    assert!(after_long >= 8 << 20, "a 4 MB frame each way, yet the segments hold {after_long} bytes");
    assert!(after_short < 1 << 20, "after short frames the segments still hold {after_short} bytes");
    assert!(after_staircase < 1 << 20, "after shrinking frames the segments still hold {after_staircase} bytes");
    assert_clean_after_run(&prefix);
}

/// Giving back a slot's pages touches that slot only: a long frame in flight in the slot beside
/// it (sent, not yet read) reads back whole after a short frame took the slot a long one left.
#[test]
fn giving_back_a_slot_s_pages_leaves_a_frame_in_flight_whole() {
    use std::sync::mpsc;
    let prefix = bus::unique_prefix("bust");
    let _guard = PrefixGuard(prefix.clone());
    let mut world = IoxWorld::create(&prefix, 1, BusOptions::default()).unwrap();
    // The agent reads as many frames as it is told to, and hands them back.
    let (read, reads) = mpsc::channel::<usize>();
    let (hand, got) = mpsc::channel::<Vec<u8>>();
    thread::scope(|scope| {
        let prefix = &prefix;
        scope.spawn(move || {
            let mut agent = IoxAgent::open(prefix, 0, BusOptions::default()).expect("opening the agent");
            for count in reads {
                for _ in 0..count {
                    hand.send(agent.recv(WATCHDOG).unwrap().expect("a frame")).unwrap();
                }
            }
            loop {
                match agent.recv(WATCHDOG) {
                    Ok(Some(_)) => continue,
                    Ok(None) | Err(BusError::WorldGone) => return,
                    Err(e) => panic!("agent: {e}"),
                }
            }
        });
        world.wait_for_agents(WATCHDOG).unwrap();
        let long = |seed| pattern(seed, 3 << 20);
        let take = |count: usize| -> Vec<Vec<u8>> {
            read.send(count).unwrap();
            (0..count).map(|_| got.recv_timeout(WATCHDOG).expect("the agent's frame")).collect()
        };
        world.send(0, &long(1)).unwrap();
        assert!(take(1)[0] == long(1));
        world.send(0, &long(2)).unwrap();
        world.send(0, &long(3)).unwrap();
        assert!(take(1)[0] == long(2));
        // Short frames while long(3) waits: one of them takes the slot that held long(2) (once
        // the publisher has taken that slot back), whose pages past its 5 bytes are given back.
        for _ in 0..6 {
            world.send(0, b"short").unwrap();
        }
        let frames = take(7);
        assert!(frames[0] == long(3), "the frame in flight was damaged");
        assert!(frames[1..].iter().all(|f| f == b"short"), "a short frame was damaged");
        drop(read);
        drop(world);
    });
    assert_clean_after_run(&prefix);
}
