//! The `oracle` reference: the whole graph known, one central TCGRE solve ([`tcgre::auto`]: JSG
//! where it fits, else the better of CES and RHOC-A*, improved on or proven optimal by the exact
//! search), turned into one script of actions per robot that the agents replay through the
//! same world, so its cost is charged by the same referee.

use crate::report::OracleReport;
use protocol::{Action, NodeId, RobotId};
use scenarios::Scenario;
use tcgre::{cost_to_f64, Problem, Solution, SolveError};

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
    };
    Ok(to_plan(&problem, found.solver, found.solution, report))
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
