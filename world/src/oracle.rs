//! The `oracle` reference: the whole graph known, one central TCGRE solve (JSG where it fits,
//! else the better of CES and RHOC-A*), turned into one script of actions per robot that the
//! agents replay through the same world, so its cost is charged by the same referee.

use protocol::{Action, NodeId, RobotId};
use scenarios::Scenario;
use tcgre::{Problem, Solution, SolveError};

/// Joint states JSG may generate for the oracle before it gives way to CES and RHOC-A*.
pub const ORACLE_JSG_LIMIT: usize = tcgre::auto::AUTO_JSG_LIMIT;

/// Which solver produced the oracle plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct OraclePlan {
    pub solver: &'static str,
    pub scripts: Vec<Vec<Action>>,
    pub solution: Solution,
}

/// Solves the scenario centrally with [`tcgre::auto`]: JSG for up to three robots; otherwise
/// (or when it exceeds its state budget) the cheaper of CES and RHOC-A* (ties: CES).
pub fn plan(scenario: &Scenario) -> Result<OraclePlan, SolveError> {
    let problem = scenario.to_problem();
    let found = tcgre::auto::solve(&problem, scenario.params.horizon, ORACLE_JSG_LIMIT)?;
    Ok(to_plan(&problem, found.solver, found.solution))
}

fn to_plan(problem: &Problem, solver: &'static str, solution: Solution) -> OraclePlan {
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
    OraclePlan { solver, scripts, solution }
}
