//! `hpr recover`: the summary of a run that ended without writing one (its launcher, its
//! server or its one process killed), rebuilt from the run folder.
//!
//! A run folder records how the run was made before it starts (`run.json`), and its world
//! flushes `events.jsonl` after every step, so the folder alone says what the summary of the
//! completed steps is ([`sim::output::rebuild_summary`], which the launcher also uses when its
//! world is lost).

use super::load;
use crate::exit::ExitError;
use sim::output::{RebuildError, RunInfo, RUN_INFO_FILE};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RecoverArgs {
    /// A run folder without summary.json (one written by `hpr run` or `hpr serve` whose run was
    /// killed).
    run_dir: PathBuf,
    /// Replace the summary.json the folder already has.
    #[arg(long)]
    force: bool,
    /// For a folder without run.json (made by an older hpr): the --algo the run was started
    /// with (required there; elsewhere it must agree with run.json).
    #[arg(long)]
    algo: Option<String>,
    /// For a folder without run.json: the run's --solver (default: rhoca, as `hpr run`'s).
    #[arg(long)]
    solver: Option<String>,
    /// For a folder without run.json: the run's --seed (default: the scenario's, as `hpr run`'s).
    #[arg(long)]
    seed: Option<u64>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

pub fn exec(args: RecoverArgs) -> anyhow::Result<()> {
    let dir = &args.run_dir;
    if !dir.is_dir() {
        let what = if dir.exists() { "is not a folder" } else { "does not exist" };
        return Err(ExitError::bad_input(format!("{}: {what}", dir.display())).into());
    }
    let summary_path = dir.join("summary.json");
    if summary_path.exists() && !args.force {
        return Err(ExitError::bad_input(format!(
            "{}: the run has a summary already; --force replaces it with one rebuilt from events.jsonl",
            summary_path.display()
        ))
        .into());
    }
    let scenario_path = dir.join("scenario.toml");
    if !scenario_path.exists() {
        return Err(ExitError::bad_input(format!(
            "{}: missing; the folder should be one written by `hpr run` or `hpr serve` (it holds the scenario \
             its run simulated, run.json and events.jsonl)",
            scenario_path.display()
        ))
        .into());
    }
    let scenario = load(&scenario_path)?;
    let info = run_info(&args, &scenario)?;
    let rebuilt = sim::output::rebuild_summary(dir, &scenario, &info, |events| {
        let found = match (events.steps.len(), events.cut_short) {
            (0, false) => "no complete step".to_string(),
            (n, false) => format!("{n} complete steps"),
            (n, true) => format!("{n} complete steps and a last line cut short, left out"),
        };
        format!(
            "recovered by hpr recover from events.jsonl ({found}): the run ended without writing its summary \
             (its processes killed or lost), so what only they knew (replanning counts, failures, bad messages) \
             is zero"
        )
    })
    .map_err(|e| match e {
        RebuildError::Events(message) => ExitError::bad_input(message),
        RebuildError::Write(message) => ExitError::failed(message),
    })?;
    if !args.quiet {
        out!("{}", sim::output::describe(&rebuilt.summary));
        let cut = if rebuilt.cut_short { " (a last line cut short left out)" } else { "" };
        out!("rebuilt {} from the {} steps in events.jsonl{cut}", summary_path.display(), rebuilt.steps);
    }
    Ok(())
}

/// How the run was made: the folder's `run.json`, which the flags may only agree with, or, in a
/// folder an older hpr made, the flags (`--algo` at least).
fn run_info(args: &RecoverArgs, scenario: &scenarios::Scenario) -> Result<RunInfo, ExitError> {
    let dir = &args.run_dir;
    match sim::output::read_run_info(dir).map_err(ExitError::bad_input)? {
        Some(info) => {
            let disagree = |flag: &str, given: String, recorded: String| {
                ExitError::bad_input(format!(
                    "{}: the run was made with --{flag} {recorded}, not {given} (the flags only fill in a folder \
                     without {RUN_INFO_FILE})",
                    dir.join(RUN_INFO_FILE).display()
                ))
            };
            if let Some(algo) = args.algo.as_ref().filter(|&a| *a != info.algo) {
                return Err(disagree("algo", algo.clone(), info.algo));
            }
            if let Some(solver) = args.solver.as_ref().filter(|&s| *s != info.solver) {
                return Err(disagree("solver", solver.clone(), info.solver));
            }
            if let Some(seed) = args.seed.filter(|&s| s != info.seed) {
                return Err(disagree("seed", seed.to_string(), info.seed.to_string()));
            }
            Ok(info)
        }
        None => match &args.algo {
            Some(algo) => Ok(RunInfo {
                algo: algo.clone(),
                solver: args.solver.clone().unwrap_or_else(|| sim::RunOptions::default().solver),
                seed: args.seed.unwrap_or(scenario.params.seed),
                mode: "unknown".into(),
                version: String::new(),
            }),
            None => Err(missing_info(dir, scenario)),
        },
    }
}

/// The refusal of a folder without `run.json`: what it lacks and the flags that fill it in.
fn missing_info(dir: &Path, scenario: &scenarios::Scenario) -> ExitError {
    ExitError::bad_input(format!(
        "{}: missing: the run was made by an older hpr, which did not record its algorithm, solver and seed; \
         give the flags it was started with: hpr recover {} --algo ALGO [--solver SOLVER] [--seed N] \
         (hpr run's defaults: --algo hpr, --solver rhoca, the scenario's seed {})",
        dir.join(RUN_INFO_FILE).display(),
        dir.display(),
        scenario.params.seed
    ))
}
