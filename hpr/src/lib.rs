//! The `hpr` command line: [`cli::main_with`] parses the arguments and runs one command, each
//! in its own file under `commands/` (`commands/run.rs` is `hpr run`, with its arguments and its
//! `exec`), and [`exit`] turns whatever error a command ends with into the exit code.
//!
//! **Boundary:** this crate is the shell. It reads the arguments and the environment, prints,
//! and is the only place where an error becomes an exit code; what it runs lives in `sim` (a
//! run), `procs` (processes), `experiment` (sweeps), `scenarios`, `tcgre` and `viz`.

/// Prints a line on stdout; a reader that went away (`hpr run | head`) is not an error.
#[macro_export]
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

pub mod cli;
pub mod commands;
pub mod exit;
pub mod progress;
