//! The run core of hpr, with no transport, command line or renderer: a run prepared from a
//! scenario and options ([`run`]), the world and its agents stepped in one process
//! ([`harness`]), the drivers that move a run's messages over any bus ([`drive`]), programs of a
//! user's own as agents ([`external`]), a run folder ([`output`]) and what a run will need of
//! the machine ([`limits`]).
//!
//! **Boundary:** this crate runs the pure state machines (`world::World`, `agent::Agent`) and
//! talks to nothing but the bus traits and the programs it starts for external agents. It reads
//! the clock only into `timing` and the agents' planning time. Transports (`procs`), sweeps
//! (`experiment`) and the command line (`hpr`) build on it; it never depends on them.

pub mod drive;
pub mod env;
pub mod external;
pub mod harness;
pub mod limits;
pub mod output;
pub mod run;

pub use harness::RunOutput;
pub use run::{prepare, run_scenario, run_scenario_streamed, MapRecording, Prepared, RunOptions};

/// Why a run could not be made. Each case is a different answer for the caller (the binary
/// turns them into its exit codes: [`SimError::is_bad_input`], [`SimError::Unsolvable`]).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario cannot be simulated (no coordinates, say), or the world refused it.
    #[error("{0}")]
    BadScenario(String),
    /// An option that cannot be (an agent command for a robot the scenario does not have).
    #[error("{0}")]
    BadOptions(String),
    /// The run would not fit this machine.
    #[error(transparent)]
    TooBig(#[from] limits::TooBig),
    /// The oracle's central solve found no plan.
    #[error("oracle: {0}")]
    Unsolvable(tcgre::SolveError),
    /// A robot's program could not be started.
    #[error("{0}")]
    AgentProgram(String),
    /// The drivers stopped early (the bus failed, an agent of another protocol version).
    #[error("the run failed: {0}")]
    Drive(#[from] drive::DriveError),
    /// Reading or writing a file of the run.
    #[error("{what}: {source}")]
    Io {
        what: String,
        #[source]
        source: std::io::Error,
    },
}

impl SimError {
    /// Whether the input was at fault (a scenario, an option, a size beyond the machine), not
    /// the run.
    pub fn is_bad_input(&self) -> bool {
        matches!(self, SimError::BadScenario(_) | SimError::BadOptions(_) | SimError::TooBig(_))
    }

    /// An I/O error with what was being done (`"writing runs/x/summary.json"`).
    pub fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> SimError {
        let what = what.into();
        move |source| SimError::Io { what, source }
    }
}
