//! TODO
use crate::{Problem, Solution, SolveError};
pub fn solve(_problem: &Problem) -> Result<Solution, SolveError> { todo!() }
