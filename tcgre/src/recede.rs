//! The receding loop RHOC-A* and its local variant share ([`recede`]): at every step the
//! robots are paired by what a coordination can save from where they stand (the previous
//! pairs kept on ties), each matched pair is planned by the variant's [`PairPlanner`], the
//! other robots step toward their goals, supports inside pairs are charged where the pair
//! planned them, and the loop stops at home, on a repeated state (positions and pairs) or at
//! the step cap; whoever is not home then finishes alone, and the moves already allowed add
//! their incidental supports.

use crate::common::{
    add_incidental_supports, assemble, max_weight_matching, path_cost, support_saving, MoveOption, Track,
};
use crate::dist::DistanceTable;
use crate::model::{Cost, Node, Problem, Solution, Support};
use std::collections::HashSet;

/// A pair that can pay, as [`crate::coord::Pairing::paying_pairs`] lists them: the two robots
/// (`a < b`), the pair's value (its cheapest remaining cost with one coordination), the
/// receiver and its crossing's index.
pub(crate) type Paying = (usize, usize, Cost, usize, u32);

/// What a variant of RHOC-A* decides in a receding step.
pub(crate) trait PairPlanner {
    /// The pairs that can pay from `positions`, sorted by pair.
    fn paying_pairs(&mut self, positions: &[Node]) -> Vec<Paying>;

    /// The moves of matched pair `(a, b)` this step (`None` for a robot: it stays), or `None`
    /// if the pair is not planned and both walk toward their goals.
    fn pair_moves(
        &mut self,
        paying: &[Paying],
        a: usize,
        b: usize,
        positions: &[Node],
    ) -> Option<(Option<MoveOption>, Option<MoveOption>)>;
}

/// The receding loop over `goal`, every robot's table toward its goal, for at most `step_cap`
/// steps.
pub(crate) fn recede(
    problem: &Problem,
    goal: &[&DistanceTable],
    step_cap: usize,
    planner: &mut impl PairPlanner,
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

    for step in 0..step_cap {
        if positions.iter().zip(robots).all(|(&p, r)| p == r.goal) {
            break;
        }
        let mut state: Vec<u32> = positions.clone();
        state.extend(previous_pairs.iter().flat_map(|&(a, b)| [a as u32, b as u32]));
        if !seen.insert(state) {
            break;
        }
        let paying = planner.paying_pairs(&positions);
        let mut weighted = Vec::with_capacity(paying.len());
        for &(a, b, value, _, _) in &paying {
            let alone =
                goal[a].cost_or_unreachable(positions[a]).saturating_add(goal[b].cost_or_unreachable(positions[b]));
            // Scaled so that the bonus for an existing pair only breaks exact ties.
            let kept = Cost::from(previous_pairs.binary_search(&(a, b)).is_ok());
            weighted.push((a, b, (alone - value) * (n_robots as Cost + 1) + kept));
        }
        let pairs = max_weight_matching(n_robots, &weighted);
        let mut moves: Vec<Option<MoveOption>> = vec![None; n_robots];
        let mut decided = vec![false; n_robots];
        let mut planned_pairs = Vec::new();
        for &(a, b) in &pairs {
            if let Some((move_a, move_b)) = planner.pair_moves(&paying, a, b, &positions) {
                moves[a] = move_a;
                moves[b] = move_b;
                decided[a] = true;
                decided[b] = true;
                planned_pairs.push((a, b));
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
        // Supports inside pairs, where a receiver crosses a risky edge beside its waiting
        // partner (exactly where the pair's plan counted them).
        for &(a, b) in &planned_pairs {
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
        previous_pairs = planned_pairs;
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
