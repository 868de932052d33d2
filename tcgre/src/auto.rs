//! The `auto` choice of solver: JSG where it fits (it is optimal); otherwise the cheaper of CES
//! and RHOC-A* (ties: CES), then the exact search over serial plans ([`crate::exact`]) told
//! that cost, which finds a cheaper plan, proves that none exists, or runs out of its budget
//! with a lower bound. The oracle reference and `hpr solve` both use it.

use crate::exact::{self, ExactOptions, Outcome};
use crate::{ces, jsg, rhoca, Cost, DistanceCache, Problem, Solution, SolveError};

/// The most robots JSG is tried for: its joint state space grows as nodes^robots.
pub const AUTO_JSG_MAX_ROBOTS: usize = 3;
/// Joint states JSG may generate before it gives way to CES and RHOC-A*.
pub const AUTO_JSG_LIMIT: usize = 5_000_000;
/// States the exact search may store (about 100 bytes each) before it gives up its proof.
pub const AUTO_EXACT_LIMIT: usize = 2_000_000;

/// The budgets of [`solve`]'s exact searches.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    pub jsg_states: usize,
    pub exact_states: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { jsg_states: AUTO_JSG_LIMIT, exact_states: AUTO_EXACT_LIMIT }
    }
}

/// What [`solve`] found, and how.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AutoSolution {
    pub solution: Solution,
    /// The solver whose plan this is: `jsg`, `exact`, `ces` or `rhoca`.
    pub solver: &'static str,
    /// Whether the cost is the optimum (JSG or the exact search completed).
    pub optimal: bool,
    /// No plan costs less: the cost itself when optimal.
    pub lower_bound: Cost,
    /// Why JSG did not answer, when it did not.
    pub jsg_skipped: Option<String>,
}

/// JSG for up to [`AUTO_JSG_MAX_ROBOTS`] robots within `limits.jsg_states`; otherwise (or past
/// that) the cheaper of CES and RHOC-A* (with `horizon`), improved on or proven optimal by the
/// exact search within `limits.exact_states`.
pub fn solve(problem: &Problem, horizon: usize, limits: &Limits) -> Result<AutoSolution, SolveError> {
    let n = problem.robots.len();
    let jsg_skipped = if n <= AUTO_JSG_MAX_ROBOTS {
        match jsg::solve(problem, &jsg::JsgOptions { max_expansions: limits.jsg_states }) {
            Ok(solution) => return Ok(optimal("jsg", solution)),
            Err(SolveError::TooLarge { limit }) => format!("JSG exceeded its limit of {limit} joint states"),
            Err(other) => return Err(other),
        }
    } else {
        format!("JSG is tried for at most {AUTO_JSG_MAX_ROBOTS} robots, this problem has {n}")
    };
    let ces = ces::solve(problem)?;
    let rhoca = rhoca::solve(problem, horizon)?;
    let (solver, solution) = if rhoca.total_cost < ces.total_cost { ("rhoca", rhoca) } else { ("ces", ces) };
    let mut cache = DistanceCache::new();
    let options = ExactOptions { max_states: limits.exact_states, upper_bound: Some(solution.total_cost) };
    let found = match exact::search(problem, &options, &mut cache)? {
        Outcome::Optimal(better) => optimal("exact", better),
        Outcome::BoundIsOptimal => optimal(solver, solution),
        Outcome::Unfinished { lower_bound } => {
            let lower_bound = lower_bound.max(exact::relaxation_bound(problem, &mut cache)?);
            AutoSolution { solution, solver, optimal: false, lower_bound, jsg_skipped: None }
        }
    };
    Ok(AutoSolution { jsg_skipped: Some(jsg_skipped), ..found })
}

fn optimal(solver: &'static str, solution: Solution) -> AutoSolution {
    AutoSolution { lower_bound: solution.total_cost, solution, solver, optimal: true, jsg_skipped: None }
}
