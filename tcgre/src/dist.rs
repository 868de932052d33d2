//! Single-robot shortest paths: [`DistanceTable`] holds, for one robot type and one target
//! node, the cost of reaching the target from every node and the next hop of a shortest path;
//! [`DistanceCache`] keeps such tables for one graph so that repeated solves on the same graph
//! (Alg. 2 runs one solve per sub-goal combination) compute each table once.
//!
//! Two edge weightings exist ([`Weights`]): the robot crossing alone, and an *optimistic* one in
//! which a risky edge costs the cheaper of crossing alone and the best supported cost over a set
//! of supporter types. The optimistic table is a lower bound on what the robot can pay in any
//! joint plan whose supporters have those types, so it is an admissible (and consistent) A*
//! heuristic for the joint searches.
//!
//! Tie-break: among shortest paths a table prefers the one with the fewest edges, then at every
//! node the lowest neighbour id, then the lowest edge index. Preferring fewer edges also keeps
//! the next hops acyclic when some edges cost zero.
//!
//! An [`Ellipse`] is the part of a table toward a robot's node that coordination can use: the
//! nodes through which the robot reaches its goal at a detour below a slack, found by an A*
//! guided by its goal table, with the same numbers and shortest paths. The cache also keeps
//! what RHOC-A*'s solves on its graph share (`coord::CoordMemo`), dropped with the tables.
//!
//! Costs are assumed non-negative (Dijkstra's precondition).

use crate::model::{Cost, Edge, Graph, Node};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

/// The cost of an unreachable node in a [`DistanceTable`].
pub const UNREACHABLE: Cost = Cost::MAX;

/// How edges are weighted for one robot type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Weights {
    /// The robot crosses every edge alone: `c[e][type]`.
    Alone,
    /// A risky edge costs `min(c[e][type], min over t in supporter_types of c_hat[e][type][t])`.
    /// `supporter_types` is a bit set (bit t = type t may support). An empty set equals
    /// [`Weights::Alone`].
    Optimistic { supporter_types: u64 },
}

impl Weights {
    /// The optimistic weighting for a team whose possible supporters have the given types.
    pub fn optimistic_for(types: impl IntoIterator<Item = usize>) -> Weights {
        let supporter_types = types.into_iter().fold(0u64, |mask, t| mask | (1u64 << t));
        if supporter_types == 0 {
            Weights::Alone
        } else {
            Weights::Optimistic { supporter_types }
        }
    }
}

/// What one table is computed for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TableKey {
    pub robot_type: usize,
    pub target: Node,
    pub weights: Weights,
}

/// A shortest path as node and edge sequences (`nodes.len() == edges.len() + 1`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Path {
    pub nodes: Vec<Node>,
    pub edges: Vec<u32>,
}

/// Cost-to-target of every node for one [`TableKey`], with a shortest-path tree.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DistanceTable {
    key: TableKey,
    cost: Vec<Cost>,
    hops: Vec<u32>,
    /// Next hop `(node, edge index)` toward the target; `None` at the target and where
    /// unreachable.
    next: Vec<Option<(Node, u32)>>,
}

/// The weight of `edge_idx` for `robot_type` under `weights`.
pub fn edge_weight(graph: &Graph, edge_idx: u32, robot_type: usize, weights: Weights) -> Cost {
    let edge = &graph.edges[edge_idx as usize];
    let alone = edge.cost[robot_type];
    match weights {
        Weights::Alone => alone,
        Weights::Optimistic { supporter_types } => {
            if !edge.is_risky() {
                return alone;
            }
            (0..graph.n_types)
                .filter(|t| supporter_types & (1u64 << t) != 0)
                .filter_map(|t| edge.supported_cost(graph.n_types, robot_type, t))
                .fold(alone, Cost::min)
        }
    }
}

impl DistanceTable {
    /// Runs Dijkstra from `key.target` (the graph is undirected, so distances *to* the target
    /// equal distances from it).
    pub fn compute(graph: &Graph, key: TableKey) -> DistanceTable {
        let weights: Vec<Cost> =
            (0..graph.edges.len() as u32).map(|e| edge_weight(graph, e, key.robot_type, key.weights)).collect();
        DistanceTable::compute_with(graph, key, &weights)
    }

    /// [`DistanceTable::compute`] with the edge weights of `key` given (one per edge).
    pub fn compute_with(graph: &Graph, key: TableKey, weights: &[Cost]) -> DistanceTable {
        let n_nodes = graph.n_nodes;
        let mut cost = vec![UNREACHABLE; n_nodes];
        let mut hops = vec![u32::MAX; n_nodes];
        let mut next = vec![None; n_nodes];
        let target = key.target as usize;
        if target >= n_nodes {
            return DistanceTable { key, cost, hops, next };
        }
        // Queue entries `(cost, hops, node)` packed into one integer, which orders them the same
        // way (costs are non-negative). A node leaves the queue for good with its final label:
        // labels only decrease and each is queued once, so an entry whose label is no longer the
        // node's is stale.
        let pack = |cost: Cost, hops: u32, node: Node| {
            (u128::from(cost as u64) << 64) | (u128::from(hops) << 32) | u128::from(node)
        };
        let mut heap = BinaryHeap::new();
        cost[target] = 0;
        hops[target] = 0;
        heap.push(Reverse(pack(0, 0, key.target)));
        while let Some(Reverse(entry)) = heap.pop() {
            let (node_cost, node_hops, node) = ((entry >> 64) as u64 as Cost, (entry >> 32) as u32, entry as u32);
            if (node_cost, node_hops) != (cost[node as usize], hops[node as usize]) {
                continue;
            }
            for &(neighbour, edge_idx) in graph.neighbours(node) {
                if neighbour == node {
                    continue;
                }
                let candidate = (node_cost + weights[edge_idx as usize], node_hops + 1);
                let slot = neighbour as usize;
                if candidate < (cost[slot], hops[slot]) {
                    debug_assert!(candidate.0 >= 0, "costs are non-negative");
                    cost[slot] = candidate.0;
                    hops[slot] = candidate.1;
                    heap.push(Reverse(pack(candidate.0, candidate.1, neighbour)));
                }
            }
        }
        // Next hops are chosen after the search so that the tie-break is the documented one
        // (lowest neighbour, then lowest edge) rather than whatever relaxation came first.
        for node in 0..n_nodes {
            if node == target || cost[node] == UNREACHABLE {
                continue;
            }
            next[node] = graph.neighbours(node as Node).iter().copied().find(|&(neighbour, edge_idx)| {
                let slot = neighbour as usize;
                neighbour as usize != node
                    && cost[slot] != UNREACHABLE
                    && cost[slot] + weights[edge_idx as usize] == cost[node]
                    && hops[slot] + 1 == hops[node]
            });
        }
        DistanceTable { key, cost, hops, next }
    }

    pub fn key(&self) -> TableKey {
        self.key
    }

    pub fn target(&self) -> Node {
        self.key.target
    }

    /// Cost from `node` to the target, `None` if unreachable.
    pub fn cost(&self, node: Node) -> Option<Cost> {
        let cost = self.cost_or_unreachable(node);
        (cost != UNREACHABLE).then_some(cost)
    }

    /// Cost from `node` to the target, [`UNREACHABLE`] if there is no path.
    #[inline]
    pub fn cost_or_unreachable(&self, node: Node) -> Cost {
        self.cost.get(node as usize).copied().unwrap_or(UNREACHABLE)
    }

    /// Edges on the table's shortest path from `node` (`u32::MAX` if unreachable).
    #[inline]
    pub fn hops(&self, node: Node) -> u32 {
        self.hops.get(node as usize).copied().unwrap_or(u32::MAX)
    }

    /// The first step `(next node, edge index)` of the shortest path from `node`; `None` at
    /// the target or when unreachable.
    #[inline]
    pub fn next_hop(&self, node: Node) -> Option<(Node, u32)> {
        self.next.get(node as usize).copied().flatten()
    }

    /// The shortest path from `node` to the target, `None` if unreachable.
    pub fn path_from(&self, node: Node) -> Option<Path> {
        self.cost(node)?;
        let mut path = Path { nodes: vec![node], edges: Vec::new() };
        let mut current = node;
        while let Some((next, edge_idx)) = self.next_hop(current) {
            path.nodes.push(next);
            path.edges.push(edge_idx);
            current = next;
        }
        Some(path)
    }
}

/// The part of a robot's distances from `source` that coordination can use: every node through
/// which it can go from `source` to its goal at a detour below `slack`, that is with
/// `D(source, n) + G(n) < G(source) + slack` (`G` its cost to the goal crossing alone), with
/// `D(source, n)` and the fewest edges of such a shortest path, exactly as a [`DistanceTable`]
/// toward `source` holds them. An A* from `source` guided by `G` (consistent, so every node it
/// settles below the bound has its final label) visits only these nodes and their neighbours,
/// a few percent of a road-like map, where a table toward `source` visits the whole graph.
///
/// Every node on a shortest path from `source` to a node inside is inside too (its detour is no
/// larger), so the shortest paths a table toward `source` gives from a node inside are read
/// here as well ([`Ellipse::first_hop_toward`]).
#[derive(Clone, Debug)]
pub(crate) struct Ellipse {
    source: Node,
    /// `(node, D(source, node), fewest edges)`, sorted by node.
    nodes: Vec<(Node, Cost, u32)>,
}

impl Ellipse {
    /// The nodes within `slack` for a robot of `robot_type` at `source` whose table toward its
    /// goal is `goal`. Empty when `source` cannot reach the goal.
    pub(crate) fn compute(
        graph: &Graph,
        robot_type: usize,
        goal: &DistanceTable,
        source: Node,
        slack: Cost,
    ) -> Ellipse {
        let home = goal.cost_or_unreachable(source);
        if home == UNREACHABLE || source as usize >= graph.n_nodes {
            return Ellipse { source, nodes: Vec::new() };
        }
        let bound = home.saturating_add(slack);
        // Labels (cost, edges) are compared lexicographically; the heuristic (G, 0) is consistent
        // for them, so a node's label is final when it leaves the queue.
        let mut labels: std::collections::HashMap<Node, (Cost, u32, bool), NodeHasher> =
            std::collections::HashMap::default();
        let pack = |estimate: Cost, edges: u32, node: Node| {
            (u128::from(estimate as u64) << 64) | (u128::from(edges) << 32) | u128::from(node)
        };
        let mut heap = BinaryHeap::new();
        labels.insert(source, (0, 0, false));
        heap.push(Reverse(pack(home, 0, source)));
        let mut nodes = Vec::new();
        while let Some(Reverse(entry)) = heap.pop() {
            let (estimate, edges, node) = ((entry >> 64) as u64 as Cost, (entry >> 32) as u32, entry as u32);
            if estimate >= bound {
                break;
            }
            let label = labels.get_mut(&node).expect("queued nodes are labelled");
            if label.2 {
                continue;
            }
            label.2 = true;
            let (cost, _, _) = *label;
            nodes.push((node, cost, edges));
            for &(neighbour, edge_idx) in graph.neighbours(node) {
                if neighbour == node {
                    continue;
                }
                let to_goal = goal.cost_or_unreachable(neighbour);
                if to_goal == UNREACHABLE {
                    continue;
                }
                let candidate = (cost + graph.edges[edge_idx as usize].cost[robot_type], edges + 1);
                let slot = labels.entry(neighbour).or_insert((UNREACHABLE, u32::MAX, false));
                if !slot.2 && candidate < (slot.0, slot.1) {
                    *slot = (candidate.0, candidate.1, false);
                    heap.push(Reverse(pack(candidate.0.saturating_add(to_goal), candidate.1, neighbour)));
                }
            }
        }
        nodes.sort_unstable();
        Ellipse { source, nodes }
    }

    /// `D(source, node)` if `node` is inside.
    #[inline]
    pub(crate) fn cost(&self, node: Node) -> Option<Cost> {
        self.label(node).map(|(cost, _)| cost)
    }

    #[inline]
    fn label(&self, node: Node) -> Option<(Cost, u32)> {
        self.nodes.binary_search_by_key(&node, |&(n, _, _)| n).ok().map(|i| (self.nodes[i].1, self.nodes[i].2))
    }

    /// How many nodes are inside.
    pub(crate) fn len(&self) -> usize {
        self.nodes.len()
    }

    /// The nodes inside with their cost from the source, by node.
    pub(crate) fn nodes(&self) -> impl Iterator<Item = (Node, Cost)> + '_ {
        self.nodes.iter().map(|&(node, cost, _)| (node, cost))
    }

    /// The first step `(node, edge)` out of the source on the shortest path from the source to
    /// `target` (inside) that a [`DistanceTable`] toward the source gives, read backwards: the
    /// table's next hops from `target` (lowest neighbour, then lowest edge, among those on a
    /// fewest-edge shortest path) up to the source. `None` at the source or outside.
    pub(crate) fn first_hop_toward(&self, graph: &Graph, robot_type: usize, target: Node) -> Option<(Node, u32)> {
        let (mut cost, mut edges) = self.label(target)?;
        let mut node = target;
        while node != self.source {
            let (next, edge_idx, label) = graph.neighbours(node).iter().find_map(|&(neighbour, edge_idx)| {
                if neighbour == node {
                    return None;
                }
                let label = self.label(neighbour)?;
                let weight = graph.edges[edge_idx as usize].cost[robot_type];
                (label.0 + weight == cost && label.1 + 1 == edges).then_some((neighbour, edge_idx, label))
            })?;
            if next == self.source {
                return Some((node, edge_idx));
            }
            node = next;
            (cost, edges) = label;
        }
        None
    }
}

/// Hashes node ids for maps that are only probed, never iterated.
type NodeHasher = std::hash::BuildHasherDefault<crate::coord::MixHasher>;

/// Identifies a table inside a [`DistanceCache`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct TableId(usize);

/// Distance tables for one graph, computed on demand and kept.
///
/// The cache keeps a copy of the graph it was filled for; [`DistanceCache::bind`] (every
/// solver's `solve_with` calls it) compares it with the solve's graph and clears the tables when
/// they differ, so handing a cache to a solve on another graph is safe, only slower. (An exact
/// comparison costs about what hashing the graph would, and cannot collide.) The graph that was
/// bound last, or a clone of it, is recognised by its stamp without the comparison.
#[derive(Clone, Debug, Default)]
pub struct DistanceCache {
    bound: Option<(usize, usize, Vec<Edge>)>,
    /// The stamp of the graph last bound (0: none).
    bound_stamp: u64,
    index: BTreeMap<TableKey, TableId>,
    tables: Vec<DistanceTable>,
    /// Edge weights per (robot type, weighting), shared by the tables that use them.
    weights: BTreeMap<(usize, Weights), Vec<Cost>>,
    /// What RHOC-A*'s solves on this graph share (`coord::CoordMemo`).
    pub(crate) memo: crate::coord::CoordMemo,
}

impl DistanceCache {
    pub fn new() -> DistanceCache {
        DistanceCache::default()
    }

    /// Prepares the cache for `graph`, dropping every table if it was filled for another graph.
    pub fn bind(&mut self, graph: &Graph) {
        // The graph's stamp vouches for its edges; comparing them all made every solve of Alg. 2
        // cost O(edges) before it began.
        if graph.stamp() != 0 && self.bound_stamp == graph.stamp() {
            return;
        }
        let same = self.bound.as_ref().is_some_and(|(n_nodes, n_types, edges)| {
            *n_nodes == graph.n_nodes && *n_types == graph.n_types && *edges == graph.edges
        });
        if !same {
            self.clear();
            self.bound = Some((graph.n_nodes, graph.n_types, graph.edges.clone()));
        }
        self.bound_stamp = graph.stamp();
    }

    pub fn clear(&mut self) {
        self.bound = None;
        self.bound_stamp = 0;
        self.index.clear();
        self.tables.clear();
        self.weights.clear();
        self.memo.clear();
    }

    /// Number of tables held.
    pub fn len(&self) -> usize {
        self.tables.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tables.is_empty()
    }

    /// The table for `key` on `graph`, computed if missing. The caller must have called
    /// [`DistanceCache::bind`] with this graph.
    pub fn ensure(&mut self, graph: &Graph, key: TableKey) -> TableId {
        debug_assert!(self.bound.is_some(), "DistanceCache::ensure before bind");
        if let Some(&id) = self.index.get(&key) {
            return id;
        }
        let id = TableId(self.tables.len());
        let weights = self.weights.entry((key.robot_type, key.weights)).or_insert_with(|| {
            (0..graph.edges.len() as u32).map(|e| edge_weight(graph, e, key.robot_type, key.weights)).collect()
        });
        self.tables.push(DistanceTable::compute_with(graph, key, weights));
        self.index.insert(key, id);
        id
    }

    /// A table for `key` on `graph`, computed with the cache's edge weights but not kept.
    pub fn compute(&mut self, graph: &Graph, key: TableKey) -> DistanceTable {
        debug_assert!(self.bound.is_some(), "DistanceCache::compute before bind");
        let weights = self.weights.entry((key.robot_type, key.weights)).or_insert_with(|| {
            (0..graph.edges.len() as u32).map(|e| edge_weight(graph, e, key.robot_type, key.weights)).collect()
        });
        DistanceTable::compute_with(graph, key, weights)
    }

    /// Shorthand for [`DistanceCache::ensure`] with [`Weights::Alone`].
    pub fn ensure_alone(&mut self, graph: &Graph, robot_type: usize, target: Node) -> TableId {
        self.ensure(graph, TableKey { robot_type, target, weights: Weights::Alone })
    }

    pub fn get(&self, id: TableId) -> &DistanceTable {
        &self.tables[id.0]
    }

    /// The table crossing alone for `robot_type` toward `target`, if it was computed.
    pub fn find_alone(&self, robot_type: usize, target: Node) -> Option<&DistanceTable> {
        let key = TableKey { robot_type, target, weights: Weights::Alone };
        self.index.get(&key).map(|id| &self.tables[id.0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn edge(u: Node, v: Node, cost: Cost, support: Vec<Node>, c_hat: Cost) -> Edge {
        let risky = !support.is_empty();
        Edge { u, v, cost: vec![cost], support, c_hat: if risky { vec![c_hat] } else { vec![] } }
    }

    #[test]
    fn shortest_paths_and_ties() {
        // 0-1-3 and 0-2-3 both cost 2; the tie goes to the lower neighbour id (1).
        let graph = Graph::new(
            5,
            1,
            vec![
                edge(0, 1, 1, vec![], 0),
                edge(1, 3, 1, vec![], 0),
                edge(0, 2, 1, vec![], 0),
                edge(2, 3, 1, vec![], 0),
            ],
        );
        let table = DistanceTable::compute(&graph, TableKey { robot_type: 0, target: 3, weights: Weights::Alone });
        assert_eq!(table.cost(0), Some(2));
        assert_eq!(table.cost(4), None);
        assert_eq!(table.hops(0), 2);
        let path = table.path_from(0).unwrap();
        assert_eq!(path.nodes, vec![0, 1, 3]);
        assert_eq!(path.edges, vec![0, 1]);
        assert_eq!(table.path_from(3).unwrap().nodes, vec![3]);
    }

    #[test]
    fn zero_cost_edges_do_not_cycle() {
        let graph =
            Graph::new(3, 1, vec![edge(0, 1, 0, vec![], 0), edge(1, 2, 0, vec![], 0), edge(0, 2, 0, vec![], 0)]);
        let table = DistanceTable::compute(&graph, TableKey { robot_type: 0, target: 2, weights: Weights::Alone });
        assert_eq!(table.path_from(0).unwrap().nodes, vec![0, 2]);
        assert_eq!(table.path_from(1).unwrap().nodes, vec![1, 2]);
    }

    #[test]
    fn optimistic_weights_use_c_hat() {
        let graph = Graph::new(2, 1, vec![edge(0, 1, 10, vec![0], 4)]);
        let alone = DistanceTable::compute(&graph, TableKey { robot_type: 0, target: 1, weights: Weights::Alone });
        let optimistic = DistanceTable::compute(
            &graph,
            TableKey { robot_type: 0, target: 1, weights: Weights::optimistic_for([0]) },
        );
        assert_eq!(alone.cost(0), Some(10));
        assert_eq!(optimistic.cost(0), Some(4));
        assert_eq!(Weights::optimistic_for([]), Weights::Alone);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 100, .. Default::default() })]

        /// An ellipse holds exactly the nodes within its slack, with the labels and the shortest
        /// paths of a table toward its source.
        #[test]
        fn ellipses_are_the_tables_within_their_slack(seed in proptest::prelude::any::<u64>()) {
            let problem = crate::coord::tests::instance(seed);
            let graph = &problem.graph;
            for robot_type in 0..graph.n_types {
                for goal in 0..graph.n_nodes as Node {
                    let to_goal = DistanceTable::compute(graph, TableKey { robot_type, target: goal, weights: Weights::Alone });
                    for source in 0..graph.n_nodes as Node {
                        let from = DistanceTable::compute(graph, TableKey { robot_type, target: source, weights: Weights::Alone });
                        for slack in [0, 1, 7, 25, UNREACHABLE / 4] {
                            let ellipse = Ellipse::compute(graph, robot_type, &to_goal, source, slack);
                            let home = to_goal.cost_or_unreachable(source);
                            let expected: Vec<(Node, Cost)> = (0..graph.n_nodes as Node)
                                .filter(|&n| {
                                    home != UNREACHABLE
                                        && to_goal.cost(n).is_some()
                                        && from.cost_or_unreachable(n) + to_goal.cost_or_unreachable(n) < home.saturating_add(slack)
                                })
                                .map(|n| (n, from.cost_or_unreachable(n)))
                                .collect();
                            proptest::prop_assert_eq!(ellipse.nodes().collect::<Vec<_>>(), expected.clone());
                            for (n, _) in expected {
                                proptest::prop_assert_eq!(ellipse.label(n), Some((from.cost_or_unreachable(n), from.hops(n))));
                                let path = from.path_from(n).unwrap();
                                let k = path.nodes.len();
                                let hop = (k >= 2).then(|| (path.nodes[k - 2], path.edges[k - 2]));
                                proptest::prop_assert_eq!(ellipse.first_hop_toward(graph, robot_type, n), hop);
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn cache_reuses_and_rebinds() {
        let graph = Graph::new(2, 1, vec![edge(0, 1, 10, vec![], 0)]);
        let mut cache = DistanceCache::new();
        cache.bind(&graph);
        let a = cache.ensure_alone(&graph, 0, 1);
        let b = cache.ensure_alone(&graph, 0, 1);
        assert_eq!(a, b);
        assert_eq!(cache.len(), 1);
        cache.bind(&graph);
        assert_eq!(cache.len(), 1);
        let other = Graph::new(2, 1, vec![edge(0, 1, 7, vec![], 0)]);
        cache.bind(&other);
        assert!(cache.is_empty());
        let id = cache.ensure_alone(&other, 0, 1);
        assert_eq!(cache.get(id).cost(0), Some(7));
    }
}
