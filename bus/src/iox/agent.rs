//! An agent's end of the iceoryx2 bus.

use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenError;

use super::{
    agents_of_up_wake, config_for, create_node, create_publisher, down_data, down_wake, poll_for_wake, receive_frame,
    service_name, up_data, DataService, DataSubscriber, FrameHeader, Hello, Outlet, Sent, WakeListener, WakeNotifier,
    Woke, AGENT_SAFETY_SLICE, KIND_BYE, KIND_BYE_ACK, KIND_DATA, KIND_HELLO, KIND_START, UP_WAKE,
};
use crate::{check_len, AgentIdx, AgentLink, BusError, BusOptions, Heartbeat, HeartbeatSource, Peer};
use std::os::fd::RawFd;
use std::sync::Arc;

/// How often an agent looks again for a world that is not there yet.
const OPEN_RETRY: Duration = Duration::from_millis(10);

type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// An agent's end of the iceoryx2 bus, built by [`IoxAgent::open`] and used through
/// [`AgentLink`]. `!Send`: it stays on the thread that opened it.
pub struct IoxAgent {
    agent_idx: AgentIdx,
    n_agents: usize,
    options: BusOptions,
    next_seq_out: u64,
    next_seq_in: u64,
    /// Set by the world's BYE: nothing more comes, nothing more may be sent.
    world_closed: bool,
    /// The world process's pidfd, waited on with the downlink ([`IoxAgent::open_watching`]).
    watch: Option<RawFd>,
    /// Service names, for error messages.
    down_data_name: String,
    down_wake_name: String,
    up_data_name: String,
    down_subscriber: DataSubscriber,
    down_listener: WakeListener,
    up_publisher: Outlet,
    /// Set during [`AgentLink::try_send`]: the publisher gives up at once on a full buffer.
    impatient: std::sync::Arc<std::sync::atomic::AtomicBool>,
    up_notifier: WakeNotifier,
    down_data: DataService,
    _down_wake: EventService,
    _up_data: DataService,
    /// Shared with the heartbeat thread, which opens its own notifier on it.
    up_wake: Arc<EventService>,
    // Declared last so that it is dropped after every port and service it owns.
    _node: Node<ipc::Service>,
}

impl std::fmt::Debug for IoxAgent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxAgent")
            .field("agent_idx", &self.agent_idx)
            .field("n_agents", &self.n_agents)
            .finish_non_exhaustive()
    }
}

impl IoxAgent {
    /// Opens agent `agent_idx`'s end of the bus on `prefix`: waits (up to
    /// [`BusOptions::open_timeout`]) for the world's services, opens them, creates this agent's
    /// ports, says HELLO and waits for the world's START, which comes once every agent said
    /// HELLO. Returns a link on which nothing is lost in either direction.
    pub fn open(prefix: &str, agent_idx: AgentIdx, options: BusOptions) -> Result<Self, BusError> {
        Self::open_watching(prefix, agent_idx, options, None)
    }

    /// As [`IoxAgent::open`], also waking whenever `watch` becomes readable: give it the world
    /// process's pidfd, and every wait of this link (for START, in `recv`) ends as soon as the
    /// world exits (a `recv` then returns `None` early). Such an agent never wakes while idle.
    /// The descriptor must stay open as long as the link.
    pub fn open_watching(
        prefix: &str,
        agent_idx: AgentIdx,
        options: BusOptions,
        watch: Option<RawFd>,
    ) -> Result<Self, BusError> {
        let mut config = config_for(prefix)?;
        // The world removes dead nodes (at creation and in `dead_agents`); N agents each
        // scanning all N nodes on creation, on every service open and on exit costs O(N^2).
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        let deadline = Instant::now() + options.open_timeout;
        let node = create_node(&config, &format!("hpr-agent-{agent_idx}"))?;
        let open_timeout = options.open_timeout;
        let no_world = || BusError::NoWorld { prefix: prefix.to_string(), timeout: open_timeout };

        // The world creates the uplink wake-up last, so once it opens, everything else exists.
        let up_wake = loop {
            match node.service_builder(&service_name(UP_WAKE)?).event().open() {
                Ok(service) => break service,
                Err(EventOpenError::DoesNotExist | EventOpenError::HangsInCreation | EventOpenError::Interrupt)
                    if Instant::now() < deadline =>
                {
                    std::thread::sleep(OPEN_RETRY)
                }
                Err(EventOpenError::DoesNotExist) => return Err(no_world()),
                Err(e) => return Err(BusError::iceoryx(format!("opening service {UP_WAKE}"), e)),
            }
        };
        let n_agents = agents_of_up_wake(up_wake.static_config().max_notifiers());
        if agent_idx >= n_agents {
            return Err(BusError::AgentOutOfRange { agent_idx, n_agents });
        }
        let down_data_name = down_data(agent_idx, options.secret);
        let down_data = open_data(&node, &down_data_name)?;
        let down_wake_name = down_wake(agent_idx, options.secret);
        let down_wake = open_event(&node, &down_wake_name)?;
        let up_data_name = up_data(agent_idx, options.secret);
        let up_data = open_data(&node, &up_data_name)?;

        // Receiving ports first: START can only be missed by a port that does not exist yet.
        let down_subscriber = down_data
            .subscriber_builder()
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating the subscriber of {down_data_name}"), e))?;
        let down_listener = down_wake
            .listener_builder()
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating the listener of {down_wake_name}"), e))?;
        let impatient = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let up_publisher = create_publisher(&up_data, &options, &up_data_name, impatient.clone())?;
        let up_notifier = up_wake
            .notifier_builder()
            // The world receives only from the uplinks whose index fired.
            .default_event_id(EventId::new(agent_idx))
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating the notifier of {UP_WAKE}"), e))?;

        let hello = Hello { node_id: node.id().value(), pid: std::process::id(), secret: options.secret };
        let mut agent = IoxAgent {
            agent_idx,
            n_agents,
            options,
            next_seq_out: 0,
            next_seq_in: 0,
            world_closed: false,
            watch,
            down_data_name,
            down_wake_name,
            up_data_name,
            down_subscriber,
            down_listener,
            up_publisher,
            impatient,
            up_notifier,
            down_data,
            _down_wake: down_wake,
            _up_data: up_data,
            up_wake: Arc::new(up_wake),
            _node: node,
        };
        agent.send_frame(KIND_HELLO, &hello.encode())?;
        agent.wait_for_start(deadline, no_world)?;
        Ok(agent)
    }

    /// The number of agents on this bus.
    pub fn n_agents(&self) -> usize {
        self.n_agents
    }

    fn wait_for_start(&mut self, deadline: Instant, no_world: impl Fn() -> BusError) -> Result<(), BusError> {
        let mut buf = Vec::new();
        loop {
            let world_left = self.world_left();
            if let Some(header) = self.receive_checked(&mut buf)? {
                if header.kind != KIND_START {
                    return Err(BusError::Protocol {
                        peer: Peer::World,
                        detail: format!("frame kind {} before START", header.kind),
                    });
                }
                return Ok(());
            }
            if world_left {
                return Err(BusError::WorldGone);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(no_world());
            }
            if self.wait_slice(deadline - now)? == Woke::Watched {
                return Err(BusError::WorldGone);
            }
        }
    }

    fn send_frame(&mut self, kind: u32, msg: &[u8]) -> Result<(), BusError> {
        let header = self.next_header(kind);
        let sent = self.up_publisher.send_parts(&self.up_notifier, header, &[msg], &self.up_data_name)?;
        self.sent(sent)
    }

    /// [`IoxAgent::send_frame`] of a frame of `len` bytes that `write` writes into the sample.
    fn send_frame_with(
        &mut self,
        kind: u32,
        len: usize,
        write: impl FnOnce(&mut [u8]) -> usize,
    ) -> Result<(), BusError> {
        let header = self.next_header(kind);
        let sent = self.up_publisher.send_with(&self.up_notifier, header, len, &self.up_data_name, write)?;
        self.sent(sent)
    }

    fn next_header(&self, kind: u32) -> FrameHeader {
        FrameHeader { seq: self.next_seq_out, agent_idx: self.agent_idx as u32, kind }
    }

    fn sent(&mut self, sent: Sent) -> Result<(), BusError> {
        match sent {
            Sent::Delivered => {
                self.next_seq_out += 1;
                Ok(())
            }
            Sent::NoReceiver => Err(BusError::WorldGone),
            Sent::TimedOut => Err(BusError::SendTimeout { peer: Peer::World, timeout: self.options.send_timeout }),
        }
    }

    /// Waits at most `timeout` for the world's next data frame and hands its payload to `read`
    /// in the shared-memory sample (released right after). The world's BYE is acknowledged and
    /// ends the link.
    fn recv_frame<R>(&mut self, timeout: Duration, read: impl FnOnce(&[u8]) -> R) -> Result<Option<R>, BusError> {
        if self.world_closed {
            return Err(BusError::WorldGone);
        }
        // The clock is read only once a look came up empty.
        let mut deadline = None;
        loop {
            let world_left = self.world_left();
            let sample = self
                .down_subscriber
                .receive()
                .map_err(|e| BusError::iceoryx(format!("receiving on {}", self.down_data_name), e))?;
            if let Some(sample) = sample {
                let header = *sample.user_header();
                self.check_header(header)?;
                if header.kind == KIND_BYE {
                    drop(sample);
                    self.world_closed = true;
                    // The world may already have given up waiting; then nobody needs the ack.
                    let _ = self.send_frame(KIND_BYE_ACK, &[]);
                    return Err(BusError::WorldGone);
                }
                if header.kind != KIND_DATA {
                    return Err(BusError::Protocol {
                        peer: Peer::World,
                        detail: format!("frame kind {} after START", header.kind),
                    });
                }
                return Ok(Some(read(sample.payload())));
            }
            if world_left {
                return Err(BusError::WorldGone);
            }
            let now = Instant::now();
            let deadline = *deadline.get_or_insert(now + timeout);
            if now >= deadline {
                return Ok(None);
            }
            if self.wait_slice(deadline - now)? == Woke::Watched {
                // The world process exited: the caller's liveness check says so.
                return Ok(None);
            }
        }
    }

    /// Checks that a frame from the world is for this agent and the next in sequence.
    fn check_header(&mut self, header: FrameHeader) -> Result<(), BusError> {
        if header.agent_idx as AgentIdx != self.agent_idx {
            return Err(BusError::Protocol {
                peer: Peer::World,
                detail: format!("a frame for agent {} on agent {}'s link", header.agent_idx, self.agent_idx),
            });
        }
        if header.seq != self.next_seq_in {
            return Err(BusError::SequenceGap { peer: Peer::World, expected: self.next_seq_in, got: header.seq });
        }
        self.next_seq_in += 1;
        Ok(())
    }

    /// The next downlink frame, with its index and sequence checked.
    fn receive_checked(&mut self, buf: &mut Vec<u8>) -> Result<Option<FrameHeader>, BusError> {
        let Some((header, _)) = receive_frame(&self.down_subscriber, buf, &self.down_data_name)? else {
            return Ok(None);
        };
        self.check_header(header)?;
        Ok(Some(header))
    }

    /// Whether the world's publisher has left the downlink. Read before a receive that then
    /// finds nothing, it proves nothing more will come: the world publishes before it drops.
    fn world_left(&self) -> bool {
        self.down_data.dynamic_config().number_of_publishers() == 0
    }

    /// Waits for the world's next notification, at most `remaining`; without a watched world
    /// process, at most [`AGENT_SAFETY_SLICE`], so that a world that left is noticed.
    fn wait_slice(&mut self, remaining: Duration) -> Result<Woke, BusError> {
        let slice = if self.watch.is_some() { remaining } else { remaining.min(AGENT_SAFETY_SLICE) };
        poll_for_wake(&self.down_listener, slice, self.watch, &self.down_wake_name, |_, _| {})
    }
}

fn open_data(node: &Node<ipc::Service>, name: &str) -> Result<DataService, BusError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .enable_safe_overflow(false)
        .open()
        .map_err(|e| BusError::iceoryx(format!("opening service {name}"), e))
}

fn open_event(node: &Node<ipc::Service>, name: &str) -> Result<EventService, BusError> {
    node.service_builder(&service_name(name)?)
        .event()
        .open()
        .map_err(|e: EventOpenError| BusError::iceoryx(format!("opening service {name}"), e))
}

impl AgentLink for IoxAgent {
    fn agent_idx(&self) -> AgentIdx {
        self.agent_idx
    }

    fn send(&mut self, msg: &[u8]) -> Result<(), BusError> {
        if self.world_closed {
            return Err(BusError::WorldGone);
        }
        check_len(msg, &self.options)?;
        self.send_frame(KIND_DATA, msg)
    }

    fn send_with(&mut self, len: usize, write: impl FnOnce(&mut [u8]) -> usize) -> Result<(), BusError> {
        if self.world_closed {
            return Err(BusError::WorldGone);
        }
        crate::check_total_len(len, &self.options)?;
        self.send_frame_with(KIND_DATA, len, write)
    }

    fn try_send(&mut self, msg: &[u8]) -> Result<bool, BusError> {
        use std::sync::atomic::Ordering;
        if self.world_closed {
            return Err(BusError::WorldGone);
        }
        check_len(msg, &self.options)?;
        self.impatient.store(true, Ordering::Relaxed);
        let sent = self.send_frame(KIND_DATA, msg);
        self.impatient.store(false, Ordering::Relaxed);
        match sent {
            Ok(()) => Ok(true),
            Err(BusError::SendTimeout { .. }) => Ok(false),
            Err(other) => Err(other),
        }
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

    fn heartbeats(&self) -> Option<Box<dyn HeartbeatSource>> {
        Some(Box::new(IoxHeartbeats { up_wake: self.up_wake.clone(), event_id: self.n_agents + self.agent_idx }))
    }
}

/// Opens heartbeat notifiers on the uplink wake-up, with event id `N + i` for agent `i`.
struct IoxHeartbeats {
    up_wake: Arc<EventService>,
    event_id: usize,
}

impl HeartbeatSource for IoxHeartbeats {
    fn open(&self) -> Result<Box<dyn Heartbeat>, BusError> {
        let notifier = self
            .up_wake
            .notifier_builder()
            .default_event_id(EventId::new(self.event_id))
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating the heartbeat notifier of {UP_WAKE}"), e))?;
        Ok(Box::new(IoxHeartbeat { notifier }))
    }
}

struct IoxHeartbeat {
    notifier: WakeNotifier,
}

impl Heartbeat for IoxHeartbeat {
    fn beat(&mut self) -> Result<(), BusError> {
        self.notifier.notify().map(|_| ()).map_err(|e| BusError::iceoryx(format!("a heartbeat on {UP_WAKE}"), e))
    }
}
