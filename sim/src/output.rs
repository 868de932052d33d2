//! A run folder: `run.json` (how the run was made, written before it starts), `summary.json`
//! (the deterministic summary plus a separate `timing` object) and `events.jsonl` (one line per
//! step, appended and flushed as steps complete). A run that ended without its summary (its
//! processes killed) can have one rebuilt from the other two ([`rebuild_summary`]).

use crate::RunOptions;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use world::report::{StepEvent, Summary};

/// The file of a run folder that says how the run was made ([`RunInfo`]).
pub const RUN_INFO_FILE: &str = "run.json";

/// What a run folder records before the run starts of how it was made, beyond its
/// `scenario.toml`: what came from the command line and `summary.json` names. With the
/// scenario and `events.jsonl` it is what rebuilding the summary of a run killed before it
/// wrote one takes ([`rebuild_summary`], `hpr recover`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The algorithm's name, as `summary.json`'s `algo` says it.
    pub algo: String,
    /// The TCGRE solver inside Alg. 2.
    pub solver: String,
    /// The seed the run used: `--seed`, or the scenario's own.
    pub seed: u64,
    /// How the run was made: `in-process`, `processes` (`hpr run` as processes) or `serve`.
    pub mode: String,
    /// The version of hpr that wrote the folder.
    pub version: String,
}

impl RunInfo {
    /// What a run of `scenario` with `options`, made the way `mode` says, records.
    pub fn new(scenario: &scenarios::Scenario, options: &RunOptions, mode: &str) -> RunInfo {
        RunInfo {
            algo: options.algo.name.clone(),
            solver: options.solver.clone(),
            seed: options.seed.unwrap_or(scenario.params.seed),
            mode: mode.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

/// Writes `run.json` into `dir`, whole or not at all.
pub fn write_run_info(dir: &Path, info: &RunInfo) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(info)?;
    text.push('\n');
    write_atomically(&dir.join(RUN_INFO_FILE), text.as_bytes())
}

/// Reads `run.json` of `dir`: `None` when the folder has none (a run of an hpr that did not
/// write it); an error names the file, and the line and column of what is wrong.
pub fn read_run_info(dir: &Path) -> Result<Option<RunInfo>, String> {
    let path = dir.join(RUN_INFO_FILE);
    let text = match fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    serde_json::from_str(&text).map(Some).map_err(|e| format!("{}: {e}", path.display()))
}

/// The complete steps of an `events.jsonl`.
#[derive(Clone, Debug, Default)]
pub struct Events {
    /// One per completed step, in order.
    pub steps: Vec<StepEvent>,
    /// Whether the file ended in a line cut short (a write the end of the run interrupted),
    /// which was left out.
    pub cut_short: bool,
}

/// Reads the steps of an `events.jsonl` (none when there is no such file: the run ended before
/// its first step). Its last line, when it does not end the file with a newline and is no
/// whole step, was cut short by the end of the run and is left out; any other line that is not
/// the next step of `scenario` is an error naming the file and the line.
pub fn read_events(path: &Path, scenario: &scenarios::Scenario) -> Result<Events, String> {
    let text = match fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Events::default()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let mut events = Events::default();
    let n_lines = text.lines().count();
    let n_robots = scenario.robots.len();
    for (index, line) in text.lines().enumerate() {
        let line_number = index + 1;
        if line.trim().is_empty() {
            continue;
        }
        let event: StepEvent = match serde_json::from_str(line) {
            Ok(event) => event,
            Err(_) if line_number == n_lines && !text.ends_with('\n') => {
                events.cut_short = true;
                break;
            }
            Err(e) => return Err(format!("{}:{line_number}: not a step event: {e}", path.display())),
        };
        let expected = events.steps.len();
        if event.step as usize != expected {
            return Err(format!(
                "{}:{line_number}: step {} where step {expected} was expected",
                path.display(),
                event.step
            ));
        }
        if event.next_positions.len() != n_robots || event.costs.len() != n_robots {
            return Err(format!(
                "{}:{line_number}: the step has {} positions and {} costs but the scenario has {n_robots} robots",
                path.display(),
                event.next_positions.len(),
                event.costs.len()
            ));
        }
        events.steps.push(event);
    }
    Ok(events)
}

/// Why [`rebuild_summary`] wrote nothing.
#[derive(Debug, thiserror::Error)]
pub enum RebuildError {
    /// `events.jsonl` could not be read or holds a line that is no step of the run (the
    /// message names the file and the line).
    #[error("{0}")]
    Events(String),
    /// `summary.json` could not be written.
    #[error("{0}")]
    Write(String),
}

/// What [`rebuild_summary`] wrote.
#[derive(Clone, Debug)]
pub struct Rebuilt {
    pub summary: Summary,
    /// The steps of `events.jsonl` it covers.
    pub steps: usize,
    /// Whether a last line cut short was left out.
    pub cut_short: bool,
}

/// Writes `summary.json` for a run that ended without one (its world lost, its processes
/// killed), from the scenario, how the run was made and the steps in `events.jsonl`
/// ([`Summary::from_events`]: `end_reason` `world_lost`, and `why`, told what was found, as the
/// violation). The launcher calls it when its world is lost, `hpr recover` on a folder.
pub fn rebuild_summary(
    dir: &Path,
    scenario: &scenarios::Scenario,
    info: &RunInfo,
    why: impl FnOnce(&Events) -> String,
) -> Result<Rebuilt, RebuildError> {
    let events = read_events(&dir.join("events.jsonl"), scenario).map_err(RebuildError::Events)?;
    let why = why(&events);
    let summary = Summary::from_events(scenario, &info.algo, &info.solver, info.seed, &events.steps, why);
    write_summary(dir, &summary)
        .map_err(|e| RebuildError::Write(format!("writing {}: {e}", dir.join("summary.json").display())))?;
    Ok(Rebuilt { summary, steps: events.steps.len(), cut_short: events.cut_short })
}

/// Creates a fresh folder `runs/<name>-<n>` (the first free n) under `base`.
pub fn fresh_run_dir(base: &Path, name: &str) -> std::io::Result<PathBuf> {
    fs::create_dir_all(base)?;
    for n in 1.. {
        let dir = base.join(format!("{name}-{n:03}"));
        match fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    unreachable!("the loop only ends by returning")
}

/// Appends step events to `events.jsonl`, flushing after every batch.
pub struct EventWriter {
    out: BufWriter<File>,
}

impl EventWriter {
    pub fn create(dir: &Path) -> std::io::Result<EventWriter> {
        Ok(EventWriter { out: BufWriter::new(File::create(dir.join("events.jsonl"))?) })
    }

    pub fn write(&mut self, events: &[StepEvent]) -> std::io::Result<()> {
        for event in events {
            serde_json::to_writer(&mut self.out, event)?;
            self.out.write_all(b"\n")?;
        }
        self.out.flush()
    }
}

/// Writes `summary.json`, whole or not at all: into a temporary file renamed over it, so a
/// reader (or a full disk) never sees half a summary.
pub fn write_summary(dir: &Path, summary: &Summary) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(summary)?;
    text.push('\n');
    write_atomically(&dir.join("summary.json"), text.as_bytes())
}

/// Writes `path` through a hidden `.NAME.tmp` beside it and a rename; on an error the temporary
/// file is removed and `path` is as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let written = fs::write(&tmp, bytes).and_then(|()| fs::rename(&tmp, path));
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// How many violations the terminal account of a run quotes (all are in summary.json).
const VIOLATIONS_QUOTED: usize = 3;

/// A short readable account of a run: the totals, and the first reasons robots failed or broke
/// the rules, so that a run that went wrong says why where it is read.
pub fn describe(summary: &Summary) -> String {
    let m = &summary.messages;
    let failed = summary.robots.iter().filter(|r| r.failed).count();
    let mut text = format!(
        "scenario {} ({}), algo {}, seed {}\n\
         total cost   {:.3}\n\
         robots home  {}/{} ({:.0}%){}\n\
         steps        {} of {} ({})\n\
         supports     {}\n\
         messages     {} sent, {} delivered, {} dropped, {} bytes, {} rounds\n\
         violations   {}",
        summary.scenario,
        summary.scenario_hash,
        summary.algo,
        summary.seed,
        summary.total_cost,
        summary.robots_at_goal,
        summary.n_robots,
        summary.success_rate * 100.0,
        if failed > 0 { format!(", {failed} failed") } else { String::new() },
        summary.steps,
        summary.step_limit,
        summary.end_reason.name(),
        summary.supports,
        m.sent,
        m.delivered,
        m.dropped,
        m.bytes,
        m.rounds,
        summary.violations.len(),
    );
    for violation in summary.violations.iter().take(VIOLATIONS_QUOTED) {
        text += &format!("\n  robot {} at step {}: {}", violation.robot, violation.step, violation.what);
    }
    if summary.violations.len() > VIOLATIONS_QUOTED {
        text += &format!("\n  ... {} more in summary.json", summary.violations.len() - VIOLATIONS_QUOTED);
    }
    text += &format!("\nplanning     {:.1} ms, wall {:.1} ms", summary.timing.planning_ms, summary.timing.wall_ms);
    text
}

/// What a run whose every robot failed says, the first reason with it: such a run computed
/// nothing, and a script that only looks at the exit status must see it (the binary exits 3).
/// `None` for any other run.
pub fn all_failed(summary: &Summary) -> Option<String> {
    let failed = summary.robots.iter().filter(|r| r.failed).count();
    if summary.n_robots == 0 || failed < summary.n_robots as usize {
        return None;
    }
    let first = summary.violations.first().map_or(String::new(), |v| format!(": robot {}: {}", v.robot, v.what));
    Some(format!("every robot failed{first}"))
}
