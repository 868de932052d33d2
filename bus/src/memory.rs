//! The in-process bus: bounded mailboxes behind a mutex, for the single-process harness and for
//! tests. It keeps the promises of the iceoryx2 bus (order, no loss, bounded buffers with a send
//! timeout, gone agents detected), so code tested here behaves the same over shared memory.
//!
//! One mailbox per agent carries the world's messages down; one mailbox shared by all agents
//! carries their messages up, counting each agent's messages separately so that one busy agent
//! cannot use up another's room, as each iceoryx2 publisher has its own buffer.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use crate::{check_len, AgentIdx, AgentLink, BusError, BusOptions, Peer, WorldLink};

/// Builds a connected bus for `n_agents` agents with default options.
pub fn pair(n_agents: usize) -> (MemoryWorld, Vec<MemoryAgent>) {
    pair_with(n_agents, BusOptions::default())
}

/// Builds a connected bus for `n_agents` agents. Every link is ready at once: there is no
/// barrier to wait for.
pub fn pair_with(n_agents: usize, options: BusOptions) -> (MemoryWorld, Vec<MemoryAgent>) {
    let uplink = Arc::new(Mailbox::new(n_agents));
    let downlinks: Vec<Arc<Mailbox>> = (0..n_agents).map(|_| Arc::new(Mailbox::new(1))).collect();
    let agents = downlinks
        .iter()
        .enumerate()
        .map(|(agent_idx, downlink)| MemoryAgent {
            agent_idx,
            downlink: Arc::clone(downlink),
            uplink: Arc::clone(&uplink),
            options: options.clone(),
        })
        .collect();
    let world = MemoryWorld { gone: vec![false; n_agents], uplink, downlinks, options };
    (world, agents)
}

/// The world's end of an in-process bus.
#[derive(Debug)]
pub struct MemoryWorld {
    uplink: Arc<Mailbox>,
    downlinks: Vec<Arc<Mailbox>>,
    gone: Vec<bool>,
    options: BusOptions,
}

/// An agent's end of an in-process bus. `Send`: move it to the agent's thread.
#[derive(Debug)]
pub struct MemoryAgent {
    agent_idx: AgentIdx,
    downlink: Arc<Mailbox>,
    uplink: Arc<Mailbox>,
    options: BusOptions,
}

impl WorldLink for MemoryWorld {
    fn n_agents(&self) -> usize {
        self.downlinks.len()
    }

    fn send(&mut self, to: AgentIdx, msg: &[u8]) -> Result<(), BusError> {
        let n_agents = self.n_agents();
        let downlink = self.downlinks.get(to).ok_or(BusError::AgentOutOfRange { agent_idx: to, n_agents })?;
        if self.gone[to] {
            return Err(BusError::AgentGone(to));
        }
        check_len(msg, &self.options)?;
        let result = downlink.send(0, msg, &self.options, Peer::Agent(to));
        if let Err(BusError::AgentGone(_)) = result {
            self.gone[to] = true;
        }
        result
    }

    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<AgentIdx>, BusError> {
        // Gone agents do not end the world's wait: the world learns about them from
        // `dead_agents`, as it does over iceoryx2.
        self.uplink.recv(buf, timeout, false)
    }

    fn dead_agents(&mut self) -> Result<Vec<AgentIdx>, BusError> {
        {
            let state = self.uplink.lock();
            for (agent_idx, alive) in state.senders_alive.iter().enumerate() {
                if !alive {
                    self.gone[agent_idx] = true;
                }
            }
        }
        Ok(gone_indices(&self.gone))
    }

    fn is_gone(&self, agent_idx: AgentIdx) -> bool {
        self.gone.get(agent_idx).copied().unwrap_or(false)
    }

    /// Dropping is already clean here: agents read everything queued before they see
    /// [`BusError::WorldGone`].
    fn shutdown(self, _timeout: Duration) -> Result<(), BusError> {
        drop(self);
        Ok(())
    }
}

impl Drop for MemoryWorld {
    fn drop(&mut self) {
        self.uplink.close_receiver();
        for downlink in &self.downlinks {
            downlink.close_sender(0);
        }
    }
}

impl AgentLink for MemoryAgent {
    fn agent_idx(&self) -> AgentIdx {
        self.agent_idx
    }

    fn send(&mut self, msg: &[u8]) -> Result<(), BusError> {
        check_len(msg, &self.options)?;
        self.uplink.send(self.agent_idx, msg, &self.options, Peer::World)
    }

    fn try_send(&mut self, msg: &[u8]) -> Result<bool, BusError> {
        check_len(msg, &self.options)?;
        let impatient = BusOptions { send_timeout: Duration::ZERO, ..self.options.clone() };
        match self.uplink.send(self.agent_idx, msg, &impatient, Peer::World) {
            Ok(()) => Ok(true),
            Err(BusError::SendTimeout { .. }) => Ok(false),
            Err(other) => Err(other),
        }
    }

    fn recv_into(&mut self, buf: &mut Vec<u8>, timeout: Duration) -> Result<Option<usize>, BusError> {
        Ok(self.downlink.recv(buf, timeout, true)?.map(|_| buf.len()))
    }
}

impl Drop for MemoryAgent {
    fn drop(&mut self) {
        self.uplink.close_sender(self.agent_idx);
        self.downlink.close_receiver();
    }
}

pub(crate) fn gone_indices(gone: &[bool]) -> Vec<AgentIdx> {
    gone.iter().enumerate().filter(|(_, gone)| **gone).map(|(agent_idx, _)| agent_idx).collect()
}

/// A bounded queue with one receiver and `n_senders` senders, each with its own quota.
#[derive(Debug)]
struct Mailbox {
    state: Mutex<MailboxState>,
    readable: Condvar,
    writable: Condvar,
}

#[derive(Debug)]
struct MailboxState {
    /// (sender slot, message), oldest first.
    queue: VecDeque<(usize, Vec<u8>)>,
    in_flight: Vec<usize>,
    senders_alive: Vec<bool>,
    receiver_alive: bool,
}

impl Mailbox {
    fn new(n_senders: usize) -> Self {
        Mailbox {
            state: Mutex::new(MailboxState {
                queue: VecDeque::new(),
                in_flight: vec![0; n_senders],
                senders_alive: vec![true; n_senders],
                receiver_alive: true,
            }),
            readable: Condvar::new(),
            writable: Condvar::new(),
        }
    }

    /// A panic on another thread cannot leave the state half-updated (every update is a single
    /// push or pop plus a counter), so a poisoned lock is still usable.
    fn lock(&self) -> MutexGuard<'_, MailboxState> {
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn send(&self, slot: usize, msg: &[u8], options: &BusOptions, receiver: Peer) -> Result<(), BusError> {
        let deadline = Instant::now() + options.send_timeout;
        let mut state = self.lock();
        loop {
            if !state.receiver_alive {
                return Err(match receiver {
                    Peer::World => BusError::WorldGone,
                    Peer::Agent(agent_idx) => BusError::AgentGone(agent_idx),
                });
            }
            if state.in_flight[slot] < options.buffer_size.max(1) {
                break;
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(BusError::SendTimeout { peer: receiver, timeout: options.send_timeout });
            }
            state = self.writable.wait_timeout(state, deadline - now).unwrap_or_else(PoisonError::into_inner).0;
        }
        state.queue.push_back((slot, msg.to_vec()));
        state.in_flight[slot] += 1;
        drop(state);
        self.readable.notify_one();
        Ok(())
    }

    /// Returns the sender slot of the received message. With `senders_gone_is_error`, an empty
    /// queue whose senders are all gone is [`BusError::WorldGone`] (the agent's view).
    fn recv(
        &self,
        buf: &mut Vec<u8>,
        timeout: Duration,
        senders_gone_is_error: bool,
    ) -> Result<Option<usize>, BusError> {
        let deadline = Instant::now() + timeout;
        let mut state = self.lock();
        loop {
            if let Some((slot, msg)) = state.queue.pop_front() {
                state.in_flight[slot] -= 1;
                drop(state);
                self.writable.notify_all();
                *buf = msg;
                return Ok(Some(slot));
            }
            if senders_gone_is_error && state.senders_alive.iter().all(|alive| !alive) {
                return Err(BusError::WorldGone);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            state = self.readable.wait_timeout(state, deadline - now).unwrap_or_else(PoisonError::into_inner).0;
        }
    }

    fn close_sender(&self, slot: usize) {
        self.lock().senders_alive[slot] = false;
        self.readable.notify_all();
    }

    fn close_receiver(&self) {
        self.lock().receiver_alive = false;
        self.writable.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_ends_can_move_to_other_threads() {
        fn assert_send<T: Send>() {}
        assert_send::<MemoryWorld>();
        assert_send::<MemoryAgent>();
    }

    #[test]
    fn quotas_are_per_sender() {
        let options = BusOptions { buffer_size: 1, send_timeout: Duration::from_millis(10), ..BusOptions::default() };
        let (mut world, mut agents) = pair_with(2, options);
        agents[0].send(b"a").unwrap();
        // Agent 0's room is used up, agent 1's is not.
        assert!(matches!(agents[0].send(b"b"), Err(BusError::SendTimeout { peer: Peer::World, .. })));
        agents[1].send(b"c").unwrap();
        assert_eq!(world.recv(Duration::ZERO).unwrap(), Some((0, b"a".to_vec())));
        assert_eq!(world.recv(Duration::ZERO).unwrap(), Some((1, b"c".to_vec())));
        agents[0].send(b"d").unwrap();
    }
}
