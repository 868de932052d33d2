//! The radio: delivers each robot's messages only to robots in range of the sender at that
//! step, in a fixed order (by sender, then sequence number, then recipient), dropping each
//! delivery with the scenario's loss probability from a seeded stream.

use crate::report::MessageCounts;
use protocol::rng::Stream;
use protocol::RadioMessage;

pub struct Radio {
    losses: Stream,
    loss_probability: f64,
}

impl Radio {
    pub fn new(seed: u64, loss_probability: f64) -> Radio {
        Radio { losses: Stream::new(seed), loss_probability }
    }

    /// Delivers `sent` (sender index, message) into `inboxes`. `can_hear(sender, recipient)`
    /// says whether the recipient takes part and is in range.
    pub fn deliver(
        &mut self,
        mut sent: Vec<(usize, RadioMessage)>,
        inboxes: &mut [Vec<RadioMessage>],
        can_hear: &dyn Fn(usize, usize) -> bool,
    ) -> MessageCounts {
        sent.sort_by_key(|(sender, message)| (*sender, message.seq));
        let mut counts = MessageCounts::default();
        for (sender, message) in sent {
            let bytes = protocol::encode(&message).map(|b| b.len() as u64).unwrap_or(0);
            counts.sent += 1;
            counts.bytes += bytes;
            let recipients: Vec<usize> = match message.to {
                Some(to) => {
                    let to = to.0 as usize;
                    if to < inboxes.len() && to != sender && can_hear(sender, to) {
                        vec![to]
                    } else {
                        counts.dropped += 1;
                        Vec::new()
                    }
                }
                None => (0..inboxes.len()).filter(|&r| r != sender && can_hear(sender, r)).collect(),
            };
            for recipient in recipients {
                if self.loss_probability > 0.0 && self.losses.unit() < self.loss_probability {
                    counts.dropped += 1;
                    continue;
                }
                counts.delivered += 1;
                counts.delivered_bytes += bytes;
                inboxes[recipient].push(message.clone());
            }
        }
        counts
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
}
