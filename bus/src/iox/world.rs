//! The world's end of the iceoryx2 bus.

use std::collections::{HashSet, VecDeque};
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use super::{
    config_for, create_node, create_publisher, down_data, down_wake, poll_for_wake, receive_frame, service_name,
    take_wakes, up_data, up_wake_notifiers, DataService, DataSubscriber, FrameHeader, Hello, Outlet, Sent,
    WakeListener, WakeNotifier, Woke, KIND_BYE, KIND_BYE_ACK, KIND_DATA, KIND_HELLO, KIND_START, UP_WAKE, WAIT_SLICE,
};
use crate::memory::gone_indices;
use crate::{AgentIdx, BusError, BusOptions, Peer, WorldLink};

/// Room in each service's node count for nodes that died and are not cleaned up yet.
const SPARE_NODES: usize = 2;

/// How many looks at the uplinks may pass between two looks at the clock for the periodic
/// sweep ([`IoxWorld::sweep`]); each look takes a microsecond or two, so a sweep that is due
/// comes at most about a hundred microseconds late.
const POLLS_PER_CLOCK_READ: u32 = 64;

/// How often every uplink is looked at whatever the notifications said ([`IoxWorld::sweep`]):
/// wake-ups are not lost (see `poll_for_wake`), so this only bounds what a failed notify
/// costs; a sweep looks at all N uplinks.
const SWEEP_PERIOD: Duration = Duration::from_millis(250);

/// How often a shutdown that waits for acknowledgements looks for agents that died.
const SHUTDOWN_LIVENESS_PERIOD: Duration = Duration::from_millis(100);

/// The world's end of the iceoryx2 bus. Create it before the agents open theirs, call
/// [`IoxWorld::wait_for_agents`], then use it through [`WorldLink`]. `!Send`: it stays on the
/// thread that created it.
pub struct IoxWorld {
    prefix: String,
    config: Config,
    options: BusOptions,
    n_agents: usize,
    agents: Vec<AgentState>,
    /// The secret each agent's HELLO must carry, when set.
    secrets: Option<Vec<u64>>,
    /// HELLOs ignored for a wrong secret.
    rejected_hellos: usize,
    ready: bool,
    downlinks: Vec<Downlink>,
    uplinks: Vec<Uplink>,
    /// The uplinks that may hold frames.
    ready_uplinks: ReadyUplinks,
    /// When every uplink was last marked ready, see [`IoxWorld::sweep`].
    last_sweep: Instant,
    /// Looks at the uplinks since the clock was last compared with `last_sweep`.
    polls_since_clock: u32,
    up_listener: WakeListener,
    _up_wake: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
    // Declared last so that it is dropped after every port and service it owns.
    _node: Node<ipc::Service>,
}

struct Downlink {
    /// The data service's name, for error messages.
    name: String,
    publisher: Outlet,
    notifier: WakeNotifier,
    _data: DataService,
    _wake: iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
}

struct Uplink {
    /// The data service's name, for error messages.
    name: String,
    subscriber: DataSubscriber,
    _data: DataService,
}

#[derive(Debug, Default)]
struct AgentState {
    /// Set by the agent's HELLO.
    hello: Option<Hello>,
    /// The publisher the agent's HELLO came from; later frames must come from it too.
    publisher_id: u128,
    gone: bool,
    next_seq_out: u64,
    next_seq_in: u64,
}

impl std::fmt::Debug for IoxWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoxWorld")
            .field("prefix", &self.prefix)
            .field("n_agents", &self.n_agents)
            .field("ready", &self.ready)
            .finish_non_exhaustive()
    }
}

impl IoxWorld {
    /// Removes what crashed earlier runs left on `prefix` ([`super::cleanup_stale`]), then
    /// creates every service of the bus, sized for `n_agents`, and the world's ports. Fails with
    /// an iceoryx2 `AlreadyExists` error if another world lives on the same prefix.
    pub fn create(prefix: &str, n_agents: usize, options: BusOptions) -> Result<Self, BusError> {
        Self::create_with_secrets(prefix, n_agents, options, None)
    }

    /// As [`IoxWorld::create`], with one secret per agent (none of them 0): agent `i`'s link
    /// services are named with `secrets[i]`, so only a process given that secret can open them,
    /// and its HELLO must carry it ([`IoxWorld::require_secrets`]).
    pub fn create_with_secrets(
        prefix: &str,
        n_agents: usize,
        options: BusOptions,
        secrets: Option<Vec<u64>>,
    ) -> Result<Self, BusError> {
        if let Some(secrets) = &secrets {
            if secrets.len() != n_agents || secrets.contains(&0) {
                return Err(BusError::Protocol {
                    peer: Peer::World,
                    detail: format!("{} secrets, some 0, for {n_agents} agents", secrets.len()),
                });
            }
        }
        let secret_of = |agent_idx: usize| secrets.as_ref().map_or(0, |s| s[agent_idx]);
        let config = config_for(prefix)?;
        super::cleanup_stale(prefix)?;
        let node = create_node(&config, "hpr-world")?;
        let buffer_size = options.buffer_size.max(1);

        // The downlinks and uplinks first and the uplink wake-up last: an agent waits for that
        // one, so once it exists every other service does too.
        let mut downlinks = Vec::with_capacity(n_agents);
        for agent_idx in 0..n_agents {
            let data_name = down_data(agent_idx, secret_of(agent_idx));
            let data = create_link_service(&node, &data_name, buffer_size)?;
            let wake_name = down_wake(agent_idx, secret_of(agent_idx));
            let wake = node
                .service_builder(&service_name(&wake_name)?)
                .event()
                .max_notifiers(1)
                .max_listeners(1)
                .max_nodes(2 + SPARE_NODES)
                // Only the default event id 0. Each wait visits every possible id (iceoryx2's
                // default is 256 of them), so fewer is cheaper.
                .event_id_max_value(0)
                .create()
                .map_err(|e| BusError::iceoryx(format!("creating service {wake_name}"), e))?;
            let publisher = create_publisher(&data, &options, &data_name, Default::default())?;
            let notifier = wake
                .notifier_builder()
                .create()
                .map_err(|e| BusError::iceoryx(format!("creating the notifier of {wake_name}"), e))?;
            downlinks.push(Downlink { name: data_name, publisher, notifier, _data: data, _wake: wake });
        }

        let mut uplinks = Vec::with_capacity(n_agents);
        for agent_idx in 0..n_agents {
            let data_name = up_data(agent_idx, secret_of(agent_idx));
            let data = create_link_service(&node, &data_name, buffer_size)?;
            let subscriber = data
                .subscriber_builder()
                .create()
                .map_err(|e| BusError::iceoryx(format!("creating the subscriber of {data_name}"), e))?;
            uplinks.push(Uplink { name: data_name, subscriber, _data: data });
        }

        // Last: agents wait for it, and read the number of agents from it.
        let up_wake = node
            .service_builder(&service_name(UP_WAKE)?)
            .event()
            // Two per agent and the spares: the agents read the number of agents from here.
            .max_notifiers(up_wake_notifiers(n_agents))
            .max_listeners(1)
            .max_nodes(n_agents + 1 + SPARE_NODES)
            // Agent i notifies a frame with id i and a heartbeat with id N + i.
            .event_id_max_value((2 * n_agents).saturating_sub(1))
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating service {UP_WAKE}"), e))?;
        let up_listener = up_wake
            .listener_builder()
            .create()
            .map_err(|e| BusError::iceoryx(format!("creating the listener of {UP_WAKE}"), e))?;

        Ok(IoxWorld {
            prefix: prefix.to_string(),
            config,
            options,
            n_agents,
            agents: (0..n_agents).map(|_| AgentState::default()).collect(),
            secrets,
            rejected_hellos: 0,
            ready: n_agents == 0,
            downlinks,
            uplinks,
            ready_uplinks: ReadyUplinks::new(n_agents),
            last_sweep: Instant::now(),
            polls_since_clock: 0,
            up_listener,
            _up_wake: up_wake,
            _node: node,
        })
    }

    /// From now on a HELLO for agent `i` is believed only if it carries `secrets[i]`: a process
    /// that opens an agent's end of the bus without it (a stray process, another run's agent)
    /// is ignored and logged, and the world keeps waiting for the real one.
    pub fn require_secrets(&mut self, secrets: Vec<u64>) {
        self.secrets = Some(secrets);
    }

    /// The HELLOs ignored so far for a wrong secret.
    pub fn rejected_hellos(&self) -> usize {
        self.rejected_hellos
    }

    /// The prefix this bus lives under.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The barrier: waits until every agent said HELLO, then sends each one START. Only after
    /// this succeeded are both directions of every link attached and lossless, so the world can
    /// send and receive application messages only afterwards. Fails with
    /// [`BusError::BarrierTimeout`] naming the missing agents.
    pub fn wait_for_agents(&mut self, timeout: Duration) -> Result<(), BusError> {
        match self.barrier(timeout, Vec::new, true)? {
            missing if missing.is_empty() => Ok(()),
            missing => {
                let arrived = self.n_agents - missing.len();
                Err(BusError::BarrierTimeout { timeout, arrived, n_agents: self.n_agents, missing })
            }
        }
    }

    /// The barrier that does not fail for a missing agent: waits until every agent said HELLO,
    /// was reported dead by `abandoned` (asked about every few milliseconds, e.g. the
    /// launcher's `waitpid`), or `timeout` passed; then sends START to those that came. Returns
    /// the agents that did not come, in ascending order: they are gone from then on (sending to
    /// one fails with [`BusError::AgentGone`], and a HELLO it sends later is ignored), so the
    /// run goes on without them, as after a death later in the run.
    pub fn wait_for_agents_or_give_up(
        &mut self,
        timeout: Duration,
        abandoned: impl FnMut() -> Vec<AgentIdx>,
    ) -> Result<Vec<AgentIdx>, BusError> {
        self.barrier(timeout, abandoned, false)
    }

    fn barrier(
        &mut self,
        timeout: Duration,
        mut abandoned: impl FnMut() -> Vec<AgentIdx>,
        strict: bool,
    ) -> Result<Vec<AgentIdx>, BusError> {
        if self.ready {
            return Ok(Vec::new());
        }
        let deadline = Instant::now() + timeout;
        let mut buf = Vec::new();
        let settled = |agents: &[AgentState]| agents.iter().filter(|a| a.hello.is_some() || a.gone).count();
        while settled(&self.agents) < self.n_agents {
            for agent_idx in abandoned() {
                if let Some(agent) = self.agents.get_mut(agent_idx) {
                    if agent.hello.is_none() && !agent.gone {
                        tracing::warn!(prefix = %self.prefix, agent_idx, "agent reported dead before its HELLO");
                        agent.gone = true;
                    }
                }
            }
            match self.poll_uplinks(&mut buf)? {
                Some((agent_idx, header, publisher_id)) => {
                    let peer = Peer::Agent(agent_idx);
                    let hello = (header.kind == KIND_HELLO).then(|| Hello::decode(&buf));
                    // With secrets, only the holder of the agent's secret speaks for it: a
                    // HELLO without it, or anything from another publisher once the real HELLO
                    // came, is ignored (it must not get the real agent left out either).
                    if let Some(secrets) = &self.secrets {
                        let authentic = matches!(&hello, Some(Ok(h)) if secrets.get(agent_idx) == Some(&h.secret));
                        let from_other = self.agents[agent_idx].hello.is_some()
                            && publisher_id != self.agents[agent_idx].publisher_id;
                        if (!authentic && self.agents[agent_idx].hello.is_none()) || from_other {
                            tracing::warn!(prefix = %self.prefix, agent_idx, kind = header.kind,
                                "a frame for this agent from a process without its secret: ignored");
                            self.rejected_hellos += 1;
                            continue;
                        }
                    }
                    let agent = &mut self.agents[agent_idx];
                    let problem = if agent.gone {
                        // Given up on already: whatever it sends is not part of the run.
                        continue;
                    } else if header.kind != KIND_HELLO || agent.hello.is_some() {
                        format!("frame kind {} before START; only one HELLO is expected", header.kind)
                    } else if header.seq != 0 {
                        format!("sequence number {} on a HELLO (expected 0)", header.seq)
                    } else {
                        // A HELLO (checked above), decoded once.
                        match hello.unwrap_or_else(|| Err("not a HELLO".into())) {
                            Ok(hello) => {
                                agent.hello = Some(hello);
                                agent.publisher_id = publisher_id;
                                agent.next_seq_in = 1;
                                continue;
                            }
                            Err(detail) => detail,
                        }
                    };
                    if strict {
                        return Err(BusError::Protocol { peer, detail: problem });
                    }
                    // One agent's bad start-up costs only that agent.
                    tracing::warn!(prefix = %self.prefix, agent_idx, detail = %problem, "agent left out of the run");
                    agent.gone = true;
                }
                None => {
                    let now = Instant::now();
                    if now >= deadline {
                        break;
                    }
                    self.wait_uplinks((deadline - now).min(Duration::from_millis(20)))?;
                }
            }
        }
        let missing: Vec<AgentIdx> =
            (0..self.n_agents).filter(|&agent_idx| self.agents[agent_idx].hello.is_none()).collect();
        if strict && !missing.is_empty() {
            return Ok(missing);
        }
        for &agent_idx in &missing {
            self.agents[agent_idx].gone = true;
        }
        for agent_idx in 0..self.n_agents {
            if self.agents[agent_idx].gone {
                continue;
            }
            match self.send_frame_to(agent_idx, KIND_START, &[]) {
                Ok(()) => {}
                Err(BusError::AgentGone(_)) if !strict => {}
                Err(error) => return Err(error),
            }
        }
        self.ready = true;
        Ok(missing)
    }

    /// Marks every uplink ready: the safety net for a frame whose notification failed, which
    /// then costs at most about one [`SWEEP_PERIOD`] of latency.
    fn sweep(&mut self) {
        self.ready_uplinks.sweep();
        self.last_sweep = Instant::now();
    }

    /// The next frame waiting on any uplink, without blocking: looks at the uplinks that were
    /// notified, round robin, then collects the notifications that came meanwhile. Returns the
    /// sender (checked against the frame's header), the header and the publisher's id. O(1) per
    /// frame, whatever the number of agents.
    fn poll_uplinks(&mut self, buf: &mut Vec<u8>) -> Result<Option<(AgentIdx, FrameHeader, u128)>, BusError> {
        self.polls_since_clock += 1;
        if self.polls_since_clock >= POLLS_PER_CLOCK_READ {
            self.polls_since_clock = 0;
            if self.last_sweep.elapsed() >= SWEEP_PERIOD {
                self.sweep();
            }
        }
        for looked_for_wakes in [false, true] {
            while let Some(agent_idx) = self.ready_uplinks.next() {
                let uplink = &self.uplinks[agent_idx];
                match receive_frame(&uplink.subscriber, buf, &uplink.name) {
                    Ok(Some((header, publisher_id))) => {
                        self.ready_uplinks.received(agent_idx);
                        if header.agent_idx as AgentIdx != agent_idx {
                            return Err(BusError::Protocol {
                                peer: Peer::Agent(agent_idx),
                                detail: format!("a frame for agent {} on agent {agent_idx}'s uplink", header.agent_idx),
                            });
                        }
                        return Ok(Some((agent_idx, header, publisher_id)));
                    }
                    Ok(None) => self.ready_uplinks.empty(agent_idx),
                    Err(error) => {
                        self.ready_uplinks.retry(agent_idx);
                        return Err(error);
                    }
                }
            }
            if looked_for_wakes {
                break;
            }
            let ready = &mut self.ready_uplinks;
            if take_wakes(&self.up_listener, UP_WAKE, |id, count| ready.notified(id.as_value(), count))? == 0 {
                break;
            }
        }
        Ok(None)
    }

    /// Blocks until an agent notifies or `remaining` (at most one [`WAIT_SLICE`]) has passed.
    /// Every uplink is looked at again about once per [`SWEEP_PERIOD`].
    fn wait_uplinks(&mut self, remaining: Duration) -> Result<(), BusError> {
        let ready = &mut self.ready_uplinks;
        let woke = poll_for_wake(&self.up_listener, remaining.min(WAIT_SLICE), None, UP_WAKE, |id, count| {
            ready.notified(id.as_value(), count);
        })?;
        if woke == Woke::TimedOut && self.last_sweep.elapsed() >= SWEEP_PERIOD {
            self.sweep();
        }
        Ok(())
    }

    fn send_frame_to(&mut self, agent_idx: AgentIdx, kind: u32, msg: &[u8]) -> Result<(), BusError> {
        self.send_parts_to(agent_idx, kind, &[msg])
    }

    fn send_parts_to<P: AsRef<[u8]>>(&mut self, agent_idx: AgentIdx, kind: u32, parts: &[P]) -> Result<(), BusError> {
        let header = FrameHeader { seq: self.agents[agent_idx].next_seq_out, agent_idx: agent_idx as u32, kind };
        let downlink = &mut self.downlinks[agent_idx];
        match downlink.publisher.send_parts(&downlink.notifier, header, parts, &downlink.name)? {
            Sent::Delivered => {
                self.agents[agent_idx].next_seq_out += 1;
                Ok(())
            }
            Sent::NoReceiver => {
                self.agents[agent_idx].gone = true;
                Err(BusError::AgentGone(agent_idx))
            }
            Sent::TimedOut => {
                // A receiver that stays full may be a dead process whose subscriber is still
                // registered: look before blaming a slow agent.
                self.refresh_liveness()?;
                if self.agents[agent_idx].gone {
                    Err(BusError::AgentGone(agent_idx))
                } else {
                    Err(BusError::SendTimeout { peer: Peer::Agent(agent_idx), timeout: self.options.send_timeout })
                }
            }
        }
    }

    /// The next uplink frame after START, checked: its sender, publisher and sequence number.
    /// Returns the sender and the frame kind; the payload is in `buf`.
    fn next_uplink_frame(&mut self, buf: &mut Vec<u8>) -> Result<Option<(AgentIdx, u32)>, BusError> {
        loop {
            let Some((agent_idx, header, publisher_id)) = self.poll_uplinks(buf)? else {
                return Ok(None);
            };
            let agent = &mut self.agents[agent_idx];
            if agent.hello.is_none() {
                // Left out at the barrier (it came too late, or was reported dead).
                continue;
            }
            if publisher_id != agent.publisher_id {
                // A second process claiming this index after START (a restarted agent, a
                // stray test): it is not part of the run, and must not end it either.
                tracing::warn!(prefix = %self.prefix, agent_idx, kind = header.kind,
                    "dropping a frame from a publisher that did not take part in the start-up");
                continue;
            }
            if header.seq != agent.next_seq_in {
                return Err(BusError::SequenceGap {
                    peer: Peer::Agent(agent_idx),
                    expected: agent.next_seq_in,
                    got: header.seq,
                });
            }
            agent.next_seq_in += 1;
            return Ok(Some((agent_idx, header.kind)));
        }
    }

    /// Lists the run's nodes once: an agent that said HELLO and whose node is now dead or
    /// missing is gone.
    fn refresh_liveness(&mut self) -> Result<(), BusError> {
        let mut alive = HashSet::new();
        Node::<ipc::Service>::list(&self.config, |node_state| {
            match node_state {
                NodeState::Alive(view) => {
                    alive.insert(view.id().value());
                }
                // Dead: not alive, so an agent on it is gone.
                NodeState::Dead(_) => {}
                // Not readable or half-built: assume alive, look again next time.
                NodeState::Inaccessible(node_id) | NodeState::Undefined(node_id) => {
                    alive.insert(node_id.value());
                }
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::iceoryx("listing the run's nodes", e))?;

        for agent in &mut self.agents {
            if let Some(hello) = agent.hello {
                if !alive.contains(&hello.node_id) {
                    agent.gone = true;
                }
            }
        }
        // Dead nodes' resources are not removed here: iceoryx2's removal of a node that died
        // while it was being built can wait without end (its adaptive wait), and nothing needs
        // them gone: a send to a dead agent times out and fails only its robot, and the
        // launcher deletes the run's files once every process has exited.
        Ok(())
    }
}

impl WorldLink for IoxWorld {
    fn n_agents(&self) -> usize {
        self.n_agents
    }

    fn send(&mut self, to: AgentIdx, msg: &[u8]) -> Result<(), BusError> {
        self.send_parts(to, &[msg], &mut Vec::new())
    }

    fn send_parts<P: AsRef<[u8]>>(&mut self, to: AgentIdx, parts: &[P], _buffer: &mut Vec<u8>) -> Result<(), BusError> {
        if to >= self.n_agents {
            return Err(BusError::AgentOutOfRange { agent_idx: to, n_agents: self.n_agents });
        }
        if !self.ready {
            return Err(BusError::NotReady("call IoxWorld::wait_for_agents before sending"));
        }
        if self.agents[to].gone {
            return Err(BusError::AgentGone(to));
        }
        crate::check_parts_len(parts, &self.options)?;
        self.send_parts_to(to, KIND_DATA, parts)
    }

    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<AgentIdx>, BusError> {
        if !self.ready {
            return Err(BusError::NotReady("call IoxWorld::wait_for_agents before receiving"));
        }
        // Read the clock only once a look came up empty: in a busy lockstep most calls find a
        // frame at once.
        let mut deadline = None;
        loop {
            if let Some((agent_idx, kind)) = self.next_uplink_frame(buf)? {
                if kind != KIND_DATA {
                    return Err(BusError::Protocol {
                        peer: Peer::Agent(agent_idx),
                        detail: format!("frame kind {kind} after START"),
                    });
                }
                return Ok(Some(agent_idx));
            }
            let now = Instant::now();
            let deadline = *deadline.get_or_insert(now + timeout);
            if now >= deadline {
                return Ok(None);
            }
            self.wait_uplinks(deadline - now)?;
        }
    }

    fn dead_agents(&mut self) -> Result<Vec<AgentIdx>, BusError> {
        self.refresh_liveness()?;
        let gone: Vec<bool> = self.agents.iter().map(|agent| agent.gone).collect();
        Ok(gone_indices(&gone))
    }

    fn is_gone(&self, agent_idx: AgentIdx) -> bool {
        self.agents.get(agent_idx).is_some_and(|agent| agent.gone)
    }

    fn take_heartbeats(&mut self, into: &mut Vec<AgentIdx>) {
        self.ready_uplinks.beats.take(into);
    }

    fn shutdown(mut self, timeout: Duration) -> Result<(), BusError> {
        if !self.ready {
            // Before START no application message was sent: nothing to lose.
            return Ok(());
        }
        let deadline = Instant::now() + timeout;
        let mut unconfirmed = Vec::new();
        let mut waiting = vec![false; self.n_agents];
        for (agent_idx, waiting_for_agent) in waiting.iter_mut().enumerate() {
            if self.agents[agent_idx].gone {
                continue;
            }
            match self.send_frame_to(agent_idx, KIND_BYE, &[]) {
                Ok(()) => *waiting_for_agent = true,
                Err(BusError::AgentGone(_)) => {}
                // Its buffer stayed full: it is not reading, so it would not acknowledge either.
                Err(BusError::SendTimeout { .. }) => unconfirmed.push(agent_idx),
                Err(error) => return Err(error),
            }
        }
        let mut buf = Vec::new();
        let mut liveness_checked = Instant::now();
        while waiting.contains(&true) {
            if let Some((agent_idx, kind)) = self.next_uplink_frame(&mut buf)? {
                // Data that crossed the BYE is discarded, as documented.
                if kind == KIND_BYE_ACK {
                    waiting[agent_idx] = false;
                }
                continue;
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            if now - liveness_checked >= SHUTDOWN_LIVENESS_PERIOD {
                self.refresh_liveness()?;
                for (agent_idx, agent) in self.agents.iter().enumerate() {
                    if agent.gone {
                        waiting[agent_idx] = false;
                    }
                }
                liveness_checked = now;
            }
            self.wait_uplinks(deadline - now)?;
        }
        unconfirmed.extend((0..self.n_agents).filter(|&agent_idx| waiting[agent_idx]));
        unconfirmed.sort_unstable();
        if unconfirmed.is_empty() {
            Ok(())
        } else {
            Err(BusError::ShutdownIncomplete { timeout, unconfirmed })
        }
    }
}

/// Which uplinks may hold frames, in the order the world looks at them (round robin, so that
/// one busy agent cannot starve the others).
///
/// An agent notifies once per frame, after publishing it, so the notifications counted for an
/// uplink are frames the world can receive without first looking at an empty uplink. Counts can
/// only be too high (a frame already taken by a sweep), which costs one empty look; a frame
/// without its notification (a failed notify) waits for the next notification or sweep.
#[derive(Debug)]
struct ReadyUplinks {
    order: VecDeque<AgentIdx>,
    uplinks: Vec<ReadyUplink>,
    beats: crate::Heartbeats,
}

#[derive(Debug, Default, Clone, Copy)]
struct ReadyUplink {
    /// In `order`.
    queued: bool,
    /// Notifications not yet matched by a received frame.
    notified: u64,
    /// Swept: receive until it is empty, whatever the count says.
    swept: bool,
}

impl ReadyUplinks {
    fn new(n_agents: usize) -> Self {
        ReadyUplinks {
            order: VecDeque::with_capacity(n_agents),
            uplinks: vec![ReadyUplink::default(); n_agents],
            beats: crate::Heartbeats::new(n_agents),
        }
    }

    fn enqueue(&mut self, agent_idx: AgentIdx) {
        let uplink = &mut self.uplinks[agent_idx];
        if !uplink.queued {
            uplink.queued = true;
            self.order.push_back(agent_idx);
        }
    }

    /// Event id `id` fired `count` times: agent `id` sent frames, or (`N + i`) agent `i` sent
    /// a heartbeat. An id the bus does not know is ignored.
    fn notified(&mut self, id: usize, count: u64) {
        let n_agents = self.uplinks.len();
        if let Some(uplink) = self.uplinks.get_mut(id) {
            uplink.notified = uplink.notified.saturating_add(count);
            self.enqueue(id);
        } else if let Some(agent_idx) = id.checked_sub(n_agents) {
            self.beats.beat(agent_idx);
        }
    }

    /// Every uplink may hold frames.
    fn sweep(&mut self) {
        for agent_idx in 0..self.uplinks.len() {
            self.uplinks[agent_idx].swept = true;
            self.enqueue(agent_idx);
        }
    }

    /// The uplink to look at next; it leaves the queue until one of the calls below.
    fn next(&mut self) -> Option<AgentIdx> {
        self.order.pop_front()
    }

    /// A frame came from the uplink that [`ReadyUplinks::next`] gave.
    fn received(&mut self, agent_idx: AgentIdx) {
        let uplink = &mut self.uplinks[agent_idx];
        uplink.notified = uplink.notified.saturating_sub(1);
        if uplink.notified > 0 || uplink.swept {
            self.order.push_back(agent_idx);
        } else {
            uplink.queued = false;
        }
    }

    /// The uplink that [`ReadyUplinks::next`] gave was empty.
    fn empty(&mut self, agent_idx: AgentIdx) {
        self.uplinks[agent_idx] = ReadyUplink::default();
    }

    /// Looking at the uplink that [`ReadyUplinks::next`] gave failed: look again later.
    fn retry(&mut self, agent_idx: AgentIdx) {
        self.order.push_back(agent_idx);
    }
}

/// One lossless link between the world and one agent (a downlink or an uplink): one publisher
/// and one subscriber, so a second agent with the same index fails to open it.
fn create_link_service(
    node: &Node<ipc::Service>,
    data_name: &str,
    buffer_size: usize,
) -> Result<DataService, BusError> {
    node.service_builder(&service_name(data_name)?)
        .publish_subscribe::<[u8]>()
        .user_header::<FrameHeader>()
        .enable_safe_overflow(false)
        .history_size(0)
        .subscriber_max_buffer_size(buffer_size)
        .subscriber_max_borrowed_samples(super::BORROWED_SAMPLES)
        .max_publishers(1)
        .max_subscribers(1)
        .max_nodes(2 + SPARE_NODES)
        .create()
        .map_err(|e| BusError::iceoryx(format!("creating service {data_name}"), e))
}
