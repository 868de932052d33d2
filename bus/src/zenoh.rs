//! The Zenoh bus: the same two ends, [`ZenohWorld`] and [`ZenohAgent`], over a Zenoh session
//! (TCP), so that the world and its agents can run on different hosts.
//!
//! (One file of about 850 lines on purpose: the two ends share the framing, the credit-based
//! flow control and the admission handshake, and each half reads against the other.)
//!
//! The world's session listens (`tcp/0.0.0.0:7447`, say) in peer mode; each agent's session
//! connects to it in client mode. Nothing is discovered: multicast scouting is off and the
//! agents connect to the one endpoint they are given, as `rmw_zenoh` does with its static
//! endpoints. Zenoh runs its own tokio runtime inside the session; both ends here are blocking,
//! like the other buses.
//!
//! Keys, under `hpr/run`: agent `i` with Zenoh session id `z` sends on `up/i/z` and listens on
//! `down/i/z`, and declares the liveliness token `alive/i/z`; the world declares
//! `alive/world`. Every frame is `[kind: u8][number: u64 LE][payload]`.
//!
//! - **Joining.** The agent sends `HELLO` (a nonce) every half second; the world answers a
//!   `CHALLENGE` the agent answers with a `PROOF` that it holds its robot's secret, never the
//!   secret itself ([`seal`] has the handshake). The first session with a valid proof gets the
//!   robot; `START` comes when the barrier is over, `REFUSED` (why: its robot taken by another
//!   session, the run started without it, no such robot) when it cannot join.
//! - **Private, authenticated links.** Every frame after the handshake, both ways, is sealed
//!   with a key of that robot's link (ChaCha20-Poly1305): a stranger on the network reads no
//!   Setup or Observe, and a frame that fails authentication (forged, altered, a stranger's)
//!   or repeats one already taken (a replay) is dropped and counted, never fatal. Why not
//!   Zenoh's own TLS with client certificates: it would encrypt the links to the world's
//!   session but every client holding a certificate could still subscribe to every key, so it
//!   would need an access-control list per run besides, and certificates to hand out; a key per
//!   robot derived from the secret the joiner already has gives both privacy and integrity per
//!   robot, with nothing to configure. TLS (`tls/` endpoints) can still be layered underneath.
//! - **The promises of the other buses** (the conformance suite): per-sender order, checked by
//!   sequence numbers; no loss (Zenoh's reliable, blocking publication over TCP); bounded
//!   buffers: a sender may have at most [`BusOptions::buffer_size`] messages the receiver has
//!   not read, the receiver returning credit (`ACK`, the count read so far) every half buffer,
//!   and a sender without credit waits up to [`BusOptions::send_timeout`]; `try_send` never
//!   waits.
//! - **Departures.** An agent whose session closes or whose host vanishes loses its liveliness
//!   token (within the lease, [`LEASE`]): the world sees it gone. A world that goes away says
//!   `BYE` (after every earlier message, acknowledged by `BYE_ACK`); one that vanishes loses its
//!   token, and its agents see [`BusError::WorldGone`].

use std::collections::VecDeque;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use ::zenoh::liveliness::LivelinessToken;
use ::zenoh::pubsub::{Publisher, Subscriber};
use ::zenoh::qos::CongestionControl;
use ::zenoh::sample::SampleKind;
use ::zenoh::{Config, Session, Wait};

use crate::{check_len, AgentIdx, AgentLink, BusError, BusOptions, Peer, WorldLink};

pub mod hostile;
pub mod seal;

use seal::{Challenger, Keys, Secret, Transcript, MAC, NONCE};

const ROOT: &str = "hpr/run";
const DATA: u8 = 0;
const ACK: u8 = 1;
const HELLO: u8 = 2;
const START: u8 = 3;
const REFUSED: u8 = 4;
const BYE: u8 = 5;
const BYE_ACK: u8 = 6;
/// Agent to world, from the agent's heartbeat thread: alive, still computing. Outside the
/// sequence numbers and the credit; never blocks.
const BEAT: u8 = 7;
/// World to agent, in clear: the answer to a HELLO (`nw` and the world's proof).
const CHALLENGE: u8 = 8;
/// Agent to world, in clear: `na` and the agent's proof.
const PROOF: u8 = 9;
const HEADER: usize = 9;

/// The environment variable naming a Zenoh configuration file (JSON5) to start from, for what
/// hpr does not set itself: TLS certificates for `tls/` endpoints, interfaces, buffer sizes.
pub const CONFIG_ENV: &str = "HPR_ZENOH_CONFIG";

/// The variable Zenoh reads its runtime's threads from (`zenoh-runtime`'s `ZENOH_RUNTIME`).
pub const RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// An agent's session: one tokio worker thread for all of Zenoh's runtimes (receive, transmit,
/// accept, network and application), where Zenoh's default is five runtimes with six worker
/// threads.
pub const AGENT_RUNTIME: &str =
    "(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app))";

/// A world's session: as [`AGENT_RUNTIME`], but transmitting keeps a worker of its own. A
/// world's session routes for the sessions connected to it, and a receive task that forwards to
/// a link whose transmit queue is full waits for that queue's transmit task: on one shared
/// worker that would be a deadlock (Zenoh's link code warns of it), here it is a wait.
pub const WORLD_RUNTIME: &str = "(rx: (handover: app), acc: (handover: app), net: (handover: app))";

/// Which end a process's Zenoh session is ([`prefer_runtime`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    World,
    Agent,
}

/// Sets this process's Zenoh runtime threads for `end` ([`WORLD_RUNTIME`], [`AGENT_RUNTIME`])
/// unless the user set [`RUNTIME_ENV`] themselves (to anything but these two); the `hpr`
/// binary calls it once it knows its command (`hpr agent`, `hpr join`: an agent; `hpr world`,
/// `hpr serve`, `hpr bench`: a world).
///
/// Why: a lockstep turn is a frame down and an answer up per robot, and with Zenoh's default
/// runtimes each crosses threads inside both sessions (the caller, the transmit runtime, the
/// receive runtime of the other end). Measured on a 2-core machine, a paper-size run over Zenoh
/// (`hpr bench run`) took 13.1-13.9 ms with the defaults, 10.4-11.1 ms with one thread at both
/// ends and 10.9-11.4 ms with a transmit thread of its own at both ends (docs/scale.md has the
/// figures for these settings). A world serving many agents on a host with many cores may do
/// better with more receive threads: set `ZENOH_RUNTIME`.
///
/// # Threads
/// It sets an environment variable: call it while the process has no other thread (first
/// thing in `main`). The setting reaches the process's children too.
pub fn prefer_runtime(end: End) {
    let runtime = match end {
        End::World => WORLD_RUNTIME,
        End::Agent => AGENT_RUNTIME,
    };
    // One of ours came from the parent (a launcher's world setting, say): not the user's.
    let users = std::env::var_os(RUNTIME_ENV).filter(|v| v != WORLD_RUNTIME && v != AGENT_RUNTIME);
    if users.is_none() {
        std::env::set_var(RUNTIME_ENV, runtime);
    }
}

/// How long a connection to a world may take to finish Zenoh's handshake (Zenoh's default is
/// ten seconds; a joiner on loopback takes milliseconds, across a continent a fraction of a
/// second).
pub const ACCEPT_TIMEOUT: Duration = Duration::from_millis(1000);

/// How many connections to a world may be in their handshake at once (Zenoh's default: 100).
pub const ACCEPT_PENDING: usize = 1000;

/// How long a session may be silent before its peer counts it as gone (Zenoh's link lease;
/// keep-alives go out four times per lease).
pub const LEASE: Duration = Duration::from_millis(1000);

/// What a world tells a joiner that said HELLO as hpr did before the handshake (its secret in
/// the clear, no nonce).
const OLDER_JOINER: &str =
    "this world proves the token without sending it and seals every frame; the joiner's hpr is older: update it";

/// How often an agent repeats its HELLO until the world answers.
const HELLO_PERIOD: Duration = Duration::from_millis(500);

/// How long a joiner keeps trying after an answer that does not hold for its secret, while
/// none does. A world that knows the secret answers every HELLO within milliseconds, so this is
/// a wrong token; a stranger's forged answers cannot end a join early while the world answers
/// (it can only before the world listens, which the joiner cannot tell from a wrong token).
const WRONG_TOKEN_GRACE: Duration = Duration::from_secs(3);

fn frame(kind: u8, number: u64, payload: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER + payload.len());
    bytes.push(kind);
    bytes.extend_from_slice(&number.to_le_bytes());
    bytes.extend_from_slice(payload);
    bytes
}

fn parse(bytes: &[u8]) -> Option<(u8, u64, &[u8])> {
    if bytes.len() < HEADER {
        return None;
    }
    Some((bytes[0], u64::from_le_bytes(bytes[1..HEADER].try_into().ok()?), &bytes[HEADER..]))
}

fn zenoh_error(operation: impl Into<String>, detail: impl std::fmt::Display) -> BusError {
    BusError::Zenoh { operation: operation.into(), detail: detail.to_string() }
}

/// The Zenoh configuration of an end: no scouting, the given endpoints, a short lease.
fn config(mode: &str, listen: &[String], connect: &[String]) -> Result<Config, BusError> {
    // A Zenoh configuration file of the user's (TLS certificates, say) is the base; the
    // settings below are laid over it.
    let mut config = match std::env::var_os(CONFIG_ENV) {
        Some(path) => Config::from_file(&path)
            .map_err(|e| zenoh_error(format!("reading {CONFIG_ENV}={}", path.to_string_lossy()), e))?,
        None => Config::default(),
    };
    let set = |config: &mut Config, key: &str, value: String| {
        config.insert_json5(key, &value).map_err(|e| zenoh_error(format!("setting {key} = {value}"), e))
    };
    for endpoint in listen.iter().chain(connect) {
        if endpoint.contains(['"', '\\']) || endpoint.is_empty() {
            return Err(zenoh_error(
                "reading an endpoint",
                format!("{endpoint:?} is not an endpoint like tcp/HOST:7447"),
            ));
        }
    }
    let list = |endpoints: &[String]| {
        format!("[{}]", endpoints.iter().map(|e| format!("\"{e}\"")).collect::<Vec<_>>().join(","))
    };
    set(&mut config, "mode", format!("\"{mode}\""))?;
    set(&mut config, "scouting/multicast/enabled", "false".into())?;
    set(&mut config, "scouting/gossip/enabled", "false".into())?;
    set(&mut config, "listen/endpoints", list(listen))?;
    set(&mut config, "connect/endpoints", list(connect))?;
    set(&mut config, "transport/link/tx/lease", LEASE.as_millis().to_string())?;
    set(&mut config, "timestamping/enabled", "false".into())?;
    if !listen.is_empty() {
        // Admission: a connection that has not finished Zenoh's handshake within a second is
        // dropped, and a thousand may be pending, so idle or slow connections to the port (a
        // stranger's, hundreds of them) cannot keep the robots' joins out.
        set(&mut config, "transport/unicast/accept_timeout", ACCEPT_TIMEOUT.as_millis().to_string())?;
        set(&mut config, "transport/unicast/accept_pending", ACCEPT_PENDING.to_string())?;
    }
    Ok(config)
}

/// `hpr/run/<part>/<i>/<zid>` → `(i, zid)`.
fn agent_of(key: &str, part: &str) -> Option<(AgentIdx, String)> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?.strip_prefix(part)?.strip_prefix('/')?;
    let (idx, zid) = rest.split_once('/')?;
    Some((idx.parse().ok()?, zid.to_string()))
}

/// The counting of one end of a link: sequence numbers both ways, and the credit.
#[derive(Default)]
struct Flow {
    /// Data frames sent (the next one's number), and how many of them the peer has read.
    sent: u64,
    acked: u64,
    /// Data frames received (the next expected number).
    received: u64,
    /// Data frames the application read, and the count last acknowledged.
    read: u64,
    read_acked: u64,
}

impl Flow {
    /// Whether fewer than `buffer` sent frames are unread at the peer.
    fn has_credit(&self, buffer: usize) -> bool {
        self.sent - self.acked < buffer as u64
    }

    /// The number of the next data frame.
    fn next_data(&mut self) -> u64 {
        self.sent += 1;
        self.sent - 1
    }

    /// Checks the number of an authenticated data frame that arrived from `peer`: `Ok(true)`
    /// to take it, `Ok(false)` for one already taken (a replay, dropped), an error for a gap
    /// (a frame of the peer's lost: the link is broken).
    fn arrived(&mut self, number: u64, peer: Peer) -> Result<bool, BusError> {
        if number < self.received {
            return Ok(false);
        }
        if number > self.received {
            return Err(BusError::SequenceGap { peer, expected: self.received, got: number });
        }
        self.received += 1;
        Ok(true)
    }

    /// The peer has read `count` of the frames sent.
    fn credit(&mut self, count: u64) {
        self.acked = self.acked.max(count);
    }

    /// Counts one frame the application read; returns the count to acknowledge (an `ACK`)
    /// once half a buffer was read since the last one. The counts acknowledged rise strictly.
    fn read_one(&mut self, buffer: usize) -> Option<u64> {
        self.read += 1;
        let every = (buffer as u64 / 2).max(1);
        (self.read - self.read_acked >= every).then(|| {
            self.read_acked = self.read;
            self.read
        })
    }
}

/// What the callbacks hand the world.
enum WorldEvent {
    Frame { agent_idx: AgentIdx, zid: String, bytes: Vec<u8> },
    Alive { agent_idx: AgentIdx, zid: String, alive: bool },
}

#[derive(Default)]
struct Link {
    /// The session that holds this robot.
    zid: Option<String>,
    /// The keys its handshake opened.
    keys: Option<Keys>,
    publisher: Option<Publisher<'static>>,
    gone: bool,
    flow: Flow,
    bye_acked: bool,
    /// The highest heartbeat number taken (a replayed heartbeat is dropped).
    beats: u64,
}

/// Who may join: the secret each agent must prove it holds, one for all, or the open secret 0.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Admission {
    /// Agent `i` must hold `secrets[i]` (a launcher that gave each agent its own).
    PerAgent(Vec<u64>),
    /// Every agent holds the run's token (`hpr serve`).
    Token(u64),
    /// Any agent with the secret 0 (tests, a world started by hand without secrets): the
    /// frames are still sealed, but with keys anyone can derive.
    Open,
}

impl Admission {
    /// The secret agent `agent_idx` must hold, if it may join at all.
    fn secret(&self, agent_idx: AgentIdx) -> Option<Secret> {
        match self {
            Admission::PerAgent(secrets) => secrets.get(agent_idx).map(|&s| Secret::new(s)),
            Admission::Token(token) => Some(Secret::new(*token)),
            Admission::Open => Some(Secret::new(0)),
        }
    }
}

/// An [`Admission`]'s secrets as MAC keys, made once: every HELLO and proof (a flood of them
/// too) uses one.
struct Secrets {
    /// Robot `i`'s.
    robots: Vec<Option<Secret>>,
    /// That of a robot the run does not have (to MAC its refusal), where there is one.
    beyond: Option<Secret>,
}

impl Secrets {
    fn new(admission: &Admission, n_agents: usize) -> Secrets {
        Secrets { robots: (0..n_agents).map(|i| admission.secret(i)).collect(), beyond: admission.secret(n_agents) }
    }

    fn of(&self, agent_idx: AgentIdx) -> Option<&Secret> {
        self.robots.get(agent_idx).map_or(self.beyond.as_ref(), Option::as_ref)
    }
}

/// The world's end over Zenoh.
pub struct ZenohWorld {
    session: Session,
    n_agents: usize,
    options: BusOptions,
    secrets: Secrets,
    links: Vec<Link>,
    events: Receiver<WorldEvent>,
    /// Data frames taken off the queue while waiting for credit, in arrival order.
    stash: VecDeque<(AgentIdx, Vec<u8>)>,
    ready: bool,
    refused: usize,
    /// Frames dropped: failed authentication, a replay, no handshake behind them.
    rejected: usize,
    refusal_log: RefusalLog,
    challenger: Challenger,
    beats: crate::Heartbeats,
    _subscriber: Subscriber<()>,
    _alive: Subscriber<()>,
    _token: LivelinessToken,
}

impl ZenohWorld {
    /// Opens the world's session listening on `endpoints` (Zenoh endpoints such as
    /// `tcp/0.0.0.0:7447`) for `n_agents` agents.
    pub fn listen(
        endpoints: &[String],
        n_agents: usize,
        options: BusOptions,
        admission: Admission,
    ) -> Result<ZenohWorld, BusError> {
        let session = ::zenoh::open(config("peer", endpoints, &[])?)
            .wait()
            .map_err(|e| zenoh_error(format!("listening on {}", endpoints.join(", ")), e))?;
        let (tx, events) = mpsc::channel::<WorldEvent>();
        let frames = tx.clone();
        let subscriber = session
            .declare_subscriber(format!("{ROOT}/up/**"))
            .callback(move |sample| {
                if let Some((agent_idx, zid)) = agent_of(sample.key_expr().as_str(), "up") {
                    let bytes = sample.payload().to_bytes().into_owned();
                    let _ = frames.send(WorldEvent::Frame { agent_idx, zid, bytes });
                }
            })
            .wait()
            .map_err(|e| zenoh_error("subscribing to the agents", e))?;
        let alive = session
            .liveliness()
            .declare_subscriber(format!("{ROOT}/alive/*/*"))
            .history(true)
            .callback(move |sample| {
                if let Some((agent_idx, zid)) = agent_of(sample.key_expr().as_str(), "alive") {
                    let alive = sample.kind() == SampleKind::Put;
                    let _ = tx.send(WorldEvent::Alive { agent_idx, zid, alive });
                }
            })
            .wait()
            .map_err(|e| zenoh_error("watching the agents' liveliness", e))?;
        let token = session
            .liveliness()
            .declare_token(format!("{ROOT}/alive/world"))
            .wait()
            .map_err(|e| zenoh_error("declaring the world's liveliness", e))?;
        Ok(ZenohWorld {
            session,
            n_agents,
            options,
            secrets: Secrets::new(&admission, n_agents),
            links: (0..n_agents).map(|_| Link::default()).collect(),
            events,
            stash: VecDeque::new(),
            ready: false,
            refused: 0,
            rejected: 0,
            refusal_log: RefusalLog::default(),
            challenger: Challenger::new(),
            beats: crate::Heartbeats::new(n_agents),
            _subscriber: subscriber,
            _alive: alive,
            _token: token,
        })
    }

    /// HELLOs and proofs refused so far (a wrong secret, a robot already taken, too late).
    pub fn refused_hellos(&self) -> usize {
        self.refused
    }

    /// Robots whose agent has joined (said HELLO with the right secret).
    pub fn joined(&self) -> usize {
        self.links.iter().filter(|l| l.zid.is_some()).count()
    }

    /// The barrier: waits until every agent joined, was reported dead by `abandoned`, or
    /// `timeout` passed; `progress(joined, n_agents)` is called whenever one joins. Then sends
    /// START to those that came and returns the others (gone from then on), ascending.
    pub fn wait_for_agents_or_give_up(
        &mut self,
        timeout: Duration,
        mut abandoned: impl FnMut() -> Vec<AgentIdx>,
        mut progress: impl FnMut(usize, usize),
    ) -> Result<Vec<AgentIdx>, BusError> {
        let deadline = Instant::now() + timeout;
        let settled = |links: &[Link]| links.iter().filter(|l| l.zid.is_some() || l.gone).count();
        while settled(&self.links) < self.n_agents {
            for agent_idx in abandoned() {
                if let Some(link) = self.links.get_mut(agent_idx) {
                    if link.zid.is_none() {
                        link.gone = true;
                    }
                }
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let before = self.joined();
            self.wait_event((deadline - now).min(Duration::from_millis(20)), "waiting for agents")?;
            if self.joined() > before {
                progress(self.joined(), self.n_agents);
            }
        }
        let mut missing = Vec::new();
        for agent_idx in 0..self.n_agents {
            if self.links[agent_idx].zid.is_some() && !self.links[agent_idx].gone {
                self.put_to(agent_idx, START, 0, &[])?;
            } else {
                self.links[agent_idx].gone = true;
                missing.push(agent_idx);
            }
        }
        self.ready = true;
        Ok(missing)
    }

    /// [`ZenohWorld::wait_for_agents_or_give_up`] that fails unless every agent came.
    pub fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), BusError> {
        let missing = self.wait_for_agents_or_give_up(timeout, Vec::new, |_, _| {})?;
        if missing.is_empty() {
            Ok(())
        } else {
            let arrived = self.n_agents - missing.len();
            Err(BusError::BarrierTimeout { timeout, arrived, n_agents: self.n_agents, missing })
        }
    }

    /// Answers a HELLO with REFUSED and `why` (with a MAC the joiner can check, where the world
    /// knows the robot's secret); logs it unless a refusal of the same `cause` was logged
    /// within the second (a flood of HELLOs costs a line a second, with a count).
    fn refuse(&mut self, agent_idx: AgentIdx, zid: &str, na: &[u8], cause: &'static str, why: &str) {
        if let Some(not_logged) = self.count_refusal(cause) {
            tracing::warn!(agent_idx, zid, why, not_logged, "refused a joiner");
        }
        let tag = match self.secrets.of(agent_idx) {
            Some(secret) => secret.refusal(agent_idx, zid, na, why.as_bytes()),
            None => [0; MAC],
        };
        let payload = [na, &tag, why.as_bytes()].concat();
        self.put_clear(agent_idx, zid, frame(REFUSED, 0, &payload));
    }

    /// Counts a refusal for `cause`; `Some(refusals not logged since)` when it is to be logged
    /// (one line per cause per second).
    fn count_refusal(&mut self, cause: &'static str) -> Option<u64> {
        self.refused += 1;
        self.refusal_log.admit(cause, Instant::now())
    }

    /// Puts a frame in clear on a joiner's downlink (the handshake's, before it has a link).
    fn put_clear(&self, agent_idx: AgentIdx, zid: &str, bytes: Vec<u8>) {
        let key = format!("{ROOT}/down/{agent_idx}/{zid}");
        let _ = self.session.put(key, bytes).congestion_control(CongestionControl::Block).wait();
    }

    /// Counts a frame dropped for `cause`, with a log line per cause per second.
    fn reject(&mut self, agent_idx: AgentIdx, cause: &'static str) {
        self.rejected += 1;
        if let Some(not_logged) = self.refusal_log.admit(cause, Instant::now()) {
            tracing::warn!(agent_idx, cause, not_logged, "dropped a frame");
        }
    }

    /// Whether a joiner may start a handshake for `agent_idx` now; refuses it if not.
    fn may_join(&mut self, agent_idx: AgentIdx, zid: &str, na: &[u8]) -> bool {
        if agent_idx >= self.n_agents {
            let why = format!(
                "the run has {} robots (0 to {}); there is no robot {agent_idx}",
                self.n_agents,
                self.n_agents.saturating_sub(1)
            );
            self.refuse(agent_idx, zid, na, "no such robot", &why);
            return false;
        }
        match &self.links[agent_idx].zid {
            Some(z) if z == zid => false, // a repeat from the holder
            Some(_) => {
                let why = format!("robot {agent_idx} is taken by another session");
                self.refuse(agent_idx, zid, na, "taken", &why);
                false
            }
            None if self.ready || self.links[agent_idx].gone => {
                let why = format!("the run started without robot {agent_idx}");
                self.refuse(agent_idx, zid, na, "too late", &why);
                false
            }
            None => true,
        }
    }

    /// A HELLO: answers with the challenge for this robot, session and nonce.
    fn hello(&mut self, agent_idx: AgentIdx, zid: &str, payload: &[u8]) {
        let Ok(na) = <[u8; NONCE]>::try_from(payload) else {
            // An hpr from before the handshake sends its secret in the number and nothing
            // else: it reads a refusal's payload as the reason. A joiner of this build never
            // sends such a HELLO and ignores such a refusal.
            self.reject(agent_idx, "malformed hello");
            self.put_clear(agent_idx, zid, frame(REFUSED, 0, OLDER_JOINER.as_bytes()));
            return;
        };
        if !self.may_join(agent_idx, zid, &na) {
            return;
        }
        let Some(secret) = self.secrets.of(agent_idx) else { return };
        let nw = self.challenger.nonce(agent_idx, zid, &na);
        let proof = secret.world_proof(&Transcript::new(agent_idx, zid, &na, &nw));
        self.put_clear(agent_idx, zid, frame(CHALLENGE, 0, &[&nw[..], &proof].concat()));
    }

    /// A PROOF: the joiner holds the robot's secret; it gets the robot if it is free.
    fn proof(&mut self, agent_idx: AgentIdx, zid: String, payload: &[u8]) -> Result<(), BusError> {
        if payload.len() != NONCE + MAC {
            self.reject(agent_idx, "malformed proof");
            return Ok(());
        }
        let (na, tag) = payload.split_at(NONCE);
        let na: [u8; NONCE] = na.try_into().expect("NONCE bytes");
        if !self.may_join(agent_idx, &zid, &na) {
            return Ok(());
        }
        let Some(secret) = self.secrets.of(agent_idx) else { return Ok(()) };
        let nw = self.challenger.nonce(agent_idx, &zid, &na);
        let transcript = Transcript::new(agent_idx, &zid, &na, &nw);
        if !secret.is_agent_proof(&transcript, tag) {
            // Not answered: whoever sent it does not hold the secret, and an answer the rightful
            // joiner could check would let a stranger end its join.
            if let Some(not_logged) = self.count_refusal("wrong token") {
                tracing::warn!(agent_idx, zid, not_logged, "a proof that does not hold: wrong secret or token");
            }
            return Ok(());
        }
        let key = format!("{ROOT}/down/{agent_idx}/{zid}");
        let publisher = self
            .session
            .declare_publisher(key)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| zenoh_error(format!("declaring agent {agent_idx}'s downlink"), e))?;
        let link = &mut self.links[agent_idx];
        link.zid = Some(zid);
        link.keys = Some(secret.keys(&transcript));
        link.publisher = Some(publisher);
        tracing::info!(agent_idx, "agent joined");
        Ok(())
    }

    /// Takes one event into the links' state; returns a data frame to deliver, if it is one.
    fn handle(&mut self, event: WorldEvent) -> Result<Option<(AgentIdx, Vec<u8>)>, BusError> {
        match event {
            WorldEvent::Alive { agent_idx, zid, alive } => {
                if let Some(link) = self.links.get_mut(agent_idx) {
                    if !alive && link.zid.as_deref() == Some(zid.as_str()) && !link.gone {
                        tracing::warn!(agent_idx, "agent's liveliness token gone: agent gone");
                        link.gone = true;
                        link.publisher = None;
                    }
                }
                Ok(None)
            }
            WorldEvent::Frame { agent_idx, zid, bytes } => {
                let Some((kind, _, payload)) = parse(&bytes) else {
                    self.reject(agent_idx, "malformed frame");
                    return Ok(None);
                };
                match kind {
                    HELLO => {
                        self.hello(agent_idx, &zid, payload);
                        return Ok(None);
                    }
                    PROOF => {
                        self.proof(agent_idx, zid, payload)?;
                        return Ok(None);
                    }
                    _ => {}
                }
                let Some(link) = self.links.get_mut(agent_idx) else {
                    self.reject(agent_idx, "no such robot");
                    return Ok(None);
                };
                if link.zid.as_deref() != Some(zid.as_str()) || link.gone {
                    self.reject(agent_idx, "no handshake");
                    return Ok(None);
                }
                let Some((kind, number, payload)) = link.keys.as_ref().and_then(|keys| keys.up.open(bytes)) else {
                    self.reject(agent_idx, "failed authentication");
                    return Ok(None);
                };
                match kind {
                    DATA => match link.flow.arrived(number, Peer::Agent(agent_idx)) {
                        Ok(true) => Ok(Some((agent_idx, payload))),
                        Ok(false) => {
                            self.reject(agent_idx, "replayed");
                            Ok(None)
                        }
                        Err(gap) => {
                            // Only the robot can seal its frames: a gap is its link broken,
                            // the robot's failure, not the run's.
                            tracing::error!(agent_idx, error = %gap, "agent's link broken: agent gone");
                            link.gone = true;
                            link.publisher = None;
                            Ok(None)
                        }
                    },
                    ACK => {
                        link.flow.credit(number);
                        Ok(None)
                    }
                    BYE_ACK => {
                        link.bye_acked = true;
                        Ok(None)
                    }
                    BEAT if number > link.beats => {
                        link.beats = number;
                        self.beats.beat(agent_idx);
                        Ok(None)
                    }
                    BEAT => {
                        self.reject(agent_idx, "replayed");
                        Ok(None)
                    }
                    _ => Ok(None),
                }
            }
        }
    }

    /// Seals a frame with `agent_idx`'s downlink key and sends it.
    fn put_to(&mut self, agent_idx: AgentIdx, kind: u8, number: u64, payload: &[u8]) -> Result<(), BusError> {
        let link = &self.links[agent_idx];
        let (Some(publisher), Some(keys)) = (&link.publisher, &link.keys) else {
            return Err(BusError::AgentGone(agent_idx));
        };
        let bytes = keys.down.seal(kind, number, payload);
        publisher.put(bytes).wait().map_err(|e| zenoh_error(format!("sending to agent {agent_idx}"), e))
    }

    /// Reads what has arrived without waiting (credit, departures), stashing data frames.
    fn drain(&mut self) -> Result<(), BusError> {
        while let Ok(event) = self.events.try_recv() {
            self.take(event)?;
        }
        Ok(())
    }

    /// Takes one event into the links' state, stashing it if it is data.
    fn take(&mut self, event: WorldEvent) -> Result<(), BusError> {
        if let Some(data) = self.handle(event)? {
            self.stash.push_back(data);
        }
        Ok(())
    }

    /// Waits up to `wait` for one event and takes it; false when none came.
    fn wait_event(&mut self, wait: Duration, doing: &str) -> Result<bool, BusError> {
        match self.events.recv_timeout(wait) {
            Ok(event) => self.take(event).map(|()| true),
            Err(RecvTimeoutError::Timeout) => Ok(false),
            Err(RecvTimeoutError::Disconnected) => Err(zenoh_error(doing, "session closed")),
        }
    }

    /// Counts a data frame read from `agent_idx` and returns credit every half buffer.
    fn consumed(&mut self, agent_idx: AgentIdx) {
        let link = &mut self.links[agent_idx];
        if let Some(count) = link.flow.read_one(self.options.buffer_size) {
            // A departed agent needs no credit.
            if !link.gone {
                let _ = self.put_to(agent_idx, ACK, count, &[]);
            }
        }
    }

    fn check(&self, agent_idx: AgentIdx) -> Result<(), BusError> {
        if agent_idx >= self.n_agents {
            return Err(BusError::AgentOutOfRange { agent_idx, n_agents: self.n_agents });
        }
        if !self.ready {
            return Err(BusError::NotReady("send before wait_for_agents"));
        }
        if self.links[agent_idx].gone {
            return Err(BusError::AgentGone(agent_idx));
        }
        Ok(())
    }

    fn send_data(&mut self, agent_idx: AgentIdx, msg: &[u8]) -> Result<(), BusError> {
        let number = self.links[agent_idx].flow.next_data();
        self.put_to(agent_idx, DATA, number, msg)
    }
}

impl WorldLink for ZenohWorld {
    fn n_agents(&self) -> usize {
        self.n_agents
    }

    fn send(&mut self, to: AgentIdx, msg: &[u8]) -> Result<(), BusError> {
        check_len(msg, &self.options)?;
        self.check(to)?;
        let deadline = Instant::now() + self.options.send_timeout;
        loop {
            self.drain()?;
            self.check(to)?;
            if self.links[to].flow.has_credit(self.options.buffer_size) {
                return self.send_data(to, msg);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(BusError::SendTimeout { peer: Peer::Agent(to), timeout: self.options.send_timeout });
            }
            // Wait for the next event (credit, most likely).
            self.wait_event((deadline - now).min(Duration::from_millis(50)), "sending")?;
        }
    }

    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<AgentIdx>, BusError> {
        buf.clear();
        let deadline = Instant::now() + timeout;
        loop {
            if let Some((agent_idx, data)) = self.stash.pop_front() {
                buf.extend_from_slice(&data);
                self.consumed(agent_idx);
                return Ok(Some(agent_idx));
            }
            if !self.wait_event(deadline.saturating_duration_since(Instant::now()), "receiving")? {
                return Ok(None);
            }
        }
    }

    fn dead_agents(&mut self) -> Result<Vec<AgentIdx>, BusError> {
        self.drain()?;
        Ok((0..self.n_agents).filter(|&i| self.links[i].gone).collect())
    }

    fn is_gone(&self, agent_idx: AgentIdx) -> bool {
        self.links.get(agent_idx).is_some_and(|l| l.gone)
    }

    fn take_heartbeats(&mut self, into: &mut Vec<AgentIdx>) {
        self.beats.take(into);
    }

    fn shutdown(mut self, timeout: Duration) -> Result<(), BusError> {
        tracing::info!(
            refused = self.refused,
            dropped = self.rejected,
            "joiners refused, and frames dropped (failed authentication, replays, no handshake)"
        );
        if !self.ready {
            return Ok(());
        }
        let deadline = Instant::now() + timeout;
        for agent_idx in 0..self.n_agents {
            if !self.links[agent_idx].gone {
                let _ = self.put_to(agent_idx, BYE, 0, &[]);
            }
        }
        let waiting = |links: &[Link]| -> Vec<AgentIdx> {
            (0..links.len()).filter(|&i| !links[i].gone && !links[i].bye_acked).collect()
        };
        while !waiting(&self.links).is_empty() {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            match self.events.recv_timeout(deadline - now) {
                // Data that crossed the BYE is discarded.
                Ok(event) => {
                    let _ = self.handle(event)?;
                }
                Err(_) => break,
            }
        }
        let unconfirmed = waiting(&self.links);
        drop(self.links);
        let _ = self.session.close().wait();
        if unconfirmed.is_empty() {
            Ok(())
        } else {
            Err(BusError::ShutdownIncomplete { timeout, unconfirmed })
        }
    }
}

/// A joiner's answers that did not hold for its secret (a wrong token, or a stranger's frames),
/// and when the first came.
#[derive(Default)]
struct Unproven {
    count: usize,
    first: Option<Instant>,
}

impl Unproven {
    /// Counts one; the first is logged, with the world's reason if it gave one.
    fn note(&mut self, agent_idx: AgentIdx, what: &str, why: &str) {
        if self.count == 0 {
            tracing::warn!(agent_idx, why, "{what}");
        }
        self.count += 1;
        self.first.get_or_insert_with(Instant::now);
    }
}

/// What the callbacks hand an agent.
enum AgentEvent {
    Frame(Vec<u8>),
    WorldAlive(bool),
}

/// An agent's end over Zenoh.
pub struct ZenohAgent {
    session: Session,
    agent_idx: AgentIdx,
    options: BusOptions,
    publisher: Publisher<'static>,
    events: Receiver<AgentEvent>,
    stash: VecDeque<Vec<u8>>,
    flow: Flow,
    /// The link's keys, shared with the heartbeat thread (which seals with the uplink key).
    keys: std::sync::Arc<Keys>,
    /// The last heartbeat's number (from whichever thread beats).
    beat_number: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// Frames dropped: failed authentication (a stranger's), replays.
    rejected: usize,
    world_gone: bool,
    /// The world's token went without a goodbye (its process or host vanished).
    vanished: bool,
    _subscriber: Subscriber<()>,
    _world: Subscriber<()>,
    _token: LivelinessToken,
}

impl ZenohAgent {
    /// Connects to the world at `endpoint` as agent `agent_idx`, says HELLO (with
    /// `options.secret`) until the world answers, and returns once the world's START came.
    /// A refusal is [`BusError::Protocol`] with the world's reason; no answer within
    /// `options.open_timeout` is [`BusError::NoWorld`].
    pub fn join(endpoint: &str, agent_idx: AgentIdx, options: BusOptions) -> Result<ZenohAgent, BusError> {
        let open_timeout = options.open_timeout;
        let no_world = move || BusError::NoWorld { prefix: endpoint.to_string(), timeout: open_timeout };
        // The world may not listen yet (its host starting, or `hpr serve` started after the
        // joins): keep trying until the open timeout.
        let give_up = Instant::now() + open_timeout;
        let session = loop {
            match ::zenoh::open(config("client", &[], &[endpoint.to_string()])?).wait() {
                Ok(session) => break session,
                Err(e) if Instant::now() < give_up => {
                    tracing::debug!(endpoint, error = %e, "the world does not answer yet");
                    std::thread::sleep(Duration::from_millis(200));
                }
                Err(e) => {
                    tracing::warn!(endpoint, error = %e, "cannot connect to the world");
                    return Err(no_world());
                }
            }
        };
        let zid = session.zid().to_string();
        let (tx, events) = mpsc::channel::<AgentEvent>();
        let frames = tx.clone();
        let subscriber = session
            .declare_subscriber(format!("{ROOT}/down/{agent_idx}/{zid}"))
            .callback(move |sample| {
                let _ = frames.send(AgentEvent::Frame(sample.payload().to_bytes().into_owned()));
            })
            .wait()
            .map_err(|e| zenoh_error("subscribing to the world", e))?;
        let world = session
            .liveliness()
            .declare_subscriber(format!("{ROOT}/alive/world"))
            .history(true)
            .callback(move |sample| {
                let _ = tx.send(AgentEvent::WorldAlive(sample.kind() == SampleKind::Put));
            })
            .wait()
            .map_err(|e| zenoh_error("watching the world's liveliness", e))?;
        let token = session
            .liveliness()
            .declare_token(format!("{ROOT}/alive/{agent_idx}/{zid}"))
            .wait()
            .map_err(|e| zenoh_error("declaring this agent's liveliness", e))?;
        let publisher = session
            .declare_publisher(format!("{ROOT}/up/{agent_idx}/{zid}"))
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| zenoh_error("declaring the uplink", e))?;
        let secret = Secret::new(options.secret);
        let na = seal::random_nonce();
        let hello = frame(HELLO, 0, &na);
        let put = |bytes: Vec<u8>| publisher.put(bytes).wait().map_err(|e| zenoh_error("sending to the world", e));
        let deadline = give_up;
        let mut next_hello = Instant::now();
        // The keys of a handshake the world proved it knows the secret for, once it answered.
        let mut keys: Option<Keys> = None;
        let mut unproven = Unproven::default();
        let mut rejected = 0usize;
        let started = loop {
            let now = Instant::now();
            if now >= next_hello {
                put(hello.clone())?;
                next_hello = now + HELLO_PERIOD;
            }
            let wrong_token = keys.is_none() && unproven.first.is_some_and(|t| now >= t + WRONG_TOKEN_GRACE);
            if wrong_token || (now >= deadline && unproven.count > 0) {
                return Err(BusError::Protocol {
                    peer: Peer::World,
                    detail: format!(
                        "robot {agent_idx}: {} answers of the world did not hold for this token and none did: \
                         wrong secret or token",
                        unproven.count
                    ),
                });
            }
            if now >= deadline {
                return Err(no_world());
            }
            let bytes = match events.recv_timeout((deadline - now).min(next_hello - now)) {
                Ok(AgentEvent::Frame(bytes)) => bytes,
                Ok(AgentEvent::WorldAlive(_)) | Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => return Err(no_world()),
            };
            let Some((kind, _, payload)) = parse(&bytes) else { continue };
            match kind {
                CHALLENGE if payload.len() == NONCE + MAC => {
                    let (nw, tag) = payload.split_at(NONCE);
                    let nw: [u8; NONCE] = nw.try_into().expect("NONCE bytes");
                    let transcript = Transcript::new(agent_idx, &zid, &na, &nw);
                    if secret.is_world_proof(&transcript, tag) {
                        let proof = secret.agent_proof(&transcript);
                        put(frame(PROOF, 0, &[&na[..], &proof].concat()))?;
                        keys = Some(secret.keys(&transcript));
                    } else {
                        unproven.note(agent_idx, "an answer of the world does not hold for this token", "");
                    }
                }
                REFUSED if payload.len() >= NONCE + MAC => {
                    let (tag_part, why) = payload.split_at(NONCE + MAC);
                    let (their_na, tag) = tag_part.split_at(NONCE);
                    let why_text = String::from_utf8_lossy(why).into_owned();
                    if their_na == na && secret.is_refusal(agent_idx, &zid, &na, why, tag) {
                        return Err(BusError::Protocol {
                            peer: Peer::World,
                            detail: format!("the world refused robot {agent_idx}: {why_text}"),
                        });
                    }
                    if their_na == na {
                        unproven.note(agent_idx, "a refusal that does not hold for this token", &why_text);
                    }
                }
                START => match keys.as_ref().and_then(|keys| keys.down.open(bytes)) {
                    Some((START, _, _)) => break keys.take().expect("keys"),
                    _ => rejected += 1,
                },
                _ => rejected += 1,
            }
        };
        Ok(ZenohAgent {
            session,
            agent_idx,
            options,
            publisher,
            events,
            stash: VecDeque::new(),
            flow: Flow::default(),
            keys: std::sync::Arc::new(started),
            beat_number: std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0)),
            rejected,
            world_gone: false,
            vanished: false,
            _subscriber: subscriber,
            _world: world,
            _token: token,
        })
    }

    /// Waits at most `timeout` for the world's next data frame and hands it, opened, to `read`.
    fn recv_frame<R>(&mut self, timeout: Duration, read: impl FnOnce(&[u8]) -> R) -> Result<Option<R>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(data) = self.stash.pop_front() {
                let answer = read(&data);
                if let Some(count) = self.flow.read_one(self.options.buffer_size) {
                    let _ = self.put(ACK, count, &[]);
                }
                return Ok(Some(answer));
            }
            if self.world_gone {
                return Err(self.gone_error());
            }
            if !self.wait_event(deadline.saturating_duration_since(Instant::now()))? {
                return Ok(None);
            }
        }
    }

    /// Seals a frame with the uplink key and sends it.
    fn put(&self, kind: u8, number: u64, payload: &[u8]) -> Result<(), BusError> {
        let bytes = self.keys.up.seal(kind, number, payload);
        self.publisher.put(bytes).wait().map_err(|e| zenoh_error("sending to the world", e))
    }

    /// What a world that left looks like: [`BusError::WorldGone`] after its goodbye, an error
    /// saying so when it vanished without one.
    fn gone_error(&self) -> BusError {
        if self.vanished {
            zenoh_error("talking to the world", "the world vanished: its session is gone and no goodbye came")
        } else {
            BusError::WorldGone
        }
    }

    /// Takes one event; returns a data frame to deliver, if it is one.
    fn handle(&mut self, event: AgentEvent) -> Result<Option<Vec<u8>>, BusError> {
        match event {
            AgentEvent::WorldAlive(false) => {
                if !self.world_gone {
                    self.vanished = true;
                }
                self.world_gone = true;
                Ok(None)
            }
            AgentEvent::WorldAlive(true) => Ok(None),
            AgentEvent::Frame(bytes) => {
                let Some((kind, number, payload)) = self.keys.down.open(bytes) else {
                    self.rejected += 1;
                    return Ok(None);
                };
                match kind {
                    DATA => {
                        if self.flow.arrived(number, Peer::World)? {
                            Ok(Some(payload))
                        } else {
                            self.rejected += 1;
                            Ok(None)
                        }
                    }
                    ACK => {
                        self.flow.credit(number);
                        Ok(None)
                    }
                    BYE if !self.world_gone => {
                        let _ = self.put(BYE_ACK, 0, &[]);
                        self.world_gone = true;
                        Ok(None)
                    }
                    _ => Ok(None),
                }
            }
        }
    }

    fn drain(&mut self) -> Result<(), BusError> {
        while let Ok(event) = self.events.try_recv() {
            self.take(event)?;
        }
        Ok(())
    }

    /// Takes one event, stashing it if it is data.
    fn take(&mut self, event: AgentEvent) -> Result<(), BusError> {
        if let Some(data) = self.handle(event)? {
            self.stash.push_back(data);
        }
        Ok(())
    }

    /// Waits up to `wait` for one event and takes it; false when none came.
    fn wait_event(&mut self, wait: Duration) -> Result<bool, BusError> {
        match self.events.recv_timeout(wait) {
            Ok(event) => self.take(event).map(|()| true),
            Err(RecvTimeoutError::Timeout) => Ok(false),
            Err(RecvTimeoutError::Disconnected) => Err(BusError::WorldGone),
        }
    }

    fn send_data(&mut self, msg: &[u8]) -> Result<(), BusError> {
        let number = self.flow.next_data();
        self.put(DATA, number, msg)
    }
}

impl AgentLink for ZenohAgent {
    fn agent_idx(&self) -> AgentIdx {
        self.agent_idx
    }

    fn send(&mut self, msg: &[u8]) -> Result<(), BusError> {
        check_len(msg, &self.options)?;
        let deadline = Instant::now() + self.options.send_timeout;
        loop {
            self.drain()?;
            if self.world_gone && self.stash.is_empty() {
                return Err(self.gone_error());
            }
            if self.flow.has_credit(self.options.buffer_size) {
                return self.send_data(msg);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(BusError::SendTimeout { peer: Peer::World, timeout: self.options.send_timeout });
            }
            self.wait_event((deadline - now).min(Duration::from_millis(50)))?;
        }
    }

    fn try_send(&mut self, msg: &[u8]) -> Result<bool, BusError> {
        check_len(msg, &self.options)?;
        self.drain()?;
        if self.world_gone && self.stash.is_empty() {
            return Err(self.gone_error());
        }
        if self.flow.has_credit(self.options.buffer_size) {
            self.send_data(msg)?;
            return Ok(true);
        }
        Ok(false)
    }

    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<usize>, BusError> {
        self.recv_frame(timeout, crate::copy_into(buf))
    }

    fn recv_with<R>(
        &mut self,
        _buf: &mut Vec<u8>,
        timeout: Duration,
        read: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, BusError> {
        self.recv_frame(timeout, read)
    }

    fn heartbeats(&self) -> Option<Box<dyn crate::HeartbeatSource>> {
        let zid = self.session.zid().to_string();
        Some(Box::new(ZenohHeartbeats {
            session: self.session.clone(),
            key: format!("{ROOT}/up/{}/{zid}", self.agent_idx),
            keys: self.keys.clone(),
            number: self.beat_number.clone(),
        }))
    }
}

/// Heartbeats from another thread: a publisher of its own on the agent's uplink key, sealed
/// with the link's uplink key and numbered (the world drops one that does not count up).
struct ZenohHeartbeats {
    session: Session,
    key: String,
    keys: std::sync::Arc<Keys>,
    number: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl crate::HeartbeatSource for ZenohHeartbeats {
    fn open(&self) -> Result<Box<dyn crate::Heartbeat>, BusError> {
        let publisher = self
            .session
            .declare_publisher(self.key.clone())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| zenoh_error("declaring the heartbeat publisher", e))?;
        Ok(Box::new(ZenohHeartbeat { publisher, keys: self.keys.clone(), number: self.number.clone() }))
    }
}

struct ZenohHeartbeat {
    publisher: Publisher<'static>,
    keys: std::sync::Arc<Keys>,
    number: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

impl crate::Heartbeat for ZenohHeartbeat {
    fn beat(&mut self) -> Result<(), BusError> {
        let number = self.number.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        let bytes = self.keys.up.seal(BEAT, number, &[]);
        self.publisher.put(bytes).wait().map_err(|e| zenoh_error("sending a heartbeat", e))
    }
}

impl Drop for ZenohAgent {
    fn drop(&mut self) {
        if self.rejected > 0 {
            tracing::warn!(
                agent_idx = self.agent_idx,
                dropped = self.rejected,
                "frames dropped (failed authentication, replays): a stranger's, not the world's"
            );
        }
        let _ = self.session.close().wait();
    }
}

/// A free TCP port on this machine's loopback (for a world started here).
pub fn free_local_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// When refusals were last logged, per cause, and how many were not logged since.
#[derive(Debug, Default)]
struct RefusalLog {
    causes: Vec<(&'static str, Instant, u64)>,
}

impl RefusalLog {
    /// How often a line per cause.
    const PERIOD: Duration = Duration::from_secs(1);

    /// Whether to log a refusal of `cause` at `now`: with the number of refusals of that cause
    /// not logged since its last line, or `None` (not this one).
    fn admit(&mut self, cause: &'static str, now: Instant) -> Option<u64> {
        match self.causes.iter_mut().find(|(c, ..)| *c == cause) {
            Some((_, last, held)) if now.saturating_duration_since(*last) < Self::PERIOD => {
                *held += 1;
                None
            }
            Some((_, last, held)) => {
                *last = now;
                Some(std::mem::take(held))
            }
            None => {
                self.causes.push((cause, now, 0));
                Some(0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_are_logged_once_a_second_per_cause_with_a_count() {
        let mut log = RefusalLog::default();
        let t0 = Instant::now();
        assert_eq!(log.admit("wrong token", t0), Some(0));
        for _ in 0..1000 {
            assert_eq!(log.admit("wrong token", t0 + Duration::from_millis(500)), None);
        }
        assert_eq!(log.admit("taken", t0 + Duration::from_millis(600)), Some(0), "another cause has its own line");
        assert_eq!(log.admit("wrong token", t0 + Duration::from_millis(1000)), Some(1000));
        assert_eq!(log.admit("wrong token", t0 + Duration::from_millis(1100)), None);
    }

    #[test]
    fn keys_name_the_agent_and_the_session() {
        assert_eq!(agent_of("hpr/run/up/12/abc", "up"), Some((12, "abc".to_string())));
        assert_eq!(agent_of("hpr/run/alive/3/z", "alive"), Some((3, "z".to_string())));
        assert_eq!(agent_of("hpr/run/alive/world", "alive"), None);
        assert_eq!(agent_of("hpr/run/up/x/abc", "up"), None);
        assert_eq!(parse(&frame(DATA, 7, b"hi")), Some((DATA, 7, &b"hi"[..])));
        assert_eq!(parse(&[1, 2]), None);
    }

    /// A joiner of an older hpr (its secret in a HELLO's number, no nonce) is told why it
    /// cannot join, in words it prints, instead of being left to its timeout.
    #[test]
    fn a_joiner_of_an_older_hpr_is_told_to_update() {
        let endpoint = format!("tcp/127.0.0.1:{}", free_local_port().unwrap());
        let mut world = ZenohWorld::listen(std::slice::from_ref(&endpoint), 1, BusOptions::default(), Admission::Open)
            .expect("a world");
        let old = ::zenoh::open(config("client", &[], &[endpoint]).unwrap()).wait().expect("a client");
        let zid = old.zid().to_string();
        let (tx, rx) = mpsc::channel();
        let _down = old
            .declare_subscriber(format!("{ROOT}/down/0/{zid}"))
            .callback(move |sample| {
                let _ = tx.send(sample.payload().to_bytes().into_owned());
            })
            .wait()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        let refusal = loop {
            old.put(format!("{ROOT}/up/0/{zid}"), frame(HELLO, 0x1234, &[])).wait().unwrap();
            let _ = world.wait_event(Duration::from_millis(200), "a test");
            if let Ok(bytes) = rx.recv_timeout(Duration::from_millis(100)) {
                break bytes;
            }
            assert!(Instant::now() < deadline, "no answer to an older joiner's HELLO");
        };
        let (kind, _, why) = parse(&refusal).unwrap();
        assert_eq!(kind, REFUSED);
        assert_eq!(String::from_utf8_lossy(why), OLDER_JOINER);
        assert_eq!(world.joined(), 0);
    }

    #[test]
    fn admission() {
        assert!(Admission::PerAgent(vec![5, 6]).secret(1).is_some());
        assert!(Admission::PerAgent(vec![5, 6]).secret(2).is_none(), "no such agent");
        assert!(Admission::Token(9).secret(30).is_some() && Admission::Open.secret(0).is_some());
    }
}
