//! The TCGRE problem as the solvers see it: a graph with per-type crossing costs, risky edges
//! with support sets and supported costs per (receiver type, supporter type), and robots.
//!
//! Costs are fixed-point integers ([`Cost`], [`COST_SCALE`] units per cost unit) so that every
//! solver, the plan checker and the world's referee add the same numbers in any order and get
//! exactly the same total: no floating-point summation order can reach a result.

use serde::{Deserialize, Serialize};

/// A cost in fixed point: `COST_SCALE` units are one cost unit of the scenario.
pub type Cost = i64;

/// Fixed-point units per cost unit (micro-units).
pub const COST_SCALE: i64 = 1_000_000;

/// Converts a scenario cost (finite, non-negative) to fixed point, rounding to nearest.
pub fn cost_from_f64(value: f64) -> Cost {
    (value * COST_SCALE as f64).round() as Cost
}

/// Converts a fixed-point cost back to scenario units, for reports.
pub fn cost_to_f64(cost: Cost) -> f64 {
    cost as f64 / COST_SCALE as f64
}

/// A node index of the solver's graph (dense, `0..n_nodes`).
pub type Node = u32;

/// One undirected edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    pub u: Node,
    pub v: Node,
    /// Crossing cost alone, one entry per robot type.
    pub cost: Vec<Cost>,
    /// Support nodes; empty means the edge is not risky.
    pub support: Vec<Node>,
    /// Supported cost paid by the receiver, `n_types * n_types` entries indexed
    /// `receiver_type * n_types + supporter_type`. Empty when the edge is not risky.
    pub c_hat: Vec<Cost>,
}

impl Edge {
    pub fn is_risky(&self) -> bool {
        !self.support.is_empty()
    }

    /// The other endpoint.
    pub fn other(&self, node: Node) -> Node {
        if node == self.u {
            self.v
        } else {
            self.u
        }
    }

    /// Supported cost for a receiver of type `receiver_type` helped by `supporter_type`,
    /// or `None` if the edge is not risky.
    pub fn supported_cost(&self, n_types: usize, receiver_type: usize, supporter_type: usize) -> Option<Cost> {
        if self.c_hat.is_empty() {
            None
        } else {
            Some(self.c_hat[receiver_type * n_types + supporter_type])
        }
    }
}

/// A graph with a sorted adjacency list. Node ids are dense; isolated nodes are allowed (an
/// agent's partial map uses global ids and leaves unknown nodes isolated).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Graph {
    pub n_nodes: usize,
    pub n_types: usize,
    pub edges: Vec<Edge>,
    /// For each node, `(neighbour, edge index)` sorted by neighbour then edge index.
    #[serde(skip)]
    adjacency: Vec<Vec<(Node, u32)>>,
    /// Which [`Graph::new`] made this graph (its clones share it): distance caches recognise
    /// their graph by it instead of comparing every edge. Edges are never changed after `new`.
    #[serde(skip)]
    stamp: Stamp,
}

/// A graph's stamp: unique per [`Graph::new`], 0 for a deserialized graph; ignored by `==`.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Stamp(pub(crate) u64);

impl PartialEq for Stamp {
    fn eq(&self, _: &Stamp) -> bool {
        true
    }
}

impl Graph {
    /// Builds a graph. Edges keep their order (edge index = position).
    pub fn new(n_nodes: usize, n_types: usize, edges: Vec<Edge>) -> Graph {
        let mut adjacency = vec![Vec::new(); n_nodes];
        for (edge_idx, edge) in edges.iter().enumerate() {
            adjacency[edge.u as usize].push((edge.v, edge_idx as u32));
            adjacency[edge.v as usize].push((edge.u, edge_idx as u32));
        }
        for list in &mut adjacency {
            list.sort_unstable();
        }
        static STAMPS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        let stamp = Stamp(STAMPS.fetch_add(1, std::sync::atomic::Ordering::Relaxed));
        Graph { n_nodes, n_types, edges, adjacency, stamp }
    }

    /// See the `stamp` field: 0 when unknown.
    pub(crate) fn stamp(&self) -> u64 {
        self.stamp.0
    }

    /// `(neighbour, edge index)` pairs of `node`, sorted.
    pub fn neighbours(&self, node: Node) -> &[(Node, u32)] {
        &self.adjacency[node as usize]
    }

    /// The cheapest edge between `a` and `b` for `robot_type` (lowest index on ties).
    pub fn edge_between(&self, a: Node, b: Node, robot_type: usize) -> Option<u32> {
        self.neighbours(a)
            .iter()
            .filter(|(n, _)| *n == b)
            .min_by_key(|(_, e)| (self.edges[*e as usize].cost[robot_type], *e))
            .map(|(_, e)| *e)
    }
}

/// One robot of a TCGRE problem.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Robot {
    pub robot_type: usize,
    pub start: Node,
    pub goal: Node,
    /// A frozen robot never moves (a finished robot kept as a supporter); its start must be its
    /// goal. It can still support from where it stands.
    pub frozen: bool,
}

/// A full-knowledge TCGRE problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Problem {
    pub graph: Graph,
    pub robots: Vec<Robot>,
}

/// One support in a joint plan: during the transition from `step` to `step + 1`, `receiver`
/// crosses `edge` while `supporter` stays on `support_node`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Support {
    pub step: usize,
    pub receiver: usize,
    pub supporter: usize,
    pub edge: u32,
    pub support_node: Node,
}

/// A joint plan: `paths[r][t]` is robot r's node at time t. All paths have the same length
/// (`n_steps + 1`); `paths[r][0]` is the start. Each transition a robot either stays or moves
/// along one edge (`edges[r][t]`, the edge index used from t to t+1, `None` when staying).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct JointPlan {
    pub paths: Vec<Vec<Node>>,
    pub edges: Vec<Vec<Option<u32>>>,
    pub supports: Vec<Support>,
}

impl JointPlan {
    pub fn n_steps(&self) -> usize {
        self.paths.first().map_or(0, |p| p.len().saturating_sub(1))
    }
}

/// What a solver returns: a plan and the costs it claims for it (the checker must agree).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Solution {
    pub plan: JointPlan,
    pub total_cost: Cost,
    pub robot_costs: Vec<Cost>,
}
