//! TODO
use crate::{Problem, Cost, SolveError};
pub fn no_coordination_cost(_problem: &Problem) -> Result<Cost, SolveError> { todo!() }
