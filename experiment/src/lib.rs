//! `hpr experiment`: a sweep of generated scenarios x graphs x algorithms, run in parallel,
//! resumable, written as `results.jsonl`, `results.csv`, `summary.md` and charts.
//!
//! Results are written in plan order whatever order the runs finish in, so two invocations
//! of the same configuration give the same `results.jsonl`, `results.csv` and cost charts
//! except for the wall-clock columns (`planning_ms`, `wall_ms`); `summary.md` also names the
//! mode and the number of jobs, and the runtime charts are wall-clock by nature.
//!
//! Resuming: every finished run is appended to `all-runs.jsonl` at once. A later invocation
//! with the same output folder reuses every row whose scenario (its hash covers every setting
//! and the seed), algorithm and solver match a planned run, and runs only the others. Failed
//! runs (an error, or a robot whose agent died or hung) are tried again. `all-runs.jsonl`
//! keeps every run ever made in the folder; `results.jsonl` holds the current plan's.
//!
//! Many machines: `--shard I/N` plans every run but makes only shard I's share ([`shard`]),
//! and [`merge`] combines the shards' folders into the outputs one invocation would have
//! written, byte for byte but the wall-clock parts above.
//!
//! **Boundary:** runs are made by the [`Runner`] the caller hands in: [`InProcess`] here (the
//! run core, `sim`), or the binary's runner of real processes. This crate starts no process and
//! knows no transport.

pub mod config;
pub mod merge;
pub mod plots;
pub mod results;
pub mod shard;
pub mod stats;

use config::{Plan, PlannedRun};
use results::Row;
use shard::{Shard, SweepRecord};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

pub use sim::RunOptions;

/// Why a sweep or a merge could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// The configuration, a flag or an input file is wrong (file, line and key named).
    #[error("{0}")]
    Config(String),
    /// Writing or reading the outputs failed, a merge misses runs, the sweep was stopped.
    #[error("{0}")]
    Failed(String),
}

impl ExperimentError {
    pub(crate) fn config(message: impl Into<String>) -> ExperimentError {
        ExperimentError::Config(message.into())
    }

    pub(crate) fn failed(message: impl Into<String>) -> ExperimentError {
        ExperimentError::Failed(message.into())
    }
}

/// How each run of a sweep is made: in one process ([`InProcess`]), or as real processes (the
/// binary's). Runs are made from several threads at once.
pub trait Runner: Sync {
    /// How the rows name the mode (`in-process`, `multi-process`).
    fn mode(&self) -> &'static str;

    /// Makes one run. With `dir`, the run keeps its folder there (scenario, summary, events,
    /// and whatever logs the runner writes).
    fn run(
        &self,
        scenario: &scenarios::Scenario,
        options: &RunOptions,
        dir: Option<&Path>,
    ) -> Result<world::report::Summary, String>;

    /// Whether every run keeps its folder, whatever `--keep-runs` says (processes keep their
    /// logs).
    fn keeps_folders(&self) -> bool {
        false
    }

    /// Whether the sweep was asked to stop (a signal): no further run is started.
    fn stopped(&self) -> bool {
        false
    }
}

/// Runs in this process, through the run core (`sim`); `stopped` is asked between runs.
pub struct InProcess {
    pub stopped: fn() -> bool,
}

impl Runner for InProcess {
    fn mode(&self) -> &'static str {
        "in-process"
    }

    fn run(
        &self,
        scenario: &scenarios::Scenario,
        options: &RunOptions,
        dir: Option<&Path>,
    ) -> Result<world::report::Summary, String> {
        let mut options = options.clone();
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            // A program's stderr goes to its robot's log in the run's folder.
            options.log_dir = Some(dir.to_path_buf());
        }
        let output = sim::run_scenario(scenario, &options, |_| {}).map_err(|e| e.to_string())?;
        if let Some(dir) = dir {
            keep_run(dir, scenario, &output)?;
        }
        Ok(output.summary)
    }

    fn stopped(&self) -> bool {
        (self.stopped)()
    }
}

/// How an experiment is run.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// The configuration file; `None` for the built-in paper configuration.
    pub config: Option<PathBuf>,
    pub quick: bool,
    /// Runs at once (at least 1).
    pub jobs: usize,
    pub out: PathBuf,
    /// Keep every run's folder (scenario, summary, events) under `out/runs/`, so `hpr render`
    /// can replay it (a runner of processes always keeps theirs, with logs).
    pub keep_runs: bool,
    /// Show a progress bar on stderr (the caller decides: stderr a terminal, and not CI).
    pub progress: bool,
    /// The share of the plan to make ([`Shard::WHOLE`]: every run).
    pub shard: Shard,
}

/// What an invocation did.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentReport {
    /// The runs of this invocation's share (the whole plan without `--shard`).
    pub planned: usize,
    /// The runs of the whole plan.
    pub sweep_runs: usize,
    /// Rows taken over from an earlier invocation.
    pub reused: usize,
    pub ran: usize,
    pub failed: usize,
    /// Stopped by a signal before every run was done.
    pub interrupted: bool,
    pub files: Vec<PathBuf>,
    pub seconds: f64,
}

fn io_error(what: &Path) -> impl Fn(std::io::Error) -> ExperimentError + '_ {
    move |e| ExperimentError::failed(format!("{}: {e}", what.display()))
}

/// Runs (or finishes) an experiment with `runner` and writes its files.
pub fn run_experiment(options: &ExperimentOptions, runner: &dyn Runner) -> Result<ExperimentReport, ExperimentError> {
    let started = Instant::now();
    let (origin, config_text) = config::read_config(options.config.as_deref())?;
    let plan = config::parse_config(&origin, &config_text, options.quick)?.plan()?;
    let shard = options.shard;
    let share: Vec<&PlannedRun> = plan.runs.iter().filter(|run| shard.owns(&plan, run)).collect();
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(io_error(out))?;
    let config_copy = out.join(CONFIG_COPY);
    std::fs::write(&config_copy, &config_text).map_err(io_error(&config_copy))?;
    let record = SweepRecord {
        quick: options.quick,
        shard: (!shard.is_whole()).then_some(shard.index),
        shards: shard.count,
        runs: share.len(),
        planned: plan.runs.len(),
        merged_from: Vec::new(),
    };
    write_atomically(out, shard::RECORD, record.to_json().as_bytes())?;

    let keys: Vec<RunKey> = plan.runs.iter().map(|run| run_key(&plan, run)).collect();
    let jsonl = out.join(ALL_RUNS);
    let mut earlier = results::read_jsonl(&out.join("results.jsonl")).map_err(ExperimentError::Config)?;
    let log = results::read_jsonl(&jsonl).map_err(ExperimentError::Config)?;
    earlier.rows.extend(log.rows);
    let outdated = earlier.outdated + log.outdated;
    let earlier = earlier.rows;
    let mut done: BTreeMap<RunKey, Row> = BTreeMap::new();
    let mut kept: Vec<Row> = Vec::new();
    for row in earlier.into_iter().filter(|r| r.ok()) {
        if done.insert(row.key(), row.clone()).is_none() {
            kept.push(row);
        }
    }
    // Rewrite what is kept (a torn last line must not stay in front of new lines).
    write_atomically(out, ALL_RUNS, results::to_jsonl(&kept).as_bytes())?;
    let pending: Vec<&PlannedRun> = share.iter().copied().filter(|run| !done.contains_key(&keys[run.index])).collect();
    let reused = share.len() - pending.len();

    let jobs = options.jobs.max(1).min(pending.len().max(1));
    let mode = runner.mode();
    let progress = Progress::new(options.progress, pending.len() as u64);
    if outdated > 0 {
        progress.println(&format!(
            "{outdated} rows in {} were written by an older hpr without makespan and flowtime: their runs are made again",
            out.display()
        ));
    }
    let which = if shard.is_whole() {
        format!("{} runs planned", plan.runs.len())
    } else {
        format!("shard {} of {}, {} of the plan's {} runs", shard.index, shard.count, share.len(), plan.runs.len())
    };
    progress.println(&format!(
        "experiment {}: {which}, {reused} done before, {} to run ({mode}, {jobs} jobs)",
        plan.config.name,
        pending.len()
    ));
    let mut file = std::fs::OpenOptions::new().append(true).open(&jsonl).map_err(io_error(&jsonl))?;
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<(usize, Option<Row>)>();
    let mut ran = 0;
    let mut write_error = None;
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, pending, plan) = (&next, &pending, &plan);
            scope.spawn(move || loop {
                if runner.stopped() {
                    break;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(run) = pending.get(i) else { break };
                let row = run_one(plan, run, options, runner);
                if tx.send((run.index, row)).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for (index, row) in rx {
            progress.inc();
            // `None`: the run was interrupted, nothing to keep.
            let Some(row) = row else { continue };
            ran += 1;
            if row.error.is_some() {
                progress.println(&format!("run failed: {}", row.error.as_deref().unwrap_or("")));
            }
            let line = results::to_jsonl(std::slice::from_ref(&row));
            if let Err(e) = file.write_all(line.as_bytes()).and_then(|_| file.flush()) {
                write_error.get_or_insert(e);
            }
            done.insert(keys[index].clone(), row);
        }
    });
    progress.finish();
    if let Some(e) = write_error {
        return Err(io_error(&jsonl)(e));
    }
    let interrupted = share.iter().any(|run| !done.contains_key(&keys[run.index]));

    let rows = plan_rows(&plan, &share, &keys, &done);
    let failed = rows.iter().filter(|r| !r.ok()).count();
    let note = if shard.is_whole() {
        String::new()
    } else {
        format!(
            "**Shard {i} of {n}** (`--shard {i}/{n}`): {} of the sweep's {} runs, so every number below is over \
             this shard's runs only (cost / oracle only where this shard made the oracle's run of the same graph). \
             `hpr experiment merge OUT DIR...` combines the shards' folders into the sweep's results.",
            share.len(),
            plan.runs.len(),
            i = shard.index,
            n = shard.count,
        )
    };
    let provenance = Provenance {
        planned: share.len(),
        made: format!("{mode} runs, {jobs} jobs"),
        note,
        partial: INTERRUPTED.into(),
    };
    let files = write_outputs(&plan, &rows, out, &provenance)?;
    Ok(ExperimentReport {
        planned: share.len(),
        sweep_runs: plan.runs.len(),
        reused,
        ran,
        failed,
        interrupted,
        files,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// Every run ever made in an output folder, appended as runs finish.
const ALL_RUNS: &str = "all-runs.jsonl";

/// The configuration's text, as the results came from it.
const CONFIG_COPY: &str = "experiment.toml";

/// What identifies a run: scenario fingerprint, algorithm, solver ([`Row::key`]).
type RunKey = (String, String, String);

/// What `summary.md` says when a sweep stopped before every run was made.
const INTERRUPTED: &str = "the sweep was interrupted; run the same command again to finish it.";

/// The rows of `runs` that have one in `done`, in plan order, with their ratios to the oracle.
/// A reused row may come from another configuration that made the same run: it takes this
/// plan's setting (the keys swept now); its mode stays the one it was made in.
fn plan_rows(plan: &Plan, runs: &[&PlannedRun], keys: &[RunKey], done: &BTreeMap<RunKey, Row>) -> Vec<Row> {
    let mut rows: Vec<Row> = runs
        .iter()
        .filter_map(|run| {
            let mut row = done.get(&keys[run.index])?.clone();
            row.setting = plan.settings[run.setting].values.clone();
            Some(row)
        })
        .collect();
    results::fill_ratios(&mut rows);
    rows
}

/// Where the rows of a folder's outputs come from, as `summary.md` tells it.
struct Provenance {
    /// The runs the outputs should hold (a shard's share, or the plan).
    planned: usize,
    /// The end of the counts line: `in-process runs, 2 jobs`.
    made: String,
    /// A paragraph after the counts line (a shard says which it is); empty for none.
    note: String,
    /// What to do about missing runs, after `**Partial:**`.
    partial: String,
}

/// Writes `out/name` whole or not at all (`sim::output::write_atomically`).
fn write_atomically(out: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, ExperimentError> {
    let path = out.join(name);
    sim::output::write_atomically(&path, bytes).map_err(io_error(&path))?;
    Ok(path)
}

/// Why a finished run does not count: a robot whose agent died or hung (its robot stood
/// still from then on, so the run's numbers are not the algorithm's).
pub fn failure_of(summary: &world::report::Summary) -> Option<String> {
    let failed: Vec<String> = summary.robots.iter().filter(|r| r.failed).map(|r| r.id.to_string()).collect();
    if failed.is_empty() {
        None
    } else {
        Some(format!("the agent of robot {} failed (died or timed out); see the run's logs", failed.join(", ")))
    }
}

fn run_key(plan: &Plan, run: &PlannedRun) -> RunKey {
    (plan.hash(run).to_string(), plan.algo(run).name().to_string(), plan.config.solver.clone())
}

fn run_dir(plan: &Plan, run: &PlannedRun, out: &Path) -> PathBuf {
    out.join("runs").join(plan.settings[run.setting].dir_name()).join(format!(
        "seed-{}-{}",
        run.seed,
        plan.algo(run).name()
    ))
}

/// Makes one run; `None` when it was interrupted by a signal.
fn run_one(plan: &Plan, run: &PlannedRun, options: &ExperimentOptions, runner: &dyn Runner) -> Option<Row> {
    let scenario = plan.scenario(run);
    let algo = plan.algo(run);
    let mut run_options =
        RunOptions { algo: algo.spec.clone(), solver: plan.config.solver.clone(), ..RunOptions::default() };
    if let Some(command) = &algo.agent_cmd {
        run_options.agents.all = Some(command.clone());
    }
    let dir = (options.keep_runs || runner.keeps_folders()).then(|| run_dir(plan, run, &options.out));
    let result = runner.run(scenario, &run_options, dir.as_deref());
    if let Ok(summary) = &result {
        if summary.end_reason == world::report::EndReason::Interrupted {
            return None;
        }
    }
    Some(make_row(plan, run, scenario, result, runner.mode()))
}

fn keep_run(dir: &Path, scenario: &scenarios::Scenario, run: &sim::RunOutput) -> Result<(), String> {
    let describe = |e: std::io::Error| format!("{}: {e}", dir.display());
    std::fs::create_dir_all(dir).map_err(describe)?;
    std::fs::write(dir.join("scenario.toml"), scenarios::to_toml(scenario)).map_err(describe)?;
    sim::output::EventWriter::create(dir).and_then(|mut w| w.write(&run.events)).map_err(describe)?;
    sim::output::write_summary(dir, &run.summary).map_err(describe)
}

fn make_row(
    plan: &Plan,
    run: &PlannedRun,
    scenario: &scenarios::Scenario,
    result: Result<world::report::Summary, String>,
    mode: &str,
) -> Row {
    let mut row = Row {
        setting: plan.settings[run.setting].values.clone(),
        seed: run.seed,
        algo: plan.algo(run).name().to_string(),
        solver: plan.config.solver.clone(),
        scenario: scenario.name.clone(),
        scenario_hash: plan.hash(run).to_string(),
        n_nodes: scenario.n_nodes as u32,
        n_robots: scenario.robots.len() as u32,
        n_types: scenario.n_types() as u32,
        total_cost: 0.0,
        total_cost_micro: 0,
        robots_at_goal: 0,
        success_rate: 0.0,
        steps: 0,
        all_home: false,
        makespan: 0,
        sum_of_arrival_steps: 0,
        end_reason: String::new(),
        supports: 0,
        planning_ms: 0.0,
        wall_ms: 0.0,
        messages: 0,
        delivered: 0,
        bytes: 0,
        ratio_to_oracle: None,
        lower_bound: None,
        oracle_optimal: None,
        oracle_in_range: None,
        alone_cost: 0.0,
        support_savings: 0.0,
        shortest_path_cost: 0.0,
        mode: mode.to_string(),
        error: None,
    };
    row.set_references(&scenario.to_problem(), result.as_ref().ok());
    match result {
        Ok(s) => {
            row.set_outcome(&s);
            row.error = failure_of(&s);
        }
        Err(e) => row.error = Some(e),
    }
    row
}

fn write_outputs(
    plan: &Plan,
    rows: &[Row],
    out: &Path,
    provenance: &Provenance,
) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut files = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<(), ExperimentError> {
        files.push(write_atomically(out, name, bytes)?);
        Ok(())
    };
    let sweep_keys: Vec<String> = plan.config.sweep.iter().map(|(k, _)| k.clone()).collect();
    write("results.jsonl", results::to_jsonl(rows).as_bytes())?;
    write("results.csv", results::to_csv(rows, &sweep_keys).as_bytes())?;
    let algos: Vec<String> = plan.config.algos.iter().map(|a| a.name().to_string()).collect();
    let settings: Vec<Vec<(String, serde_json::Value)>> = plan.settings.iter().map(|s| s.values.clone()).collect();
    let ctx = results::SummaryContext {
        name: &plan.config.name,
        algos: &algos,
        sweep: &plan.config.sweep,
        settings: &settings,
        planned: provenance.planned,
        made: &provenance.made,
        note: &provenance.note,
        partial: &provenance.partial,
    };
    write("summary.md", results::summary_markdown(rows, &ctx).as_bytes())?;
    for chart in plots::charts(plan, rows, &algos) {
        write(&format!("{}.svg", chart.name), chart.svg.as_bytes())?;
        match viz::png::svg_to_png(&chart.svg, 2.0) {
            Ok(png) => write(&format!("{}.png", chart.name), &png)?,
            // Thousands of bars: the SVG is still there, a PNG that wide is of no use.
            Err(viz::png::PngError::Size(w, h)) => say(&format!(
                "{}.png left out: {w} x {h} pixels is too large; {}.svg has the chart",
                chart.name, chart.name
            )),
            Err(e) => return Err(ExperimentError::failed(format!("{}.png: {e}", chart.name))),
        }
    }
    Ok(files)
}

/// A progress bar on the terminal (stderr), or a line on stdout every tenth of the way
/// otherwise (a sweep's log in a pipe or a cluster job's output file).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    count: AtomicUsize,
}

impl Progress {
    fn new(show: bool, total: u64) -> Progress {
        let bar = show.then(|| {
            let bar = indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stderr());
            let style = indicatif::ProgressStyle::with_template(
                "{bar:40.cyan/blue} {pos}/{len} runs  {elapsed_precise} elapsed, ETA {eta_precise}",
            )
            .expect("a valid template");
            bar.set_style(style);
            bar
        });
        Progress { bar, total, count: AtomicUsize::new(0) }
    }

    fn inc(&self) {
        let count = self.count.fetch_add(1, Ordering::SeqCst) as u64 + 1;
        match &self.bar {
            Some(bar) => bar.inc(1),
            None => {
                let tenth = (self.total / 10).max(1);
                if count % tenth == 0 || count == self.total {
                    say(&format!("{count}/{} runs", self.total));
                }
            }
        }
    }

    fn println(&self, line: &str) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None => say(line),
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// A line on stdout; a closed pipe (`hpr experiment | head`) must not stop the sweep.
pub fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}").and_then(|_| out.flush());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_with_a_failed_agent_does_not_count() {
        let scenario = scenarios::builtin_default();
        let mut summary = sim::run_scenario(&scenario, &RunOptions::default(), |_| {}).unwrap().summary;
        assert_eq!(failure_of(&summary), None);
        summary.robots[2].failed = true;
        summary.robots[5].failed = true;
        let failure = failure_of(&summary).expect("a failed agent is a failed run");
        assert!(failure.contains("robot 2, 5 failed"), "{failure}");
    }
}
