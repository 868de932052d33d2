//! TODO
use crate::{Problem, Solution, SolveError};
#[derive(Clone, Debug)]
pub struct JsgOptions { pub max_expansions: usize }
impl Default for JsgOptions { fn default() -> Self { JsgOptions { max_expansions: 20_000_000 } } }
pub fn solve(_problem: &Problem, _options: &JsgOptions) -> Result<Solution, SolveError> { todo!() }
