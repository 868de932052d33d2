//! TODO
use crate::{Problem, Solution, SolveError};
pub fn solve(_problem: &Problem, _horizon: usize) -> Result<Solution, SolveError> { todo!() }
