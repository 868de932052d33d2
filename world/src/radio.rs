//! The radio: who is in range of whom this step, and the delivery of transmissions.
//!
//! A transmission without addressees reaches every participant in range of its sender; one with
//! addressees reaches those of them in range (an addressee out of range is a dropped delivery).
//! Each transmission is encoded once, as the [`Heard`] its recipients read, and those bytes are
//! shared by every recipient; its wire size (addressees and body) is counted once in `bytes`,
//! each delivery in `delivered` and `delivered_bytes`. Deliveries are decided in a fixed order
//! (by sender, then the order the sender gave, then recipient) and each may be lost, from a
//! seeded stream: one draw per delivery whenever the loss probability is above 0, compared with
//! the probability ([`LossModel::Uniform`]) or with the probability scaled by the distance
//! ([`LossModel::Distance`]: none up to half the pair's range, rising linearly to the
//! probability at the range), so for one seed the distance model loses a subset of what the
//! uniform one loses. A robot receives at most [`ROUND_BUDGET`] bytes per round (at least one
//! message); the rest waits, in order, for the next round.
//!
//! Two options hold transmissions back across steps (docs/model.md section 4, beyond the paper):
//!
//! - **A byte budget per robot and step** (`radio_budget_bytes`). A sender's transmissions go on
//!   the air in order while their wire bytes fit what is left of its budget for the step; the
//!   first that does not fit, and everything after it, waits in the sender's backlog and goes
//!   on the air in a later step before anything the sender hands over then. A transmission
//!   bigger than the whole budget goes as the first of a step. Recipients and losses are decided
//!   when it goes on the air, with that step's positions. A backlog never keeps a phase from
//!   going quiet; a robot that stops taking part (home, failed) loses its backlog unsent.
//! - **A delay of whole steps** (`radio_delay_steps`). A transmission that goes on the air in
//!   step t reaches the robots that were in range then (minus losses, decided then) in step
//!   t + d, in the first round of that step's exchange, in sending order, and is counted as
//!   delivered then (dropped if its recipient no longer takes part).
//!
//! Every delivery carries the step its sender handed it over (`Heard::sent_step`), so agents
//! can tell a late message from a current one. Backlogs are per robot and the delayed
//! deliveries one queue ordered by delivery step, so nothing is per pair of robots.

use crate::report::MessageCounts;
use protocol::codec::ROUND_BUDGET;
use protocol::rng::Stream;
use protocol::{encode, encoded_len, Heard, RadioMessage, RobotId};
use scenarios::{LossModel, Point, RunParams, Scenario};
use std::collections::{BTreeSet, VecDeque};
use std::sync::Arc;

/// One transmission as its recipients get it.
#[derive(Debug)]
pub struct Delivery {
    pub from: u32,
    /// The step its sender handed it to the world.
    pub sent_step: u32,
    pub body: protocol::Radio,
    /// `encode(&Heard { from, sent_step, body })`, shared by the recipients' rounds.
    pub encoded: Arc<[u8]>,
    /// Bytes of the transmission on the wire (addressees and body).
    pub wire_bytes: u64,
    /// What it counts against a recipient's round budget: its encoding without `sent_step`
    /// (the size it had before deliveries carried one, so rounds are cut where they were).
    pub inbox_bytes: usize,
}

/// Who hears whom this step: for each robot, the participants in range, sorted.
#[derive(Clone, Debug, Default)]
pub struct Neighbourhood {
    pub neighbours: Vec<Vec<u32>>,
    /// For each entry of `neighbours`, the distance between the two robots as a fraction of
    /// their range (0 to 1).
    pub ratios: Vec<Vec<f64>>,
}

impl Neighbourhood {
    /// Nobody hears anybody.
    pub fn empty(n_robots: usize) -> Neighbourhood {
        Neighbourhood { neighbours: vec![Vec::new(); n_robots], ratios: vec![Vec::new(); n_robots] }
    }

    /// The participants within `range(a, b)` of each other, found through a grid of cells as
    /// wide as the longest range, so the cost follows the number of pairs in range.
    pub fn new(
        n_robots: usize,
        participants: &[usize],
        position: impl Fn(usize) -> Point,
        longest: f64,
        range: impl Fn(usize, usize) -> f64,
    ) -> Neighbourhood {
        let mut hood = Neighbourhood::empty(n_robots);
        if participants.len() > 1 {
            let points: Vec<Point> = participants.iter().map(|&r| position(r)).collect();
            let min_x = points.iter().map(|p| p.x).fold(f64::INFINITY, f64::min);
            let min_y = points.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
            let max_x = points.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max);
            let max_y = points.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
            let extent = (max_x - min_x).max(max_y - min_y).max(f64::MIN_POSITIVE);
            let floor = extent / ((4 * participants.len()) as f64).sqrt();
            let cell = longest.max(floor).max(f64::MIN_POSITIVE);
            let width = ((max_x - min_x) / cell) as usize + 1;
            let height = ((max_y - min_y) / cell) as usize + 1;
            let cell_of = |p: Point| {
                ((((p.x - min_x) / cell) as usize).min(width - 1), (((p.y - min_y) / cell) as usize).min(height - 1))
            };
            let mut cells: Vec<Vec<usize>> = vec![Vec::new(); width * height];
            for (i, &p) in points.iter().enumerate() {
                let (cx, cy) = cell_of(p);
                cells[cy * width + cx].push(i);
            }
            let mut found: Vec<(u32, f64)> = Vec::new();
            for (i, &a) in participants.iter().enumerate() {
                let (cx, cy) = cell_of(points[i]);
                found.clear();
                for ny in cy.saturating_sub(1)..=(cy + 1).min(height - 1) {
                    for nx in cx.saturating_sub(1)..=(cx + 1).min(width - 1) {
                        for &j in &cells[ny * width + nx] {
                            let b = participants[j];
                            let distance = points[i].distance(points[j]);
                            let reach = range(a, b);
                            if b != a && distance <= reach {
                                let ratio = if reach > 0.0 { (distance / reach).min(1.0) } else { 0.0 };
                                found.push((b as u32, ratio));
                            }
                        }
                    }
                }
                found.sort_unstable_by_key(|&(b, _)| b);
                hood.neighbours[a] = found.iter().map(|&(b, _)| b).collect();
                hood.ratios[a] = found.iter().map(|&(_, ratio)| ratio).collect();
            }
        }
        hood
    }

    /// The scenario's radio: the participants within `min(D_n, D_m)` of each other, robot `r`
    /// standing on node `node_of(r)` (section 4 of docs/model.md).
    pub fn of_scenario(
        scenario: &Scenario,
        points: &[Point],
        participants: &[usize],
        node_of: impl Fn(usize) -> u32,
    ) -> Neighbourhood {
        let reach: Vec<f64> = scenario.robots.iter().map(|r| scenario.comm_distance(r.robot_type)).collect();
        let longest = reach.iter().copied().fold(0.0, f64::max);
        Neighbourhood::new(
            scenario.robots.len(),
            participants,
            |r| points[node_of(r) as usize],
            longest,
            |a, b| reach[a].min(reach[b]),
        )
    }

    pub fn hears(&self, sender: usize, recipient: usize) -> bool {
        self.position(sender, recipient).is_some()
    }

    /// Where `recipient` is in `sender`'s list, if it is in range.
    fn position(&self, sender: usize, recipient: usize) -> Option<usize> {
        self.neighbours[sender].binary_search(&(recipient as u32)).ok()
    }

    /// Every pair in range once, `(a, b)` with `a < b`, sorted.
    pub fn links(&self) -> Vec<(usize, usize)> {
        let mut links = Vec::new();
        for (a, list) in self.neighbours.iter().enumerate() {
            links.extend(list.iter().filter(|&&b| (b as usize) > a).map(|&b| (a, b as usize)));
        }
        links
    }
}

/// The radio options of a scenario (docs/model.md section 4).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RadioConfig {
    pub loss_probability: f64,
    pub loss_model: LossModel,
    /// Wire bytes per robot and step; 0 is unlimited.
    pub budget_bytes: u64,
    pub delay_steps: u32,
}

impl RadioConfig {
    pub fn of(params: &RunParams) -> RadioConfig {
        RadioConfig {
            loss_probability: params.loss_probability,
            loss_model: params.loss_model,
            budget_bytes: params.radio_budget_bytes,
            delay_steps: params.radio_delay_steps,
        }
    }
}

/// A transmission waiting in its sender's backlog.
#[derive(Debug)]
struct Pending {
    sent_step: u32,
    wire_bytes: u64,
    message: RadioMessage,
    /// Already counted in `deferred`.
    counted: bool,
}

pub struct Radio {
    losses: Stream,
    config: RadioConfig,
    /// The step transmissions are now handed over in.
    step: u32,
    /// Deliveries waiting for a robot's next round.
    queues: Vec<VecDeque<Arc<Delivery>>>,
    /// Per robot, transmissions that did not fit its budget, in order; and who has any.
    backlog: Vec<VecDeque<Pending>>,
    backlogged: BTreeSet<usize>,
    /// Wire bytes each robot put on the air this step, and the robots with any.
    used: Vec<u64>,
    spent: Vec<usize>,
    /// Delayed deliveries: (delivery step, recipient, delivery), in sending order.
    in_flight: VecDeque<(u32, usize, Arc<Delivery>)>,
}

impl Radio {
    pub fn new(seed: u64, config: RadioConfig, n_robots: usize) -> Radio {
        let budgeted = config.budget_bytes > 0;
        Radio {
            losses: Stream::new(seed),
            config,
            step: 0,
            queues: vec![VecDeque::new(); n_robots],
            backlog: if budgeted { (0..n_robots).map(|_| VecDeque::new()).collect() } else { Vec::new() },
            backlogged: BTreeSet::new(),
            used: if budgeted { vec![0; n_robots] } else { Vec::new() },
            spent: Vec::new(),
            in_flight: VecDeque::new(),
        }
    }

    /// A step begins: budgets are renewed, robots that no longer take part lose their backlogs,
    /// and the deliveries delayed until this step reach the recipients that still take part
    /// (waiting for their next round); the counts are those deliveries.
    pub fn begin_step(&mut self, step: u32, takes_part: &[bool]) -> MessageCounts {
        self.step = step;
        for robot in self.spent.drain(..) {
            self.used[robot] = 0;
        }
        let gone: Vec<usize> = self.backlogged.iter().copied().filter(|&r| !takes_part[r]).collect();
        for robot in gone {
            self.forget(robot);
        }
        let mut counts = MessageCounts::default();
        while self.in_flight.front().is_some_and(|(due, _, _)| *due <= step) {
            let (_, recipient, delivery) = self.in_flight.pop_front().expect("front exists");
            if takes_part[recipient] {
                counts.delivered += 1;
                counts.delivered_bytes += delivery.wire_bytes;
                self.queues[recipient].push_back(delivery);
            } else {
                counts.dropped += 1;
            }
        }
        counts
    }

    /// Drops a robot's backlog (it failed, or no longer takes part).
    pub fn forget(&mut self, robot: usize) {
        if self.backlogged.remove(&robot) {
            self.backlog[robot].clear();
        }
    }

    /// Puts `sent` (sender index, messages in the sender's order; senders ascending) on the
    /// air, after each sender's backlog, as far as the senders' budgets allow.
    pub fn transmit(
        &mut self,
        sent: Vec<(usize, Vec<RadioMessage>)>,
        hood: &Neighbourhood,
    ) -> Result<MessageCounts, protocol::CodecError> {
        let mut counts = MessageCounts::default();
        let step = self.step;
        if self.config.budget_bytes == 0 {
            for (sender, messages) in sent {
                for message in messages {
                    let wire_bytes = wire_bytes(&message)?;
                    self.put_on_air(sender, step, wire_bytes, message, hood, &mut counts)?;
                }
            }
            return Ok(counts);
        }
        // Senders with new messages or a backlog, ascending.
        let mut senders: Vec<(usize, Vec<RadioMessage>)> = Vec::with_capacity(sent.len() + self.backlogged.len());
        let mut waiting = std::mem::take(&mut self.backlogged).into_iter().peekable();
        for (sender, messages) in sent {
            while let Some(&r) = waiting.peek().filter(|&&r| r < sender) {
                senders.push((r, Vec::new()));
                waiting.next();
            }
            if waiting.peek() == Some(&sender) {
                waiting.next();
            }
            senders.push((sender, messages));
        }
        senders.extend(waiting.map(|r| (r, Vec::new())));
        let budget = self.config.budget_bytes;
        for (sender, messages) in senders {
            let mut queue = std::mem::take(&mut self.backlog[sender]);
            for message in messages {
                queue.push_back(Pending {
                    sent_step: step,
                    wire_bytes: wire_bytes(&message)?,
                    message,
                    counted: false,
                });
            }
            while let Some(front) = queue.front() {
                let used = self.used[sender];
                // The first transmission of a step always goes, even one bigger than the budget.
                if used > 0 && used.saturating_add(front.wire_bytes) > budget {
                    break;
                }
                let Pending { sent_step, wire_bytes, message, .. } = queue.pop_front().expect("front exists");
                if used == 0 {
                    self.spent.push(sender);
                }
                self.used[sender] = used.saturating_add(wire_bytes);
                self.put_on_air(sender, sent_step, wire_bytes, message, hood, &mut counts)?;
            }
            for pending in queue.iter_mut().filter(|p| !p.counted) {
                pending.counted = true;
                counts.deferred += 1;
                counts.deferred_bytes += pending.wire_bytes;
            }
            if !queue.is_empty() {
                self.backlogged.insert(sender);
            }
            self.backlog[sender] = queue;
        }
        Ok(counts)
    }

    /// One transmission goes on the air now: recipients in range, losses, then delivery in
    /// this step or a later one.
    fn put_on_air(
        &mut self,
        sender: usize,
        sent_step: u32,
        wire_bytes: u64,
        message: RadioMessage,
        hood: &Neighbourhood,
        counts: &mut MessageCounts,
    ) -> Result<(), protocol::CodecError> {
        let RadioMessage { mut to, body } = message;
        let heard = Heard { from: RobotId(sender as u32), sent_step, body };
        let encoded = encode(&heard)?;
        let inbox_bytes = encoded.len() - encoded_len(&heard.sent_step)?;
        counts.sent += 1;
        counts.bytes += wire_bytes;
        // Recipients with their distance as a fraction of the pair's range.
        let recipients: Vec<(usize, f64)> = if to.is_empty() {
            hood.neighbours[sender].iter().zip(&hood.ratios[sender]).map(|(&r, &ratio)| (r as usize, ratio)).collect()
        } else {
            to.sort_unstable();
            to.dedup();
            let mut recipients = Vec::with_capacity(to.len());
            for RobotId(r) in to {
                let r = r as usize;
                match hood.position(sender, r).filter(|_| r < self.queues.len() && r != sender) {
                    Some(i) => recipients.push((r, hood.ratios[sender][i])),
                    None => counts.dropped += 1,
                }
            }
            recipients
        };
        let delivery = Arc::new(Delivery {
            from: sender as u32,
            sent_step,
            body: heard.body,
            encoded: encoded.into(),
            wire_bytes,
            inbox_bytes,
        });
        let p = self.config.loss_probability;
        let delay = self.config.delay_steps;
        for (recipient, ratio) in recipients {
            if p > 0.0 && self.losses.unit() < self.config.loss_model.loss_at(p, ratio) {
                counts.dropped += 1;
                continue;
            }
            if delay == 0 {
                counts.delivered += 1;
                counts.delivered_bytes += wire_bytes;
                self.queues[recipient].push_back(Arc::clone(&delivery));
            } else {
                self.in_flight.push_back((self.step.saturating_add(delay), recipient, Arc::clone(&delivery)));
            }
        }
        Ok(())
    }

    /// What `robot` receives this round: its oldest waiting deliveries, up to the round budget.
    pub fn take_inbox(&mut self, robot: usize) -> Vec<Arc<Delivery>> {
        let queue = &mut self.queues[robot];
        let mut inbox = Vec::new();
        let mut bytes = 0;
        while let Some(next) = queue.front() {
            if !inbox.is_empty() && bytes + next.inbox_bytes > ROUND_BUDGET {
                break;
            }
            bytes += next.inbox_bytes;
            inbox.push(queue.pop_front().expect("front exists"));
        }
        inbox
    }

    /// Whether deliveries are waiting for `robot`'s next round.
    pub fn has_inbox(&self, robot: usize) -> bool {
        !self.queues[robot].is_empty()
    }

    /// Whether deliveries are waiting for a round (backlogs and delayed deliveries wait for a
    /// later step, not for a round).
    pub fn busy(&self) -> bool {
        self.queues.iter().any(|q| !q.is_empty())
    }

    /// Drops every waiting delivery (a phase ended); returns how many there were.
    pub fn discard(&mut self) -> u64 {
        self.queues.iter_mut().map(|q| std::mem::take(q).len() as u64).sum()
    }
}

/// Wire bytes of a transmission: its addressees and its body.
fn wire_bytes(message: &RadioMessage) -> Result<u64, protocol::CodecError> {
    Ok((encoded_len(&message.to)? + encoded_len(&message.body)?) as u64)
}

/// Connected components of `members` under `links`, each sorted, ordered by smallest member.
pub fn components(members: &[usize], links: &[(usize, usize)]) -> Vec<Vec<usize>> {
    let n = members.iter().copied().max().map_or(0, |m| m + 1);
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(parent: &mut [usize], x: usize) -> usize {
        let mut root = x;
        while parent[root] != root {
            root = parent[root];
        }
        let mut node = x;
        while parent[node] != root {
            let next = parent[node];
            parent[node] = root;
            node = next;
        }
        root
    }
    for &(a, b) in links {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = std::collections::BTreeMap::new();
    for &m in members {
        let root = find(&mut parent, m);
        groups.entry(root).or_default().push(m);
    }
    let mut groups: Vec<Vec<usize>> = groups.into_values().collect();
    for g in &mut groups {
        g.sort_unstable();
    }
    groups.sort_by_key(|g| g[0]);
    groups
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_of_a_chain_and_a_singleton() {
        let groups = components(&[0, 1, 2, 3], &[(0, 2), (2, 3)]);
        assert_eq!(groups, vec![vec![0, 2, 3], vec![1]]);
    }

    #[test]
    fn the_grid_finds_every_pair_in_range() {
        let points: Vec<Point> =
            (0..60).map(|i| Point { x: ((i * 37) % 61) as f64 / 61.0, y: ((i * 53) % 59) as f64 / 59.0 }).collect();
        let participants: Vec<usize> = (0..60).filter(|i| i % 7 != 3).collect();
        for longest in [0.05, 0.2, 0.9] {
            let range = |a: usize, b: usize| longest * if (a + b) % 2 == 0 { 1.0 } else { 0.6 };
            let hood = Neighbourhood::new(60, &participants, |r| points[r], longest, range);
            for &a in &participants {
                let expected: Vec<u32> = participants
                    .iter()
                    .copied()
                    .filter(|&b| b != a && points[a].distance(points[b]) <= range(a, b))
                    .map(|b| b as u32)
                    .collect();
                assert_eq!(hood.neighbours[a], expected);
            }
        }
    }

    #[test]
    fn one_transmission_is_counted_once_and_shared() {
        let points: Vec<Point> = (0..4).map(|i| Point { x: i as f64 * 0.1, y: 0.0 }).collect();
        let hood = Neighbourhood::new(4, &[0, 1, 2, 3], |r| points[r], 0.25, |_, _| 0.25);
        let mut radio = Radio::new(1, RadioConfig::default(), 4);
        let sent = vec![
            (1, vec![RadioMessage { to: Vec::new(), body: protocol::Radio::Reply }]),
            (2, vec![RadioMessage { to: vec![RobotId(0), RobotId(3)], body: protocol::Radio::Confirm }]),
        ];
        let counts = radio.transmit(sent, &hood).unwrap();
        // Robot 1's broadcast reaches 0, 2 and 3; robot 2's message reaches its two addressees.
        assert_eq!((counts.sent, counts.delivered, counts.dropped), (2, 5, 0));
        let one = protocol::encoded_len(&RadioMessage { to: Vec::new(), body: protocol::Radio::Reply }).unwrap();
        let two =
            protocol::encoded_len(&RadioMessage { to: vec![RobotId(0), RobotId(3)], body: protocol::Radio::Confirm })
                .unwrap();
        assert_eq!(counts.bytes, (one + two) as u64, "each transmission counted once, at its wire size");
        let inbox0 = radio.take_inbox(0);
        let inbox3 = radio.take_inbox(3);
        assert_eq!((inbox0.len(), inbox3.len()), (2, 2));
        assert!(Arc::ptr_eq(&inbox0[1], &inbox3[1]), "one encoding for every recipient");
        assert_eq!(radio.take_inbox(2).len(), 1);
        assert!(radio.take_inbox(1).is_empty() && !radio.busy());
    }
}

#[cfg(test)]
mod option_tests {
    use super::*;
    use protocol::NodeId;

    /// Robots on a line, 0.1 apart, every pair in range (range 1).
    fn line(n: usize) -> (Vec<Point>, Neighbourhood) {
        let points: Vec<Point> = (0..n).map(|i| Point { x: i as f64 * 0.1, y: 0.0 }).collect();
        let all: Vec<usize> = (0..n).collect();
        let hood = Neighbourhood::new(n, &all, |r| points[r], 1.0, |_, _| 1.0);
        (points, hood)
    }

    /// A broadcast whose body is `Want` of `k` small ids, tagged by its first id.
    fn want(tag: u32, k: usize) -> RadioMessage {
        let mut ids = vec![NodeId(tag)];
        ids.resize(k.max(1), NodeId(0));
        RadioMessage { to: Vec::new(), body: protocol::Radio::Want(ids) }
    }

    fn tag(delivery: &Delivery) -> u32 {
        match &delivery.body {
            protocol::Radio::Want(ids) => ids[0].0,
            other => panic!("unexpected {other:?}"),
        }
    }

    fn config(budget_bytes: u64, delay_steps: u32) -> RadioConfig {
        RadioConfig { budget_bytes, delay_steps, ..RadioConfig::default() }
    }

    #[test]
    fn a_budget_holds_bytes_per_robot_and_step_keeps_the_order_and_drains() {
        let (_, hood) = line(3);
        let budget = 40;
        let mut radio = Radio::new(7, config(budget, 0), 3);
        // Robot 0 hands over eight messages in step 0, one of them bigger than the whole
        // budget, and two more in step 2; robot 2 a small one every step.
        let sizes = [10, 12, 9, 15, 60, 5, 5, 20];
        let first: Vec<RadioMessage> = sizes.iter().enumerate().map(|(i, &k)| want(i as u32 + 1, k)).collect();
        let bytes_of = |m: &RadioMessage| wire_bytes(m).unwrap();
        let oversized = bytes_of(&first[4]);
        assert!(oversized > budget);
        let mut heard_by_1: Vec<(u32, u32, u32)> = Vec::new();
        let mut deferred = 0;
        for step in 0..8u32 {
            radio.begin_step(step, &[true; 3]);
            let mut from_0 = match step {
                0 => first.clone(),
                2 => vec![want(101, 3), want(102, 3)],
                _ => Vec::new(),
            };
            // Handed over in two rounds, as agents do.
            let later = if from_0.len() > 3 { from_0.split_off(3) } else { Vec::new() };
            let mut step_bytes_of_0 = 0;
            let mut transmissions_of_0 = 0;
            for (round, batch) in [from_0, later].into_iter().enumerate() {
                let mut sent = Vec::new();
                if !batch.is_empty() {
                    sent.push((0, batch));
                }
                if round == 0 {
                    sent.push((2, vec![want(200 + step, 1)]));
                }
                let counts = radio.transmit(sent, &hood).unwrap();
                deferred += counts.deferred;
                for d in radio.take_inbox(1) {
                    if d.from == 0 {
                        step_bytes_of_0 += d.wire_bytes;
                        transmissions_of_0 += 1;
                    }
                    heard_by_1.push((step, d.from, tag(&d)));
                    assert!(d.sent_step <= step);
                }
                radio.take_inbox(0);
                radio.take_inbox(2);
                assert!(!radio.busy(), "a backlog is not a delivery waiting for a round");
            }
            let oversized_alone = transmissions_of_0 == 1 && step_bytes_of_0 == oversized;
            assert!(step_bytes_of_0 <= budget || oversized_alone, "step {step}: {step_bytes_of_0} bytes on the air");
        }
        let order: Vec<u32> = heard_by_1.iter().filter(|(_, from, _)| *from == 0).map(|(_, _, t)| *t).collect();
        assert_eq!(order, vec![1, 2, 3, 4, 5, 6, 7, 8, 101, 102], "everything went, in order");
        // The oversized one went first in its step, alone.
        let step_of = |t: u32| heard_by_1.iter().find(|(_, f, x)| *f == 0 && *x == t).unwrap().0;
        assert!(step_of(5) > step_of(4) && step_of(4) > step_of(3));
        // Step 2's new messages went after the backlog of step 0.
        assert!(step_of(101) >= step_of(8));
        // Robot 2's small messages fit every step.
        let from_2: Vec<(u32, u32)> = heard_by_1.iter().filter(|(_, f, _)| *f == 2).map(|(s, _, t)| (*s, *t)).collect();
        assert_eq!(from_2, (0..8).map(|s| (s, 200 + s)).collect::<Vec<_>>());
        assert!(deferred >= 5, "held-back transmissions are counted once each ({deferred})");
        assert!(radio.backlogged.is_empty());
    }

    #[test]
    fn late_deliveries_carry_the_step_they_were_handed_over() {
        let (_, hood) = line(2);
        let mut radio = Radio::new(7, config(12, 0), 2);
        assert_eq!((wire_bytes(&want(1, 5)).unwrap(), wire_bytes(&want(3, 1)).unwrap()), (8, 4));
        radio.begin_step(4, &[true; 2]);
        radio.transmit(vec![(0, vec![want(1, 5), want(2, 5)])], &hood).unwrap();
        assert_eq!(radio.take_inbox(1).iter().map(|d| (tag(d), d.sent_step)).collect::<Vec<_>>(), [(1, 4)]);
        radio.begin_step(5, &[true; 2]);
        radio.transmit(vec![(0, vec![want(3, 1)])], &hood).unwrap();
        let inbox: Vec<(u32, u32)> = radio.take_inbox(1).iter().map(|d| (tag(d), d.sent_step)).collect();
        assert_eq!(inbox, [(2, 4), (3, 5)]);
        let heard: Heard = protocol::decode(&radio_encoding(0, 6, want(9, 1))).unwrap();
        assert_eq!(heard.sent_step, 6);
        // A robot that stops taking part loses its backlog.
        radio.begin_step(6, &[true; 2]);
        radio.transmit(vec![(0, vec![want(4, 5), want(5, 5)])], &hood).unwrap();
        radio.take_inbox(1);
        radio.begin_step(7, &[false, true]);
        assert!(radio.backlogged.is_empty() && radio.backlog[0].is_empty());
    }

    /// The encoding the radio gives a transmission handed over in `step`.
    fn radio_encoding(from: usize, step: u32, message: RadioMessage) -> Vec<u8> {
        let (_, hood) = line(2);
        let mut radio = Radio::new(1, RadioConfig::default(), 2);
        radio.begin_step(step, &[true; 2]);
        radio.transmit(vec![(from, vec![message])], &hood).unwrap();
        radio.take_inbox(1 - from)[0].encoded.to_vec()
    }

    #[test]
    fn a_delay_delivers_exactly_d_steps_later_to_who_was_in_range_then() {
        let delay = 3;
        let mut radio = Radio::new(7, config(0, delay), 3);
        // Step 2: robots 0 and 1 in range, robot 2 far away.
        let points = |far: usize| -> Vec<Point> {
            (0..3).map(|i| Point { x: if i == far { 50.0 } else { i as f64 * 0.1 }, y: 0.0 }).collect()
        };
        let hood_with = |far: usize| {
            let p = points(far);
            Neighbourhood::new(3, &[0, 1, 2], |r| p[r], 1.0, |_, _| 1.0)
        };
        let mut received: Vec<(u32, usize, u32)> = Vec::new();
        for step in 0..10u32 {
            let arrived = radio.begin_step(step, &[true; 3]);
            // From step 3 on, robot 1 is the one far away and robot 2 is near robot 0.
            let hood = hood_with(if step < 3 { 2 } else { 1 });
            for r in 0..3 {
                for d in radio.take_inbox(r) {
                    assert_eq!(d.sent_step, 2);
                    received.push((step, r, tag(&d)));
                }
            }
            assert_eq!(arrived.delivered as usize, received.iter().filter(|x| x.0 == step).count());
            let sent = if step == 2 { vec![(0, vec![want(1, 1), want(2, 1)])] } else { Vec::new() };
            let counts = radio.transmit(sent, &hood).unwrap();
            assert_eq!(counts.delivered, 0, "nothing is delivered in the step it is sent");
            for r in 0..3 {
                assert!(radio.take_inbox(r).is_empty(), "step {step}: robot {r} heard something early");
            }
        }
        assert_eq!(received, vec![(5, 1, 1), (5, 1, 2)], "in step 2 + 3, to robot 1 only, in order");
        // A recipient that no longer takes part when the delivery is due loses it.
        let mut radio = Radio::new(7, config(0, 1), 3);
        radio.begin_step(0, &[true; 3]);
        radio.transmit(vec![(0, vec![want(1, 1)])], &hood_with(9)).unwrap();
        let arrived = radio.begin_step(1, &[true, false, true]);
        assert_eq!((arrived.delivered, arrived.dropped), (1, 1));
        assert!(radio.take_inbox(1).is_empty());
        assert_eq!(radio.take_inbox(2).len(), 1);
    }

    #[test]
    fn distance_loss_is_none_up_to_half_the_range_and_rises_to_p_at_the_range() {
        let p = 0.6;
        assert_eq!(LossModel::Distance.loss_at(p, 0.0), 0.0);
        assert_eq!(LossModel::Distance.loss_at(p, 0.5), 0.0);
        assert_eq!(LossModel::Distance.loss_at(p, 1.0), p);
        assert!((LossModel::Distance.loss_at(p, 0.75) - p / 2.0).abs() < 1e-12);
        let mut last = 0.0;
        for i in 0..=1000 {
            let q = LossModel::Distance.loss_at(p, i as f64 / 1000.0);
            assert!(q >= last && q <= p, "not monotone at {i}");
            last = q;
        }
        assert_eq!(LossModel::Uniform.loss_at(p, 0.1), p);
        // Through the radio: pairs at 0.4, 0.75 and 1.0 of their range (range 1).
        let lost_fraction = |d: f64, model: LossModel| {
            let points = [Point { x: 0.0, y: 0.0 }, Point { x: d, y: 0.0 }];
            let hood = Neighbourhood::new(2, &[0, 1], |r| points[r], 1.0, |_, _| 1.0);
            let mut radio =
                Radio::new(3, RadioConfig { loss_probability: p, loss_model: model, ..RadioConfig::default() }, 2);
            let n = 4000;
            let counts = radio.transmit(vec![(0, (0..n).map(|i| want(i, 1)).collect())], &hood).unwrap();
            assert_eq!(counts.dropped + counts.delivered, n as u64);
            counts.dropped as f64 / n as f64
        };
        assert_eq!(lost_fraction(0.4, LossModel::Distance), 0.0);
        assert_eq!(lost_fraction(0.5, LossModel::Distance), 0.0);
        let mid = lost_fraction(0.75, LossModel::Distance);
        let at_range = lost_fraction(1.0, LossModel::Distance);
        assert!((mid - p / 2.0).abs() < 0.04, "{mid}");
        assert!((at_range - p).abs() < 0.04, "{at_range}");
        // Uniform loses about p at any distance, from the same draws.
        assert!((lost_fraction(0.4, LossModel::Uniform) - p).abs() < 0.04);
        assert_eq!(lost_fraction(1.0, LossModel::Uniform), at_range);
    }
}
