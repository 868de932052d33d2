//! Single coordinations, shared by CES and RHOC-A*.
//!
//! A coordination is (receiver, supporter, risky edge crossed from `from` to `to`, support node):
//! the receiver walks its shortest path to `from`, crosses while the supporter stands on the
//! support node, then walks its shortest path from `to` to its goal; the supporter walks its
//! shortest path to the support node, waits there for the crossing, then walks to its goal.
//! Waiting is free, so the pair's cost does not depend on who arrives first:
//!
//! `D_r(x_r, from) + c_hat + D_r(to, g_r) + D_s(x_s, node) + D_s(node, g_s)`.
//!
//! [`PairCandidates`] precomputes, for every ordered (receiver, supporter) pair, the
//! goal-dependent part of that sum for every usable (edge, direction, node), so evaluating a
//! pair at arbitrary positions costs two table look-ups per candidate.

use crate::dist::{DistanceCache, DistanceTable, TableId, UNREACHABLE};
use crate::model::{Cost, Node, Problem};

/// One usable coordination for a fixed ordered (receiver, supporter) pair.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate<'a> {
    pub edge: u32,
    pub from: Node,
    pub to: Node,
    pub support_node: Node,
    pub c_hat: Cost,
    /// `c_hat + D_r(to, g_r) + D_s(node, g_s)`.
    constant: Cost,
    /// Receiver's table toward `from`.
    pub receiver_to_from: &'a DistanceTable,
    /// Supporter's table toward the support node; `None` for a frozen supporter, which can only
    /// support from where it stands.
    pub supporter_to_node: Option<&'a DistanceTable>,
}

impl Candidate<'_> {
    /// The pair's remaining cost with this coordination from positions `(x_r, x_s)`.
    #[inline]
    pub fn value(&self, receiver_at: Node, supporter_at: Node) -> Cost {
        let to_from = self.receiver_to_from.cost_or_unreachable(receiver_at);
        let to_node = match self.supporter_to_node {
            Some(table) => table.cost_or_unreachable(supporter_at),
            None => 0,
        };
        to_from.saturating_add(to_node).saturating_add(self.constant)
    }
}

/// The tables coordination needs: per robot type, toward every risky-edge endpoint and support
/// node. They do not depend on starts or goals, so a cache shared across solves on one graph
/// computes them once.
pub(crate) fn ensure_tables(problem: &Problem, cache: &mut DistanceCache) -> Vec<Option<TableId>> {
    let graph = &problem.graph;
    let n_nodes = graph.n_nodes;
    let mut ids = vec![None; graph.n_types * n_nodes];
    let mut interesting = vec![false; n_nodes];
    for edge in graph.edges.iter().filter(|e| e.is_risky() && e.u != e.v) {
        interesting[edge.u as usize] = true;
        interesting[edge.v as usize] = true;
        for &node in &edge.support {
            if (node as usize) < n_nodes {
                interesting[node as usize] = true;
            }
        }
    }
    let mut types: Vec<usize> = problem.robots.iter().map(|r| r.robot_type).collect();
    types.sort_unstable();
    types.dedup();
    for robot_type in types {
        for node in (0..n_nodes).filter(|&n| interesting[n]) {
            ids[robot_type * n_nodes + node] = Some(cache.ensure_alone(graph, robot_type, node as Node));
        }
    }
    ids
}

/// Usable coordinations for every ordered robot pair.
pub(crate) struct PairCandidates<'a> {
    n_robots: usize,
    lists: Vec<Vec<Candidate<'a>>>,
    goal: Vec<&'a DistanceTable>,
}

impl<'a> PairCandidates<'a> {
    /// `node_tables` comes from [`ensure_tables`], `goal` holds each robot's table toward its
    /// goal. Candidates are listed by edge index, then direction (`u` to `v` first), then support
    /// node in the edge's order; only those with `c_hat < c` for the pair's types are kept.
    pub fn new(
        problem: &Problem,
        cache: &'a DistanceCache,
        node_tables: &[Option<TableId>],
        goal: Vec<&'a DistanceTable>,
    ) -> PairCandidates<'a> {
        let graph = &problem.graph;
        let n_nodes = graph.n_nodes;
        let n_robots = problem.robots.len();
        let table = |robot_type: usize, node: Node| -> Option<&'a DistanceTable> {
            node_tables.get(robot_type * n_nodes + node as usize).copied().flatten().map(|id| cache.get(id))
        };
        let mut lists = Vec::with_capacity(n_robots * n_robots);
        for (receiver_idx, receiver) in problem.robots.iter().enumerate() {
            for (supporter_idx, supporter) in problem.robots.iter().enumerate() {
                let mut list = Vec::new();
                if receiver_idx == supporter_idx || receiver.frozen {
                    lists.push(list);
                    continue;
                }
                for (edge_idx, edge) in graph.edges.iter().enumerate() {
                    if !edge.is_risky() || edge.u == edge.v {
                        continue;
                    }
                    let alone = edge.cost[receiver.robot_type];
                    let Some(c_hat) = edge.supported_cost(graph.n_types, receiver.robot_type, supporter.robot_type)
                    else {
                        continue;
                    };
                    if c_hat >= alone {
                        continue;
                    }
                    for (from, to) in [(edge.u, edge.v), (edge.v, edge.u)] {
                        let Some(receiver_to_from) = table(receiver.robot_type, from) else { continue };
                        let after = goal[receiver_idx].cost_or_unreachable(to);
                        for &support_node in &edge.support {
                            let (supporter_to_node, supporter_after) = if supporter.frozen {
                                if support_node != supporter.goal {
                                    continue;
                                }
                                (None, 0)
                            } else {
                                let Some(t) = table(supporter.robot_type, support_node) else { continue };
                                (Some(t), goal[supporter_idx].cost_or_unreachable(support_node))
                            };
                            let constant = c_hat.saturating_add(after).saturating_add(supporter_after);
                            if constant == UNREACHABLE {
                                continue;
                            }
                            list.push(Candidate {
                                edge: edge_idx as u32,
                                from,
                                to,
                                support_node,
                                c_hat,
                                constant,
                                receiver_to_from,
                                supporter_to_node,
                            });
                        }
                    }
                }
                lists.push(list);
            }
        }
        PairCandidates { n_robots, lists, goal }
    }

    /// The robot's table toward its goal.
    pub fn goal(&self, robot: usize) -> &'a DistanceTable {
        self.goal[robot]
    }

    /// The cheapest coordination with `receiver` helped by `supporter` from the given
    /// positions, with its value (first in candidate order on ties).
    pub fn best_directed(
        &self,
        receiver: usize,
        supporter: usize,
        receiver_at: Node,
        supporter_at: Node,
    ) -> Option<(Cost, &Candidate<'a>)> {
        let mut best: Option<(Cost, &Candidate<'a>)> = None;
        for candidate in &self.lists[receiver * self.n_robots + supporter] {
            let value = candidate.value(receiver_at, supporter_at);
            if value < UNREACHABLE && best.is_none_or(|(b, _)| value < b) {
                best = Some((value, candidate));
            }
        }
        best
    }

    /// The pair's cheapest remaining cost with at most one coordination between them:
    /// `(value, Some((receiver, candidate)))`, or `(alone, None)` when no coordination beats both
    /// walking alone. Ties: alone, then `a` receiving, then `b` receiving.
    pub fn best_pair(&self, a: usize, b: usize, a_at: Node, b_at: Node) -> (Cost, Option<(usize, &Candidate<'a>)>) {
        let alone = self.goal[a].cost_or_unreachable(a_at).saturating_add(self.goal[b].cost_or_unreachable(b_at));
        let mut best = (alone, None);
        if let Some((value, candidate)) = self.best_directed(a, b, a_at, b_at) {
            if value < best.0 {
                best = (value, Some((a, candidate)));
            }
        }
        if let Some((value, candidate)) = self.best_directed(b, a, b_at, a_at) {
            if value < best.0 {
                best = (value, Some((b, candidate)));
            }
        }
        best
    }

    /// Just the value of [`PairCandidates::best_pair`].
    #[inline]
    pub fn pair_value(&self, a: usize, b: usize, a_at: Node, b_at: Node) -> Cost {
        self.best_pair(a, b, a_at, b_at).0
    }
}
