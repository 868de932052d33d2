//! The `hpr` executable's library: building a run from a scenario ([`run`]), the in-process
//! harness ([`harness`]), writing a run folder ([`output`]) and the `solve` report ([`solve`]).
//!
//! **Boundary:** this is the shell around the pure crates: it reads files, reads the clock
//! (only into `timing`), spawns processes and handles signals. Nothing it measures reaches a
//! result other than `timing`.

pub mod bench;
pub mod bench_scale;
pub mod cli;
pub mod drive;
pub mod experiment;
pub mod external;
pub mod generate_args;
pub mod harness;
pub mod interchange;
pub mod limits;
pub mod logs;
pub mod output;
pub mod procs;
pub mod render;
pub mod run;
pub mod sandbox;
pub mod soak;
pub mod solve;

/// Exit codes of `hpr`.
pub mod exit {
    /// Done: the command did what it was asked (a run's robots may still have failed: see its
    /// summary).
    pub const DONE: i32 = 0;
    /// The input could be read but has no solution (e.g. `solve` on an unsolvable instance).
    pub const UNSOLVABLE: i32 = 1;
    /// Malformed input, or a size beyond this machine: a bad scenario file, a bad flag value.
    pub const BAD_INPUT: i32 = 2;
    /// The run or the command failed: an I/O error, a lost process, an interrupted sweep, an
    /// internal error. What was computed before is kept.
    pub const RUN_FAILED: i32 = 3;
}

/// An error that carries the exit code it should end the program with.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct ExitError {
    pub code: i32,
    pub message: String,
}

impl ExitError {
    pub fn bad_input(message: impl Into<String>) -> ExitError {
        ExitError { code: exit::BAD_INPUT, message: message.into() }
    }

    pub fn failed(message: impl Into<String>) -> ExitError {
        ExitError { code: exit::RUN_FAILED, message: message.into() }
    }

    pub fn unsolvable(message: impl Into<String>) -> ExitError {
        ExitError { code: exit::UNSOLVABLE, message: message.into() }
    }
}
