//! The rules by which a robot's map and links grow, written once: the agents follow them, and
//! the world's record of every robot's map (which `Observe` relies on to send only what a map
//! lacks, and which the replay shows) follows them with the agents. If the two drifted apart,
//! `Observe` would leave out what a robot does not know, silently; so both call these.
//!
//! - **Merging a map delta** ([`MapDelta::merge_into`]): every well-formed node; then every
//!   well-formed edge (for the scenario's number of types) whose two ends are known, the delta's
//!   own nodes included; then every sensed id of a known node.
//! - **Links** ([`completes_link`]): within a step, a `Reply` from a higher id or a `Confirm`
//!   from a lower id completes the paper's handshake with its sender.
//! - **Which messages' map items are merged** ([`merges_map_items`]): a late message's (sent in
//!   an earlier step: its stars are facts about the graph, whoever sent them), and a current
//!   message's in the exchange phase when its sender is linked.

use crate::{EdgeRef, MapDelta, NodeId, NodeInfo, Phase, Radio, RobotId};

/// A map that takes a delta's items by [`MapDelta::merge_into`]: an agent's partial map, or
/// the world's record of one.
pub trait MergeTarget {
    /// Whether the map holds this node (with its coordinates).
    fn knows(&self, node: NodeId) -> bool;
    /// A well-formed node (the map may know it already).
    fn add_node(&mut self, node: &NodeInfo);
    /// A well-formed edge whose ends the map knows (the map may know it already).
    fn add_edge(&mut self, edge: &EdgeRef<'_>);
    /// A sensed id of a node the map knows (the map may have it already).
    fn add_sensed(&mut self, node: NodeId);
}

impl MapDelta {
    /// Hands `map` the items a map accepts, in the order it takes them (module docs); returns
    /// how many items were rejected.
    pub fn merge_into(&self, n_types: usize, map: &mut impl MergeTarget) -> u32 {
        let mut rejected = 0;
        for node in &self.nodes {
            if node.is_well_formed() {
                map.add_node(node);
            } else {
                rejected += 1;
            }
        }
        for edge in &self.edges {
            if map.knows(edge.u) && map.knows(edge.v) && edge.is_well_formed(n_types) {
                map.add_edge(&edge);
            } else {
                rejected += 1;
            }
        }
        for &node in &self.sensed {
            if map.knows(node) {
                map.add_sensed(node);
            } else {
                rejected += 1;
            }
        }
        rejected
    }
}

/// Whether `body`, sent by `from` in the step it reached `me`, completes their handshake.
pub fn completes_link(me: RobotId, from: RobotId, body: &Radio) -> bool {
    match body {
        Radio::Reply => from > me,
        Radio::Confirm => from < me,
        _ => false,
    }
}

/// Whether the map items of a message sent in `sent_step`, reaching a robot in `step` and
/// `phase`, are merged into its map; `linked`: the sender's handshake with the robot completed
/// this step.
pub fn merges_map_items(step: u32, phase: Phase, sent_step: u32, linked: bool) -> bool {
    sent_step < step || (sent_step == step && phase == Phase::Exchange && linked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::EdgeInfo;
    use std::collections::BTreeSet;

    #[derive(Default)]
    struct Record {
        nodes: BTreeSet<u32>,
        edges: Vec<(u32, u32)>,
        sensed: Vec<u32>,
    }

    impl MergeTarget for Record {
        fn knows(&self, node: NodeId) -> bool {
            self.nodes.contains(&node.0)
        }
        fn add_node(&mut self, node: &NodeInfo) {
            self.nodes.insert(node.id.0);
        }
        fn add_edge(&mut self, edge: &EdgeRef<'_>) {
            self.edges.push((edge.u.0, edge.v.0));
        }
        fn add_sensed(&mut self, node: NodeId) {
            self.sensed.push(node.0);
        }
    }

    #[test]
    fn a_delta_brings_its_nodes_first_and_only_what_is_well_formed() {
        let node = |id: u32, x: f64| NodeInfo { id: NodeId(id), x, y: 0.0 };
        let edge =
            |u: u32, v: u32| EdgeInfo { u: NodeId(u), v: NodeId(v), cost: vec![1], support: vec![], c_hat: vec![] };
        let delta = MapDelta {
            nodes: vec![node(0, 0.0), node(1, 1.0), node(2, f64::NAN)],
            sensed: vec![NodeId(0), NodeId(2)],
            // 0-1 is fine (both ends came in the delta), 1-2 has an end never accepted, 1-0 is
            // reversed.
            edges: vec![edge(0, 1), edge(1, 2), edge(1, 0)].into(),
        };
        let mut record = Record::default();
        assert_eq!(delta.merge_into(1, &mut record), 4);
        assert_eq!(record.nodes, BTreeSet::from([0, 1]));
        assert_eq!(record.edges, vec![(0, 1)]);
        assert_eq!(record.sensed, vec![0]);
    }

    #[test]
    fn links_and_merges_follow_the_handshake_and_the_steps() {
        let (low, me, high) = (RobotId(1), RobotId(2), RobotId(3));
        assert!(completes_link(me, high, &Radio::Reply) && !completes_link(me, low, &Radio::Reply));
        assert!(completes_link(me, low, &Radio::Confirm) && !completes_link(me, high, &Radio::Confirm));
        assert!(!completes_link(me, high, &Radio::Want(vec![])));
        assert!(merges_map_items(5, Phase::Plan, 4, false), "late stars are merged whoever sent them");
        assert!(merges_map_items(5, Phase::Exchange, 5, true));
        assert!(!merges_map_items(5, Phase::Exchange, 5, false), "not from a peer without a link");
        assert!(!merges_map_items(5, Phase::Plan, 5, true), "not in the plan phase");
        assert!(!merges_map_items(5, Phase::Exchange, 6, true), "not from a later step");
    }
}
