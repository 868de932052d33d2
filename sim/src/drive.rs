//! The loops that move a run's messages over a bus: [`drive_world`] runs the `World` state
//! machine against a `WorldLink`, [`drive_agent`] runs one robot's [`Answerer`] against an
//! `AgentLink`. The world and agent processes run them over iceoryx2 or Zenoh (`procs`), and
//! tests over the in-memory bus; a run in one process needs no bus and no thread per robot (the
//! harness, `crate::harness`), and gives the same bytes.
//!
//! Every message is encoded with the protocol codec on one side and decoded on the other.
//! Replies are collected per turn and handed to the world sorted by robot, so thread and
//! process timing never reaches a result. A reply that does not decode is the agent's answer
//! for that turn (the world records it and goes on), never something to wait out.

use crate::external::ExternalAgent;
use agent::Agent;
use bus::{AgentLink, BusError, WorldLink};
use protocol::codec::encode_into;
use protocol::{decode, encode, encoded_len, AgentStats, Frame, Phase, ToAgent, ToWorld};
use std::collections::BTreeSet;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use world::report::{StepEvent, Summary, Timing};
use world::{Answer, Next, World};

/// One message crossing between the world and an agent, as a tap sees it: the world's messages
/// as the frames it sent (decode them with `protocol::decode_frame` if needed), the agents'
/// decoded.
#[derive(Clone, Copy, Debug)]
pub enum Traffic<'a> {
    ToAgent(&'a Frame),
    ToWorld(&'a ToWorld),
}

/// What the world's driver learns from outside the bus each time it looks.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Control {
    /// Agents known dead (e.g. from `waitpid` in the launcher).
    pub dead: Vec<usize>,
    /// Stop the run now and report what was computed (a signal).
    pub stop: bool,
}

/// How long a stopped run waits for its agents' `Done` (their counters for the summary);
/// agents that did not answer by then are left out of those counters.
pub const STOPPED_FINISH_WAIT: Duration = Duration::from_secs(1);

/// Timing knobs of the world's driver (none of them reaches a result unless an agent fails).
#[derive(Clone, Debug)]
pub struct WorldDriveOptions {
    /// An agent that neither answers nor sends a heartbeat for this long, while the world hears
    /// from others, or for this long after the last agent it heard from, is declared failed. So
    /// a thousand agents sharing two cores are not failed for waiting their turn, and a hung
    /// agent costs at most this long once the others have answered.
    pub step_timeout: Duration,
    /// How long one wait on the bus lasts before outside control is looked at again.
    pub poll: Duration,
    /// How often the bus is asked which agents are gone, while an answer is overdue (silent for
    /// half the step timeout): the scan costs a look at every agent's node.
    pub liveness_check: Duration,
}

impl Default for WorldDriveOptions {
    fn default() -> Self {
        WorldDriveOptions {
            step_timeout: Duration::from_secs(2),
            poll: Duration::from_millis(10),
            liveness_check: Duration::from_millis(50),
        }
    }
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct RunOutput {
    pub summary: Summary,
    pub events: Vec<StepEvent>,
}

/// Why a driver stopped early.
#[derive(Debug, thiserror::Error)]
pub enum DriveError {
    #[error("bus: {0}")]
    Bus(#[from] BusError),
    #[error("codec: {0}")]
    Codec(#[from] protocol::CodecError),
    #[error("robot {robot}'s agent speaks protocol version {theirs}, this side speaks {ours}: refusing it")]
    VersionMismatch { robot: usize, theirs: u32, ours: u32 },
    #[error("the world speaks protocol version {world}, this agent speaks {agent}: refusing it")]
    WorldVersionMismatch { world: u32, agent: u32 },
    #[error("the agent panicked: {0}")]
    Panicked(String),
}

/// Runs `world` over `link` until the run is over. `extra_planning` is planning time spent
/// before the run (the oracle's solve). `on_events` sees each batch of completed steps as soon
/// as it exists; `control` is polled while answers are awaited; `tap` sees every message.
pub fn drive_world<L: WorldLink>(
    link: &mut L,
    mut world: World,
    options: &WorldDriveOptions,
    extra_planning: Duration,
    mut on_events: impl FnMut(&[StepEvent]),
    mut control: impl FnMut() -> Control,
    mut tap: impl FnMut(usize, Traffic<'_>),
) -> Result<RunOutput, DriveError> {
    let started = Instant::now();
    let mut events = Vec::new();
    world.build_frames_when_sent();
    let mut next = Next::Turn(world.start());
    let mut stopping = false;
    let mut buffer = Vec::new();
    let mut outgoing = Vec::new();
    let mut beats = Vec::new();
    while let Next::Turn(mut turn) = next {
        let mut expected: BTreeSet<usize> = BTreeSet::new();
        // Asked robots must answer; told ones (a `Finish` whose `Done` is not awaited) are sent
        // their frames and not listened to. A step's frames are built robot by robot as they
        // are sent, and dropped once sent, so the world never holds every robot's observation.
        let unbuilt = turn.unbuilt;
        let asked = turn.messages.iter_mut().map(|m| (m, true));
        for ((robot_idx, frames), answers) in asked.chain(turn.told.iter_mut().map(|m| (m, false))) {
            if unbuilt && answers {
                world.build_step_frames(*robot_idx, frames);
            }
            let frames = std::mem::take(frames);
            if world.is_failed(*robot_idx) {
                continue;
            }
            if answers {
                expected.insert(*robot_idx);
            }
            for frame in &frames {
                tap(*robot_idx, Traffic::ToAgent(frame));
                match link.send_parts(*robot_idx, frame.parts(), &mut outgoing) {
                    Ok(()) => {}
                    Err(BusError::AgentGone(_) | BusError::SendTimeout { .. }) if !answers => break,
                    Err(BusError::AgentGone(_)) => {
                        world.mark_failed(*robot_idx);
                        expected.remove(robot_idx);
                        break;
                    }
                    // An agent that does not read its link costs only its own robot.
                    Err(BusError::SendTimeout { timeout, .. }) => {
                        world.mark_failed_because(
                            *robot_idx,
                            format!("agent stopped reading: its receive buffer stayed full for {timeout:?}"),
                        );
                        expected.remove(robot_idx);
                        break;
                    }
                    Err(other) => return Err(other.into()),
                }
            }
        }
        let finishing = turn.finishing;
        let mut replies = Vec::with_capacity(expected.len());
        let started_turn = Instant::now();
        // When each expected agent last showed life, and when any agent last did.
        let mut heard_from: Vec<Instant> = vec![started_turn; world.n_robots()];
        let mut last_progress = started_turn;
        let mut last_liveness = started_turn;
        // Asked once before waiting too, so that a stop or a death is seen even by a turn that
        // expects no answer (every agent gone before its hello, say).
        let stop_first = apply_control(control(), &mut world, &mut expected) && !stopping && !finishing;
        if stop_first {
            stopping = true;
        }
        while !stop_first && !expected.is_empty() {
            // A stopped run's `Finish` is waited for a bounded time, heartbeats or not: a stop
            // ends the run within seconds whatever its agents do.
            if stopping && finishing && started_turn.elapsed() >= STOPPED_FINISH_WAIT {
                break;
            }
            // Outside control is cheap to ask (a channel); ask it every time round.
            if apply_control(control(), &mut world, &mut expected) && !stopping && !finishing {
                stopping = true;
                break;
            }
            let received = link.recv_into(&mut buffer, options.poll)?;
            // Heartbeats that came out of band (over iceoryx2: a notification, no frame).
            link.take_heartbeats(&mut beats);
            if !beats.is_empty() {
                let now = Instant::now();
                for idx in beats.drain(..) {
                    if expected.contains(&idx) {
                        heard_from[idx] = now;
                        last_progress = now;
                    }
                }
            }
            if let Some(idx) = received {
                if expected.contains(&idx) {
                    let now = Instant::now();
                    heard_from[idx] = now;
                    last_progress = now;
                    match decode_answer(&world, &buffer) {
                        Ok(ToWorld::Working { .. }) => {}
                        Ok(reply) => {
                            tap(idx, Traffic::ToWorld(&reply));
                            replies.push((idx, Answer::Message(reply)));
                            expected.remove(&idx);
                        }
                        // The agent's answer for this turn: the world records it at once.
                        Err(error) => {
                            replies.push((idx, Answer::Garbled(error)));
                            expected.remove(&idx);
                        }
                    }
                }
                continue;
            }
            let now = Instant::now();
            let overdue = |i: &usize| now.duration_since(heard_from[*i]) >= options.step_timeout / 2;
            if last_liveness.elapsed() >= options.liveness_check && expected.iter().any(overdue) {
                last_liveness = now;
                for idx in link.dead_agents()? {
                    world.mark_failed(idx);
                    expected.remove(&idx);
                }
            }
            // Late: silent for the step timeout, and nobody else said anything for as long.
            let quiet = now.duration_since(last_progress) >= options.step_timeout;
            let late: Vec<usize> = if quiet {
                expected
                    .iter()
                    .copied()
                    .filter(|&i| now.duration_since(heard_from[i]) >= options.step_timeout)
                    .collect()
            } else {
                Vec::new()
            };
            for idx in late {
                world.mark_failed(idx);
                expected.remove(&idx);
            }
        }
        next = if stopping && !finishing {
            // Answers of the interrupted turn are dropped: the world ends at the last
            // completed step and asks every live agent to finish.
            world.interrupt()
        } else {
            world.on_replies(replies)
        };
        // An agent of another protocol version answered its `Setup` (the first turn's answers).
        if let Some(&(robot, theirs)) = world.refused_agents().first() {
            return Err(DriveError::VersionMismatch { robot, theirs, ours: protocol::PROTOCOL_VERSION });
        }
        let batch = world.take_events();
        if !batch.is_empty() {
            on_events(&batch);
            events.extend(batch);
        }
    }
    Ok(RunOutput { summary: world.summary(run_timing(&world, extra_planning, started)), events })
}

/// A run's timing in one process or from the world's side: the planning time the agents
/// reported plus `extra_planning` (spent before the run, e.g. the oracle's solve), and the
/// wall time since `started`.
pub(crate) fn run_timing(world: &World, extra_planning: Duration, started: Instant) -> Timing {
    let planning_us: u64 = world.agents_planning_us();
    Timing {
        planning_ms: extra_planning.as_secs_f64() * 1e3 + planning_us as f64 / 1e3,
        wall_ms: started.elapsed().as_secs_f64() * 1e3,
        startup_ms: 0.0,
    }
}

/// Fails the robots `outside` reports dead (no answer is awaited from them any more); returns
/// whether it asks the run to stop.
fn apply_control(outside: Control, world: &mut World, expected: &mut BTreeSet<usize>) -> bool {
    for idx in outside.dead {
        world.mark_failed(idx);
        expected.remove(&idx);
    }
    outside.stop
}

/// Knobs of an agent's driver.
#[derive(Clone, Debug)]
pub struct AgentDriveOptions {
    /// How long one wait on the bus lasts before `world_alive` is asked (over iceoryx2 the wait
    /// also ends when the world's process exits, so this is only a safety net).
    pub poll: Duration,
    /// Heartbeat period while an answer takes long (a heartbeat goes out once one has taken a
    /// period).
    pub heartbeat: Duration,
    /// The protocol version this agent speaks (tests pretend to be another build with it).
    pub protocol_version: u32,
    /// After answering a message of at least this many bytes, drop the receive buffer (a
    /// transport that lends the bytes, iceoryx2 or Zenoh, needs none) and give the memory freed
    /// back to the operating system (glibc's `malloc_trim`), so that an agent
    /// process's resident memory follows what it holds, not its largest message. `None`: keep
    /// it (in one process with many robots the allocator's cache is shared).
    pub release_after: Option<usize>,
}

impl Default for AgentDriveOptions {
    fn default() -> Self {
        AgentDriveOptions {
            poll: Duration::from_secs(2),
            heartbeat: Duration::from_millis(250),
            protocol_version: protocol::PROTOCOL_VERSION,
            release_after: None,
        }
    }
}

/// How an agent's driver ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentExit {
    /// The world said goodbye after the run (its `Finish` came first).
    Finished,
    /// The world said goodbye before the run was over (no `Finish` came: it failed or gave up).
    EndedEarly,
    /// The world disappeared (`world_alive` said so).
    WorldLost,
}

/// Something an agent's driver reports as it goes (for its log).
#[derive(Clone, Debug)]
pub enum AgentNote<'a> {
    /// A message from the world other than a round.
    Received(&'a ToAgent),
    /// A round, with the kinds of its messages ([`radio_kind`]), in order. A round the driver
    /// handled as it read it is noted once it was handled.
    Round {
        step: u32,
        phase: Phase,
        round: u32,
        kinds: &'a [&'static str],
    },
    Answered(&'a ToWorld),
    BadMessage(String),
}

/// What answers a robot's messages, in both drivers ([`drive_agent`] and the in-process
/// harness): the built-in [`Agent`], or the bridge to a program of the user's.
pub enum Answerer {
    Agent(Box<Agent>),
    Program(Box<ExternalAgent>),
}

impl Answerer {
    pub fn handle(&mut self, message: ToAgent) -> Option<ToWorld> {
        match self {
            Answerer::Agent(agent) => agent.handle(message),
            Answerer::Program(program) => program.handle(&message),
        }
    }

    /// Whether any answer may take long (a program's): then every message is handled while
    /// heartbeats go out, not only rounds and `Act`.
    pub fn slow(&self) -> bool {
        matches!(self, Answerer::Program(_))
    }
}

/// An agent's answer as the world reads it, in both drivers: refused before decoding when it is
/// longer than any answer can mean in this run ([`world::Bounds::message_bytes`]), so that no
/// agent makes the world decode more than the map could fill; otherwise decoded. The error is
/// the text of an [`Answer::Garbled`].
pub fn decode_answer(world: &World, bytes: &[u8]) -> Result<ToWorld, String> {
    let most = world.bounds().message_bytes();
    if bytes.len() > most {
        return Err(format!(
            "an answer of {} bytes, longer than the {most} any answer can mean in this run",
            bytes.len()
        ));
    }
    decode::<ToWorld>(bytes).map_err(|e| e.to_string())
}

/// Whether the time spent answering `message` is the agent's planning time: the plan phase's
/// rounds (where a leader runs Alg. 2 in the first, and a robot that expects nothing more
/// chooses its action, Alg. 1 or its part of the joint step) and `Act`. The one definition of
/// what `timing.planning_ms` counts, for both drivers.
pub fn is_planning(message: &ToAgent) -> bool {
    matches!(message, ToAgent::Act { .. } | ToAgent::Round { phase: Phase::Plan, .. })
}

/// An agent's answer with what its driver measured: a `Done`, or the tally of an answer that
/// gives an action, carries the planning time the driver counted and the frames it could not
/// decode (added to the agent's own count).
pub fn with_driver_counts(mut reply: ToWorld, planning: Duration, bad_frames: u32) -> ToWorld {
    let stats = match &mut reply {
        ToWorld::Done { stats, .. } => Some(stats),
        ToWorld::Action { tally: Some(tally), .. } | ToWorld::Outbox { tally: Some(tally), .. } => {
            Some(&mut tally.stats)
        }
        _ => None,
    };
    if let Some(stats) = stats {
        *stats = AgentStats {
            planning_us: planning.as_micros() as u64,
            bad_messages: stats.bad_messages + bad_frames,
            ..*stats
        };
    }
    reply
}

/// Runs one agent over `link` until the world says goodbye or is gone. Over a link with
/// out-of-band heartbeats ([`AgentLink::heartbeats`], iceoryx2) every message is answered on
/// this thread while a heartbeat thread beats for answers that take long; otherwise rounds and
/// `Act` (where a leader runs Alg. 2, and where a big group's exchange may take a while) are
/// answered on a worker thread while this one sends heartbeats as messages. The time spent on
/// the plan phase's rounds and on `Act` is the agent's planning time ([`is_planning`]).
pub fn drive_agent<L: AgentLink>(
    link: &mut L,
    options: &AgentDriveOptions,
    handler: Answerer,
    world_alive: impl Fn() -> bool,
    note: impl FnMut(AgentNote<'_>),
) -> Result<AgentExit, DriveError> {
    match link.heartbeats() {
        Some(source) => drive_inline(link, options, handler, source, world_alive, note),
        None => drive_with_worker(link, options, handler, world_alive, note),
    }
}

/// What the driver does with the next frame from the world.
enum Incoming {
    Message(ToAgent),
    /// A round handled as it was read (see [`RoundHandler`]): its answer, and the time it took
    /// if that is planning time ([`is_planning`]).
    Handled(Option<ToWorld>, Duration),
    /// Nothing to answer (a wait that timed out, a frame that did not decode).
    Nothing,
    Exit(AgentExit),
}

/// Handles a round given a message at a time, as its frame is read where it arrived
/// ([`protocol::codec::read_round`]): the built-in agent merges each message before the next is
/// decoded, so a round of megabytes of stars is never held decoded whole.
type RoundHandler<'h> =
    dyn FnMut(u32, Phase, u32, &mut dyn Iterator<Item = protocol::Heard>) -> Result<Option<ToWorld>, DriveError> + 'h;

/// A frame as read where it lies: a round handled as it was read, or a message decoded whole.
enum Lent {
    Round {
        step: u32,
        phase: Phase,
        round: u32,
        kinds: Vec<&'static str>,
        /// Why the round broke off before its end, if it did.
        broke: Option<protocol::CodecError>,
        reply: Result<Option<ToWorld>, DriveError>,
        spent: Duration,
    },
    Whole(Result<ToAgent, protocol::CodecError>),
}

/// What an agent's driver has received: the buffer of the last frame, the frames that did not
/// decode, and whether the world's `Finish` came (a goodbye before it ends the run early).
#[derive(Default)]
struct Inbox {
    /// Where a transport that cannot lend a message's bytes receives it.
    buffer: Vec<u8>,
    /// The length of the last message received.
    last_len: usize,
    bad_frames: u32,
    finished: bool,
}

/// The kind of a radio message, as an agent's log counts them.
pub fn radio_kind(body: &protocol::Radio) -> &'static str {
    match body {
        protocol::Radio::Hello { .. } => "hello",
        protocol::Radio::Reply => "reply",
        protocol::Radio::Confirm => "confirm",
        protocol::Radio::MapDelta(_) => "map",
        protocol::Radio::Roster(_) => "roster",
        protocol::Radio::JointStep { .. } => "joint",
        protocol::Radio::Tree { .. } => "tree",
        protocol::Radio::Sensed { .. } => "sensed",
        protocol::Radio::Want(_) => "want",
        protocol::Radio::Supporting { .. } => "supporting",
    }
}

/// Receives and decodes the world's next message, waiting at most `options.poll`; checks the
/// protocol version of a `Setup`. With `stream`, a round is handed to it a message at a time as
/// its frame is read, and comes back handled.
fn next_message<L: AgentLink>(
    link: &mut L,
    options: &AgentDriveOptions,
    inbox: &mut Inbox,
    world_alive: &impl Fn() -> bool,
    note: &mut impl FnMut(AgentNote<'_>),
    stream: Option<&mut RoundHandler<'_>>,
) -> Result<Incoming, DriveError> {
    // Decoded where it arrived (the shared-memory sample, the opened Zenoh frame): no copy.
    let received = link.recv_with(&mut inbox.buffer, options.poll, |bytes| {
        let len = bytes.len();
        if let (Some(stream), Some(Ok(mut reader))) = (stream, protocol::codec::read_round(bytes)) {
            let (step, phase, round) = (reader.step, reader.phase, reader.round);
            let mut kinds = Vec::new();
            let mut broke = None;
            let t0 = Instant::now();
            let reply = {
                let mut heard = reader.by_ref().map_while(|read| match read {
                    Ok(heard) => {
                        kinds.push(radio_kind(&heard.body));
                        Some(heard)
                    }
                    Err(error) => {
                        broke = Some(error);
                        None
                    }
                });
                let reply = stream(step, phase, round, &mut heard);
                // What the handler left unread (an agent not set up yet reads nothing) is still
                // read: a round is checked whole, as one decoded at once.
                heard.for_each(drop);
                reply
            };
            let planning = is_planning(&ToAgent::Round { step, phase, round, inbox: Vec::new() });
            let spent = if planning { t0.elapsed() } else { Duration::ZERO };
            let broke = broke.or_else(|| reader.finish().err());
            return (len, Lent::Round { step, phase, round, kinds, broke, reply, spent });
        }
        (len, Lent::Whole(decode::<ToAgent>(bytes)))
    });
    let lent = match received {
        Ok(Some((len, lent))) => {
            inbox.last_len = len;
            lent
        }
        Ok(None) if world_alive() => return Ok(Incoming::Nothing),
        // Gone after its `Finish`: the run is over.
        Ok(None) => return Ok(Incoming::Exit(if inbox.finished { AgentExit::Finished } else { AgentExit::WorldLost })),
        Err(BusError::WorldGone) => {
            return Ok(Incoming::Exit(if inbox.finished { AgentExit::Finished } else { AgentExit::EndedEarly }))
        }
        Err(other) => return Err(other.into()),
    };
    let decoded = match lent {
        Lent::Round { step, phase, round, kinds, broke, reply, spent } => {
            note(AgentNote::Round { step, phase, round, kinds: &kinds });
            if let Some(error) = broke {
                // What came before the break was handled; the rest of the round is lost.
                inbox.bad_frames += 1;
                note(AgentNote::BadMessage(error.to_string()));
            }
            return Ok(Incoming::Handled(reply?, spent));
        }
        Lent::Whole(decoded) => decoded,
    };
    let message = match decoded {
        Ok(message) => message,
        Err(error) => {
            inbox.bad_frames += 1;
            note(AgentNote::BadMessage(error.to_string()));
            return Ok(Incoming::Nothing);
        }
    };
    match &message {
        ToAgent::Round { step, phase, round, inbox } => {
            let kinds: Vec<&'static str> = inbox.iter().map(|heard| radio_kind(&heard.body)).collect();
            note(AgentNote::Round { step: *step, phase: *phase, round: *round, kinds: &kinds });
        }
        other => note(AgentNote::Received(other)),
    }
    inbox.finished |= matches!(message, ToAgent::Finish);
    if let ToAgent::Setup(setup) = &message {
        if setup.version != options.protocol_version {
            let ready = ToWorld::Ready { version: options.protocol_version, robot: setup.robot };
            let _ = link.send(&encode(&ready)?);
            return Err(DriveError::WorldVersionMismatch { world: setup.version, agent: options.protocol_version });
        }
    }
    Ok(Incoming::Message(message))
}

/// Sends an answer with the driver's counts; `Some` if the run is over for this agent. A world
/// gone once its `Finish` came ended the run: it waits for no `Done` from an agent whose last
/// action carried its tally.
fn send_answer<L: AgentLink>(
    link: &mut L,
    reply: ToWorld,
    planning: Duration,
    inbox: &Inbox,
    note: &mut impl FnMut(AgentNote<'_>),
) -> Result<Option<AgentExit>, DriveError> {
    let reply = with_driver_counts(reply, planning, inbox.bad_frames);
    note(AgentNote::Answered(&reply));
    // Encoded where it goes out (the shared-memory sample): a long answer has no copy here.
    let len = encoded_len(&reply)?;
    let mut failed = None;
    let sent = link.send_with(len, |buf| {
        encode_into(&reply, buf).unwrap_or_else(|error| {
            failed = Some(error);
            0
        })
    });
    if let Some(error) = failed {
        return Err(error.into());
    }
    match sent {
        Ok(()) => Ok(None),
        Err(BusError::WorldGone) => Ok(Some(if inbox.finished { AgentExit::Finished } else { AgentExit::WorldLost })),
        Err(other) => Err(other.into()),
    }
}

/// How long a heartbeat thread that saw its agent idle this many periods in a row sleeps
/// without a timeout (until the agent is busy again): an idle agent costs no wake-ups.
const IDLE_PERIODS_BEFORE_PARKING: u32 = 4;

/// What the answering thread tells its heartbeat thread.
struct BusyFlag {
    /// 0 while idle; else 1 + the microseconds from `base` at which the current answer began.
    since_us: std::sync::atomic::AtomicU64,
    /// The heartbeat thread sleeps without a timeout: unpark it when work starts.
    parked: std::sync::atomic::AtomicBool,
    stop: std::sync::atomic::AtomicBool,
    base: Instant,
}

impl BusyFlag {
    fn new() -> BusyFlag {
        use std::sync::atomic::{AtomicBool, AtomicU64};
        BusyFlag {
            since_us: AtomicU64::new(0),
            parked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            base: Instant::now(),
        }
    }

    /// An answer begins: wakes the heartbeat thread if it sleeps without a timeout.
    fn start(&self, beater: &std::thread::Thread) {
        use std::sync::atomic::Ordering::SeqCst;
        self.since_us.store(1 + self.base.elapsed().as_micros() as u64, SeqCst);
        if self.parked.load(SeqCst) {
            beater.unpark();
        }
    }

    /// The answer is done.
    fn finish(&self) {
        self.since_us.store(0, std::sync::atomic::Ordering::SeqCst);
    }

    /// The heartbeat thread ends.
    fn stop(&self, beater: &std::thread::Thread) {
        self.stop.store(true, std::sync::atomic::Ordering::SeqCst);
        beater.unpark();
    }

    fn busy_for(&self) -> Option<Duration> {
        let since = self.since_us.load(std::sync::atomic::Ordering::SeqCst);
        (since != 0).then(|| self.base.elapsed().saturating_sub(Duration::from_micros(since - 1)))
    }
}

/// The heartbeat thread: every `period` while an answer is being computed for longer than a
/// period, one heartbeat; parked while the agent is idle.
fn beat_while_busy(port: &mut dyn bus::Heartbeat, busy: &BusyFlag, period: Duration) {
    use std::sync::atomic::Ordering::SeqCst;
    let mut idle_periods = 0;
    while !busy.stop.load(SeqCst) {
        match busy.busy_for() {
            None => {
                idle_periods += 1;
                if idle_periods >= IDLE_PERIODS_BEFORE_PARKING {
                    idle_periods = 0;
                    busy.parked.store(true, SeqCst);
                    // Looked at again after saying so: work that began in between unparks us.
                    if busy.busy_for().is_none() && !busy.stop.load(SeqCst) {
                        std::thread::park();
                    }
                    busy.parked.store(false, SeqCst);
                    continue;
                }
            }
            Some(elapsed) => {
                idle_periods = 0;
                if elapsed >= period {
                    // A lost heartbeat is noticed by the answering thread's next send.
                    let _ = port.beat();
                }
            }
        }
        std::thread::park_timeout(period);
    }
}

/// [`drive_agent`] over a link with out-of-band heartbeats: no message crosses threads.
fn drive_inline<L: AgentLink>(
    link: &mut L,
    options: &AgentDriveOptions,
    mut handler: Answerer,
    source: Box<dyn bus::HeartbeatSource>,
    world_alive: impl Fn() -> bool,
    mut note: impl FnMut(AgentNote<'_>),
) -> Result<AgentExit, DriveError> {
    let busy = BusyFlag::new();
    std::thread::scope(|scope| {
        let (opened_tx, opened) = mpsc::channel::<Result<(), BusError>>();
        let busy = &busy;
        let beats = scope.spawn(move || match source.open() {
            Ok(mut port) => {
                let _ = opened_tx.send(Ok(()));
                beat_while_busy(port.as_mut(), busy, options.heartbeat);
            }
            Err(error) => {
                let _ = opened_tx.send(Err(error));
            }
        });
        let result = (|| {
            opened.recv().unwrap_or(Err(BusError::NotReady("the heartbeat thread ended before it started")))?;
            let mut planning = Duration::ZERO;
            let mut inbox = Inbox::default();
            loop {
                let incoming = match &mut handler {
                    // The built-in agent takes a round a message at a time, as it is read.
                    Answerer::Agent(agent) => {
                        let mut stream = |step, phase, round, heard: &mut dyn Iterator<Item = protocol::Heard>| {
                            while_beating(busy, beats.thread(), || agent.handle_round(step, phase, round, heard))
                        };
                        next_message(link, options, &mut inbox, &world_alive, &mut note, Some(&mut stream))?
                    }
                    Answerer::Program(_) => next_message(link, options, &mut inbox, &world_alive, &mut note, None)?,
                };
                let (reply, spent) = match incoming {
                    Incoming::Message(message) => {
                        let planning_message = is_planning(&message);
                        let t0 = Instant::now();
                        let reply = while_beating(busy, beats.thread(), || handler.handle(message))?;
                        (reply, if planning_message { t0.elapsed() } else { Duration::ZERO })
                    }
                    Incoming::Handled(reply, spent) => (reply, spent),
                    Incoming::Nothing => continue,
                    Incoming::Exit(exit) => return Ok(exit),
                };
                planning += spent;
                if let Some(reply) = reply {
                    if let Some(exit) = send_answer(link, reply, planning, &inbox, &mut note)? {
                        return Ok(exit);
                    }
                }
                release_if_big(options, &mut inbox);
            }
        })();
        busy.stop(beats.thread());
        result
    })
}

/// Runs `answer` while the heartbeat thread `beats` beats for it; a panic in it is the agent's
/// failure, not the driver's.
fn while_beating<R>(busy: &BusyFlag, beats: &std::thread::Thread, answer: impl FnOnce() -> R) -> Result<R, DriveError> {
    busy.start(beats);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(answer));
    busy.finish();
    result.map_err(|panic| DriveError::Panicked(panic_text(&panic)))
}

/// The message of a caught panic.
fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".to_string())
}

/// [`drive_agent`] over a link whose heartbeats are messages: answers that may take long are
/// computed on a worker thread while this one sends heartbeats.
fn drive_with_worker<L: AgentLink>(
    link: &mut L,
    options: &AgentDriveOptions,
    handler: Answerer,
    world_alive: impl Fn() -> bool,
    mut note: impl FnMut(AgentNote<'_>),
) -> Result<AgentExit, DriveError> {
    // The agent is shared with a worker thread that computes planning answers, so that this
    // thread can send heartbeats meanwhile; everything else is handled right here. Only one of
    // the two touches the agent at a time: this thread waits for the worker's answer.
    let slow = handler.slow();
    let agent = std::sync::Mutex::new(handler);
    std::thread::scope(|scope| {
        let (to_worker, worker_inbox) = mpsc::channel::<ToAgent>();
        let (worker_outbox, from_worker) = mpsc::channel::<(Option<ToWorld>, Duration)>();
        let shared = &agent;
        scope.spawn(move || {
            for message in worker_inbox {
                let t0 = Instant::now();
                let reply = shared.lock().unwrap_or_else(|p| p.into_inner()).handle(message);
                if worker_outbox.send((reply, t0.elapsed())).is_err() {
                    break;
                }
            }
        });
        let mut planning = Duration::ZERO;
        let mut inbox = Inbox::default();
        loop {
            let message = match next_message(link, options, &mut inbox, &world_alive, &mut note, None)? {
                Incoming::Message(message) => message,
                Incoming::Handled(..) => unreachable!("no round is streamed here"),
                Incoming::Nothing => continue,
                Incoming::Exit(exit) => return Ok(exit),
            };
            let step = match &message {
                ToAgent::Act { step } | ToAgent::Round { step, .. } | ToAgent::Observe { step, .. } => *step,
                _ => 0,
            };
            // Rounds and `Act` may take long (a leader runs Alg. 2, a big group's exchange merges
            // much): they go to the worker while this thread sends heartbeats.
            let planning_message = is_planning(&message);
            let may_take_long = matches!(message, ToAgent::Act { .. } | ToAgent::Round { .. })
                || (slow && matches!(message, ToAgent::Setup(_) | ToAgent::Finish));
            let (reply, spent) = if may_take_long {
                if to_worker.send(message).is_err() {
                    return Ok(AgentExit::WorldLost);
                }
                loop {
                    match from_worker.recv_timeout(options.heartbeat) {
                        Ok(answer) => break answer,
                        // A heartbeat that finds the world's buffer full is dropped: the world has
                        // not read the ones before it, so it knows this agent is alive.
                        Err(mpsc::RecvTimeoutError::Timeout) => {
                            link.try_send(&encode(&ToWorld::Working { step })?)?;
                        }
                        // The planner panicked: nothing more will come; the world times this
                        // agent out.
                        Err(mpsc::RecvTimeoutError::Disconnected) => return Ok(AgentExit::WorldLost),
                    }
                }
            } else {
                let reply = agent.lock().unwrap_or_else(|p| p.into_inner()).handle(message);
                (reply, Duration::ZERO)
            };
            if planning_message {
                planning += spent;
            }
            if let Some(reply) = reply {
                if let Some(exit) = send_answer(link, reply, planning, &inbox, &mut note)? {
                    return Ok(exit);
                }
            }
            release_if_big(options, &mut inbox);
        }
    })
}

/// See [`AgentDriveOptions::release_after`].
fn release_if_big(options: &AgentDriveOptions, inbox: &mut Inbox) {
    if options.release_after.is_some_and(|big| inbox.last_len >= big) {
        inbox.buffer = Vec::new();
        inbox.last_len = 0;
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: malloc_trim only returns free heap memory to the system.
        unsafe {
            libc::malloc_trim(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{AgentLink, WorldLink};
    use world::WorldConfig;

    /// An agent that answers every round with bytes that do not decode, and everything else as
    /// a real agent would.
    fn garbling_agent(link: &mut bus::MemoryAgent) {
        let mut agent = Agent::new();
        let mut buffer = Vec::new();
        loop {
            match link.recv_into(&mut buffer, Duration::from_millis(100)) {
                Ok(Some(_)) => {}
                Ok(None) => continue,
                Err(_) => return,
            }
            let message: ToAgent = decode(&buffer).unwrap();
            let is_round = matches!(message, ToAgent::Round { .. });
            if let Some(reply) = agent.handle(message) {
                let bytes = if is_round { vec![0xff; 9] } else { encode(&reply).unwrap() };
                if link.send(&bytes).is_err() {
                    return;
                }
            }
        }
    }

    /// Counts its heartbeats.
    struct CountingPort(std::sync::Arc<std::sync::atomic::AtomicUsize>);

    impl bus::Heartbeat for CountingPort {
        fn beat(&mut self) -> Result<(), BusError> {
            self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            Ok(())
        }
    }

    /// A memory link whose heartbeats go out of band, as iceoryx2's do: the driver answers on
    /// the link's own thread and takes rounds a message at a time ([`drive_inline`]).
    struct Inline(bus::MemoryAgent);

    struct QuietSource;

    impl bus::HeartbeatSource for QuietSource {
        fn open(&self) -> Result<Box<dyn bus::Heartbeat>, BusError> {
            Ok(Box::new(CountingPort(Default::default())))
        }
    }

    impl AgentLink for Inline {
        fn agent_idx(&self) -> bus::AgentIdx {
            self.0.agent_idx()
        }
        fn send(&mut self, msg: &[u8]) -> Result<(), BusError> {
            self.0.send(msg)
        }
        fn try_send(&mut self, msg: &[u8]) -> Result<bool, BusError> {
            self.0.try_send(msg)
        }
        fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<usize>, BusError> {
            self.0.recv_into(buf, timeout)
        }
        fn heartbeats(&self) -> Option<Box<dyn bus::HeartbeatSource>> {
            Some(Box::new(QuietSource))
        }
    }

    /// The default scenario's run over the memory bus, every agent driven inline (rounds read
    /// a message at a time) or with a worker (rounds decoded whole): its summary, timing left
    /// out, and its events.
    fn memory_run(inline: bool) -> (serde_json::Value, Vec<StepEvent>) {
        let scenario = scenarios::builtin_default();
        let world = World::new(&scenario, WorldConfig::new(agent::algorithms::spec("hpr"), 1), None).unwrap();
        let (mut world_link, agent_links) = bus::memory::pair(world.n_robots());
        let mut events = Vec::new();
        let output = std::thread::scope(|scope| {
            for link in agent_links {
                scope.spawn(move || {
                    let (options, agent) = (AgentDriveOptions::default(), Answerer::Agent(Box::default()));
                    if inline {
                        drive_agent(&mut Inline(link), &options, agent, || true, |_| {})
                    } else {
                        drive_agent(&mut { link }, &options, agent, || true, |_| {})
                    }
                });
            }
            let output = drive_world(
                &mut world_link,
                world,
                &WorldDriveOptions::default(),
                Duration::ZERO,
                |batch| events.extend_from_slice(batch),
                Control::default,
                |_, _| {},
            );
            let _ = world_link.shutdown(Duration::from_secs(5));
            output.unwrap()
        });
        let mut summary = serde_json::to_value(&output.summary).unwrap();
        summary.as_object_mut().unwrap().remove("timing");
        (summary, events)
    }

    #[test]
    fn rounds_read_a_message_at_a_time_give_the_run_of_rounds_decoded_whole() {
        let (whole, whole_events) = memory_run(false);
        let (streamed, streamed_events) = memory_run(true);
        assert_eq!(whole["robots_at_goal"], whole["n_robots"]);
        assert_eq!(streamed, whole);
        assert_eq!(format!("{streamed_events:?}"), format!("{whole_events:?}"));
    }

    /// A world that builds each robot's step frames as they are sent (as `drive_world` runs it)
    /// sends, turn by turn, the very frames of a world that builds them all first (as the
    /// in-process harness runs it), on a scenario whose robots sense and talk; the runs end alike.
    #[test]
    fn a_world_building_frames_as_they_are_sent_sends_what_one_building_them_first_sends() {
        let scenario = scenarios::builtin_default();
        let make = || World::new(&scenario, WorldConfig::new(agent::algorithms::spec("hpr"), 1), None).unwrap();
        let (mut eager, mut lazy) = (make(), make());
        lazy.build_frames_when_sent();
        let n = eager.n_robots();
        let mut agents: Vec<Agent> = (0..n).map(|_| Agent::new()).collect();
        let (mut next_eager, mut next_lazy) = (Next::Turn(eager.start()), Next::Turn(lazy.start()));
        let mut turns = 0;
        let mut observed = 0;
        while let (Next::Turn(first), Next::Turn(mut later)) = (next_eager, next_lazy) {
            assert!(!first.unbuilt);
            let unbuilt = later.unbuilt;
            for (r, frames) in &mut later.messages {
                if unbuilt {
                    lazy.build_step_frames(*r, frames);
                }
            }
            assert_eq!(first, world::Turn { unbuilt: false, ..later.clone() }, "turn {turns}");
            observed += usize::from(unbuilt);
            let replies: Vec<(usize, Answer)> = first
                .messages
                .iter()
                .filter_map(|(r, frames)| {
                    let mut reply = None;
                    for frame in frames {
                        reply = agents[*r].handle(protocol::decode_frame(frame).unwrap()).or(reply);
                    }
                    reply.map(|reply| (*r, Answer::Message(reply)))
                })
                .collect();
            for (r, frames) in &first.told {
                for frame in frames {
                    agents[*r].handle(protocol::decode_frame(frame).unwrap());
                }
            }
            next_eager = eager.on_replies(replies.clone());
            next_lazy = lazy.on_replies(replies);
            turns += 1;
        }
        assert!(observed >= 2 && turns > observed, "{observed} steps begun in {turns} turns");
        let summary = |world: &World| {
            let mut value = serde_json::to_value(world.summary(Timing::default())).unwrap();
            value.as_object_mut().unwrap().remove("timing");
            value
        };
        assert_eq!(summary(&lazy), summary(&eager));
        assert_eq!(summary(&eager)["robots_at_goal"], summary(&eager)["n_robots"]);
    }

    /// A round whose frame breaks off in its second message: the first is handled, the round
    /// is answered, and the break counts as one undecodable frame.
    #[test]
    fn a_round_broken_off_is_answered_with_what_came_before_the_break() {
        let (mut world_link, mut agent_links) = bus::memory::pair(1);
        let link = agent_links.remove(0);
        let notes = std::sync::Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            let notes = &notes;
            let agent = scope.spawn(move || {
                drive_agent(
                    &mut Inline(link),
                    &AgentDriveOptions::default(),
                    Answerer::Agent(Box::default()),
                    || true,
                    |note| {
                        notes.lock().unwrap().push(match note {
                            AgentNote::Round { kinds, .. } => format!("round {kinds:?}"),
                            AgentNote::BadMessage(_) => "bad".to_string(),
                            AgentNote::Received(_) | AgentNote::Answered(_) => String::new(),
                        })
                    },
                )
            });
            let heard = |from: u32, body: protocol::Radio| protocol::Heard {
                from: protocol::RobotId(from),
                sent_step: 0,
                body,
            };
            let round = ToAgent::Round {
                step: 0,
                phase: Phase::Exchange,
                round: 1,
                inbox: vec![
                    heard(1, protocol::Radio::Reply),
                    heard(2, protocol::Radio::Want(vec![protocol::NodeId(3); 9])),
                ],
            };
            let bytes = encode(&round).unwrap();
            world_link.send(0, &bytes[..bytes.len() - 4]).unwrap();
            let mut answer = Vec::new();
            assert!(world_link.recv_into(&mut answer, Duration::from_secs(30)).unwrap().is_some(), "an answer");
            let outbox: ToWorld = decode(&answer).unwrap();
            assert!(matches!(outbox, ToWorld::Outbox { step: 0, round: 1, .. }), "{outbox:?}");
            world_link.send(0, &encode(&ToAgent::Finish).unwrap()).unwrap();
            assert!(world_link.recv_into(&mut answer, Duration::from_secs(30)).unwrap().is_some(), "Done");
            let ToWorld::Done { stats, .. } = decode(&answer).unwrap() else { panic!("not Done") };
            assert_eq!(stats.bad_messages, 1, "the broken round, once");
            world_link.shutdown(Duration::from_secs(1)).unwrap();
            assert_eq!(agent.join().unwrap().unwrap(), AgentExit::Finished);
        });
        let notes: Vec<String> = notes.into_inner().unwrap().into_iter().filter(|n| !n.is_empty()).collect();
        assert_eq!(notes, ["round [\"reply\"]", "bad"]);
    }

    /// The heartbeat thread says nothing while its agent is idle (and then sleeps without a
    /// timeout), beats while an answer takes longer than a period, and wakes for the next
    /// long answer after it parked.
    #[test]
    fn the_heartbeat_thread_beats_only_while_an_answer_takes_long() {
        use std::sync::atomic::{AtomicUsize, Ordering::SeqCst};
        let period = Duration::from_millis(5);
        let beats = std::sync::Arc::new(AtomicUsize::new(0));
        let busy = BusyFlag::new();
        let wait_for = |what: &str, done: &dyn Fn() -> bool| {
            let deadline = Instant::now() + Duration::from_secs(60);
            while !done() {
                assert!(Instant::now() < deadline, "{what}");
                std::thread::sleep(Duration::from_millis(1));
            }
        };
        std::thread::scope(|scope| {
            let mut port = CountingPort(beats.clone());
            let shared = &busy;
            let beater = scope.spawn(move || beat_while_busy(&mut port, shared, period));
            // Idle: it parks after a few periods, without a heartbeat.
            wait_for("the idle heartbeat thread never parked", &|| busy.parked.load(SeqCst));
            assert_eq!(beats.load(SeqCst), 0, "heartbeats while idle");
            for _ in 0..2 {
                // A long answer: heartbeats come; after it, they stop.
                let before = beats.load(SeqCst);
                busy.start(beater.thread());
                wait_for("no heartbeat during a long answer", &|| beats.load(SeqCst) >= before + 3);
                busy.finish();
                wait_for("the heartbeat thread did not park again", &|| busy.parked.load(SeqCst));
                let after = beats.load(SeqCst);
                std::thread::sleep(period * 4);
                assert_eq!(beats.load(SeqCst), after, "heartbeats after the answer");
            }
            busy.stop(beater.thread());
        });
    }

    /// An agent's exit says how the run ended for it: a goodbye after `Finish` is a finished
    /// run, one before it (a world that failed or gave up) is not (a joiner exits non-zero).
    #[test]
    fn a_goodbye_before_finish_is_not_a_finished_run() {
        for finish in [true, false] {
            let (mut world_link, mut agent_links) = bus::memory::pair(1);
            let mut link = agent_links.remove(0);
            let agent = std::thread::spawn(move || {
                drive_agent(&mut link, &AgentDriveOptions::default(), Answerer::Agent(Box::default()), || true, |_| {})
            });
            if finish {
                world_link.send(0, &encode(&ToAgent::Finish).unwrap()).unwrap();
                let mut answer = Vec::new();
                assert_eq!(world_link.recv_into(&mut answer, Duration::from_secs(30)).unwrap(), Some(0), "Done");
            }
            world_link.shutdown(Duration::from_secs(1)).unwrap();
            let exit = agent.join().unwrap().unwrap();
            let expected = if finish { AgentExit::Finished } else { AgentExit::EndedEarly };
            assert_eq!(exit, expected, "finish sent: {finish}");
        }
    }

    #[test]
    fn an_undecodable_outbox_is_answered_at_once_not_waited_out() {
        let scenario = scenarios::builtin_default();
        let world = World::new(&scenario, WorldConfig::new(agent::algorithms::spec("hpr"), 1), None).unwrap();
        let n = world.n_robots();
        let (mut world_link, agent_links) = bus::memory::pair(n);
        // An hour: a world that waited for the garbling agent would never finish this test.
        let options = WorldDriveOptions { step_timeout: Duration::from_secs(3600), ..WorldDriveOptions::default() };
        let (done_tx, done_rx) = mpsc::channel();
        std::thread::scope(|scope| {
            for (idx, mut link) in agent_links.into_iter().enumerate() {
                scope.spawn(move || {
                    if idx == 2 {
                        garbling_agent(&mut link);
                    } else {
                        let _ = drive_agent(
                            &mut link,
                            &AgentDriveOptions::default(),
                            Answerer::Agent(Box::default()),
                            || true,
                            |_| {},
                        );
                    }
                });
            }
            scope.spawn(move || {
                let output =
                    drive_world(&mut world_link, world, &options, Duration::ZERO, |_| {}, Control::default, |_, _| {});
                let _ = world_link.shutdown(Duration::from_secs(5));
                let _ = done_tx.send(output);
            });
            let output = done_rx
                .recv_timeout(Duration::from_secs(120))
                .expect("the world waited for an answer it already had")
                .unwrap();
            let summary = output.summary;
            let garbled: Vec<_> = summary.violations.iter().filter(|v| v.what.contains("undecodable")).collect();
            assert!(!garbled.is_empty() && garbled.iter().all(|v| v.robot == 2), "{:?}", summary.violations);
            assert!(summary.bad_messages as usize >= garbled.len());
            assert!(!summary.robots[2].failed, "a garbled answer is an answer, not a death");
            assert_eq!(summary.robots_at_goal, summary.n_robots, "the others and the garbler (alone) still get home");
        });
    }
}
