//! The `oracle` reference: the whole graph known, one central TCGRE solve ([`tcgre::auto`]: JSG
//! where it fits, else the better of CES and RHOC-A*, improved on or proven optimal by the exact
//! search), turned into one script of actions per robot that the agents replay through the
//! same world, so its cost is charged by the same referee.

use crate::radio::{components, Neighbourhood};
use crate::report::{BeyondRange, OracleReport};
use protocol::{Action, NodeId, RobotId};
use scenarios::Scenario;
use tcgre::{cost_to_f64, Cost, JointPlan, Problem, Solution, SolveError};

/// Joint states JSG may generate for the oracle before it gives way to CES and RHOC-A*.
pub const ORACLE_JSG_LIMIT: usize = tcgre::auto::AUTO_JSG_LIMIT;
/// States the exact search may store for the oracle (a deterministic budget, not a time).
pub const ORACLE_EXACT_LIMIT: usize = tcgre::auto::AUTO_EXACT_LIMIT;

/// The oracle's plan: which solver produced it, the robots' scripts, and what it is worth.
#[derive(Clone, Debug, PartialEq)]
pub struct OraclePlan {
    pub solver: &'static str,
    pub scripts: Vec<Vec<Action>>,
    pub solution: Solution,
    pub report: OracleReport,
}

/// Solves the scenario centrally with [`tcgre::auto`]. A plan longer than the scenario's step
/// limit would be cut off by the world: then the cheaper of CES and RHOC-A* that fits is used,
/// not proven optimal.
pub fn plan(scenario: &Scenario) -> Result<OraclePlan, SolveError> {
    let problem = scenario.to_problem();
    let limits = tcgre::auto::Limits { jsg_states: ORACLE_JSG_LIMIT, exact_states: ORACLE_EXACT_LIMIT };
    let mut found = tcgre::auto::solve(&problem, scenario.params.horizon, &limits)?;
    let step_limit = scenario.step_limit() as usize;
    if found.solution.plan.n_steps() > step_limit {
        let heuristic =
            [("ces", tcgre::ces::solve(&problem)?), ("rhoca", tcgre::rhoca::solve(&problem, scenario.params.horizon)?)];
        let fitting = heuristic.into_iter().filter(|(_, s)| s.plan.n_steps() <= step_limit);
        if let Some((solver, solution)) = fitting.min_by_key(|(_, s)| s.total_cost) {
            found = tcgre::auto::AutoSolution { solution, solver, optimal: false, ..found };
        }
    }
    let report = OracleReport {
        solver: found.solver.to_string(),
        optimal: found.optimal,
        lower_bound: cost_to_f64(found.lower_bound),
        lower_bound_micro: found.lower_bound,
        beyond_range: beyond_range(scenario, &problem, &found.solution.plan),
    };
    Ok(to_plan(&problem, found.solver, found.solution, report))
}

/// The supports of `plan` whose receiver and supporter are in different communication groups
/// at their step, were every robot a participant ([`OracleReport::beyond_range`]), and what
/// each saved its receiver (its cost alone less its supported cost). `None` without
/// coordinates. Costs O(supports * robots) plus the pairs in range at those steps.
pub fn beyond_range(scenario: &Scenario, problem: &Problem, plan: &JointPlan) -> Option<BeyondRange> {
    let points = scenario.coordinates.as_ref()?;
    let n_robots = problem.robots.len();
    let everyone: Vec<usize> = (0..n_robots).collect();
    let n_types = problem.graph.n_types;
    let mut found = BeyondRange::default();
    let mut group_of = vec![0usize; n_robots];
    let mut grouped_step = None;
    for support in &plan.supports {
        if grouped_step != Some(support.step) {
            let hood = Neighbourhood::of_scenario(scenario, points, &everyone, |r| plan.paths[r][support.step]);
            for (g, members) in components(&everyone, &hood.links()).iter().enumerate() {
                for &m in members {
                    group_of[m] = g;
                }
            }
            grouped_step = Some(support.step);
        }
        if group_of[support.receiver] == group_of[support.supporter] {
            continue;
        }
        let edge = &problem.graph.edges[support.edge as usize];
        let receiver_type = problem.robots[support.receiver].robot_type;
        let supporter_type = problem.robots[support.supporter].robot_type;
        let alone: Cost = edge.cost[receiver_type];
        let supported = edge.supported_cost(n_types, receiver_type, supporter_type).unwrap_or(alone);
        found.supports += 1;
        found.savings_micro += (alone - supported).max(0);
    }
    found.savings = cost_to_f64(found.savings_micro);
    Some(found)
}

fn to_plan(problem: &Problem, solver: &'static str, solution: Solution, report: OracleReport) -> OraclePlan {
    let plan = &solution.plan;
    let n_steps = plan.n_steps();
    let mut scripts: Vec<Vec<Action>> = vec![Vec::with_capacity(n_steps); problem.robots.len()];
    for step in 0..n_steps {
        for (robot_idx, script) in scripts.iter_mut().enumerate() {
            let from = plan.paths[robot_idx][step];
            let to = plan.paths[robot_idx][step + 1];
            let supports = plan
                .supports
                .iter()
                .find(|s| s.step == step && s.supporter == robot_idx)
                .map(|s| RobotId(s.receiver as u32));
            script.push(Action { move_to: (from != to).then_some(NodeId(to)), supports });
        }
    }
    OraclePlan { solver, scripts, solution, report }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenarios::generate::{generate, GeneratorConfig};

    /// What the plan's walked edges would cost, every crossing alone.
    fn alone_cost(problem: &Problem, plan: &JointPlan) -> Cost {
        (0..problem.robots.len())
            .map(|r| {
                let robot_type = problem.robots[r].robot_type;
                plan.edges[r].iter().flatten().map(|&e| problem.graph.edges[e as usize].cost[robot_type]).sum::<Cost>()
            })
            .sum()
    }

    #[test]
    fn supports_beyond_the_range_are_those_no_chain_of_robots_in_range_joins() {
        let mut with_supports = 0;
        for seed in 1..=6 {
            let mut scenario = generate(&GeneratorConfig { seed, ..GeneratorConfig::default() });
            let oracle = plan(&scenario).expect("the oracle plans a generated scenario");
            let problem = scenario.to_problem();
            let plan = &oracle.solution.plan;
            let supports = plan.supports.len() as u32;
            with_supports += usize::from(supports > 0);
            // Everyone within range of everyone: no support is beyond it.
            scenario.params.comm_factor = 10.0;
            assert_eq!(beyond_range(&scenario, &problem, plan), Some(BeyondRange::default()), "seed {seed}");
            // Nobody within range of anybody but robots on one node (none in these plans'
            // supports): every support is beyond it, and together they saved what the plan saves
            // on the crossings alone.
            scenario.params.comm_factor = 1e-9;
            let beyond = beyond_range(&scenario, &problem, plan).expect("coordinates");
            assert_eq!(beyond.supports, supports, "seed {seed}");
            assert_eq!(beyond.savings_micro, alone_cost(&problem, plan) - oracle.solution.total_cost, "seed {seed}");
            assert_eq!(beyond.savings, cost_to_f64(beyond.savings_micro));
            // The report the world carries says the same at the scenario's own range.
            assert!(oracle.report.beyond_range.is_some_and(|b| b.supports <= supports), "seed {seed}");
        }
        assert!(with_supports >= 2, "the oracle's plans should hold supports: {with_supports} of 6");
    }

    #[test]
    fn a_scenario_without_coordinates_has_no_range() {
        let mut scenario = generate(&GeneratorConfig { seed: 1, ..GeneratorConfig::default() });
        let oracle = plan(&scenario).expect("plans");
        scenario.coordinates = None;
        assert_eq!(beyond_range(&scenario, &scenario.to_problem(), &oracle.solution.plan), None);
    }
}
