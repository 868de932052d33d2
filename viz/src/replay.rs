//! The replay page of a run and a static picture of one of its steps.

use scenarios::Scenario;
use std::path::{Path, PathBuf};
use world::report::{StepEvent, Summary};

/// Everything a run folder holds that the pictures need.
#[derive(Clone, Debug)]
pub struct RunRecord {
    pub scenario: Scenario,
    pub summary: Summary,
    /// One per completed step, in order.
    pub events: Vec<StepEvent>,
}

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("step {step} does not exist: the run has steps 0 to {last}")]
    NoSuchStep { step: u32, last: u32 },
    #[error("{0}")]
    Inconsistent(String),
}

/// Why a run folder could not be read: names the file (and line for events.jsonl).
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{path}:{line}: {message}")]
    Line { path: PathBuf, line: usize, message: String },
}

impl RunRecord {
    /// Reads `scenario.toml`, `summary.json` and `events.jsonl` of a run folder.
    pub fn load(dir: &Path) -> Result<RunRecord, LoadError> {
        let _ = dir;
        todo!("implemented in replay.rs")
    }
}

/// The self-contained replay page (HTML with inline SVG, script and the run's data).
pub fn replay_html(run: &RunRecord) -> Result<String, ReplayError> {
    let _ = run;
    todo!("implemented in replay.rs")
}

/// A static SVG of the world at step `step` (robots where they are before the step's moves).
pub fn step_svg(run: &RunRecord, step: u32) -> Result<String, ReplayError> {
    let _ = (run, step);
    todo!("implemented in replay.rs")
}
