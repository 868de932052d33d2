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

pub mod config;
pub mod merge;
pub mod plots;
pub mod results;
pub mod shard;
pub mod stats;

use crate::run::{run_scenario, RunOptions};
use crate::{output, procs, ExitError};
use config::{Plan, PlannedRun};
use results::Row;
use shard::{Shard, SweepRecord};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

/// How an experiment is run.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// The configuration file; `None` for the built-in paper configuration.
    pub config: Option<PathBuf>,
    pub quick: bool,
    /// Every run as real world and agent processes.
    pub processes: bool,
    /// Runs at once (at least 1).
    pub jobs: usize,
    pub out: PathBuf,
    /// Keep every in-process run's folder (scenario, summary, events) under `out/runs/`, so
    /// `hpr render` can replay it. Multi-process runs always keep theirs (with logs).
    pub keep_runs: bool,
    /// Show a progress bar (the caller decides: a terminal, and not CI).
    pub progress: bool,
    /// The `hpr` binary multi-process runs start (default: this executable).
    pub exe: Option<PathBuf>,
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

fn io_error(what: &Path) -> impl Fn(std::io::Error) -> ExitError + '_ {
    move |e| ExitError::failed(format!("{}: {e}", what.display()))
}

/// Runs (or finishes) an experiment and writes its files.
pub fn run_experiment(options: &ExperimentOptions) -> Result<ExperimentReport, ExitError> {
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
    let mut earlier = results::read_jsonl(&out.join("results.jsonl")).map_err(ExitError::bad_input)?;
    let log = results::read_jsonl(&jsonl).map_err(ExitError::bad_input)?;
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
    let mode = mode_name(options);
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
                if procs::signalled() {
                    break;
                }
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(run) = pending.get(i) else { break };
                let row = run_one(plan, run, options);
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

fn mode_name(options: &ExperimentOptions) -> &'static str {
    if options.processes {
        "multi-process"
    } else {
        "in-process"
    }
}

/// Writes `out/name` through a temporary file, so a reader never sees half of it.
fn write_atomically(out: &Path, name: &str, bytes: &[u8]) -> Result<PathBuf, ExitError> {
    let path = out.join(name);
    let tmp = out.join(format!(".{name}.tmp"));
    std::fs::write(&tmp, bytes).map_err(io_error(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io_error(&path))?;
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
fn run_one(plan: &Plan, run: &PlannedRun, options: &ExperimentOptions) -> Option<Row> {
    let scenario = plan.scenario(run);
    let algo = plan.algo(run);
    let mut run_options =
        RunOptions { algo: algo.spec.clone(), solver: plan.config.solver.clone(), ..RunOptions::default() };
    if let Some(command) = &algo.agent_cmd {
        run_options.agents.all = Some(command.clone());
        if options.keep_runs && !options.processes {
            let dir = run_dir(plan, run, &options.out);
            if std::fs::create_dir_all(&dir).is_ok() {
                run_options.log_dir = Some(dir);
            }
        }
    }
    let mode = mode_name(options);
    let result: Result<world::report::Summary, String> = if options.processes {
        let dir = run_dir(plan, run, &options.out);
        let launched = (|| {
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            let file = dir.join("scenario.toml");
            std::fs::write(&file, scenarios::to_toml(scenario)).map_err(|e| format!("{}: {e}", file.display()))?;
            let launch = procs::LaunchOptions { exe: options.exe.clone(), ..procs::LaunchOptions::default() };
            procs::launch(&file, scenario.robots.len(), &run_options, &dir, &launch)
                .map(|report| report.summary)
                .map_err(|e| e.message)
        })();
        launched
    } else {
        run_scenario(scenario, &run_options, |_| {}).map_err(|e| e.message).and_then(|output| {
            if options.keep_runs {
                keep_run(&run_dir(plan, run, &options.out), scenario, &output)?;
            }
            Ok(output.summary)
        })
    };
    if let Ok(summary) = &result {
        if summary.end_reason == world::report::EndReason::Interrupted {
            return None;
        }
    }
    Some(make_row(plan, run, scenario, result, mode))
}

fn keep_run(dir: &Path, scenario: &scenarios::Scenario, run: &crate::harness::RunOutput) -> Result<(), String> {
    let describe = |e: std::io::Error| format!("{}: {e}", dir.display());
    std::fs::create_dir_all(dir).map_err(describe)?;
    std::fs::write(dir.join("scenario.toml"), scenarios::to_toml(scenario)).map_err(describe)?;
    output::EventWriter::create(dir).and_then(|mut w| w.write(&run.events)).map_err(describe)?;
    output::write_summary(dir, &run.summary).map_err(describe)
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
        mode: mode.to_string(),
        error: None,
    };
    match result {
        Ok(s) => {
            row.set_outcome(&s);
            row.error = failure_of(&s);
        }
        Err(e) => row.error = Some(e),
    }
    row
}

fn write_outputs(plan: &Plan, rows: &[Row], out: &Path, provenance: &Provenance) -> Result<Vec<PathBuf>, ExitError> {
    let mut files = Vec::new();
    let mut write = |name: &str, bytes: &[u8]| -> Result<(), ExitError> {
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
            Err(e) => return Err(ExitError::failed(format!("{}.png: {e}", chart.name))),
        }
    }
    Ok(files)
}

/// A progress bar on a terminal, or a line every tenth of the way otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    count: AtomicUsize,
}

impl Progress {
    fn new(show: bool, total: u64) -> Progress {
        let bar = show.then(|| {
            let bar = indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stdout());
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
        let mut summary = run_scenario(&scenario, &RunOptions::default(), |_| {}).unwrap().summary;
        assert_eq!(failure_of(&summary), None);
        summary.robots[2].failed = true;
        summary.robots[5].failed = true;
        let failure = failure_of(&summary).expect("a failed agent is a failed run");
        assert!(failure.contains("robot 2, 5 failed"), "{failure}");
    }
}
