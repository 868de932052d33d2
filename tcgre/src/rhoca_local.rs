//! RHOC-A* where its coordination tables do not fit ([`crate::rhoca::RhocaOptions::table_budget`]).
//!
//! RHOC-A*'s pair searches value a coordination from any joint state within the horizon, which
//! takes distances toward every crossing's `from` node and support node: on a graph of ten
//! thousand nodes and a thousand robots that was tens of thousands of tables of ten thousand
//! entries, and the budget on them still decides which variant runs. Here each receding step
//! needs each robot's distances from its current node only, within the reach where a
//! coordination can pay (`coord::Reach`: the same numbers and shortest paths as a table toward
//! the node, for the nodes that matter):
//!
//! 1. **Pairing**, exactly as RHOC-A* pairs: every pair's best single coordination from where
//!    the robots stand (`coord::Pairing::paying_pairs`), matched by saving, the previous pairs
//!    kept on ties.
//! 2. **One step of the best coordination** instead of the pair's joint search: the receiver
//!    walks toward `from` and crosses once the supporter stands on the support node; the
//!    supporter walks toward it and waits. Robots without a pair step toward their goals.
//! 3. **Recede**, with the same stopping rules, the finish alone, the incidental supports and
//!    the comparison with no coordination as RHOC-A*.
//!
//! It plans what CES would, re-decided at every step; it never does worse than no coordination.

use crate::common::MoveOption;
use crate::coord::{CoordMemo, Crossings, LocalCrossing, Pairing};
use crate::dist::{DistanceCache, DistanceTable, TableId};
use crate::model::{Node, Problem, Solution};
use crate::recede::{PairPlanner, Paying};

pub(crate) fn run(
    problem: &Problem,
    cache: &DistanceCache,
    goal_ids: &[TableId],
    crossings: Crossings,
    memo: &mut CoordMemo,
) -> Solution {
    let robots = &problem.robots;
    let max_hops = robots.iter().zip(goal_ids).map(|(r, &t)| cache.get(t).hops(r.start) as usize).max().unwrap_or(0);
    let step_cap = 2 * (problem.graph.n_nodes + max_hops) + 8;
    let goal: Vec<&DistanceTable> = goal_ids.iter().map(|&id| cache.get(id)).collect();
    let pairing = Pairing::new(problem, goal.clone(), crossings);
    crate::recede::recede(problem, &goal, step_cap, &mut Local { problem, pairing, memo })
}

/// The local variant's pairs follow their best single coordination one step.
struct Local<'a, 'm> {
    problem: &'a Problem,
    pairing: Pairing<'a>,
    memo: &'m mut CoordMemo,
}

impl Local<'_, '_> {
    /// The first step toward `toward` on the shortest path a table toward the robot's node
    /// would give (the node is inside its reach: the coordination beats walking alone).
    fn first_hop(&mut self, robot: usize, at: Node, toward: Node) -> Option<MoveOption> {
        let robot_type = self.problem.robots[robot].robot_type;
        let (to, edge) = self.pairing.first_hop(self.memo, robot, at, toward)?;
        let edge_data = &self.problem.graph.edges[edge as usize];
        Some(MoveOption { edge, to, cost: edge_data.cost[robot_type], risky: edge_data.is_risky() })
    }
}

impl PairPlanner for Local<'_, '_> {
    fn paying_pairs(&mut self, positions: &[Node]) -> Vec<Paying> {
        self.pairing.paying_pairs(self.memo, positions)
    }

    /// The receiver walks toward the crossing's `from` and crosses once the supporter stands
    /// on the support node; the supporter walks toward it and waits. Always planned.
    fn pair_moves(
        &mut self,
        paying: &[Paying],
        a: usize,
        b: usize,
        positions: &[Node],
    ) -> Option<(Option<MoveOption>, Option<MoveOption>)> {
        let robots = &self.problem.robots;
        // The coordination of a matched pair (`paying` is sorted by pair).
        let slot = paying.binary_search_by_key(&(a, b), |p| (p.0, p.1)).expect("matched pairs pay");
        let (_, _, _, receiver, index) = paying[slot];
        let supporter = if receiver == a { b } else { a };
        let crossing: LocalCrossing = self.pairing.crossing(receiver, index, robots[supporter].robot_type);
        let (mut move_receiver, mut move_supporter) = (None, None);
        let receiver_ready = positions[receiver] == crossing.from;
        let supporter_ready = positions[supporter] == crossing.support_node;
        if receiver_ready && supporter_ready {
            let edge_data = &self.problem.graph.edges[crossing.edge as usize];
            move_receiver = Some(MoveOption {
                edge: crossing.edge,
                to: crossing.to,
                cost: edge_data.cost[robots[receiver].robot_type],
                risky: true,
            });
        } else {
            if !receiver_ready {
                move_receiver = self.first_hop(receiver, positions[receiver], crossing.from);
            }
            if !supporter_ready && !robots[supporter].frozen {
                move_supporter = self.first_hop(supporter, positions[supporter], crossing.support_node);
            }
        }
        Some(if receiver == a { (move_receiver, move_supporter) } else { (move_supporter, move_receiver) })
    }
}
