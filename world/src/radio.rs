//! The radio: who is in range of whom this step, and the delivery of transmissions.
//!
//! A transmission without addressees reaches every participant in range of its sender; one with
//! addressees reaches those of them in range (an addressee out of range is a dropped delivery).
//! Each transmission is encoded once, as the [`Heard`] its recipients read, and those bytes are
//! shared by every recipient; its wire size is counted once in `bytes`, each delivery in
//! `delivered` and `delivered_bytes`. Deliveries are decided in a fixed order (by sender, then
//! the order the sender gave, then recipient) and each may be lost with the scenario's loss
//! probability, from a seeded stream. A robot receives at most [`ROUND_BUDGET`] bytes per round
//! (at least one message); the rest waits, in order, for the next round.

use crate::report::MessageCounts;
use protocol::codec::ROUND_BUDGET;
use protocol::rng::Stream;
use protocol::{encode, encoded_len, Heard, RadioMessage, RobotId};
use scenarios::Point;
use std::collections::VecDeque;
use std::sync::Arc;

/// One transmission as its recipients get it.
#[derive(Debug)]
pub struct Delivery {
    pub from: u32,
    pub body: protocol::Radio,
    /// `encode(&Heard { from, body })`, shared by the recipients' rounds.
    pub encoded: Arc<[u8]>,
    /// Bytes of the transmission on the wire (addressees and body).
    pub wire_bytes: u64,
}

/// Who hears whom this step: for each robot, the participants in range, sorted.
#[derive(Clone, Debug, Default)]
pub struct Neighbourhood {
    pub neighbours: Vec<Vec<u32>>,
}

impl Neighbourhood {
    /// The participants within `range(a, b)` of each other, found through a grid of cells as
    /// wide as the longest range, so the cost follows the number of pairs in range.
    pub fn new(
        n_robots: usize,
        participants: &[usize],
        position: impl Fn(usize) -> Point,
        longest: f64,
        range: impl Fn(usize, usize) -> f64,
    ) -> Neighbourhood {
        let mut neighbours = vec![Vec::new(); n_robots];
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
            for (i, &a) in participants.iter().enumerate() {
                let (cx, cy) = cell_of(points[i]);
                for ny in cy.saturating_sub(1)..=(cy + 1).min(height - 1) {
                    for nx in cx.saturating_sub(1)..=(cx + 1).min(width - 1) {
                        for &j in &cells[ny * width + nx] {
                            let b = participants[j];
                            if b != a && points[i].distance(points[j]) <= range(a, b) {
                                neighbours[a].push(b as u32);
                            }
                        }
                    }
                }
                neighbours[a].sort_unstable();
            }
        }
        Neighbourhood { neighbours }
    }

    pub fn hears(&self, sender: usize, recipient: usize) -> bool {
        self.neighbours[sender].binary_search(&(recipient as u32)).is_ok()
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

pub struct Radio {
    losses: Stream,
    loss_probability: f64,
    /// Deliveries waiting for a robot's next round.
    queues: Vec<VecDeque<Arc<Delivery>>>,
}

impl Radio {
    pub fn new(seed: u64, loss_probability: f64, n_robots: usize) -> Radio {
        Radio { losses: Stream::new(seed), loss_probability, queues: vec![VecDeque::new(); n_robots] }
    }

    /// Puts `sent` (sender index, messages in the sender's order; senders ascending) on the air.
    pub fn transmit(
        &mut self,
        sent: Vec<(usize, Vec<RadioMessage>)>,
        hood: &Neighbourhood,
    ) -> Result<MessageCounts, protocol::CodecError> {
        let mut counts = MessageCounts::default();
        for (sender, messages) in sent {
            for message in messages {
                let RadioMessage { mut to, body } = message;
                let wire_bytes = encoded_len(&to)? as u64;
                let heard = Heard { from: RobotId(sender as u32), body };
                let encoded = encode(&heard)?;
                let wire_bytes = wire_bytes + (encoded.len() - encoded_len(&heard.from)?) as u64;
                counts.sent += 1;
                counts.bytes += wire_bytes;
                let recipients: Vec<usize> = if to.is_empty() {
                    hood.neighbours[sender].iter().map(|&r| r as usize).collect()
                } else {
                    to.sort_unstable();
                    to.dedup();
                    let mut recipients = Vec::with_capacity(to.len());
                    for RobotId(r) in to {
                        let r = r as usize;
                        if r < self.queues.len() && r != sender && hood.hears(sender, r) {
                            recipients.push(r);
                        } else {
                            counts.dropped += 1;
                        }
                    }
                    recipients
                };
                let delivery =
                    Arc::new(Delivery { from: sender as u32, body: heard.body, encoded: encoded.into(), wire_bytes });
                for recipient in recipients {
                    if self.loss_probability > 0.0 && self.losses.unit() < self.loss_probability {
                        counts.dropped += 1;
                        continue;
                    }
                    counts.delivered += 1;
                    counts.delivered_bytes += wire_bytes;
                    self.queues[recipient].push_back(Arc::clone(&delivery));
                }
            }
        }
        Ok(counts)
    }

    /// What `robot` receives this round: its oldest waiting deliveries, up to the round budget.
    pub fn take_inbox(&mut self, robot: usize) -> Vec<Arc<Delivery>> {
        let queue = &mut self.queues[robot];
        let mut inbox = Vec::new();
        let mut bytes = 0;
        while let Some(next) = queue.front() {
            if !inbox.is_empty() && bytes + next.encoded.len() > ROUND_BUDGET {
                break;
            }
            bytes += next.encoded.len();
            inbox.push(queue.pop_front().expect("front exists"));
        }
        inbox
    }

    /// Whether deliveries are waiting.
    pub fn busy(&self) -> bool {
        self.queues.iter().any(|q| !q.is_empty())
    }

    /// Drops every waiting delivery (a phase ended); returns how many there were.
    pub fn discard(&mut self) -> u64 {
        self.queues.iter_mut().map(|q| std::mem::take(q).len() as u64).sum()
    }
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
        let mut radio = Radio::new(1, 0.0, 4);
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
