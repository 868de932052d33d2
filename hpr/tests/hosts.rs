//! Several hosts over Zenoh, on this machine's loopback: `hpr run --transport zenoh`,
//! `hpr serve` with `hpr join`s, and what goes wrong between hosts (a robot joined twice, a
//! wrong token, a joined agent's host vanishing, the world vanishing). Results must be the
//! in-process run's bytes.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{hpr, outcome, summary, text, HPR};

fn scratch(name: &str) -> PathBuf {
    common::scratch("hosts", name)
}

/// A port nothing listens on now.
fn free_port() -> u16 {
    bus::zenoh::free_local_port().unwrap()
}

/// Kills what it holds when dropped, so a failing test leaves no process behind.
struct Procs(Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for child in &mut self.0 {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

fn spawn(args: &[&str], envs: &[(&str, &str)]) -> Child {
    let mut cmd = Command::new(HPR);
    cmd.args(args).env("CI", "1").stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.spawn().unwrap()
}

fn wait_output(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().unwrap();
    (out.status.code(), text(&out))
}

const TOKEN: &str = "0123456789abcdef";

/// `hpr serve SCENARIO --listen ENDPOINT --out OUT --token TOKEN EXTRA...`.
fn serve(scenario: &str, endpoint: &str, out: &Path, extra: &[&str]) -> Child {
    let mut args = vec!["serve", scenario, "--listen", endpoint, "--out", out.to_str().unwrap(), "--token", TOKEN];
    args.extend(extra);
    spawn(&args, &[])
}

fn generated(dir: &Path, seed: &str, robots: &str, nodes: &str) -> String {
    let path = dir.join(format!("g{seed}.toml"));
    let out = hpr(&[
        "generate",
        "--seed",
        seed,
        "--robots",
        robots,
        "--nodes",
        nodes,
        "--types",
        "3",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    path.display().to_string()
}

#[test]
fn run_over_zenoh_gives_the_in_process_bytes() {
    let dir = scratch("run");
    let scenario = generated(&dir, "7", "6", "30");
    for (name, extra) in
        [("plain", vec![]), ("external", vec!["--agent-cmd".to_string(), format!("2={HPR} agent-json")])]
    {
        let run = |mode: &str, more: &[&str]| {
            let folder = dir.join(format!("{name}-{mode}"));
            let mut args = vec!["run", scenario.as_str(), "--out", folder.to_str().unwrap(), "-q"];
            args.extend(more);
            args.extend(extra.iter().map(String::as_str));
            let out = hpr(&args);
            assert!(out.status.success(), "{name} {mode}: {}", text(&out));
            outcome(&folder)
        };
        let in_process = run("in-process", &["--in-process"]);
        assert_eq!(run("zenoh", &["--transport", "zenoh"]), in_process, "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A 5-robot scenario run in one process (`reference`), and served on a free loopback port
/// (`served`, 60 s for the joins) for a test's joins.
struct Served {
    dir: PathBuf,
    reference: PathBuf,
    endpoint: String,
    served: PathBuf,
    server: Child,
}

fn served_with_reference(name: &str) -> Served {
    let dir = scratch(name);
    let scenario = generated(&dir, "9", "5", "25");
    let reference = dir.join("reference");
    let out = hpr(&["run", &scenario, "--in-process", "--out", reference.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", text(&out));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let served = dir.join("served");
    let server = serve(&scenario, &endpoint, &served, &["--join-timeout-s", "60"]);
    Served { dir, reference, endpoint, served, server }
}

/// `hpr serve` and one `hpr join` per robot, each its own process (as on separate hosts), give
/// the in-process run's bytes; the world says how many joined as they come.
#[test]
fn serve_and_join_give_the_in_process_bytes() {
    let Served { dir, reference, endpoint, served, server } = served_with_reference("serve");
    let mut procs = Procs(Vec::new());
    for robot in 0..5 {
        let robot = robot.to_string();
        let mut args = vec!["join", endpoint.as_str(), "--robot", robot.as_str()];
        // One robot driven by a program, as a user's agent on its own host would be.
        let program = format!("{HPR} agent-json");
        if robot == "3" {
            args.extend(["--agent-cmd", program.as_str()]);
        }
        procs.0.push(spawn(&args, &[("HPR_JOIN_TOKEN", TOKEN)]));
    }
    let (code, said) = wait_output(server);
    assert_eq!(code, Some(0), "{said}");
    assert!(said.contains(&format!("token {TOKEN}")) && said.contains("5 of 5 robots joined"), "{said}");
    for (robot, child) in procs.0.drain(..).enumerate() {
        let (code, said) = wait_output(child);
        assert_eq!(code, Some(0), "a joined agent: {said}");
        // One line says what was joined, and who drives the robot.
        let driver = if robot == 3 { format!("`{HPR} agent-json`") } else { "the built-in agent".to_string() };
        assert!(said.contains(&format!("joined {endpoint} as robot {robot}, driven by {driver}")), "{said}");
    }
    assert_eq!(outcome(&served), outcome(&reference));
    assert!(served.join("world.log").exists());
    // What `hpr recover` would need, had the server been killed.
    let info = std::fs::read_to_string(served.join("run.json")).unwrap();
    assert!(info.contains("\"mode\": \"serve\""), "{info}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A stranger on the served port without the token (`bus::zenoh::hostile`: it subscribes to
/// every key and liveliness token, replays, alters and forges frames of every kind on every
/// key it sees, floods HELLOs for every robot and one more, fakes the robots' liveliness
/// tokens) learns nothing and changes nothing: no frame it saw holds the token or a message
/// in clear, every robot joins and gets home, the world drops and counts its frames, and the
/// run's summary and events are the in-process run's bytes.
#[test]
fn a_hostile_session_on_the_port_learns_nothing_and_changes_nothing() {
    use bus::zenoh::hostile::{Hostile, HostileOptions};
    let Served { dir, reference, endpoint, served, server } = served_with_reference("hostile");
    let mut procs = Procs(Vec::new());
    // It acts every 2 ms: the run lasts about half a second.
    let options = HostileOptions {
        n_robots: 5,
        hellos_per_period: 2,
        period: Duration::from_millis(2),
        ..HostileOptions::default()
    };
    let hostile = Hostile::attach(&endpoint, options, Duration::from_secs(30)).expect("the hostile session connects");
    let joiner_log = dir.join("join-0.log");
    for robot in 0..5 {
        let robot = robot.to_string();
        let mut args = vec!["join", endpoint.as_str(), "--robot", robot.as_str()];
        if robot == "0" {
            args.extend(["--log", joiner_log.to_str().unwrap()]);
        }
        procs.0.push(spawn(&args, &[("HPR_JOIN_TOKEN", TOKEN)]));
    }
    let (code, said) = wait_output(server);
    let report = hostile.finish();
    assert_eq!(code, Some(0), "{said}");
    for child in procs.0.drain(..) {
        let (code, said) = wait_output(child);
        assert_eq!(code, Some(0), "a joined agent: {said}");
    }
    assert_eq!(outcome(&served), outcome(&reference), "the hostile session changed the run");
    // It was there and busy: it saw every robot's uplink and downlink and attacked them.
    for robot in 0..5 {
        for part in ["up", "down"] {
            let prefix = format!("hpr/run/{part}/{robot}/");
            assert!(report.keys.iter().any(|k| k.starts_with(&prefix)), "never saw {prefix}: {:?}", report.keys);
        }
    }
    let counts = format!(
        "seen {}, replayed {}, altered {}, forged {}, hellos {}, tokens faked {}",
        report.frames_seen, report.replayed, report.altered, report.forged, report.hellos, report.tokens_faked
    );
    assert!(report.replayed > 20 && report.altered > 20 && report.forged > 200 && report.hellos > 10, "{counts}");
    assert!(report.tokens_faked >= 5, "{counts}");
    // It learnt nothing: not the token, in any spelling, and no message of the world's.
    let token = u64::from_str_radix(TOKEN, 16).unwrap();
    let spellings: Vec<Vec<u8>> = vec![
        token.to_le_bytes().to_vec(),
        token.to_be_bytes().to_vec(),
        TOKEN.as_bytes().to_vec(),
        token.to_string().into_bytes(),
    ];
    let mut world_frames = 0;
    for (key, bytes) in &report.captured {
        for spelling in &spellings {
            assert!(!bytes.windows(spelling.len()).any(|w| w == &spelling[..]), "the token on {key}");
        }
        if key.contains("/down/") && bytes.len() > 9 {
            world_frames += 1;
            let decoded = protocol::codec::decode::<protocol::ToAgent>(&bytes[9..]);
            assert!(decoded.is_err(), "a message in clear on {key}: {decoded:?}");
        }
    }
    assert!(world_frames >= 20, "too few of the world's frames seen to tell: {world_frames}");
    // The count of frames dropped in a log's "frames dropped" line.
    let dropped_in = |log: &Path| {
        let log = std::fs::read_to_string(log).unwrap();
        log.lines()
            .find(|l| l.contains("frames dropped"))
            .and_then(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .and_then(|v| v["dropped"].as_u64())
    };
    let dropped = dropped_in(&served.join("world.log"));
    assert!(dropped.is_some_and(|n| n > 0), "the world counts what it dropped: {dropped:?}");
    // So does a joiner (the forgeries on its downlink).
    let dropped = dropped_in(&joiner_log);
    assert!(dropped.is_some_and(|n| n > 0), "a joiner counts what it dropped: {dropped:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `hpr soak --network-faults`: served runs under a hostile session and idle connections, each
/// the in-process run's events, every joiner exiting 0, no frame holding the token.
#[test]
fn a_short_network_soak_accounts_for_every_run() {
    let dir = scratch("soak");
    let out = dir.join("soak");
    let result = hpr(&["soak", "--network-faults", "--runs", "2", "--seed", "5", "--out", out.to_str().unwrap()]);
    let said = text(&result);
    assert!(result.status.success(), "{said}");
    assert!(said.contains("2 served runs under network faults, 2 accounted for"), "{said}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A second `hpr join` for a robot that is taken is refused (exit 2, saying so), a join with
/// the wrong token too, and one for a robot the run does not have, and the run goes on with the rightful agents; a robot nobody joins in
/// time is failed and the others run.
#[test]
fn a_robot_joined_twice_or_with_a_wrong_token_is_refused() {
    let dir = scratch("refused");
    let scenario = generated(&dir, "3", "3", "20");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let served = dir.join("served");
    let mut procs = Procs(Vec::new());
    let server = serve(&scenario, &endpoint, &served, &["--join-timeout-s", "8"]);
    let join = |robot: &str, token: &str| spawn(&["join", &endpoint, "--robot", robot, "--token", token], &[]);
    procs.0.push(join("0", TOKEN));
    // Wait until robot 0 is surely joined before the second claim on it.
    std::thread::sleep(Duration::from_millis(1500));
    let (code, said) = wait_output(join("0", TOKEN));
    assert_eq!(code, Some(2), "{said}");
    assert!(said.contains("robot 0 is taken by another session"), "{said}");
    let (code, said) = wait_output(join("1", "ffffffffffffffff"));
    assert_eq!(code, Some(2), "{said}");
    assert!(said.contains("wrong secret or token"), "{said}");
    // A robot the run does not have is refused at once, not waited out.
    let (code, said) = wait_output(join("99", TOKEN));
    assert_eq!(code, Some(2), "{said}");
    assert!(said.contains("the run has 3 robots (0 to 2); there is no robot 99"), "{said}");
    procs.0.push(join("1", TOKEN));
    // Robot 2 never joins: after the join timeout the run starts without it.
    let (code, said) = wait_output(server);
    assert_eq!(code, Some(0), "{said}");
    assert!(said.contains("starting without robots [2]"), "{said}");
    let s = summary(&served);
    assert_eq!(s["robots"][2]["failed"], true, "{s}");
    assert_eq!(s["robots"][0]["reached"], true, "{s}");
    assert_eq!(s["robots"][1]["reached"], true, "{s}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Three hundred idle TCP connections to the served port, opened before the joins and kept
/// open, do not keep the robots out: every robot joins within a join timeout of 8 s (Zenoh's
/// default handshake timeout held the idle connections' slots for 10 s, and the robots waited
/// behind them), and gets home.
#[test]
fn idle_connections_to_the_port_do_not_keep_robots_out() {
    let dir = scratch("idle-connections");
    let scenario = generated(&dir, "3", "3", "20");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let served = dir.join("served");
    let server = serve(&scenario, &endpoint, &served, &["--join-timeout-s", "8"]);
    // Wait until the world listens, then take up the port with connections that say nothing.
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut idle = Vec::new();
    while idle.is_empty() {
        match std::net::TcpStream::connect(("127.0.0.1", port)) {
            Ok(stream) => idle.push(stream),
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("the world never listened: {e}"),
        }
    }
    for _ in 1..300 {
        if let Ok(stream) = std::net::TcpStream::connect(("127.0.0.1", port)) {
            idle.push(stream);
        }
    }
    let mut procs = Procs(Vec::new());
    for robot in ["0", "1", "2"] {
        procs.0.push(spawn(&["join", &endpoint, "--robot", robot, "--token", TOKEN], &[]));
    }
    let (code, said) = wait_output(server);
    assert_eq!(code, Some(0), "{said}");
    assert!(!said.contains("starting without robots"), "{said}");
    let s = summary(&served);
    assert_eq!(s["robots_at_goal"], 3, "{s}");
    drop(idle);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ctrl-C on `hpr serve` while it waits for joins stops at once and says so: the summary is
/// an interrupted run of no steps, and no robot is failed for not having joined.
#[test]
fn ctrl_c_during_the_join_wait_says_so() {
    let dir = scratch("join-wait-stop");
    let scenario = generated(&dir, "3", "3", "20");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let served = dir.join("served");
    let server = serve(&scenario, &endpoint, &served, &["--join-timeout-s", "120"]);
    let joined = spawn(&["join", &endpoint, "--robot", "0", "--token", TOKEN], &[]);
    std::thread::sleep(Duration::from_millis(2500));
    unsafe { libc::kill(server.id() as i32, libc::SIGINT) };
    let (_, said) = wait_output(server);
    assert!(said.contains("stopped while waiting for robots to join: 1 of 3 had joined"), "{said}");
    assert!(!said.contains("did not join within"), "{said}");
    let s = summary(&served);
    assert_eq!(s["end_reason"], "interrupted", "{s}");
    assert_eq!(s["steps"], 0, "{s}");
    assert!(s["robots"].as_array().unwrap().iter().all(|r| r["failed"] == false), "{s}");
    let _ = wait_output(joined);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A joined agent's host vanishes mid-run (its process stopped: no goodbye, no closed socket,
/// its keep-alives just stop, as when a host loses power or its network): its robot is failed
/// within the step timeout and the others finish. The same for a host whose process is killed.
#[test]
fn a_joined_agent_s_host_vanishing_fails_its_robot_and_the_others_finish() {
    if !common::python3() {
        eprintln!("skipped: python3 not found (the slow agent is Python)");
        return;
    }
    for how in ["stopped", "killed"] {
        let dir = scratch(&format!("vanish-{how}"));
        let scenario = common::long_walk(&dir).display().to_string();
        let slow = dir.join("slow.py");
        std::fs::write(&slow, common::PROXY_AGENT).unwrap();
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let served = dir.join("served");
        let mut procs = Procs(Vec::new());
        let server = serve(&scenario, &endpoint, &served, &["--algo", "naive", "--step-timeout-ms", "3000"]);
        // Robot 2 walks for 7 steps, each taking its program 0.6 s.
        let program = format!("python3 {} {HPR} slow 0.6", slow.display());
        for robot in ["0", "1", "2", "3"] {
            let mut args = vec!["join", endpoint.as_str(), "--robot", robot, "--token", TOKEN];
            if robot == "2" {
                args.extend(["--agent-cmd", program.as_str()]);
            }
            procs.0.push(spawn(&args, &[]));
        }
        // Let a few steps go by, then lose robot 2's host.
        std::thread::sleep(Duration::from_millis(2500));
        let victim = procs.0[2].id() as i32;
        let lost = Instant::now();
        // SAFETY: signalling a child of this test.
        unsafe { libc_kill(victim, if how == "stopped" { 19 } else { 9 }) };
        let (code, said) = wait_output(server);
        let took = lost.elapsed();
        assert_eq!(code, Some(0), "{how}: {said}");
        let s = summary(&served);
        assert_eq!(s["robots"][2]["failed"], true, "{how}: {s}");
        let path = s["robots"][2]["path"].as_array().unwrap();
        assert!(path.iter().any(|n| *n != path[0]), "{how}: robot 2 moved before: {s}");
        assert!(s["violations"].as_array().unwrap().iter().all(|v| v["robot"] == 2), "{how}: only robot 2 failed: {s}");
        for i in [0, 1, 3] {
            assert_eq!(s["robots"][i]["reached"], true, "{how}: robot {i}: {s}");
        }
        // Detected within the step timeout (plus the run's remaining steps, which are quick).
        assert!(took < Duration::from_secs(20), "{how}: the world took {took:?}");
        if how == "stopped" {
            unsafe { libc_kill(victim, 9) };
        }
        drop(procs);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The world vanishing mid-run (killed): every joined agent notices and exits within 3 s,
/// saying why.
#[test]
fn the_world_vanishing_makes_joined_agents_exit_within_3_s() {
    if !common::python3() {
        eprintln!("skipped: python3 not found (the slow agent is Python)");
        return;
    }
    let dir = scratch("world-vanish");
    let scenario = common::long_walk(&dir).display().to_string();
    let slow = dir.join("slow.py");
    std::fs::write(&slow, common::PROXY_AGENT).unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let served = dir.join("served");
    let mut procs = Procs(Vec::new());
    let mut server = serve(&scenario, &endpoint, &served, &["--algo", "naive"]);
    let program = format!("python3 {} {HPR} slow 0.6", slow.display());
    for robot in ["0", "1", "2", "3"] {
        let mut args = vec!["join", endpoint.as_str(), "--robot", robot, "--token", TOKEN];
        if robot == "2" {
            args.extend(["--agent-cmd", program.as_str()]);
        }
        procs.0.push(spawn(&args, &[]));
    }
    std::thread::sleep(Duration::from_millis(2500));
    let killed = Instant::now();
    server.kill().unwrap();
    server.wait().unwrap();
    for child in procs.0.drain(..) {
        let (code, said) = wait_output(child);
        let took = killed.elapsed();
        assert!(took < Duration::from_secs(3), "an agent took {took:?} to notice: {said}");
        assert_ne!(code, Some(0), "{said}");
        assert!(said.contains("the world vanished"), "{said}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, signal: i32) -> i32;
}

/// Two network namespaces joined by a veth pair, removed when dropped.
struct Namespaces {
    names: [String; 2],
}

impl Namespaces {
    /// The namespaces `a` (10.77.x.1) and `b` (10.77.x.2), or why they cannot be made here.
    fn new() -> Result<Namespaces, String> {
        let tag = std::process::id() % 10_000;
        let names = [format!("hpra{tag}"), format!("hprb{tag}")];
        let run = |args: &[&str]| -> Result<(), String> {
            let out = Command::new("ip").args(args).output().map_err(|e| format!("ip: {e}"))?;
            if out.status.success() {
                Ok(())
            } else {
                Err(format!("ip {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
            }
        };
        let spaces = Namespaces { names: names.clone() };
        let subnet = 1 + tag % 250;
        let (va, vb) = (format!("hva{tag}"), format!("hvb{tag}"));
        run(&["netns", "add", &names[0]])?;
        run(&["netns", "add", &names[1]])?;
        run(&["link", "add", &va, "type", "veth", "peer", "name", &vb])?;
        run(&["link", "set", &va, "netns", &names[0]])?;
        run(&["link", "set", &vb, "netns", &names[1]])?;
        for (ns, dev, host) in [(&names[0], &va, 1), (&names[1], &vb, 2)] {
            run(&["-n", ns, "addr", "add", &format!("10.77.{subnet}.{host}/24"), "dev", dev])?;
            run(&["-n", ns, "link", "set", dev, "up"])?;
            run(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(spaces)
    }

    fn address(&self, host: u32) -> String {
        format!("10.77.{}.{host}", 1 + (std::process::id() % 10_000) % 250)
    }

    /// Adds delay and loss to both ends with netem, or says why it cannot.
    fn impair(&self) -> Result<(), String> {
        let tag = std::process::id() % 10_000;
        for (ns, dev) in [(&self.names[0], format!("hva{tag}")), (&self.names[1], format!("hvb{tag}"))] {
            let out = Command::new("ip")
                .args([
                    "netns", "exec", ns, "tc", "qdisc", "add", "dev", &dev, "root", "netem", "delay", "20ms", "loss",
                    "5%",
                ])
                .output()
                .map_err(|e| format!("tc: {e}"))?;
            if !out.status.success() {
                return Err(format!("tc netem: {}", String::from_utf8_lossy(&out.stderr).trim()));
            }
        }
        Ok(())
    }

    fn spawn(&self, which: usize, args: &[&str]) -> Child {
        Command::new("ip")
            .args(["netns", "exec", &self.names[which], HPR])
            .args(args)
            .env("CI", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for name in &self.names {
            let _ = Command::new("ip").args(["netns", "del", name]).output();
        }
    }
}

/// The world in one network namespace, the robots in another, over a veth pair (two hosts'
/// network stacks on one machine), with 20 ms delay and 5% loss where netem is available: the
/// results are the in-process run's. Skipped, saying why, where namespaces cannot be made
/// (not root); the delay and loss are left out, saying so, where netem is missing.
#[test]
fn two_network_namespaces_with_delay_and_loss_give_the_in_process_bytes() {
    let spaces = match Namespaces::new() {
        Ok(spaces) => spaces,
        Err(why) => {
            eprintln!("skipped: network namespaces cannot be made here ({why})");
            return;
        }
    };
    match spaces.impair() {
        Ok(()) => eprintln!("netem: 20 ms delay and 5% loss on both ends of the link"),
        Err(why) => {
            eprintln!("netem is not available ({why}): the link between the namespaces runs without delay or loss")
        }
    }
    let dir = scratch("netns");
    let scenario = generated(&dir, "9", "5", "25");
    let reference = dir.join("reference");
    let out = hpr(&["run", &scenario, "--in-process", "--out", reference.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", text(&out));
    let served = dir.join("served");
    let listen = format!("tcp/{}:7447", spaces.address(1));
    let mut procs = Procs(Vec::new());
    let server = spaces
        .spawn(0, &["serve", &scenario, "--listen", &listen, "--out", served.to_str().unwrap(), "--token", TOKEN]);
    for robot in ["0", "1", "2", "3", "4"] {
        procs.0.push(spaces.spawn(1, &["join", &listen, "--robot", robot, "--token", TOKEN]));
    }
    let (code, said) = wait_output(server);
    assert_eq!(code, Some(0), "{said}");
    for child in procs.0.drain(..) {
        let (code, said) = wait_output(child);
        assert_eq!(code, Some(0), "{said}");
    }
    assert_eq!(outcome(&served), outcome(&reference));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The names of process `pid`'s threads (none if it is gone).
#[cfg(target_os = "linux")]
fn thread_names(pid: u32) -> Vec<String> {
    let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) else { return Vec::new() };
    tasks
        .flatten()
        .filter_map(|task| std::fs::read_to_string(task.path().join("comm")).ok())
        .map(|name| name.trim().to_string())
        .collect()
}

/// The names of the threads of an `hpr serve` once it listens and `ready` holds of them (or
/// after 30 s, whatever they are then: Zenoh starts its runtimes' threads as it needs them, and
/// on a loaded machine that can be a while after the server said it listens), with
/// `ZENOH_RUNTIME` set to `runtime` (or unset).
#[cfg(target_os = "linux")]
fn serving_threads(name: &str, runtime: Option<&str>, ready: impl Fn(&[String]) -> bool) -> Vec<String> {
    use std::io::BufRead as _;
    let dir = scratch(name);
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let out = dir.join("served");
    let mut cmd = Command::new(HPR);
    cmd.args(["serve", "--listen", &endpoint, "--out", out.to_str().unwrap(), "--token", TOKEN]);
    cmd.env("CI", "1").stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::null());
    match runtime {
        Some(runtime) => cmd.env("ZENOH_RUNTIME", runtime),
        None => cmd.env_remove("ZENOH_RUNTIME"),
    };
    let mut procs = Procs(vec![cmd.spawn().unwrap()]);
    // Kept open until the server is killed, so that nothing it prints meets a closed pipe.
    let mut stdout = std::io::BufReader::new(procs.0[0].stdout.take().unwrap());
    let listening = (&mut stdout).lines().map_while(Result::ok).any(|l| l.starts_with("waiting for"));
    assert!(listening, "hpr serve ended before it listened");
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut names = thread_names(procs.0[0].id());
    while !ready(&names) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
        names = thread_names(procs.0[0].id());
    }
    assert!(!names.is_empty(), "hpr serve's threads could not be read");
    drop(procs);
    drop(stdout);
    std::fs::remove_dir_all(&dir).unwrap();
    names
}

/// A world's Zenoh session receives, accepts and routes on one worker thread (transmitting on
/// a thread of its own once it has links), unless the user set `ZENOH_RUNTIME`, which is then
/// Zenoh's to read.
#[cfg(target_os = "linux")]
#[test]
fn zenoh_runs_on_few_threads_unless_the_user_sets_its_runtime() {
    let ours = serving_threads("few-threads", None, |names| names.iter().any(|name| name.starts_with("app-")));
    let merged: Vec<&String> =
        ours.iter().filter(|name| ["acc-", "net-", "rx-"].iter().any(|p| name.starts_with(p))).collect();
    assert!(merged.is_empty(), "threads of runtimes handed over to the application's: {ours:?}");
    assert!(ours.iter().any(|name| name.starts_with("app-")), "{ours:?}");
    let theirs = serving_threads("users-runtime", Some("(app: (worker_threads: 3))"), |names| {
        names.iter().filter(|name| name.starts_with("app-")).count() >= 3
            && names.iter().any(|name| name.starts_with("acc-") || name.starts_with("net-"))
    });
    let workers = theirs.iter().filter(|name| name.starts_with("app-")).count();
    assert!(workers >= 3, "the user's ZENOH_RUNTIME asked for 3 application workers: {theirs:?}");
    // Its other runtimes keep their threads (which of them has started by now depends on the
    // machine's load: accepting, or the network's).
    assert!(theirs.iter().any(|name| name.starts_with("acc-") || name.starts_with("net-")), "{theirs:?}");
}

/// The names of the threads of `hpr join` for `robot`, joined and waiting for the others, with
/// `ZENOH_RUNTIME` set to `runtime` (or unset).
#[cfg(target_os = "linux")]
fn joined_threads(served: &Served, robot: &str, runtime: Option<&str>) -> Vec<String> {
    let mut cmd = Command::new(HPR);
    cmd.args(["join", served.endpoint.as_str(), "--robot", robot]).env("HPR_JOIN_TOKEN", TOKEN).env("CI", "1");
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    match runtime {
        Some(runtime) => cmd.env("ZENOH_RUNTIME", runtime),
        None => cmd.env_remove("ZENOH_RUNTIME"),
    };
    let procs = Procs(vec![cmd.spawn().unwrap()]);
    let pid = procs.0[0].id();
    let names = || thread_names(pid);
    // Joined once its session has threads and they stop coming: the same number of threads for
    // half a second after a Zenoh worker appeared.
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut last = Vec::new();
    let mut since = Instant::now();
    while Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(50));
        let now = names();
        if now.len() != last.len() || !now.iter().any(|name| name.starts_with("app-")) {
            since = Instant::now();
        }
        last = now;
        if since.elapsed() >= Duration::from_millis(500) {
            break;
        }
    }
    drop(procs);
    last
}

/// An agent's Zenoh session runs on one worker thread, transmitting included, unless the user
/// set `ZENOH_RUNTIME`.
#[cfg(target_os = "linux")]
#[test]
fn a_joined_agent_runs_zenoh_on_one_worker_thread() {
    let served = served_with_reference("join-threads");
    let others = |names: &[String]| -> Vec<String> {
        names.iter().filter(|n| ["acc-", "net-", "rx-", "tx-"].iter().any(|p| n.starts_with(p))).cloned().collect()
    };
    let ours = joined_threads(&served, "0", None);
    assert!(ours.iter().any(|name| name.starts_with("app-")), "{ours:?}");
    assert_eq!(others(&ours), Vec::<String>::new(), "{ours:?}");
    // Zenoh's defaults (the user's choice here) have their receive and transmit threads.
    let theirs = joined_threads(&served, "1", Some("()"));
    assert!(!others(&theirs).is_empty(), "{theirs:?}");
    let Served { dir, mut server, .. } = served;
    let _ = server.kill();
    let _ = server.wait();
    std::fs::remove_dir_all(&dir).unwrap();
}
