//! The registry of TCGRE solvers: one entry per solver (name, one line, whether its answers are
//! proven optimal, and how to call it). `hpr solve --solver`, the `--solver` of runs and sweeps,
//! their help text, the agents' Alg. 2 and the reports all read this list, so adding a solver
//! is its own module plus one line in [`SOLVERS`].

use crate::{ces, exact, jsg, rhoca, DistanceCache, Problem, Solution, SolveError};

/// The numbers a solver may read; each uses those it needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SolverParams {
    /// RHOC-A*'s horizon H.
    pub horizon: usize,
    /// A budget of joint states for searches that can run out of memory (JSG): past it the
    /// solver answers [`SolveError::TooLarge`].
    pub max_states: usize,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams { horizon: 3, max_states: jsg::JsgOptions::default().max_expansions }
    }
}

/// One solver.
pub struct SolverEntry {
    /// The name on the command line, in configs and reports.
    pub name: &'static str,
    /// One line for the help text.
    pub summary: &'static str,
    /// Whether a plan it returns is proven optimal.
    pub optimal: bool,
    /// Solves with distance tables shared across calls.
    pub solve: fn(&Problem, &SolverParams, &mut DistanceCache) -> Result<Solution, SolveError>,
}

impl std::fmt::Debug for SolverEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SolverEntry").field("name", &self.name).finish_non_exhaustive()
    }
}

/// Every solver, in the order the help text lists them.
pub static SOLVERS: &[SolverEntry] = &[
    SolverEntry {
        name: "rhoca",
        summary:
            "receding-horizon optimistic cooperative A*: one joint step at a time, pairs searched jointly to depth H",
        optimal: false,
        solve: |problem, params, cache| rhoca::solve_with(problem, params.horizon, cache),
    },
    SolverEntry {
        name: "ces",
        summary: "coordination exhaustive search: the best single coordination per robot pair, matched exactly",
        optimal: false,
        solve: |problem, _, cache| ces::solve_with(problem, cache),
    },
    SolverEntry {
        name: "jsg",
        summary: "A* over the joint state graph: optimal, exponential in the robots (a budget of joint states)",
        optimal: true,
        solve: |problem, params, cache| {
            jsg::solve_with(problem, &jsg::JsgOptions { max_expansions: params.max_states }, cache)
        },
    },
    SolverEntry {
        name: "exact",
        summary: "A* over serial plans (one robot moves per step, same optimum): optimal for larger teams than JSG, a budget of states",
        optimal: true,
        solve: |problem, params, cache| exact::solve_with(problem, params.max_states, cache),
    },
];

/// The solver of this name.
pub fn find(name: &str) -> Option<&'static SolverEntry> {
    SOLVERS.iter().find(|s| s.name == name)
}

/// The names, comma separated (for error messages).
pub fn names() -> String {
    SOLVERS.iter().map(|s| s.name).collect::<Vec<_>>().join(", ")
}

impl SolverEntry {
    /// Solves `problem` with fresh distance tables.
    pub fn run(&self, problem: &Problem, params: &SolverParams) -> Result<Solution, SolveError> {
        (self.solve)(problem, params, &mut DistanceCache::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        for (i, s) in SOLVERS.iter().enumerate() {
            assert!(SOLVERS[..i].iter().all(|t| t.name != s.name), "{} twice", s.name);
            assert_eq!(find(s.name).unwrap().name, s.name);
        }
        assert!(find("nope").is_none());
    }
}
