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

use crate::common::{
    add_incidental_supports, assemble, max_weight_matching, path_cost, support_saving, MoveOption, Track,
};
use crate::coord::{CoordMemo, Crossings, LocalCrossing, Pairing};
use crate::dist::{DistanceCache, DistanceTable, TableId};
use crate::model::{Cost, Node, Problem, Solution, Support};
use std::collections::HashSet;

/// One pair's chosen coordination.
#[derive(Clone, Copy, Debug)]
struct Chosen {
    receiver: usize,
    supporter: usize,
    crossing: LocalCrossing,
}

pub(crate) fn run(
    problem: &Problem,
    cache: &DistanceCache,
    goal_ids: &[TableId],
    crossings: Crossings,
    memo: &mut CoordMemo,
) -> Solution {
    let robots = &problem.robots;
    let n_robots = robots.len();
    let graph = &problem.graph;
    let mut positions: Vec<Node> = robots.iter().map(|r| r.start).collect();
    let mut tracks: Vec<Track> = robots.iter().map(|r| Track::new(r.start)).collect();
    let mut robot_costs = vec![0 as Cost; n_robots];
    let mut supports = Vec::new();
    let mut previous_pairs: Vec<(usize, usize)> = Vec::new();
    let mut seen: HashSet<Vec<u32>> = HashSet::new();
    let max_hops = robots.iter().zip(goal_ids).map(|(r, &t)| cache.get(t).hops(r.start) as usize).max().unwrap_or(0);
    let step_cap = 2 * (graph.n_nodes + max_hops) + 8;
    let goal: Vec<&DistanceTable> = goal_ids.iter().map(|&id| cache.get(id)).collect();
    let pairing = Pairing::new(problem, goal.clone(), crossings);

    for step in 0..step_cap {
        if positions.iter().zip(robots).all(|(&p, r)| p == r.goal) {
            break;
        }
        let mut state: Vec<u32> = positions.clone();
        state.extend(previous_pairs.iter().flat_map(|&(a, b)| [a as u32, b as u32]));
        if !seen.insert(state) {
            break;
        }
        let paying = pairing.paying_pairs(memo, &positions);
        let mut weighted = Vec::with_capacity(paying.len());
        for &(a, b, value, _, _) in &paying {
            let alone =
                goal[a].cost_or_unreachable(positions[a]).saturating_add(goal[b].cost_or_unreachable(positions[b]));
            let saving = alone - value;
            let kept = Cost::from(previous_pairs.binary_search(&(a, b)).is_ok());
            weighted.push((a, b, saving * (n_robots as Cost + 1) + kept));
        }
        // The coordination of a matched pair (`paying` is sorted by pair).
        let chosen = |a: usize, b: usize| -> Chosen {
            let slot = paying.binary_search_by_key(&(a, b), |p| (p.0, p.1)).expect("matched pairs pay");
            let (_, _, _, receiver, index) = paying[slot];
            let supporter = if receiver == a { b } else { a };
            Chosen { receiver, supporter, crossing: pairing.crossing(receiver, index, robots[supporter].robot_type) }
        };
        let pairs = max_weight_matching(n_robots, &weighted);
        let mut moves: Vec<Option<MoveOption>> = vec![None; n_robots];
        let mut decided = vec![false; n_robots];
        // The first step toward `toward` on the shortest path a table toward the robot's node
        // would give (the node is inside its reach: the coordination beats walking alone).
        let first_hop = |memo: &mut CoordMemo, robot: usize, toward: Node| -> Option<MoveOption> {
            let robot_type = robots[robot].robot_type;
            let (to, edge) = pairing.first_hop(memo, robot, positions[robot], toward)?;
            let edge_data = &graph.edges[edge as usize];
            Some(MoveOption { edge, to, cost: edge_data.cost[robot_type], risky: edge_data.is_risky() })
        };
        for &(a, b) in &pairs {
            let how = chosen(a, b);
            let (receiver, supporter, crossing) = (how.receiver, how.supporter, how.crossing);
            decided[receiver] = true;
            decided[supporter] = true;
            let receiver_ready = positions[receiver] == crossing.from;
            let supporter_ready = positions[supporter] == crossing.support_node;
            if receiver_ready && supporter_ready {
                let edge_data = &graph.edges[crossing.edge as usize];
                moves[receiver] = Some(MoveOption {
                    edge: crossing.edge,
                    to: crossing.to,
                    cost: edge_data.cost[robots[receiver].robot_type],
                    risky: true,
                });
            } else {
                if !receiver_ready {
                    moves[receiver] = first_hop(memo, receiver, crossing.from);
                }
                if !supporter_ready && !robots[supporter].frozen {
                    moves[supporter] = first_hop(memo, supporter, crossing.support_node);
                }
            }
        }
        for robot_idx in 0..n_robots {
            if decided[robot_idx] || robots[robot_idx].frozen {
                continue;
            }
            if let Some((to, edge)) = goal[robot_idx].next_hop(positions[robot_idx]) {
                let edge_data = &graph.edges[edge as usize];
                let cost = edge_data.cost[robots[robot_idx].robot_type];
                moves[robot_idx] = Some(MoveOption { edge, to, cost, risky: edge_data.is_risky() });
            }
        }
        // Supports inside pairs, where a receiver crosses a risky edge beside its waiting partner.
        for &(a, b) in &pairs {
            for (receiver, supporter) in [(a, b), (b, a)] {
                let (Some(crossing), None) = (moves[receiver], moves[supporter]) else { continue };
                let saving = support_saving(
                    graph,
                    crossing.edge,
                    robots[receiver].robot_type,
                    robots[supporter].robot_type,
                    positions[supporter],
                );
                if saving > 0 {
                    robot_costs[receiver] -= saving;
                    supports.push(Support {
                        step,
                        receiver,
                        supporter,
                        edge: crossing.edge,
                        support_node: positions[supporter],
                    });
                }
            }
        }
        for robot_idx in 0..n_robots {
            match moves[robot_idx] {
                Some(m) => {
                    tracks[robot_idx].cross(m.edge, m.to);
                    robot_costs[robot_idx] += m.cost;
                    positions[robot_idx] = m.to;
                }
                None => tracks[robot_idx].wait(1),
            }
        }
        previous_pairs = pairs;
    }
    // Whoever is not home yet (step cap or a repeated state) finishes alone.
    for robot_idx in 0..n_robots {
        let path = goal[robot_idx].path_from(positions[robot_idx]).expect("the goal stays reachable");
        robot_costs[robot_idx] += path_cost(graph, robots[robot_idx].robot_type, &path);
        tracks[robot_idx].follow(&path);
    }
    let mut plan = assemble(tracks, supports);
    add_incidental_supports(problem, &mut plan, &mut robot_costs);
    Solution { plan, total_cost: robot_costs.iter().sum(), robot_costs }
}
