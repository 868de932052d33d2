//! CES, coordination exhaustive search: every robot on its shortest path, plus the best set of
//! single coordinations with each robot in at most one.
//!
//! For every unordered robot pair the search tries every coordination (module `coord`):
//! either robot as receiver, every risky edge in both directions, every support node, keeping
//! the one with the largest saving over both walking alone. The pairs with positive savings
//! form a weighted graph on the robots; an exact maximum-weight matching picks the set of
//! coordinations (greedy above 14 robots involved). Since each robot takes part in at most one
//! coordination, the result is optimal among plans where that holds, in particular whenever no
//! robot can profit from more than one.
//!
//! Finally the plan takes every support its moves allow anyway (a robot waiting on a support
//! node while another crosses; see `common::add_incidental_supports`), which never changes a path.
//!
//! Timing: in a coordination the receiver walks to the edge's near end and the supporter to the
//! support node; whoever arrives first waits (free), the receiver crosses at step
//! `T = max(arrival times)` while the supporter stays, then both walk their shortest paths home.
//!
//! Tie-break: candidates in edge, direction, support-node order (first best wins); pair roles
//! as in `coord::PairCandidates::best_pair`; matching as in the shared matcher.

use crate::common::{add_incidental_supports, assemble, goal_tables, max_weight_matching, path_cost, Track};
use crate::coord::{Candidate, Crossings, PairCandidates};
use crate::dist::{DistanceCache, Path};
use crate::model::{Cost, Problem, Solution, Support};
use crate::SolveError;

/// Solves `problem` with CES.
pub fn solve(problem: &Problem) -> Result<Solution, SolveError> {
    solve_with(problem, &mut DistanceCache::new())
}

/// [`solve`] reusing `cache`'s distance tables.
pub fn solve_with(problem: &Problem, cache: &mut DistanceCache) -> Result<Solution, SolveError> {
    let goal_ids = goal_tables(problem, cache)?;
    let crossings = Crossings::find(problem, cache, &goal_ids);
    for (robot_type, node) in crossings.tables(problem) {
        cache.ensure_alone(&problem.graph, robot_type, node);
    }
    let cache: &DistanceCache = cache;
    let goal = goal_ids.iter().map(|&id| cache.get(id)).collect();
    let candidates = PairCandidates::new(problem, cache, crossings, goal);
    let robots = &problem.robots;
    let n_robots = robots.len();

    // Per robot pair with a positive saving: (a, b, saving) and (receiver, supporter, how).
    let mut weighted = Vec::new();
    let mut chosen: Vec<(usize, usize, Candidate)> = Vec::new();
    let starts: Vec<_> = robots.iter().map(|r| r.start).collect();
    let views = candidates.views(&starts);
    for a in 0..n_robots {
        for b in a + 1..n_robots {
            let (value, best) = candidates.best_pair_in(&views, a, b, robots[a].start, robots[b].start);
            if let Some((receiver, candidate)) = best {
                let alone = candidates.goal(a).cost_or_unreachable(robots[a].start)
                    + candidates.goal(b).cost_or_unreachable(robots[b].start);
                let supporter = if receiver == a { b } else { a };
                weighted.push((a, b, alone - value));
                chosen.push((receiver, supporter, candidate));
            }
        }
    }
    let matching = max_weight_matching(n_robots, &weighted);

    let mut tracks: Vec<Track> = robots.iter().map(|r| Track::new(r.start)).collect();
    let mut robot_costs = vec![0 as Cost; n_robots];
    let mut in_coordination = vec![false; n_robots];
    let mut supports = Vec::new();
    for (a, b) in matching {
        let slot = weighted.iter().position(|&(x, y, _)| (x, y) == (a, b)).expect("matched pairs are weighted");
        let (receiver, supporter, candidate) = chosen[slot];
        in_coordination[receiver] = true;
        in_coordination[supporter] = true;
        let support =
            build_coordination(problem, &candidates, receiver, supporter, &candidate, &mut tracks, &mut robot_costs);
        supports.push(support);
    }
    for (robot_idx, robot) in robots.iter().enumerate() {
        if in_coordination[robot_idx] {
            continue;
        }
        let path = candidates.goal(robot_idx).path_from(robot.start).expect("goal_tables checked reachability");
        robot_costs[robot_idx] = path_cost(&problem.graph, robot.robot_type, &path);
        tracks[robot_idx].follow(&path);
    }
    let mut plan = assemble(tracks, supports);
    add_incidental_supports(problem, &mut plan, &mut robot_costs);
    Ok(Solution { plan, total_cost: robot_costs.iter().sum(), robot_costs })
}

/// Writes the tracks of one coordination from the robots' starts and returns its support.
fn build_coordination(
    problem: &Problem,
    candidates: &PairCandidates,
    receiver: usize,
    supporter: usize,
    candidate: &Candidate,
    tracks: &mut [Track],
    robot_costs: &mut [Cost],
) -> Support {
    let graph = &problem.graph;
    let receiver_robot = &problem.robots[receiver];
    let supporter_robot = &problem.robots[supporter];
    let to_edge = candidate.receiver_to_from.path_from(receiver_robot.start).expect("candidate is reachable");
    let to_node = match candidate.supporter_to_node {
        Some(table) => table.path_from(supporter_robot.start).expect("candidate is reachable"),
        None => Path { nodes: vec![supporter_robot.start], edges: Vec::new() },
    };
    let receiver_home = candidates.goal(receiver).path_from(candidate.to).expect("candidate is reachable");
    let supporter_home = candidates.goal(supporter).path_from(candidate.support_node).expect("candidate is reachable");
    debug_assert_eq!(to_edge.nodes.last(), Some(&candidate.from));
    let crossing_step = to_edge.edges.len().max(to_node.edges.len());

    let track = &mut tracks[receiver];
    track.follow(&to_edge);
    track.wait(crossing_step - to_edge.edges.len());
    track.cross(candidate.edge, candidate.to);
    track.follow(&receiver_home);
    robot_costs[receiver] = path_cost(graph, receiver_robot.robot_type, &to_edge)
        + candidate.c_hat
        + path_cost(graph, receiver_robot.robot_type, &receiver_home);

    let track = &mut tracks[supporter];
    track.follow(&to_node);
    track.wait(crossing_step - to_node.edges.len() + 1);
    track.follow(&supporter_home);
    robot_costs[supporter] = path_cost(graph, supporter_robot.robot_type, &to_node)
        + path_cost(graph, supporter_robot.robot_type, &supporter_home);

    Support { step: crossing_step, receiver, supporter, edge: candidate.edge, support_node: candidate.support_node }
}
