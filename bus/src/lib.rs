//! The bus: how the world and the agents exchange opaque byte messages.
//!
//! The topology is a star. The world is the radio, so every message goes through it: an agent
//! only ever talks to the world, and the world talks to each agent. Two small traits describe
//! the two ends, [`WorldLink`] and [`AgentLink`], and three implementations provide them:
//!
//! - [`memory`]: [`memory::MemoryWorld`] and [`memory::MemoryAgent`], in-process and `Send`, for
//!   tests and benchmarks (a run in one process needs no bus: `sim`'s harness);
//! - `iox` (feature `iox`): `IoxWorld` and `IoxAgent`, one process per end over iceoryx2 shared
//!   memory;
//! - `zenoh` (feature `zenoh`): `ZenohWorld` and `ZenohAgent`, over the network.
//!
//! **Invariant:** this is the only crate that names iceoryx2 or Zenoh. Everything else sees
//! byte slices, [`AgentIdx`] and [`BusError`]; without features it is the traits and the
//! in-memory bus only, which is all a run in one process needs.
//!
//! Both implementations give the same guarantees, checked by one conformance suite
//! (`tests/conformance.rs`):
//!
//! - messages from one sender to one receiver arrive complete and in order;
//! - nothing is lost or overwritten: each link buffers [`BusOptions::buffer_size`] messages, a
//!   sender facing a full buffer blocks, and gives up with [`BusError::SendTimeout`] after
//!   [`BusOptions::send_timeout`];
//! - a receiver waits at most the timeout it was given and then returns `None`;
//! - an agent that is gone (dropped, exited, killed) is reported by [`WorldLink::dead_agents`]
//!   and sending to it fails with [`BusError::AgentGone`] instead of blocking.
//!
//! Because buffers are bounded, a protocol must not let both ends of one link send more than
//! `buffer_size` messages at each other without receiving: both would block until the send
//! timeout. A lockstep (the world sends, every agent answers, repeat) never comes close.
//!
//! ```text
//!            world process                                agent process i
//!   +----------------------------+                 +--------------------------+
//!   | IoxWorld                   |  down/i (data)  | IoxAgent                 |
//!   |   send(i, msg) ------------+---------------->+--> recv()                |
//!   |                            |  down/i/wake    |                          |
//!   |                            |  (event)        |                          |
//!   |   recv() <-----------------+<----------------+---- send(msg)            |
//!   |   (N subscribers; receives |  up/i (data)    |                          |
//!   |    only from those whose   |  up/wake (event |                          |
//!   |    event id fired)         |  id = i, shared)|                          |
//!   +----------------------------+                 +--------------------------+
//!
//!   start-up:  world: IoxWorld::create   (creates every service, sized from N)
//!              agent: IoxAgent::open      (opens, sends HELLO, waits for START)
//!              world: wait_for_agents     (collects N HELLOs, answers each with START)
//!   then:      application messages, lossless in both directions
//!   end:       world: shutdown            (BYE to each agent, waits for each agent's ack)
//!              agent: recv -> WorldGone   (after every earlier message)
//! ```
//!
//! # Using the iceoryx2 bus
//!
//! - World process: [`init_iceoryx_logging`], pick a prefix ([`unique_prefix`], or the run's
//!   `config.global.prefix`), [`IoxWorld::create`] (it first cleans what crashed runs left on the
//!   prefix), spawn the agents, [`IoxWorld::wait_for_agents`], run the loop, then
//!   [`WorldLink::shutdown`] and, once every process of the run has exited,
//!   [`remove_prefix_leftovers`].
//! - Agent process: [`IoxAgent::open`] with the same prefix and options; it returns once the
//!   world's START came. Loop on [`AgentLink::recv`]; [`BusError::WorldGone`] means exit.
//! - Never wait without a timeout: `recv(timeout)` returns `None` when nothing came. When an
//!   agent is late, [`WorldLink::dead_agents`] says whether it is gone (a dead process is found
//!   through iceoryx2's node monitoring, and its resources are removed on the way); the launcher
//!   may also learn it from `waitpid`. A world whose process was killed is detected by an agent
//!   opened with [`IoxAgent::open_watching`] and the world's pidfd (its receive returns `None`
//!   at once); other agents' receives keep timing out, and the launcher must kill them.
//! - Heartbeats: an agent that computes for long tells the world from another thread, through
//!   [`AgentLink::heartbeats`] (over iceoryx2 a notification with event id `N + i`, no frame),
//!   and the world collects them with [`WorldLink::take_heartbeats`].
//! - One end per thread: iceoryx2 ports are `!Send`, so an [`IoxWorld`] or [`IoxAgent`] stays on
//!   the thread that built it. Signals are left alone (the launcher owns them).

use std::fmt;
use std::time::Duration;

#[cfg(feature = "iox")]
pub mod iox;
pub mod memory;
#[cfg(feature = "zenoh")]
pub mod zenoh;

#[cfg(feature = "iox")]
pub use iox::{
    cleanup_stale, init_iceoryx_logging, remove_dead_prefix, remove_prefix_leftovers, unique_prefix, IoxAgent, IoxWorld,
};
pub use memory::{MemoryAgent, MemoryWorld};

/// The index of an agent on the bus, `0..n_agents`. The bus knows nothing about robots; the
/// caller maps indices to its own ids.
pub type AgentIdx = usize;

/// The other end of a link, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    /// The world, seen from an agent.
    World,
    /// An agent, seen from the world.
    Agent(AgentIdx),
}

impl fmt::Display for Peer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Peer::World => write!(f, "the world"),
            Peer::Agent(agent_idx) => write!(f, "agent {agent_idx}"),
        }
    }
}

/// Everything that can go wrong on the bus.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BusError {
    /// The world addressed an agent index that the bus was not built for.
    #[error("agent index {agent_idx} is out of range: the bus has {n_agents} agents")]
    AgentOutOfRange { agent_idx: AgentIdx, n_agents: usize },
    /// The agent dropped its end, exited or died; nothing more can be sent to it.
    #[error("agent {0} is gone (its end was dropped or its process exited or died)")]
    AgentGone(AgentIdx),
    /// The world dropped its end or its process exited.
    #[error("the world is gone (its end was dropped or its process exited)")]
    WorldGone,
    /// The receiver's buffer stayed full for the whole send timeout.
    #[error("sending to {peer} timed out after {timeout:?}: its receive buffer stayed full")]
    SendTimeout { peer: Peer, timeout: Duration },
    /// A message's writer ([`AgentLink::send_with`]) wrote another number of bytes than the
    /// message's length said: nothing was sent.
    #[error("a message of {len} bytes was written as {wrote}: not sent")]
    WrongLength { len: usize, wrote: usize },
    /// A message longer than [`BusOptions::max_message_len`].
    #[error("a message of {len} bytes exceeds the bus limit of {max} bytes")]
    MessageTooLarge { len: usize, max: usize },
    /// A frame arrived out of sequence: a message was lost or reordered. Never expected; it
    /// means the transport broke its promise.
    #[error("message from {peer} out of sequence: expected number {expected}, got {got}")]
    SequenceGap { peer: Peer, expected: u64, got: u64 },
    /// The other end sent something this bus does not understand.
    #[error("protocol violation by {peer}: {detail}")]
    Protocol { peer: Peer, detail: String },
    /// The call is not allowed yet, e.g. sending before [`iox::IoxWorld::wait_for_agents`].
    #[error("the bus is not ready: {0}")]
    NotReady(&'static str),
    /// Removing a prefix's files failed.
    #[error("cleaning up prefix {prefix}: {detail}")]
    Cleanup { prefix: String, detail: String },
    /// Not every agent said hello before the timeout.
    #[error("only {arrived} of {n_agents} agents said hello within {timeout:?}; missing: {missing:?}")]
    BarrierTimeout { timeout: Duration, arrived: usize, n_agents: usize, missing: Vec<AgentIdx> },
    /// Not every agent confirmed [`WorldLink::shutdown`] in time.
    #[error("{} agents did not confirm the shutdown within {timeout:?}: {unconfirmed:?}", unconfirmed.len())]
    ShutdownIncomplete { timeout: Duration, unconfirmed: Vec<AgentIdx> },
    /// The world's services did not appear, or its START did not come, within the agent's
    /// open timeout.
    #[error("the world on prefix {prefix:?} did not answer within {timeout:?}")]
    NoWorld { prefix: String, timeout: Duration },
    /// The prefix cannot be used as an iceoryx2 file name prefix.
    #[error("invalid bus prefix {prefix:?}: {reason}")]
    InvalidPrefix { prefix: String, reason: &'static str },
    /// A Zenoh call failed; `operation` names what the bus was doing.
    #[error("zenoh failed while {operation}: {detail}")]
    Zenoh { operation: String, detail: String },
    /// An iceoryx2 call failed; `operation` names what the bus was doing.
    #[error("iceoryx2 failed while {operation}: {detail}")]
    Iceoryx { operation: String, detail: String },
}

impl BusError {
    #[cfg(feature = "iox")]
    pub(crate) fn iceoryx(operation: impl Into<String>, detail: impl fmt::Debug) -> Self {
        BusError::Iceoryx { operation: operation.into(), detail: format!("{detail:?}") }
    }
}

/// Sizes and timeouts of a bus. The world and the agents of one run must use the same values
/// (the agents only read `send_timeout`, `max_message_len` and `open_timeout`; the rest is
/// fixed by the world when it creates the services).
#[derive(Debug, Clone)]
pub struct BusOptions {
    /// Messages one link buffers per direction before the sender blocks.
    pub buffer_size: usize,
    /// How long a sender waits for room in a full buffer before [`BusError::SendTimeout`].
    pub send_timeout: Duration,
    /// The longest message accepted by `send`.
    pub max_message_len: usize,
    /// iceoryx2 only: how long [`iox::IoxAgent::open`] waits for the world's services to appear
    /// and then for the world's START.
    pub open_timeout: Duration,
    /// iceoryx2 agents only: the secret this agent's HELLO carries (see
    /// [`iox::IoxWorld::require_secrets`]).
    pub secret: u64,
}

impl Default for BusOptions {
    fn default() -> Self {
        BusOptions {
            // A lockstep has a few frames in flight per link (an observation in pieces, a
            // round, a heartbeat); each buffered sample is shared memory as big as the largest
            // frame the link carried, times a thousand links at scale.
            buffer_size: 8,
            send_timeout: Duration::from_secs(5),
            max_message_len: 16 << 20,
            open_timeout: Duration::from_secs(30),
            secret: 0,
        }
    }
}

/// The world's end of the bus: one link to every agent.
pub trait WorldLink {
    /// The number of agents the bus was built for; valid indices are `0..n_agents()`.
    fn n_agents(&self) -> usize;

    /// Sends one message to one agent. Blocks while that agent's buffer is full, at most
    /// [`BusOptions::send_timeout`]. Fails at once with [`BusError::AgentGone`] for an agent
    /// known to be gone.
    fn send(&mut self, to: AgentIdx, msg: &[u8]) -> Result<(), BusError>;

    /// Sends the concatenation of `parts` as one message, as [`WorldLink::send`] does. A
    /// transport that can copies each part once, straight to where the message goes (the
    /// iceoryx2 bus: into the shared-memory sample); the others concatenate in `buffer` first.
    fn send_parts<P: AsRef<[u8]>>(&mut self, to: AgentIdx, parts: &[P], buffer: &mut Vec<u8>) -> Result<(), BusError>
    where
        Self: Sized,
    {
        if let [only] = parts {
            return self.send(to, only.as_ref());
        }
        buffer.clear();
        for part in parts {
            buffer.extend_from_slice(part.as_ref());
        }
        self.send(to, buffer)
    }

    /// Receives the next message from any agent into `buf` (cleared first) and returns the
    /// sender, or `None` once `timeout` has passed without a message.
    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<AgentIdx>, BusError>;

    /// Like [`WorldLink::recv_into`], with a fresh buffer.
    fn recv(&mut self, timeout: Duration) -> Result<Option<(AgentIdx, Vec<u8>)>, BusError> {
        let mut buf = Vec::new();
        Ok(self.recv_into(&mut buf, timeout)?.map(|from| (from, buf)))
    }

    /// Re-checks which agents are still there and returns every agent known to be gone, in
    /// ascending order. Costs a scan (for iceoryx2, of the run's node directory), so call it when
    /// an agent is late, not on every message.
    fn dead_agents(&mut self) -> Result<Vec<AgentIdx>, BusError>;

    /// Whether the agent is known to be gone, from what the bus learned so far. Cheap, no scan.
    fn is_gone(&self, agent_idx: AgentIdx) -> bool;

    /// Ends the run's traffic cleanly and drops the world's end: every message sent before is
    /// received by its agent before the agent sees [`BusError::WorldGone`]. Waits at most
    /// `timeout` for the agents to confirm; agents that are gone are not waited for. Messages
    /// still arriving from agents are discarded, so receive what you need first. Fails with
    /// [`BusError::ShutdownIncomplete`] naming the agents that did not confirm.
    ///
    /// Just dropping the world is abrupt: over iceoryx2, a message an agent has not started to
    /// read may then be lost (see [`iox`]).
    fn shutdown(self, timeout: Duration) -> Result<(), BusError>
    where
        Self: Sized;

    /// Appends to `into` the agents whose heartbeat came out of band (not as a message, see
    /// [`AgentLink::heartbeats`]) since the last call. The default: none ever does.
    fn take_heartbeats(&mut self, into: &mut Vec<AgentIdx>) {
        let _ = into;
    }

    /// Sends the message to every agent not known to be gone. Tries all of them and returns
    /// the first error, if any.
    fn broadcast(&mut self, msg: &[u8]) -> Result<(), BusError> {
        let mut first_error = None;
        for agent_idx in 0..self.n_agents() {
            if self.is_gone(agent_idx) {
                continue;
            }
            if let Err(error) = self.send(agent_idx, msg) {
                first_error.get_or_insert(error);
            }
        }
        first_error.map_or(Ok(()), Err)
    }
}

/// An agent's end of the bus: one link to the world.
pub trait AgentLink {
    /// This agent's index.
    fn agent_idx(&self) -> AgentIdx;

    /// Sends one message to the world. Blocks while the world's buffer for this agent is full,
    /// at most [`BusOptions::send_timeout`].
    fn send(&mut self, msg: &[u8]) -> Result<(), BusError>;

    /// Sends one message if the world's buffer for this agent has room now; returns whether it
    /// went. For messages that may be dropped (heartbeats): never blocks.
    fn try_send(&mut self, msg: &[u8]) -> Result<bool, BusError>;

    /// Receives the next message from the world into `buf` (cleared first) and returns its
    /// length, or `None` once `timeout` has passed without a message.
    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<usize>, BusError>;

    /// Sends a message of `len` bytes that `write` puts into the buffer it is handed, like
    /// [`AgentLink::send`]; `write` returns how many bytes it wrote, and a message whose writer
    /// wrote fewer or more than `len` is not sent. A transport that can hands `write` the memory
    /// the message goes out in (iceoryx2: the shared-memory sample), so that a long answer never
    /// has a copy in the agent's heap; the others write into a buffer and send that.
    fn send_with(&mut self, len: usize, write: impl FnOnce(&mut [u8]) -> usize) -> Result<(), BusError>
    where
        Self: Sized,
    {
        let mut buf = vec![0; len];
        check_written(len, write(&mut buf))?;
        self.send(&buf)
    }

    /// Like [`AgentLink::recv_into`], with a fresh buffer.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Vec<u8>>, BusError> {
        let mut buf = Vec::new();
        Ok(self.recv_into(&mut buf, timeout)?.map(|_| buf))
    }

    /// Like [`AgentLink::recv_into`], handing the message's bytes to `read` and returning what
    /// it returns. A transport that can lends them where they arrived, without a copy, and
    /// leaves `buf` untouched (iceoryx2: the shared-memory sample; Zenoh: the opened frame); the
    /// in-memory bus receives into `buf` first.
    fn recv_with<R>(
        &mut self,
        buf: &mut Vec<u8>,
        timeout: Duration,
        read: impl FnOnce(&[u8]) -> R,
    ) -> Result<Option<R>, BusError>
    where
        Self: Sized,
    {
        Ok(self.recv_into(buf, timeout)?.map(|_| read(buf)))
    }

    /// Heartbeats that another thread can send while this link's thread computes an answer,
    /// out of band (the world learns them from [`WorldLink::take_heartbeats`]): then an agent's
    /// driver answers every message on the link's own thread. `None` (the default): heartbeats
    /// are messages, sent with [`AgentLink::try_send`] from the link's thread, so the answer
    /// must be computed on another.
    fn heartbeats(&self) -> Option<Box<dyn HeartbeatSource>> {
        None
    }
}

/// Opens heartbeat ports for the thread that calls it ([`AgentLink::heartbeats`]).
pub trait HeartbeatSource: Send {
    /// The calling thread's heartbeat port; it stays on that thread.
    fn open(&self) -> Result<Box<dyn Heartbeat>, BusError>;
}

/// One thread's heartbeat port.
pub trait Heartbeat {
    /// Tells the world that the agent is alive. Never blocks.
    fn beat(&mut self) -> Result<(), BusError>;
}

/// The out-of-band heartbeats a world's end collected and `take_heartbeats` has not handed out
/// yet, each agent once (shared by the iceoryx2 and Zenoh ends).
#[derive(Debug, Default)]
#[cfg_attr(not(any(feature = "iox", feature = "zenoh")), allow(dead_code))]
pub(crate) struct Heartbeats {
    pending: Vec<AgentIdx>,
    is_pending: Vec<bool>,
}

#[cfg_attr(not(any(feature = "iox", feature = "zenoh")), allow(dead_code))]
impl Heartbeats {
    pub(crate) fn new(n_agents: usize) -> Self {
        Heartbeats { pending: Vec::new(), is_pending: vec![false; n_agents] }
    }

    /// Agent `agent_idx` beat (an index the bus does not know is ignored).
    pub(crate) fn beat(&mut self, agent_idx: AgentIdx) {
        if let Some(flag) = self.is_pending.get_mut(agent_idx) {
            if !std::mem::replace(flag, true) {
                self.pending.push(agent_idx);
            }
        }
    }

    /// Moves the heartbeats collected since the last call to `into`.
    pub(crate) fn take(&mut self, into: &mut Vec<AgentIdx>) {
        for &agent_idx in &self.pending {
            self.is_pending[agent_idx] = false;
        }
        into.append(&mut self.pending);
    }
}

/// Checks the message length against the options; shared by every transport.
pub(crate) fn check_len(msg: &[u8], options: &BusOptions) -> Result<(), BusError> {
    check_total_len(msg.len(), options)
}

/// [`check_len`] for a message in parts.
#[cfg_attr(not(feature = "iox"), allow(dead_code))]
pub(crate) fn check_parts_len<P: AsRef<[u8]>>(parts: &[P], options: &BusOptions) -> Result<(), BusError> {
    check_total_len(parts.iter().map(|p| p.as_ref().len()).sum(), options)
}

/// That a message's writer wrote its whole length ([`AgentLink::send_with`]).
pub(crate) fn check_written(len: usize, wrote: usize) -> Result<(), BusError> {
    if wrote != len {
        return Err(BusError::WrongLength { len, wrote });
    }
    Ok(())
}

pub(crate) fn check_total_len(len: usize, options: &BusOptions) -> Result<(), BusError> {
    if len > options.max_message_len {
        return Err(BusError::MessageTooLarge { len, max: options.max_message_len });
    }
    Ok(())
}

/// What `recv_into` hands a transport's lending receive: the bytes copied into `buf` (cleared
/// first), their length returned.
#[cfg_attr(not(any(feature = "iox", feature = "zenoh")), allow(dead_code))]
pub(crate) fn copy_into(buf: &mut Vec<u8>) -> impl FnOnce(&[u8]) -> usize + '_ {
    buf.clear();
    move |bytes| {
        buf.extend_from_slice(bytes);
        bytes.len()
    }
}
