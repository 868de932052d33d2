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
//! - **Joining.** The agent sends `HELLO` (number: its secret) every half second until the
//!   world answers `START` (the barrier is over) or `REFUSED` (why: a wrong secret, its robot
//!   taken by another session, the run started without it). The first session with the right
//!   secret gets the robot; frames of any other session for that robot are ignored.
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
const HEADER: usize = 9;

/// The environment variable naming a Zenoh configuration file (JSON5) to start from, for what
/// hpr does not set itself: TLS certificates for `tls/` endpoints, interfaces, buffer sizes.
pub const CONFIG_ENV: &str = "HPR_ZENOH_CONFIG";

/// How long a connection to a world may take to finish Zenoh's handshake (Zenoh's default is
/// ten seconds; a joiner on loopback takes milliseconds, across a continent a fraction of a
/// second).
pub const ACCEPT_TIMEOUT: Duration = Duration::from_millis(1000);

/// How many connections to a world may be in their handshake at once (Zenoh's default: 100).
pub const ACCEPT_PENDING: usize = 1000;

/// How long a session may be silent before its peer counts it as gone (Zenoh's link lease;
/// keep-alives go out four times per lease).
pub const LEASE: Duration = Duration::from_millis(1000);

/// How often an agent repeats its HELLO until the world answers.
const HELLO_PERIOD: Duration = Duration::from_millis(500);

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

    /// The next data frame carrying `msg`.
    fn data(&mut self, msg: &[u8]) -> Vec<u8> {
        let bytes = frame(DATA, self.sent, msg);
        self.sent += 1;
        bytes
    }

    /// Checks the number of a data frame that arrived from `peer`.
    fn arrived(&mut self, number: u64, peer: Peer) -> Result<(), BusError> {
        if number != self.received {
            return Err(BusError::SequenceGap { peer, expected: self.received, got: number });
        }
        self.received += 1;
        Ok(())
    }

    /// The peer has read `count` of the frames sent.
    fn credit(&mut self, count: u64) {
        self.acked = self.acked.max(count);
    }

    /// Counts one frame the application read; returns the ACK to send once half a buffer was
    /// read since the last one.
    fn read_one(&mut self, buffer: usize) -> Option<Vec<u8>> {
        self.read += 1;
        let every = (buffer as u64 / 2).max(1);
        (self.read - self.read_acked >= every).then(|| {
            self.read_acked = self.read;
            frame(ACK, self.read, &[])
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
    publisher: Option<Publisher<'static>>,
    gone: bool,
    flow: Flow,
    bye_acked: bool,
}

/// Who may join: the secret each agent's HELLO must carry, one for all, or anyone.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Admission {
    /// Agent `i` must present `secrets[i]` (a launcher that gave each agent its own).
    PerAgent(Vec<u64>),
    /// Every agent presents the run's token (`hpr serve`).
    Token(u64),
    /// Anyone may take a free robot (tests).
    Open,
}

impl Admission {
    fn admits(&self, agent_idx: AgentIdx, secret: u64) -> bool {
        match self {
            Admission::PerAgent(secrets) => secrets.get(agent_idx) == Some(&secret),
            Admission::Token(token) => *token == secret,
            Admission::Open => true,
        }
    }
}

/// The world's end over Zenoh.
pub struct ZenohWorld {
    session: Session,
    n_agents: usize,
    options: BusOptions,
    admission: Admission,
    links: Vec<Link>,
    events: Receiver<WorldEvent>,
    /// Data frames taken off the queue while waiting for credit, in arrival order.
    stash: VecDeque<(AgentIdx, Vec<u8>)>,
    ready: bool,
    refused: usize,
    refusal_log: RefusalLog,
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
            admission,
            links: (0..n_agents).map(|_| Link::default()).collect(),
            events,
            stash: VecDeque::new(),
            ready: false,
            refused: 0,
            refusal_log: RefusalLog::default(),
            beats: crate::Heartbeats::new(n_agents),
            _subscriber: subscriber,
            _alive: alive,
            _token: token,
        })
    }

    /// HELLOs refused so far (a wrong secret, a robot already taken, too late).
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
                self.put_to(agent_idx, frame(START, 0, &[]))?;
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

    /// Answers a HELLO with REFUSED and `why`; logs it unless a refusal of the same `cause` was
    /// logged within the second (a flood of HELLOs costs a line a second, with a count).
    fn refuse(&mut self, agent_idx: AgentIdx, zid: &str, cause: &'static str, why: &str) {
        self.refused += 1;
        if let Some(not_logged) = self.refusal_log.admit(cause, Instant::now()) {
            tracing::warn!(agent_idx, zid, why, not_logged, "refused a HELLO");
        }
        let key = format!("{ROOT}/down/{agent_idx}/{zid}");
        let _ = self
            .session
            .put(key, frame(REFUSED, 0, why.as_bytes()))
            .congestion_control(CongestionControl::Block)
            .wait();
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
                let Some((kind, number, payload)) = parse(&bytes) else { return Ok(None) };
                if agent_idx >= self.n_agents {
                    if kind == HELLO {
                        let why = format!(
                            "the run has {} robots (0 to {}); there is no robot {agent_idx}",
                            self.n_agents,
                            self.n_agents.saturating_sub(1)
                        );
                        self.refuse(agent_idx, &zid, "no such robot", &why);
                    }
                    return Ok(None);
                }
                let holder = self.links[agent_idx].zid.clone();
                if kind == HELLO {
                    match holder {
                        Some(z) if z == zid => {} // a repeat
                        Some(_) => {
                            let why = format!("robot {agent_idx} is taken by another session");
                            self.refuse(agent_idx, &zid, "taken", &why)
                        }
                        None if self.ready || self.links[agent_idx].gone => {
                            let why = format!("the run started without robot {agent_idx}");
                            self.refuse(agent_idx, &zid, "too late", &why)
                        }
                        None if !self.admission.admits(agent_idx, number) => {
                            self.refuse(agent_idx, &zid, "wrong token", "wrong secret or token")
                        }
                        None => {
                            let key = format!("{ROOT}/down/{agent_idx}/{zid}");
                            let publisher = self
                                .session
                                .declare_publisher(key)
                                .congestion_control(CongestionControl::Block)
                                .wait()
                                .map_err(|e| zenoh_error(format!("declaring agent {agent_idx}'s downlink"), e))?;
                            let link = &mut self.links[agent_idx];
                            link.zid = Some(zid);
                            link.publisher = Some(publisher);
                            tracing::info!(agent_idx, "agent joined");
                        }
                    }
                    return Ok(None);
                }
                if holder.as_deref() != Some(zid.as_str()) {
                    return Ok(None);
                }
                let link = &mut self.links[agent_idx];
                match kind {
                    DATA => {
                        link.flow.arrived(number, Peer::Agent(agent_idx))?;
                        Ok(Some((agent_idx, payload.to_vec())))
                    }
                    ACK => {
                        link.flow.credit(number);
                        Ok(None)
                    }
                    BYE_ACK => {
                        link.bye_acked = true;
                        Ok(None)
                    }
                    BEAT => {
                        self.beats.beat(agent_idx);
                        Ok(None)
                    }
                    _ => Ok(None),
                }
            }
        }
    }

    fn put_to(&mut self, agent_idx: AgentIdx, bytes: Vec<u8>) -> Result<(), BusError> {
        let link = &self.links[agent_idx];
        let Some(publisher) = &link.publisher else { return Err(BusError::AgentGone(agent_idx)) };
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
        if let Some(ack) = link.flow.read_one(self.options.buffer_size) {
            // A departed agent needs no credit.
            if !link.gone {
                let _ = self.put_to(agent_idx, ack);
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
        let bytes = self.links[agent_idx].flow.data(msg);
        self.put_to(agent_idx, bytes)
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
        if !self.ready {
            return Ok(());
        }
        let deadline = Instant::now() + timeout;
        for agent_idx in 0..self.n_agents {
            if !self.links[agent_idx].gone {
                let _ = self.put_to(agent_idx, frame(BYE, 0, &[]));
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
        let agent = ZenohAgent {
            session,
            agent_idx,
            options,
            publisher,
            events,
            stash: VecDeque::new(),
            flow: Flow::default(),
            world_gone: false,
            vanished: false,
            _subscriber: subscriber,
            _world: world,
            _token: token,
        };
        let deadline = give_up;
        let mut next_hello = Instant::now();
        loop {
            let now = Instant::now();
            if now >= next_hello {
                agent.put(frame(HELLO, agent.options.secret, &[]))?;
                next_hello = now + HELLO_PERIOD;
            }
            if now >= deadline {
                return Err(no_world());
            }
            match agent.events.recv_timeout((deadline - now).min(next_hello - now)) {
                Ok(AgentEvent::Frame(bytes)) => match parse(&bytes) {
                    Some((START, _, _)) => return Ok(agent),
                    Some((REFUSED, _, why)) => {
                        return Err(BusError::Protocol {
                            peer: Peer::World,
                            detail: format!("the world refused robot {agent_idx}: {}", String::from_utf8_lossy(why)),
                        })
                    }
                    _ => {}
                },
                Ok(AgentEvent::WorldAlive(_)) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Err(no_world()),
            }
        }
    }

    fn put(&self, bytes: Vec<u8>) -> Result<(), BusError> {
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
                let Some((kind, number, payload)) = parse(&bytes) else { return Ok(None) };
                match kind {
                    DATA => {
                        self.flow.arrived(number, Peer::World)?;
                        Ok(Some(payload.to_vec()))
                    }
                    ACK => {
                        self.flow.credit(number);
                        Ok(None)
                    }
                    BYE => {
                        let _ = self.put(frame(BYE_ACK, 0, &[]));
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
        let bytes = self.flow.data(msg);
        self.put(bytes)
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
        buf.clear();
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(data) = self.stash.pop_front() {
                buf.extend_from_slice(&data);
                if let Some(ack) = self.flow.read_one(self.options.buffer_size) {
                    let _ = self.put(ack);
                }
                return Ok(Some(buf.len()));
            }
            if self.world_gone {
                return Err(self.gone_error());
            }
            if !self.wait_event(deadline.saturating_duration_since(Instant::now()))? {
                return Ok(None);
            }
        }
    }

    fn heartbeats(&self) -> Option<Box<dyn crate::HeartbeatSource>> {
        let zid = self.session.zid().to_string();
        Some(Box::new(ZenohHeartbeats {
            session: self.session.clone(),
            key: format!("{ROOT}/up/{}/{zid}", self.agent_idx),
        }))
    }
}

/// Heartbeats from another thread: a publisher of its own on the agent's uplink key.
struct ZenohHeartbeats {
    session: Session,
    key: String,
}

impl crate::HeartbeatSource for ZenohHeartbeats {
    fn open(&self) -> Result<Box<dyn crate::Heartbeat>, BusError> {
        let publisher = self
            .session
            .declare_publisher(self.key.clone())
            .congestion_control(CongestionControl::Drop)
            .wait()
            .map_err(|e| zenoh_error("declaring the heartbeat publisher", e))?;
        Ok(Box::new(ZenohHeartbeat { publisher }))
    }
}

struct ZenohHeartbeat {
    publisher: Publisher<'static>,
}

impl crate::Heartbeat for ZenohHeartbeat {
    fn beat(&mut self) -> Result<(), BusError> {
        self.publisher.put(frame(BEAT, 0, &[])).wait().map_err(|e| zenoh_error("sending a heartbeat", e))
    }
}

impl Drop for ZenohAgent {
    fn drop(&mut self) {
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

    #[test]
    fn admission() {
        assert!(Admission::PerAgent(vec![5, 6]).admits(1, 6));
        assert!(!Admission::PerAgent(vec![5, 6]).admits(2, 6));
        assert!(Admission::Token(9).admits(3, 9) && !Admission::Token(9).admits(3, 8));
        assert!(Admission::Open.admits(0, 0));
    }
}
