//! A robot's partial map: the nodes it knows (with coordinates), the nodes it has sensed, and
//! the edges it has seen, each with its per-type costs. It only grows.
//!
//! **Invariant:** everything in a `PartialMap` came from the robot's own observations or from
//! a peer's message; `version` changes exactly when the map grows.

use protocol::{EdgeInfo, MapDelta, MapSummary, NodeId, NodeInfo};
use std::collections::{BTreeMap, BTreeSet};
use tcgre::{Cost, Graph};

/// What a peer is known to have this step (from its summary and what was sent to it).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PeerKnowledge {
    pub nodes: BTreeSet<NodeId>,
    pub sensed: BTreeSet<NodeId>,
    pub edges: BTreeSet<(NodeId, NodeId)>,
}

impl PeerKnowledge {
    pub fn from_summary(summary: &MapSummary) -> PeerKnowledge {
        PeerKnowledge {
            nodes: summary.nodes.iter().copied().collect(),
            sensed: summary.sensed.iter().copied().collect(),
            edges: summary.edges.iter().copied().collect(),
        }
    }

    pub fn absorb(&mut self, delta: &MapDelta) {
        self.nodes.extend(delta.nodes.iter().map(|n| n.id));
        self.sensed.extend(delta.sensed.iter().copied());
        self.edges.extend(delta.edges.iter().map(EdgeInfo::key));
    }
}

#[derive(Clone, Debug, Default)]
pub struct PartialMap {
    nodes: BTreeMap<NodeId, (f64, f64)>,
    sensed: BTreeSet<NodeId>,
    edges: BTreeMap<(NodeId, NodeId), EdgeInfo>,
    version: u64,
    graph_cache: Option<(u64, Graph)>,
}

impl PartialMap {
    /// Merges a delta; returns whether the map grew. Malformed items (an edge whose endpoints
    /// are not ordered or whose cost table has the wrong size) are skipped and counted.
    pub fn merge(&mut self, delta: &MapDelta, n_types: usize) -> MergeOutcome {
        let mut outcome = MergeOutcome::default();
        for node in &delta.nodes {
            if !node.x.is_finite() || !node.y.is_finite() {
                outcome.rejected += 1;
                continue;
            }
            if self.nodes.insert(node.id, (node.x, node.y)).is_none() {
                outcome.grew = true;
            }
        }
        for edge in &delta.edges {
            let well_formed = edge.u < edge.v
                && edge.cost.len() == n_types
                && edge.cost.iter().all(|&c| c >= 0)
                && (edge.support.is_empty() == edge.c_hat.is_empty())
                && (edge.c_hat.is_empty() || edge.c_hat.len() == n_types * n_types)
                && edge.c_hat.iter().all(|&c| c >= 0)
                && self.nodes.contains_key(&edge.u)
                && self.nodes.contains_key(&edge.v)
                && edge.support.iter().all(|s| s.0 < u32::MAX);
            if !well_formed {
                outcome.rejected += 1;
                continue;
            }
            if !self.edges.contains_key(&edge.key()) {
                self.edges.insert(edge.key(), edge.clone());
                outcome.grew = true;
            }
        }
        for &node in &delta.sensed {
            if !self.nodes.contains_key(&node) {
                outcome.rejected += 1;
                continue;
            }
            if self.sensed.insert(node) {
                outcome.grew = true;
            }
        }
        if outcome.grew {
            self.version += 1;
        }
        outcome
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    /// Sizes (known nodes, sensed nodes, edges): equal sizes mean equal maps for one robot,
    /// since its map only grows.
    pub fn size(&self) -> (usize, usize, usize) {
        (self.nodes.len(), self.sensed.len(), self.edges.len())
    }

    pub fn knows(&self, node: NodeId) -> bool {
        self.nodes.contains_key(&node)
    }

    pub fn point(&self, node: NodeId) -> Option<(f64, f64)> {
        self.nodes.get(&node).copied()
    }

    pub fn is_sensed(&self, node: NodeId) -> bool {
        self.sensed.contains(&node)
    }

    /// Known but never sensed: the only sub-goal candidates.
    pub fn frontier(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.nodes.keys().copied().filter(|n| !self.sensed.contains(n))
    }

    pub fn summary(&self) -> MapSummary {
        MapSummary {
            nodes: self.nodes.keys().copied().collect(),
            sensed: self.sensed.iter().copied().collect(),
            edges: self.edges.keys().copied().collect(),
        }
    }

    /// Everything in this map that `peer` lacks.
    pub fn delta_for(&self, peer: &PeerKnowledge) -> MapDelta {
        MapDelta {
            nodes: self
                .nodes
                .iter()
                .filter(|(id, _)| !peer.nodes.contains(id))
                .map(|(&id, &(x, y))| NodeInfo { id, x, y })
                .collect(),
            sensed: self.sensed.iter().copied().filter(|n| !peer.sensed.contains(n)).collect(),
            edges: self.edges.values().filter(|e| !peer.edges.contains(&e.key())).cloned().collect(),
        }
    }

    /// The whole map as a delta (the final report).
    pub fn as_delta(&self) -> MapDelta {
        self.delta_for(&PeerKnowledge::default())
    }

    /// The map as a solver graph over global node ids (`0..=max known id`; unknown ids are
    /// isolated nodes). Cached until the map grows.
    pub fn graph(&mut self, n_types: usize) -> &Graph {
        let stale = self.graph_cache.as_ref().is_none_or(|(v, _)| *v != self.version);
        if stale {
            let n_nodes = self.nodes.keys().next_back().map_or(0, |n| n.0 as usize + 1);
            let edges = self
                .edges
                .values()
                .map(|e| tcgre::Edge {
                    u: e.u.0,
                    v: e.v.0,
                    cost: e.cost.clone(),
                    support: e.support.iter().map(|s| s.0).filter(|&s| (s as usize) < n_nodes).collect(),
                    c_hat: if e.support.iter().any(|s| (s.0 as usize) < n_nodes) {
                        e.c_hat.clone()
                    } else {
                        Vec::new()
                    },
                })
                .collect();
            self.graph_cache = Some((self.version, Graph::new(n_nodes, n_types, edges)));
        }
        &self.graph_cache.as_ref().expect("just built").1
    }

    /// Euclidean distance between two known nodes, in fixed point.
    pub fn distance(&self, a: NodeId, b: NodeId) -> Option<Cost> {
        let (pa, pb) = (self.point(a)?, self.point(b)?);
        Some(tcgre::cost_from_f64(((pa.0 - pb.0).powi(2) + (pa.1 - pb.1).powi(2)).sqrt()))
    }
}

/// What a merge did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MergeOutcome {
    pub grew: bool,
    /// Items skipped as malformed.
    pub rejected: u32,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(id: u32, x: f64) -> NodeInfo {
        NodeInfo { id: NodeId(id), x, y: 0.0 }
    }

    fn edge(u: u32, v: u32) -> EdgeInfo {
        EdgeInfo { u: NodeId(u), v: NodeId(v), cost: vec![10], support: vec![], c_hat: vec![] }
    }

    fn delta(nodes: &[u32], sensed: &[u32], edges: &[(u32, u32)]) -> MapDelta {
        MapDelta {
            nodes: nodes.iter().map(|&n| node(n, n as f64)).collect(),
            sensed: sensed.iter().map(|&n| NodeId(n)).collect(),
            edges: edges.iter().map(|&(u, v)| edge(u, v)).collect(),
        }
    }

    #[test]
    fn a_map_only_grows_and_its_version_follows() {
        let mut map = PartialMap::default();
        assert!(map.merge(&delta(&[0, 1], &[0], &[(0, 1)]), 1).grew);
        assert_eq!(map.version(), 1);
        assert!(!map.merge(&delta(&[0, 1], &[0], &[(0, 1)]), 1).grew, "the same items again change nothing");
        assert_eq!(map.version(), 1);
        assert!(map.merge(&delta(&[2], &[1], &[(1, 2)]), 1).grew);
        assert_eq!(map.size(), (3, 2, 2));
        assert_eq!(map.frontier().collect::<Vec<_>>(), vec![NodeId(2)]);
    }

    #[test]
    fn malformed_items_are_skipped_and_counted() {
        let mut map = PartialMap::default();
        let mut bad = delta(&[0, 1], &[5], &[(1, 0)]);
        bad.edges.push(EdgeInfo { u: NodeId(0), v: NodeId(1), cost: vec![1, 2], support: vec![], c_hat: vec![] });
        bad.nodes.push(NodeInfo { id: NodeId(3), x: f64::NAN, y: 0.0 });
        let outcome = map.merge(&bad, 1);
        assert_eq!(outcome.rejected, 4, "unordered edge, wrong cost table, unknown sensed node, NaN coordinate");
        assert_eq!(map.size(), (2, 0, 0));
    }

    #[test]
    fn a_delta_holds_exactly_what_the_peer_lacks() {
        let mut map = PartialMap::default();
        map.merge(&delta(&[0, 1, 2], &[0, 1], &[(0, 1), (1, 2)]), 1);
        let peer = PeerKnowledge::from_summary(&MapSummary {
            nodes: vec![NodeId(0), NodeId(1)],
            sensed: vec![NodeId(0)],
            edges: vec![(NodeId(0), NodeId(1))],
        });
        let missing = map.delta_for(&peer);
        assert_eq!(missing.nodes.iter().map(|n| n.id.0).collect::<Vec<_>>(), vec![2]);
        assert_eq!(missing.sensed, vec![NodeId(1)]);
        assert_eq!(missing.edges.iter().map(|e| (e.u.0, e.v.0)).collect::<Vec<_>>(), vec![(1, 2)]);
        let mut peer = peer;
        peer.absorb(&missing);
        assert!(map.delta_for(&peer).is_empty());
    }

    #[test]
    fn the_solver_graph_uses_global_ids() {
        let mut map = PartialMap::default();
        map.merge(&delta(&[3, 7], &[3], &[(3, 7)]), 1);
        let graph = map.graph(1);
        assert_eq!(graph.n_nodes, 8);
        assert_eq!(graph.neighbours(3), &[(7, 0)]);
        assert!(graph.neighbours(5).is_empty());
    }
}
