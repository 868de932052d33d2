//! RHOC-A* where its coordination tables do not fit ([`crate::rhoca::RhocaOptions::table_budget`]).
//!
//! RHOC-A*'s pair searches value a coordination from any joint state within the horizon, which
//! takes a distance table toward every crossing's `from` node and support node: on a graph of
//! ten thousand nodes and a thousand robots that is tens of thousands of tables of ten thousand
//! entries. Here each receding step needs one table per robot instead, toward its current node
//! (the graph is undirected, so it holds the robot's distance to every node and its shortest
//! paths out):
//!
//! 1. **Pairing**, exactly as RHOC-A* pairs: every pair's best single coordination from where
//!    the robots stand (the receiver's crossings that can pay from its node, see
//!    `coord::PairCandidates::views`), matched by saving, the previous pairs kept on ties.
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
use crate::coord::{Crossings, LocalCrossing};
use crate::dist::{DistanceCache, DistanceTable, TableId, TableKey, Weights, UNREACHABLE};
use crate::model::{Cost, Node, Problem, Solution, Support};
use std::collections::{BTreeMap, BTreeSet, HashSet};

/// One pair's chosen coordination.
#[derive(Clone, Copy, Debug)]
struct Chosen {
    receiver: usize,
    supporter: usize,
    crossing: LocalCrossing,
}

pub(crate) fn run(
    problem: &Problem,
    cache: &mut DistanceCache,
    goal_ids: &[TableId],
    crossings: &Crossings,
) -> Solution {
    let robots = &problem.robots;
    let n_robots = robots.len();
    let graph = &problem.graph;
    let n_types = graph.n_types;
    let mut positions: Vec<Node> = robots.iter().map(|r| r.start).collect();
    let mut tracks: Vec<Track> = robots.iter().map(|r| Track::new(r.start)).collect();
    let mut robot_costs = vec![0 as Cost; n_robots];
    let mut supports = Vec::new();
    let mut previous_pairs: Vec<(usize, usize)> = Vec::new();
    let mut seen: HashSet<Vec<u32>> = HashSet::new();
    let max_hops = robots.iter().zip(goal_ids).map(|(r, &t)| cache.get(t).hops(r.start) as usize).max().unwrap_or(0);
    let step_cap = 2 * (graph.n_nodes + max_hops) + 8;
    // Every robot can support, a frozen one from its goal: its type counts too.
    let mut supporter_types = vec![false; n_types];
    for robot in robots {
        supporter_types[robot.robot_type] = true;
    }
    // Tables toward the robots' current nodes, kept while some robot stands there.
    let mut here: BTreeMap<(usize, Node), DistanceTable> = BTreeMap::new();

    for step in 0..step_cap {
        if positions.iter().zip(robots).all(|(&p, r)| p == r.goal) {
            break;
        }
        let mut state: Vec<u32> = positions.clone();
        state.extend(previous_pairs.iter().flat_map(|&(a, b)| [a as u32, b as u32]));
        if !seen.insert(state) {
            break;
        }
        let wanted: BTreeSet<(usize, Node)> =
            robots.iter().zip(&positions).filter(|(r, _)| !r.frozen).map(|(r, &p)| (r.robot_type, p)).collect();
        here.retain(|key, _| wanted.contains(key));
        for &(robot_type, node) in &wanted {
            here.entry((robot_type, node)).or_insert_with(|| {
                cache.compute(graph, TableKey { robot_type, target: node, weights: Weights::Alone })
            });
        }
        let goal: Vec<&DistanceTable> = goal_ids.iter().map(|&id| cache.get(id)).collect();
        let at = |robot: usize| here.get(&(robots[robot].robot_type, positions[robot]));
        // Per robot and supporter type: the crossings that can pay from where it stands.
        let views: Vec<Vec<Vec<(Cost, LocalCrossing)>>> = (0..n_robots)
            .map(|robot| {
                let Some(table) = at(robot) else { return vec![Vec::new(); n_types] };
                let alone = goal[robot].cost_or_unreachable(positions[robot]);
                (0..n_types)
                    .map(|t| {
                        if !supporter_types[t] {
                            return Vec::new();
                        }
                        crossings
                            .of(robot, t)
                            .filter_map(|c| {
                                let part = table.cost_or_unreachable(c.from).saturating_add(c.receiver_part);
                                (part < alone).then_some((part, c))
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        let best_directed = |receiver: usize, supporter: usize| -> Option<(Cost, LocalCrossing)> {
            let helper = &robots[supporter];
            let view = &views[receiver][helper.robot_type];
            let mut best: Option<(Cost, LocalCrossing)> = None;
            for &(part, crossing) in view {
                let supporter_part = if helper.frozen {
                    if crossing.support_node != helper.goal {
                        continue;
                    }
                    0
                } else {
                    let Some(table) = at(supporter) else { continue };
                    table
                        .cost_or_unreachable(crossing.support_node)
                        .saturating_add(goal[supporter].cost_or_unreachable(crossing.support_node))
                };
                let value = part.saturating_add(supporter_part);
                if value < UNREACHABLE && best.is_none_or(|(b, _)| value < b) {
                    best = Some((value, crossing));
                }
            }
            best
        };
        let mut weighted = Vec::new();
        let mut chosen: BTreeMap<(usize, usize), Chosen> = BTreeMap::new();
        for a in 0..n_robots {
            for b in a + 1..n_robots {
                if robots[a].frozen && robots[b].frozen {
                    continue;
                }
                let alone =
                    goal[a].cost_or_unreachable(positions[a]).saturating_add(goal[b].cost_or_unreachable(positions[b]));
                let mut best: (Cost, Option<Chosen>) = (alone, None);
                for (receiver, supporter) in [(a, b), (b, a)] {
                    if let Some((value, crossing)) = best_directed(receiver, supporter) {
                        if value < best.0 {
                            best = (value, Some(Chosen { receiver, supporter, crossing }));
                        }
                    }
                }
                if let (value, Some(how)) = best {
                    let saving = alone - value;
                    let kept = Cost::from(previous_pairs.contains(&(a, b)));
                    weighted.push((a, b, saving * (n_robots as Cost + 1) + kept));
                    chosen.insert((a, b), how);
                }
            }
        }
        let pairs = max_weight_matching(n_robots, &weighted);
        let mut moves: Vec<Option<MoveOption>> = vec![None; n_robots];
        let mut decided = vec![false; n_robots];
        let first_hop = |robot: usize, toward: Node| -> Option<MoveOption> {
            let path = at(robot)?.path_from(toward)?;
            let n = path.nodes.len();
            if n < 2 {
                return None;
            }
            let edge = path.edges[n - 2];
            let edge_data = &graph.edges[edge as usize];
            Some(MoveOption {
                edge,
                to: path.nodes[n - 2],
                cost: edge_data.cost[robots[robot].robot_type],
                risky: edge_data.is_risky(),
            })
        };
        for &(a, b) in &pairs {
            let how = chosen[&(a, b)];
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
                    moves[receiver] = first_hop(receiver, crossing.from);
                }
                if !supporter_ready && !robots[supporter].frozen {
                    moves[supporter] = first_hop(supporter, crossing.support_node);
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
        let path = cache.get(goal_ids[robot_idx]).path_from(positions[robot_idx]).expect("the goal stays reachable");
        robot_costs[robot_idx] += path_cost(graph, robots[robot_idx].robot_type, &path);
        tracks[robot_idx].follow(&path);
    }
    let mut plan = assemble(tracks, supports);
    add_incidental_supports(problem, &mut plan, &mut robot_costs);
    Solution { plan, total_cost: robot_costs.iter().sum(), robot_costs }
}
