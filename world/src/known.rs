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
use protocol::MapDelta;
use std::collections::BTreeSet;
use tcgre::Graph;

#[derive(Clone, Debug, Default)]
struct Bits(Vec<u64>);

impl Bits {
    fn new(n: usize) -> Bits {
        Bits(vec![0; n.div_ceil(64)])
    }
    fn get(&self, i: usize) -> bool {
        self.0[i / 64] & (1 << (i % 64)) != 0
    }
    fn set(&mut self, i: usize) -> bool {
        let fresh = !self.get(i);
        self.0[i / 64] |= 1 << (i % 64);
        fresh
    }
}

/// One robot's map as the world sees it.
#[derive(Clone, Debug, Default)]
pub struct Known {
    nodes: Bits,
    sensed: Bits,
    edges: Bits,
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
        Known {
            nodes: Bits::new(n_nodes),
            sensed: Bits::new(n_nodes),
            edges: Bits::new(n_edges),
            record,
            ..Known::default()
        }
    }

    fn n_nodes(&self) -> usize {
        self.nodes.0.len() * 64
    }

    fn knows_node(&self, node: u32, n_nodes: usize) -> bool {
        if (node as usize) < n_nodes {
            self.nodes.get(node as usize)
        } else {
            self.other_nodes.contains(&node)
        }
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
            if self.nodes.set(node as usize) {
                let p = points[node as usize];
                delta.nodes.push(protocol::NodeInfo { id: protocol::NodeId(node), x: p.x, y: p.y });
                if self.record {
                    self.fresh.nodes.push(node);
                }
            }
        }
        for &edge in &observation.edges {
            if self.edges.set(edge as usize) {
                let info = crate::sensing::edge_info(&graph.edges[edge as usize]);
                if self.record {
                    self.fresh.edges.push((info.u.0, info.v.0));
                }
                delta.edges.push(info);
            }
        }
        for &node in &observation.sensed {
            if self.sensed.set(node as usize) {
                delta.sensed.push(protocol::NodeId(node));
                if self.record {
                    self.fresh.sensed.push(node);
                }
            }
        }
        delta
    }

    /// Records a map delta delivered to the robot from a linked peer, by the agent's rules.
    pub fn absorb(&mut self, delta: &MapDelta, graph: &Graph, n_types: usize) {
        let n_nodes = graph.n_nodes.min(self.n_nodes());
        for node in &delta.nodes {
            if !node.is_well_formed() {
                continue;
            }
            let id = node.id.0;
            let fresh = if (id as usize) < n_nodes { self.nodes.set(id as usize) } else { self.other_nodes.insert(id) };
            if fresh && self.record {
                self.fresh.nodes.push(id);
            }
        }
        for edge in &delta.edges {
            let (u, v) = (edge.u.0, edge.v.0);
            if !self.knows_node(u, n_nodes) || !self.knows_node(v, n_nodes) || !edge.is_well_formed(n_types) {
                continue;
            }
            let true_edge = if (u as usize) < n_nodes && (v as usize) < n_nodes {
                let neighbours = graph.neighbours(u);
                neighbours.binary_search_by_key(&v, |&(n, _)| n).ok().map(|at| neighbours[at].1)
            } else {
                None
            };
            let fresh = match true_edge {
                Some(index) => self.edges.set(index as usize),
                None => self.other_edges.insert((u, v)),
            };
            if fresh && self.record {
                self.fresh.edges.push((u, v));
            }
        }
        for node in &delta.sensed {
            let id = node.0;
            if !self.knows_node(id, n_nodes) {
                continue;
            }
            let fresh =
                if (id as usize) < n_nodes { self.sensed.set(id as usize) } else { self.other_sensed.insert(id) };
            if fresh && self.record {
                self.fresh.sensed.push(id);
            }
        }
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
