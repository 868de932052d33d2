//! Turning a scenario and the run flags into a `World`, and running it in one process.

use crate::external::{AgentCommands, ExternalAgent, StderrSink};
use crate::harness::{run_in_process_with, RunOutput};
use crate::SimError;
use protocol::AlgoSpec;
use scenarios::Scenario;
use std::time::{Duration, Instant};
use world::report::StepEvent;
use world::{World, WorldConfig};

/// Everything that selects a run besides the scenario.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The algorithm (`agent::algorithms` has the registry; an external one names its own).
    pub algo: AlgoSpec,
    /// The TCGRE solver's registry name (`tcgre::solvers`).
    pub solver: String,
    /// Programs that drive some robots instead of the built-in agent.
    pub agents: AgentCommands,
    /// How long a program may take to answer one message (the step timeout).
    pub reply_timeout: Duration,
    /// Where an in-process run writes each program's stderr (`agent-<i>.log`); `None`: nowhere.
    pub log_dir: Option<std::path::PathBuf>,
    /// Overrides the scenario's seed.
    pub seed: Option<u64>,
    /// Whether the events record every robot's map.
    pub maps: MapRecording,
    /// In one process: once set (a signal handler's flag), the run ends at the last completed
    /// step and its summary says `interrupted`.
    pub stop: Option<&'static std::sync::atomic::AtomicBool>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            algo: agent::algorithms::spec("hpr"),
            solver: "rhoca".into(),
            agents: AgentCommands::default(),
            reply_timeout: Duration::from_millis(2000),
            log_dir: None,
            seed: None,
            maps: MapRecording::Auto,
            stop: None,
        }
    }
}

/// Whether a run's events record what every robot's map gains each step (`learned`, which
/// the replay draws). Everything else of a run is the same either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MapRecording {
    /// Recorded while robots times map items (nodes plus edges) stay within
    /// [`AUTO_MAP_RECORD_LIMIT`]: beyond it the record outweighs the rest of the run.
    #[default]
    Auto,
    All,
    None,
}

/// Robots times the scenario's nodes and edges up to which `MapRecording::Auto` records maps
/// (128 robots on 1000 nodes: 0.8 million; 1000 robots on 10,000 nodes: 60 million, about 700 MB
/// of events).
pub const AUTO_MAP_RECORD_LIMIT: usize = 10_000_000;

impl MapRecording {
    pub fn name(self) -> &'static str {
        match self {
            MapRecording::Auto => "auto",
            MapRecording::All => "all",
            MapRecording::None => "none",
        }
    }

    /// What to tell the user when `Auto` leaves the maps of this scenario out, so that a
    /// replay without them is no surprise. `None` when they are recorded or were not asked for.
    pub fn auto_note(self, scenario: &Scenario) -> Option<String> {
        if self != MapRecording::Auto || self.records(scenario) {
            return None;
        }
        let items = scenario.n_nodes + scenario.edges.len();
        Some(format!(
            "partial maps will not be recorded: {} robots x {items} map items (nodes and edges) passes --maps auto's \
             limit of {AUTO_MAP_RECORD_LIMIT}; --maps all records them for the replay",
            scenario.robots.len()
        ))
    }

    /// Whether maps are recorded for this scenario.
    pub fn records(self, scenario: &Scenario) -> bool {
        match self {
            MapRecording::All => true,
            MapRecording::None => false,
            MapRecording::Auto => {
                let items = scenario.n_nodes + scenario.edges.len();
                scenario.robots.len().saturating_mul(items) <= AUTO_MAP_RECORD_LIMIT
            }
        }
    }
}

/// A world ready to run, and the planning time already spent (the oracle's central solve).
pub struct Prepared {
    pub world: World,
    pub planning: Duration,
}

/// Builds the world of a run. The oracle's central solve happens here.
pub fn prepare(scenario: &Scenario, options: &RunOptions) -> Result<Prepared, SimError> {
    scenario.check_simulatable().map_err(|e| SimError::BadScenario(e.to_string()))?;
    let seed = options.seed.unwrap_or(scenario.params.seed);
    let mut config = WorldConfig::new(options.algo.clone(), seed);
    config.solver = options.solver.clone();
    config.record_maps = options.maps.records(scenario);
    let t0 = Instant::now();
    let scripts = if options.algo.central() {
        let plan = world::oracle::plan(scenario).map_err(SimError::Unsolvable)?;
        config.oracle = Some(plan.report);
        Some(plan.scripts)
    } else {
        None
    };
    let planning = t0.elapsed();
    let world = World::new(scenario, config, scripts).map_err(|e| SimError::BadScenario(e.to_string()))?;
    Ok(Prepared { world, planning })
}

/// Runs a scenario in this process; the output holds the events.
pub fn run_scenario(
    scenario: &Scenario,
    options: &RunOptions,
    on_events: impl FnMut(&[StepEvent]),
) -> Result<RunOutput, SimError> {
    run_prepared(scenario, options, on_events, true)
}

/// As [`run_scenario`], with the events only handed to `on_events` (the output's are empty).
pub fn run_scenario_streamed(
    scenario: &Scenario,
    options: &RunOptions,
    on_events: impl FnMut(&[StepEvent]),
) -> Result<RunOutput, SimError> {
    run_prepared(scenario, options, on_events, false)
}

fn run_prepared(
    scenario: &Scenario,
    options: &RunOptions,
    on_events: impl FnMut(&[StepEvent]),
    keep_events: bool,
) -> Result<RunOutput, SimError> {
    let prepared = prepare(scenario, options)?;
    let mut externals = spawn_externals(scenario.robots.len(), options)?;
    // This process knows the run: its programs' lines are held to what an answer can mean in it.
    let line_bytes = prepared.world.bounds().message_bytes();
    for program in externals.iter_mut().flatten() {
        program.limit_lines(line_bytes);
    }
    Ok(run_in_process_with(prepared.world, prepared.planning, on_events, keep_events, externals, options.stop)?)
}

/// Starts the program of every robot that has one (their stderr to `agent-<i>.log` in the run
/// folder, when there is one).
pub fn spawn_externals(n_robots: usize, options: &RunOptions) -> Result<Vec<Option<ExternalAgent>>, SimError> {
    if options.agents.is_empty() {
        return Ok(Vec::new());
    }
    options.agents.check(n_robots).map_err(SimError::BadOptions)?;
    (0..n_robots)
        .map(|robot| {
            let Some(command) = options.agents.for_robot(robot) else { return Ok(None) };
            let sink = match &options.log_dir {
                Some(dir) => StderrSink::File(dir.join(format!("agent-{robot}.log"))),
                None => StderrSink::Discard,
            };
            ExternalAgent::spawn(robot, command, options.reply_timeout, sink)
                .map(|mut program| {
                    if let Some(stop) = options.stop {
                        program.stop_on(stop);
                    }
                    Some(program)
                })
                .map_err(SimError::AgentProgram)
        })
        .collect()
}
