//! The world's record of what each robot's partial map holds, built from what reached the robot
//! (its observations, and the map items delivered to it over a completed handshake) with the
//! agents' own merge rules (`EdgeInfo::is_well_formed`, `NodeInfo::is_well_formed`, endpoints
//! known first). It serves the replay (what a robot knew at any step) and lets `Observe` carry
//! only what a robot's map lacks.
//!
//! Items of the true graph are bits (per node, per edge index); anything else a peer made up is
//! kept by id, so the record costs a few bits per node and edge of the scenario per robot.

use crate::report::Learned;
use crate::sensing::Observation;
use protocol::bits::BitSet;
use protocol::rules::MergeTarget;
use protocol::{MapDelta, NodeId, NodeInfo};
use std::collections::BTreeSet;
use tcgre::Graph;

/// One robot's map as the world sees it.
#[derive(Clone, Debug, Default)]
pub struct Known {
    /// The scenario's nodes: ids below are bits, others a peer made up.
    n_nodes: usize,
    nodes: BitSet,
    sensed: BitSet,
    edges: BitSet,
    /// Items a peer named that are not in the true graph.
    other_nodes: BTreeSet<u32>,
    other_sensed: BTreeSet<u32>,
    other_edges: BTreeSet<(u32, u32)>,
    /// Peers whose handshake with this robot completed this step: an agent merges map items
    /// only from those.
    pub links: BTreeSet<u32>,
    /// Gained since the last step event, when recorded.
    fresh: Learned,
    record: bool,
}

impl Known {
    /// An empty record; `record` keeps what is gained for the step events.
    pub fn new(n_nodes: usize, n_edges: usize, record: bool) -> Known {
        let mut known = Known { n_nodes, record, ..Known::default() };
        known.nodes.reserve(n_nodes);
        known.sensed.reserve(n_nodes);
        known.edges.reserve(n_edges);
        known
    }

    /// The part of an observation this map lacks, as the `Observe` message carries it, and
    /// recorded as known.
    pub fn take_observation(
        &mut self,
        observation: &Observation,
        graph: &Graph,
        points: &[scenarios::Point],
    ) -> MapDelta {
        let mut delta = MapDelta::default();
        for &node in &observation.known {
            if self.nodes.insert(node as usize) {
                let p = points[node as usize];
                delta.nodes.push(protocol::NodeInfo { id: protocol::NodeId(node), x: p.x, y: p.y });
                if self.record {
                    self.fresh.nodes.push(node);
                }
            }
        }
        for &edge in &observation.edges {
            if self.edges.insert(edge as usize) {
                crate::sensing::push_edge(&mut delta.edges, &graph.edges[edge as usize]);
                if self.record {
                    let info = delta.edges.last().expect("just pushed");
                    self.fresh.edges.push((info.u.0, info.v.0));
                }
            }
        }
        for &node in &observation.sensed {
            if self.sensed.insert(node as usize) {
                delta.sensed.push(protocol::NodeId(node));
                if self.record {
                    self.fresh.sensed.push(node);
                }
            }
        }
        delta
    }

    /// Records a map delta delivered to the robot from a linked peer, by the agents' merge rule
    /// (`protocol::rules`).
    pub fn absorb(&mut self, delta: &MapDelta, graph: &Graph, n_types: usize) {
        delta.merge_into(n_types, &mut Absorbing { known: self, graph });
    }

    /// What the map gained since the last call, each list sorted.
    pub fn take_fresh(&mut self) -> Learned {
        let mut fresh = std::mem::take(&mut self.fresh);
        fresh.nodes.sort_unstable();
        fresh.sensed.sort_unstable();
        fresh.edges.sort_unstable();
        fresh
    }
}

/// A delta being recorded: the record and the true graph its items are looked up in.
struct Absorbing<'a> {
    known: &'a mut Known,
    graph: &'a Graph,
}

impl Absorbing<'_> {
    fn in_scenario(&self, node: u32) -> bool {
        (node as usize) < self.known.n_nodes.min(self.graph.n_nodes)
    }
}

impl MergeTarget for Absorbing<'_> {
    fn knows(&self, node: NodeId) -> bool {
        if self.in_scenario(node.0) {
            self.known.nodes.contains(node.0 as usize)
        } else {
            self.known.other_nodes.contains(&node.0)
        }
    }

    fn add_node(&mut self, node: &NodeInfo) {
        let id = node.id.0;
        let in_scenario = self.in_scenario(id);
        let known = &mut *self.known;
        let fresh = if in_scenario { known.nodes.insert(id as usize) } else { known.other_nodes.insert(id) };
        if fresh && known.record {
            known.fresh.nodes.push(id);
        }
    }

    fn add_edge(&mut self, edge: &protocol::EdgeRef<'_>) {
        let (u, v) = (edge.u.0, edge.v.0);
        let true_edge = if self.in_scenario(u) && self.in_scenario(v) {
            let neighbours = self.graph.neighbours(u);
            neighbours.binary_search_by_key(&v, |&(n, _)| n).ok().map(|at| neighbours[at].1)
        } else {
            None
        };
        let known = &mut *self.known;
        let fresh = match true_edge {
            Some(index) => known.edges.insert(index as usize),
            None => known.other_edges.insert((u, v)),
        };
        if fresh && known.record {
            known.fresh.edges.push((u, v));
        }
    }

    fn add_sensed(&mut self, node: NodeId) {
        let id = node.0;
        let in_scenario = self.in_scenario(id);
        let known = &mut *self.known;
        let fresh = if in_scenario { known.sensed.insert(id as usize) } else { known.other_sensed.insert(id) };
        if fresh && known.record {
            known.fresh.sensed.push(id);
        }
    }
}
