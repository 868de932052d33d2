//! Full-knowledge TCGRE: the problem model ([`model`]), the cost rules and plan checker
//! ([`check`]), and the solvers: exact joint-state-graph search ([`jsg`]), exact search over
//! serial plans for larger teams ([`exact`]), coordination
//! exhaustive search ([`ces`]), receding-horizon optimistic cooperative A* ([`rhoca`]) and the
//! no-coordination baseline ([`nocoord`]); [`solvers`] is the registry every caller reads.
//!
//! **Invariant:** this crate never does I/O and never reads a clock; every search breaks ties
//! explicitly, so the same problem always gives the same plan.

pub mod auto;
pub mod ces;
pub mod check;
mod common;
mod coord;
pub mod dist;
pub mod exact;
pub mod jsg;
pub mod model;
pub mod nocoord;
mod recede;
pub mod rhoca;
mod rhoca_local;
pub mod solvers;
pub mod splitmix;

pub use check::{charge_step, check_plan, CheckedCost, PlanError, StepCharge, SupportClaim};
pub use dist::DistanceCache;
pub use model::{
    cost_from_f64, cost_to_f64, Cost, Edge, Graph, JointPlan, Node, Problem, Robot, Solution, Support, COST_SCALE,
};

/// Why a problem could not be solved.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SolveError {
    #[error("robot {robot} cannot reach its goal {goal} from {start}")]
    Unreachable { robot: usize, start: Node, goal: Node },
    #[error("frozen robot {robot} is not at its goal")]
    FrozenOffGoal { robot: usize },
    #[error("search exceeded its limit of {limit} joint states")]
    TooLarge { limit: usize },
}
