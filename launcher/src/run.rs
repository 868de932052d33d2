//! Turning a scenario and the run flags into a `World`, and running it in one process.

use crate::harness::{run_in_process, RunOutput};
use crate::ExitError;
use protocol::{Algo, SolverChoice};
use scenarios::Scenario;
use std::time::{Duration, Instant};
use world::report::StepEvent;
use world::{World, WorldConfig};

/// Everything that selects a run besides the scenario.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub algo: Algo,
    pub solver: SolverChoice,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions { algo: Algo::Hpr, solver: SolverChoice::Rhoca, seed: None }
    }
}

/// A world ready to run, and the planning time already spent (the oracle's central solve).
pub struct Prepared {
    pub world: World,
    pub planning: Duration,
    pub oracle_solver: Option<&'static str>,
}

/// Builds the world of a run. The oracle's central solve happens here.
pub fn prepare(scenario: &Scenario, options: &RunOptions) -> Result<Prepared, ExitError> {
    scenario.check_simulatable().map_err(|e| ExitError::bad_input(e.to_string()))?;
    let seed = options.seed.unwrap_or(scenario.params.seed);
    let mut config = WorldConfig::new(options.algo, seed);
    config.solver = options.solver;
    let t0 = Instant::now();
    let (scripts, oracle_solver) = if options.algo == Algo::Oracle {
        let plan = world::oracle::plan(scenario).map_err(|e| ExitError::unsolvable(format!("oracle: {e}")))?;
        (Some(plan.scripts), Some(plan.solver))
    } else {
        (None, None)
    };
    let planning = t0.elapsed();
    let world = World::new(scenario, config, scripts).map_err(|e| ExitError::bad_input(e.to_string()))?;
    Ok(Prepared { world, planning, oracle_solver })
}

/// Runs a scenario in this process.
pub fn run_scenario(
    scenario: &Scenario,
    options: &RunOptions,
    on_events: impl FnMut(&[StepEvent]),
) -> Result<RunOutput, ExitError> {
    let prepared = prepare(scenario, options)?;
    run_in_process(prepared.world, prepared.planning, on_events)
        .map_err(|e| ExitError { code: 3, message: format!("in-process run failed: {e}") })
}
