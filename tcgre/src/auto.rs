//! The `auto` choice of solver: JSG where it fits (it is optimal), otherwise the cheaper of CES
//! and RHOC-A* (ties: CES), saying which one answered and whether the cost is proven optimal.
//! The oracle reference and `hpr solve` both use it.

use crate::{ces, jsg, rhoca, Problem, Solution, SolveError};

/// The most robots JSG is tried for: its joint state space grows as nodes^robots.
pub const AUTO_JSG_MAX_ROBOTS: usize = 3;
/// Joint states JSG may generate before it gives way to CES and RHOC-A*.
pub const AUTO_JSG_LIMIT: usize = 5_000_000;

/// What [`solve`] found, and how.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AutoSolution {
    pub solution: Solution,
    /// The solver whose plan this is: `jsg`, `ces` or `rhoca`.
    pub solver: &'static str,
    /// Whether the cost is the optimum (JSG completed).
    pub optimal: bool,
    /// Why JSG did not answer, when it did not.
    pub jsg_skipped: Option<String>,
}

/// JSG for up to [`AUTO_JSG_MAX_ROBOTS`] robots within `jsg_limit` joint states; otherwise (or
/// past the limit) both CES and RHOC-A* (with `horizon`), keeping the cheaper.
pub fn solve(problem: &Problem, horizon: usize, jsg_limit: usize) -> Result<AutoSolution, SolveError> {
    let n = problem.robots.len();
    let jsg_skipped = if n <= AUTO_JSG_MAX_ROBOTS {
        match jsg::solve(problem, &jsg::JsgOptions { max_expansions: jsg_limit }) {
            Ok(solution) => return Ok(AutoSolution { solution, solver: "jsg", optimal: true, jsg_skipped: None }),
            Err(SolveError::TooLarge { limit }) => format!("JSG exceeded its limit of {limit} joint states"),
            Err(other) => return Err(other),
        }
    } else {
        format!("JSG is tried for at most {AUTO_JSG_MAX_ROBOTS} robots, this problem has {n}")
    };
    let ces = ces::solve(problem)?;
    let rhoca = rhoca::solve(problem, horizon)?;
    let (solver, solution) = if rhoca.total_cost < ces.total_cost { ("rhoca", rhoca) } else { ("ces", ces) };
    Ok(AutoSolution { solution, solver, optimal: false, jsg_skipped: Some(jsg_skipped) })
}
