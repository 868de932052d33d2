//! `hpr experiment` and `hpr experiment merge`: sweeps, made in this process or as real
//! processes ([`Processes`], the runner handed to the `experiment` crate).

use super::sanitize;
use crate::exit::ExitError;
use clap::Subcommand;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    command: Option<ExperimentCommand>,
    /// Experiment configuration (default: the paper's, experiments/paper.toml).
    config: Option<PathBuf>,
    /// A small subset of the configuration (its [quick] table) with the same outputs.
    #[arg(long)]
    quick: bool,
    /// Every run as real world and agent processes (default: each run in one process).
    #[arg(long)]
    processes: bool,
    /// Runs at once (default: the number of cores).
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Output folder; an unfinished sweep in it is resumed (default: results/<name>[-quick]).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep every run's folder (scenario, summary, events) under OUT/runs/ for `hpr render`.
    #[arg(long)]
    keep_runs: bool,
    /// Make only shard I of N of the plan, counted from 0 (`--shard $SLURM_ARRAY_TASK_ID/N`
    /// with `--array=0-(N-1)`); `hpr experiment merge` combines the shards' folders
    /// (default OUT: results/<name>[-quick]-shard-I-of-N).
    #[arg(long, value_name = "I/N")]
    shard: Option<experiment::shard::Shard>,
}

#[derive(Subcommand)]
pub enum ExperimentCommand {
    /// Combine the folders of a sharded sweep (`--shard I/N`) into the outputs one machine
    /// would have written; names the shard of every run no folder holds (then exits 3).
    Merge {
        /// Output folder (a new one, or one to merge into again).
        out: PathBuf,
        /// The shards' folders; the first that holds a run gives its row.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

pub fn exec(args: ExperimentArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let say = experiment::say;
    if let Some(ExperimentCommand::Merge { out, dirs }) = args.command {
        let options = experiment::merge::MergeOptions { out: out.clone(), dirs };
        let report = experiment::merge::merge(&options)?;
        if report.outdated > 0 {
            say(&format!(
                "{} rows were written by an older hpr without makespan and flowtime: left out",
                report.outdated
            ));
        }
        if let Some(message) = report.conflict_message() {
            say(&message);
        }
        say(&format!(
            "merged {} of {} runs of experiment {} ({} shards), {} failed",
            report.found, report.planned, report.name, report.shards, report.failed
        ));
        say(&format!("wrote {} ({} files)", out.display(), report.files.len()));
        if report.failed > 0 {
            say("failed runs are listed at the end of summary.md; making their shard again tries them again");
        }
        return match report.missing_message(&out) {
            None => Ok(()),
            Some(message) => Err(ExitError::failed(message).into()),
        };
    }
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(ExitError::bad_input("--jobs must be at least 1").into());
    }
    let shard = args.shard.unwrap_or(experiment::shard::Shard::WHOLE);
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            let config = experiment::config::load_config(args.config.as_deref(), args.quick)?;
            let mut name = sanitize(&config.name);
            if args.quick {
                name.push_str("-quick");
            }
            if !shard.is_whole() {
                name.push_str(&format!("-shard-{}-of-{}", shard.index, shard.count));
            }
            PathBuf::from("results").join(name)
        }
    };
    let progress = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
    procs::os::install_signal_flag();
    let options = experiment::ExperimentOptions {
        config: args.config,
        quick: args.quick,
        jobs,
        out: out.clone(),
        keep_runs: args.keep_runs,
        progress,
        shard,
    };
    let report = if args.processes {
        experiment::run_experiment(&options, &Processes { exe: None })?
    } else {
        experiment::run_experiment(&options, &experiment::InProcess { stopped: procs::os::signalled })?
    };
    say(&format!(
        "{} runs: {} reused, {} ran, {} failed, in {:.1} s",
        report.planned, report.reused, report.ran, report.failed, report.seconds
    ));
    say(&format!("wrote {} ({} files)", out.display(), report.files.len()));
    if report.failed > 0 {
        say("failed runs are listed at the end of summary.md; the next invocation tries them again");
    }
    if !shard.is_whole() {
        say(&format!(
            "shard {} of {}: {} of the plan's {} runs; `hpr experiment merge OUT DIR...` combines the shards' folders",
            shard.index, shard.count, report.planned, report.sweep_runs
        ));
    }
    if report.interrupted {
        let message = format!("interrupted: run the same command again to finish the sweep in {}", out.display());
        return Err(ExitError::failed(message).into());
    }
    Ok(())
}

/// Every run of a sweep as a real world and agent processes (`--processes`), in its folder
/// with every process's log.
pub struct Processes {
    /// The `hpr` binary to start (default: this executable).
    pub exe: Option<PathBuf>,
}

impl experiment::Runner for Processes {
    fn mode(&self) -> &'static str {
        "multi-process"
    }

    fn run(
        &self,
        scenario: &scenarios::Scenario,
        options: &sim::RunOptions,
        dir: Option<&Path>,
    ) -> Result<world::report::Summary, String> {
        let dir = dir.ok_or("a multi-process run needs its folder")?;
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let file = dir.join("scenario.toml");
        std::fs::write(&file, scenarios::to_toml(scenario)).map_err(|e| format!("{}: {e}", file.display()))?;
        let launch = procs::LaunchOptions { exe: self.exe.clone(), ..procs::LaunchOptions::default() };
        procs::launch(&file, scenario.robots.len(), options, dir, &launch)
            .map(|report| report.summary)
            .map_err(|e| e.to_string())
    }

    fn keeps_folders(&self) -> bool {
        true
    }

    fn stopped(&self) -> bool {
        procs::os::signalled()
    }
}
