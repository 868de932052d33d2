//! The no-coordination baseline: every robot walks its own shortest path alone (frozen robots
//! stay), nobody supports anybody. Its cost is an upper bound on every TCGRE optimum, and its
//! plan is the fallback the heuristic solvers never do worse than.

use crate::common::{assemble, goal_tables, path_cost, Track};
use crate::dist::DistanceCache;
use crate::model::{Cost, Problem, Solution};
use crate::SolveError;

/// The sum of every robot's shortest-path cost alone.
pub fn no_coordination_cost(problem: &Problem) -> Result<Cost, SolveError> {
    no_coordination_cost_with(problem, &mut DistanceCache::new())
}

/// [`no_coordination_cost`] reusing `cache`'s tables.
pub fn no_coordination_cost_with(problem: &Problem, cache: &mut DistanceCache) -> Result<Cost, SolveError> {
    let ids = goal_tables(problem, cache)?;
    Ok(problem.robots.iter().zip(&ids).map(|(robot, &id)| cache.get(id).cost_or_unreachable(robot.start)).sum())
}

/// The no-coordination plan: shortest paths padded with waits at the goals, no supports.
pub fn no_coordination_solution(problem: &Problem) -> Result<Solution, SolveError> {
    no_coordination_solution_with(problem, &mut DistanceCache::new())
}

/// [`no_coordination_solution`] reusing `cache`'s tables.
pub fn no_coordination_solution_with(problem: &Problem, cache: &mut DistanceCache) -> Result<Solution, SolveError> {
    let ids = goal_tables(problem, cache)?;
    let mut tracks = Vec::with_capacity(problem.robots.len());
    let mut robot_costs = Vec::with_capacity(problem.robots.len());
    for (robot, &id) in problem.robots.iter().zip(&ids) {
        let table = cache.get(id);
        let mut track = Track::new(robot.start);
        let path = table.path_from(robot.start).expect("goal_tables checked reachability");
        track.follow(&path);
        let cost = path_cost(&problem.graph, robot.robot_type, &path);
        debug_assert_eq!(Some(cost), table.cost(robot.start));
        tracks.push(track);
        robot_costs.push(cost);
    }
    let plan = assemble(tracks, Vec::new());
    Ok(Solution { plan, total_cost: robot_costs.iter().sum(), robot_costs })
}
