//! The replay page of a run and a static picture of one of its steps.
//!
//! A run folder (written by `hpr run`) holds `scenario.toml`, `summary.json` and
//! `events.jsonl`; [`RunRecord::load`] reads and cross-checks them, [`replay_html`] turns the
//! record into one self-contained HTML page (script and style inline, the run's data embedded
//! as compact JSON), [`replay_page`] does the same with the data of a large run in a sidecar
//! file next to the page, and [`step_svg`] draws one step as a standalone SVG.
//!
//! "Step `t`" of a picture shows the robots where they are *before* step `t`'s moves, together
//! with what happens during step `t` (links, groups, supports, the moves about to be made). Step
//! `T` (the number of steps) shows the final positions.

mod geometry;
pub mod pack;
mod page;
mod picture;

pub use page::{DataPlacement, Page, SIDECAR_BYTES};

use scenarios::Scenario;
use std::collections::BTreeMap;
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
    /// `scenario.toml` could not be parsed or validated (the message names the file, and the
    /// line and field where known).
    #[error("{0}")]
    Scenario(scenarios::ScenarioError),
    /// The files read fine one by one but do not belong together.
    #[error("{dir}: {message}")]
    Inconsistent { dir: PathBuf, message: String },
}

/// The three files of a run folder.
const SCENARIO_FILE: &str = "scenario.toml";
const SUMMARY_FILE: &str = "summary.json";
const EVENTS_FILE: &str = "events.jsonl";
const RUN_FOLDER_HINT: &str =
    "the folder should be one written by `hpr run` (it holds scenario.toml, summary.json and events.jsonl)";

impl RunRecord {
    /// Reads `scenario.toml`, `summary.json` and `events.jsonl` of a run folder.
    pub fn load(dir: &Path) -> Result<RunRecord, LoadError> {
        if !dir.is_dir() {
            let message = if dir.exists() { "is not a folder" } else { "does not exist" };
            return Err(LoadError::File { path: dir.to_path_buf(), message: format!("{message}; {RUN_FOLDER_HINT}") });
        }
        let scenario_path = dir.join(SCENARIO_FILE);
        let summary_path = dir.join(SUMMARY_FILE);
        let events_path = dir.join(EVENTS_FILE);
        let scenario_text = read(&scenario_path)?;
        if !summary_path.exists() && events_path.exists() {
            // A run killed before it wrote its summary: its steps are there to rebuild it from.
            return Err(LoadError::File {
                path: summary_path,
                message: format!("missing; `hpr recover {}` rebuilds it from events.jsonl", dir.display()),
            });
        }
        let summary_text = read(&summary_path)?;
        let events_text = read(&events_path)?;

        let scenario =
            scenarios::parse_toml(&scenario_text, &scenario_path.display().to_string()).map_err(LoadError::Scenario)?;
        if scenario.coordinates.is_none() {
            return Err(LoadError::File {
                path: scenario_path,
                message: "the scenario has no node coordinates, so it cannot have been simulated".into(),
            });
        }
        let summary: Summary = serde_json::from_str(&summary_text)
            .map_err(|error| LoadError::File { path: summary_path.clone(), message: json_message(&error, true) })?;

        let mut events = Vec::new();
        let n_lines = events_text.lines().count();
        let mut cut_short = None;
        for (index, line) in events_text.lines().enumerate() {
            let line_number = index + 1;
            if line.trim().is_empty() {
                continue;
            }
            let event: StepEvent = match serde_json::from_str(line) {
                Ok(event) => event,
                // A last line without its newline that is no whole step was cut short by the
                // end of a killed run (every line is written with its newline): left out when
                // the summary left it out too (one rebuilt from these events), below.
                Err(error) if line_number == n_lines && !events_text.ends_with('\n') => {
                    cut_short = Some(LoadError::Line {
                        path: events_path.clone(),
                        line: line_number,
                        message: json_message(&error, false),
                    });
                    break;
                }
                Err(error) => {
                    return Err(LoadError::Line {
                        path: events_path.clone(),
                        line: line_number,
                        message: json_message(&error, false),
                    })
                }
            };
            check_event(&scenario, &event, events.len()).map_err(|message| LoadError::Line {
                path: events_path.clone(),
                line: line_number,
                message,
            })?;
            events.push(event);
        }

        if let Some(error) = cut_short.filter(|_| summary.steps as usize != events.len()) {
            return Err(error);
        }
        let record = RunRecord { scenario, summary, events };
        check_summary(&record).map_err(|message| LoadError::File { path: summary_path.clone(), message })?;
        // Everything else the pictures rely on (already covered above for a loaded folder).
        check_record(&record).map_err(|message| LoadError::Inconsistent { dir: dir.to_path_buf(), message })?;
        Ok(record)
    }

    /// Number of steps run (`T`); pictures exist for steps `0..=T`.
    pub fn n_steps(&self) -> u32 {
        self.events.len() as u32
    }

    /// Node of every robot at step `t` (before the step's moves; `t = T`: the final nodes).
    fn positions_at(&self, step: usize) -> Vec<u32> {
        match self.events.get(step) {
            Some(event) => event.positions.clone(),
            None => match self.events.last() {
                Some(last) => last.next_positions.clone(),
                None => self.scenario.robots.iter().map(|r| r.start as u32).collect(),
            },
        }
    }

    /// Team cost of the steps before `t`.
    fn cost_before(&self, step: usize) -> f64 {
        if step == 0 {
            return 0.0;
        }
        match self.events.get(step - 1).or(self.events.last()) {
            Some(event) => event.cost_so_far,
            None => 0.0,
        }
    }
}

fn read(path: &Path) -> Result<String, LoadError> {
    match std::fs::read(path) {
        Ok(bytes) => String::from_utf8(bytes)
            .map_err(|_| LoadError::File { path: path.to_path_buf(), message: "is not UTF-8 text".into() }),
        Err(error) if error.kind() == std::io::ErrorKind::NotFound => {
            Err(LoadError::File { path: path.to_path_buf(), message: format!("missing; {RUN_FOLDER_HINT}") })
        }
        Err(error) => {
            Err(LoadError::File { path: path.to_path_buf(), message: format!("cannot read the file: {error}") })
        }
    }
}

/// serde_json's message without its " at line L column C" tail, which is restated in a form
/// that fits the file (`line L, column C` for a whole file, `column C` for one line).
fn json_message(error: &serde_json::Error, whole_file: bool) -> String {
    let text = error.to_string();
    let tail = format!(" at line {} column {}", error.line(), error.column());
    let message = text.strip_suffix(&tail).unwrap_or(&text);
    let what = match error.classify() {
        serde_json::error::Category::Eof => "truncated JSON",
        serde_json::error::Category::Syntax => "invalid JSON",
        serde_json::error::Category::Data => "unexpected content",
        serde_json::error::Category::Io => "cannot read",
    };
    if error.line() == 0 {
        format!("{what}: {message}")
    } else if whole_file {
        format!("{what} at line {}, column {}: {message}", error.line(), error.column())
    } else {
        format!("{what} at column {}: {message}", error.column())
    }
}

/// One event against the scenario: its step number and every id it names.
fn check_event(scenario: &Scenario, event: &StepEvent, expected_step: usize) -> Result<(), String> {
    let n_robots = scenario.robots.len();
    let n_nodes = scenario.n_nodes;
    if event.step as usize != expected_step {
        return Err(format!(
            "step {} where step {expected_step} was expected (steps must be 0, 1, 2, ... in order)",
            event.step
        ));
    }
    let per_robot = [
        ("positions", event.positions.len()),
        ("next_positions", event.next_positions.len()),
        ("actions", event.actions.len()),
        ("costs", event.costs.len()),
    ];
    for (field, len) in per_robot {
        if len != n_robots {
            return Err(format!("{field} has {len} entries but the scenario has {n_robots} robots"));
        }
    }
    if !event.learned.is_empty() && event.learned.len() != n_robots {
        return Err(format!("learned has {} entries but the scenario has {n_robots} robots", event.learned.len()));
    }
    let node = |field: &str, id: u32| -> Result<(), String> {
        if (id as usize) < n_nodes {
            Ok(())
        } else {
            Err(format!("{field}: node {id} does not exist (the scenario has {n_nodes} nodes)"))
        }
    };
    let robot = |field: &str, id: u32| -> Result<(), String> {
        if (id as usize) < n_robots {
            Ok(())
        } else {
            Err(format!("{field}: robot {id} does not exist (the scenario has {n_robots} robots)"))
        }
    };
    for (r, &id) in event.positions.iter().enumerate() {
        node(&format!("positions[{r}]"), id)?;
    }
    for (r, &id) in event.next_positions.iter().enumerate() {
        node(&format!("next_positions[{r}]"), id)?;
    }
    for (r, action) in event.actions.iter().enumerate() {
        if let Some(id) = action.move_to {
            node(&format!("actions[{r}].move_to"), id)?;
        }
        if let Some(id) = action.supports {
            robot(&format!("actions[{r}].supports"), id)?;
        }
    }
    for (r, cost) in event.costs.iter().enumerate() {
        if !cost.is_finite() {
            return Err(format!("costs[{r}] is not a finite number"));
        }
    }
    if !event.step_cost.is_finite() || !event.cost_so_far.is_finite() {
        return Err("step_cost and cost_so_far must be finite numbers".into());
    }
    let edges = edge_index(scenario);
    for (i, support) in event.supports.iter().enumerate() {
        robot(&format!("supports[{i}].receiver"), support.receiver)?;
        robot(&format!("supports[{i}].supporter"), support.supporter)?;
        node(&format!("supports[{i}].edge"), support.edge.0)?;
        node(&format!("supports[{i}].edge"), support.edge.1)?;
        node(&format!("supports[{i}].support_node"), support.support_node)?;
    }
    for (g, group) in event.groups.iter().enumerate() {
        for &id in group {
            robot(&format!("groups[{g}]"), id)?;
        }
    }
    for (l, &(a, b)) in event.links.iter().enumerate() {
        robot(&format!("links[{l}]"), a)?;
        robot(&format!("links[{l}]"), b)?;
    }
    for &id in &event.active {
        robot("active", id)?;
    }
    for (r, learned) in event.learned.iter().enumerate() {
        for &id in &learned.nodes {
            node(&format!("learned[{r}].nodes"), id)?;
        }
        for &id in &learned.sensed {
            node(&format!("learned[{r}].sensed"), id)?;
        }
        for &(u, v) in &learned.edges {
            if !edges.contains_key(&edge_key(u, v)) {
                return Err(format!("learned[{r}].edges: ({u},{v}) is not an edge of the scenario"));
            }
        }
    }
    Ok(())
}

/// The summary against the scenario and the events.
fn check_summary(run: &RunRecord) -> Result<(), String> {
    let n_robots = run.scenario.robots.len();
    if run.summary.n_robots as usize != n_robots {
        return Err(format!("n_robots is {} but the scenario has {n_robots} robots", run.summary.n_robots));
    }
    if run.summary.robots.len() != n_robots {
        return Err(format!("robots lists {} robots but the scenario has {n_robots}", run.summary.robots.len()));
    }
    if run.summary.steps as usize != run.events.len() {
        return Err(format!(
            "steps is {} but events.jsonl holds {} steps (is the folder complete?)",
            run.summary.steps,
            run.events.len()
        ));
    }
    Ok(())
}

/// Everything the pictures index with, so that a hand-made record cannot make them panic.
fn check_record(run: &RunRecord) -> Result<(), String> {
    let scenario = &run.scenario;
    let Some(points) = &scenario.coordinates else {
        return Err(format!("scenario {:?} has no node coordinates", scenario.name));
    };
    if points.len() != scenario.n_nodes {
        return Err(format!("scenario has {} nodes but {} coordinates", scenario.n_nodes, points.len()));
    }
    if points.iter().any(|p| !p.x.is_finite() || !p.y.is_finite()) || !scenario.side.is_finite() {
        return Err("scenario coordinates must be finite numbers".into());
    }
    if scenario.robots.is_empty() {
        return Err("the scenario has no robots".into());
    }
    for (i, edge) in scenario.edges.iter().enumerate() {
        if edge.u >= scenario.n_nodes
            || edge.v >= scenario.n_nodes
            || edge.support.iter().any(|&s| s >= scenario.n_nodes)
        {
            return Err(format!("scenario edges[{i}] names a node that does not exist"));
        }
    }
    for (r, robot) in scenario.robots.iter().enumerate() {
        if robot.robot_type >= scenario.types.len() || robot.start >= scenario.n_nodes || robot.goal >= scenario.n_nodes
        {
            return Err(format!("scenario robots[{r}] names a type or node that does not exist"));
        }
    }
    for ty in &scenario.types {
        if !ty.sigma.is_finite() || !ty.tau.is_finite() {
            return Err(format!("robot type {:?} has a non-finite sigma or tau", ty.name));
        }
    }
    if !scenario.params.sensing_factor.is_finite() || !scenario.params.comm_factor.is_finite() {
        return Err("sensing_factor and comm_factor must be finite numbers".into());
    }
    check_summary(run)?;
    for (index, event) in run.events.iter().enumerate() {
        check_event(scenario, event, index).map_err(|message| format!("events.jsonl step {index}: {message}"))?;
    }
    Ok(())
}

/// An undirected edge as `(min, max)`.
fn edge_key(u: u32, v: u32) -> (u32, u32) {
    (u.min(v), u.max(v))
}

/// Index of every scenario edge by its endpoints.
fn edge_index(scenario: &Scenario) -> BTreeMap<(u32, u32), usize> {
    scenario.edges.iter().enumerate().map(|(i, e)| (edge_key(e.u as u32, e.v as u32), i)).collect()
}

/// The self-contained replay page (HTML with its script, style and the run's data inline).
pub fn replay_html(run: &RunRecord) -> Result<String, ReplayError> {
    Ok(replay_page(run, "", DataPlacement::Inline)?.html)
}

/// The replay page, its data inline or in a sidecar file as `placement` says; `sidecar_name`
/// is the sidecar's file name, to be written next to the page (`replay.data.js`).
pub fn replay_page(run: &RunRecord, sidecar_name: &str, placement: DataPlacement) -> Result<Page, ReplayError> {
    check_record(run).map_err(ReplayError::Inconsistent)?;
    Ok(page::page(run, sidecar_name, placement))
}

/// A static SVG of the world at step `step` (robots where they are before the step's moves).
pub fn step_svg(run: &RunRecord, step: u32) -> Result<String, ReplayError> {
    check_record(run).map_err(ReplayError::Inconsistent)?;
    let last = run.n_steps();
    if step > last {
        return Err(ReplayError::NoSuchStep { step, last });
    }
    Ok(picture::step_svg(run, step as usize))
}

/// Per robot, the first step at which its partial map held each node, sensed node and edge
/// (`-1`: never). The map after step `t`'s communication is everything with a first step in
/// `0..=t`. Empty when the run recorded no maps (events without `learned`).
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub(crate) struct FirstKnown {
    pub nodes: Vec<i64>,
    pub sensed: Vec<i64>,
    /// By index into the scenario's edges.
    pub edges: Vec<i64>,
}

pub(crate) fn first_known(run: &RunRecord) -> Vec<FirstKnown> {
    if run.events.iter().all(|e| e.learned.is_empty()) {
        return Vec::new();
    }
    let n_nodes = run.scenario.n_nodes;
    let index = edge_index(&run.scenario);
    let mut maps = vec![
        FirstKnown {
            nodes: vec![-1; n_nodes],
            sensed: vec![-1; n_nodes],
            edges: vec![-1; run.scenario.edges.len()]
        };
        run.scenario.robots.len()
    ];
    for (step, event) in run.events.iter().enumerate() {
        for (map, learned) in maps.iter_mut().zip(&event.learned) {
            let mark = |slot: Option<&mut i64>| {
                if let Some(slot) = slot {
                    if *slot < 0 {
                        *slot = step as i64;
                    }
                }
            };
            for &n in &learned.nodes {
                mark(map.nodes.get_mut(n as usize));
            }
            for &n in &learned.sensed {
                mark(map.sensed.get_mut(n as usize));
            }
            for &(u, v) in &learned.edges {
                if let Some(&e) = index.get(&edge_key(u, v)) {
                    mark(map.edges.get_mut(e));
                }
            }
        }
    }
    maps
}
