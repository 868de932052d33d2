//! The experiment configuration: which scenarios (generator settings), which graphs (seeds) and
//! which algorithms, and its expansion into the list of runs.
//!
//! ```toml
//! name = "paper"
//! algos = ["naive", "no-c3", "eps", "hpr", "oracle",
//!          { name = "mine", agent_cmd = "python3 my_agent.py", like = "naive" }]
//! graphs = 10            # graph seeds first_seed .. first_seed + graphs - 1
//! first_seed = 1         # or: seeds = [3, 7, 11]
//!
//! [scenario]             # fixed generator settings and run parameters
//! n_nodes = 20
//!
//! [sweep]                # every combination of these is one setting
//! n_types = [1, 2, 3]
//! sensing_factor = [0.02, 0.15, 0.4]
//! comm_factor = { from = 0.1, to = 0.5, step = 0.2 }
//!
//! [quick]                # what --quick changes
//! graphs = 2
//! ```
//!
//! Keys of `[scenario]`, `[sweep]` and `[quick.sweep]` are the generator's settings
//! ([`GENERATOR_KEYS`]) and the run parameters ([`PARAM_KEYS`]); values are numbers or
//! booleans, and for `family` and `loss_model` a name. A family's own settings (`edge_prob`
//! for erdos-renyi, `radius` for geometric, ...: [`FAMILY_SETTINGS`]) may be set only when
//! every graph of the configuration is of that family. A run's seed is its graph's seed.
//!
//! An `algos` entry is a registered algorithm's name (`agent::algorithms`), or a program of the
//! user's that drives every robot: `{ name, agent_cmd, like }`, where `like` (default `hpr`)
//! names the registered algorithm whose rounds the world runs for it (`naive`: none, so the
//! robots never talk).

use crate::ExperimentError;
use protocol::AlgoSpec;
use scenarios::generate::{try_generate, GeneratorConfig, GraphFamily, FAMILY_SETTINGS};
use scenarios::{LossModel, Scenario};
use serde::Deserialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in configuration: the paper's experiment (docs/model.md section 7).
pub const PAPER_CONFIG: &str = include_str!("../../experiments/paper.toml");

/// Generator settings a configuration may set or sweep, in the order settings are listed.
pub const GENERATOR_KEYS: [&str; 13] = [
    "family",
    "n_nodes",
    "edge_prob",
    "radius",
    "knn_k",
    "grid_rows",
    "grid_cols",
    "grid_jitter",
    "grid_removal",
    "risky_fraction",
    "n_robots",
    "n_types",
    "side",
];
/// Run parameters a configuration may set or sweep.
pub const PARAM_KEYS: [&str; 12] = [
    "sensing_factor",
    "comm_factor",
    "step_limit",
    "alpha",
    "candidate_cap",
    "epsilon",
    "finished_robots_support",
    "loss_probability",
    "horizon",
    "loss_model",
    "radio_budget_bytes",
    "radio_delay_steps",
];

/// Most runs one experiment may plan (a typo in a range should not plan a billion runs).
pub const MAX_RUNS: usize = 1_000_000;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: Option<String>,
    algos: Option<Vec<toml::Spanned<toml::Value>>>,
    solver: Option<toml::Spanned<String>>,
    graphs: Option<u64>,
    first_seed: Option<u64>,
    seeds: Option<Vec<u64>>,
    #[serde(default)]
    scenario: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    sweep: BTreeMap<String, toml::Spanned<toml::Value>>,
    quick: Option<RawQuick>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQuick {
    graphs: Option<u64>,
    seeds: Option<Vec<u64>>,
    #[serde(default)]
    sweep: BTreeMap<String, toml::Spanned<toml::Value>>,
}

/// A parsed, checked configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentConfig {
    pub name: String,
    pub algos: Vec<AlgoRun>,
    /// The TCGRE solver's registry name.
    pub solver: String,
    pub seeds: Vec<u64>,
    /// Fixed settings, by key.
    pub fixed: Vec<(String, Value)>,
    /// Swept keys (in [`GENERATOR_KEYS`] then [`PARAM_KEYS`] order) and their values.
    pub sweep: Vec<(String, Vec<Value>)>,
}

/// An algorithm of a sweep: a registered one, or a program that drives every robot.
#[derive(Clone, Debug, PartialEq)]
pub struct AlgoRun {
    pub spec: AlgoSpec,
    /// The program driving every robot (`agent_cmd`).
    pub agent_cmd: Option<String>,
}

impl AlgoRun {
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// A registered algorithm.
    pub fn registered(name: &str) -> AlgoRun {
        AlgoRun { spec: agent::algorithms::spec(name), agent_cmd: None }
    }
}

/// One setting: a value for every swept key.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub values: Vec<(String, Value)>,
}

impl Setting {
    /// `n_types=2 sensing_factor=0.1`: the setting as text (`all` when nothing is swept).
    pub fn label(&self) -> String {
        or_all(describe(&self.values, Style::Label))
    }

    /// A folder name: `n_types-2_sensing_factor-0.1`.
    pub fn dir_name(&self) -> String {
        or_all(describe(&self.values, Style::Dir))
    }
}

/// How settings (or some of their values) are written.
#[derive(Clone, Copy, Debug)]
pub enum Style {
    /// `n_types=2 comm_factor=0.3`
    Label,
    /// `#2 c=0.3`, for charts (the paper labels the number of types "#").
    Short,
    /// `n_types-2_comm_factor-0.3`, for folder names.
    Dir,
    /// `n_types = 2, comm_factor = 0.3`, for headings.
    Heading,
}

/// Key-value pairs in `style`; empty for no values.
pub fn describe(values: &[(String, Value)], style: Style) -> String {
    let part = |k: &str, v: String| match style {
        Style::Label => format!("{k}={v}"),
        Style::Short => format!("{}{v}", short_key(k)),
        Style::Dir => format!("{k}-{v}"),
        Style::Heading => format!("{k} = {v}"),
    };
    let sep = match style {
        Style::Label | Style::Short => " ",
        Style::Dir => "_",
        Style::Heading => ", ",
    };
    values.iter().map(|(k, v)| part(k, value_text(v))).collect::<Vec<_>>().join(sep)
}

/// `text`, or `all` when it is empty (nothing swept).
pub fn or_all(text: String) -> String {
    if text.is_empty() {
        "all".into()
    } else {
        text
    }
}

/// The chart abbreviation of a key (the paper labels the number of types "#").
pub fn short_key(key: &str) -> String {
    match key {
        "n_types" => "#".into(),
        "sensing_factor" => "s=".into(),
        "comm_factor" => "c=".into(),
        "n_robots" => "N=".into(),
        "n_nodes" => "V=".into(),
        "radio_budget_bytes" => "B=".into(),
        "radio_delay_steps" => "delay=".into(),
        "loss_model" => "loss:".into(),
        "family" => "".into(),
        other => format!("{other}="),
    }
}

/// A value as it appears in labels and CSV.
pub fn value_text(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// One planned run.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    /// Position in the plan (the order results are written in).
    pub index: usize,
    pub setting: usize,
    /// Index of the graph in the configuration's seeds.
    pub graph: usize,
    pub seed: u64,
    /// Index of the algorithm in the configuration's `algos`.
    pub algo: usize,
}

/// The expanded experiment: settings, the scenario of every (setting, seed), and the runs.
pub struct Plan {
    pub config: ExperimentConfig,
    pub settings: Vec<Setting>,
    /// `scenarios[setting][graph]`.
    pub scenarios: Vec<Vec<Scenario>>,
    /// The fingerprint of every scenario, computed once.
    pub hashes: Vec<Vec<String>>,
    pub runs: Vec<PlannedRun>,
}

impl Plan {
    pub fn scenario(&self, run: &PlannedRun) -> &Scenario {
        &self.scenarios[run.setting][run.graph]
    }

    pub fn hash(&self, run: &PlannedRun) -> &str {
        &self.hashes[run.setting][run.graph]
    }

    pub fn algo(&self, run: &PlannedRun) -> &AlgoRun {
        &self.config.algos[run.algo]
    }
}

/// One `algos` entry: a registered name, or `{ name, agent_cmd, like }`.
fn parse_algo(value: &toml::Value) -> Result<AlgoRun, String> {
    let known = || format!("known: {}, or {{ name, agent_cmd, like }}", agent::algorithms::names());
    match value {
        toml::Value::String(name) => match agent::algorithms::find(name) {
            Some(entry) => Ok(AlgoRun { spec: entry.spec(), agent_cmd: None }),
            None => Err(format!("unknown algorithm {name:?} ({})", known())),
        },
        toml::Value::Table(table) => {
            for key in table.keys() {
                if !["name", "agent_cmd", "like"].contains(&key.as_str()) {
                    return Err(format!("unknown key {key:?} in an algorithm entry (name, agent_cmd, like)"));
                }
            }
            let text = |key: &str| -> Result<Option<String>, String> {
                match table.get(key) {
                    None => Ok(None),
                    Some(toml::Value::String(s)) if !s.trim().is_empty() => Ok(Some(s.clone())),
                    Some(other) => Err(format!("{key} must be a non-empty string, not {other}")),
                }
            };
            let name = text("name")?.ok_or("an algorithm entry needs a name")?;
            let agent_cmd = text("agent_cmd")?
                .ok_or_else(|| format!("{name:?}: agent_cmd is missing (the program that drives every robot)"))?;
            let like = text("like")?.unwrap_or_else(|| "hpr".into());
            let Some(base) = agent::algorithms::find(&like) else {
                return Err(format!("{name:?}: like: unknown algorithm {like:?} ({})", agent::algorithms::names()));
            };
            if base.teamwork == protocol::Teamwork::Central {
                return Err(format!(
                    "{name:?}: like = {like:?}: a central algorithm's robots only play the world's script"
                ));
            }
            let name_ok = name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
            if !name_ok {
                return Err(format!("{name:?}: a name has only letters, digits, '-' and '_' (it names run folders)"));
            }
            Ok(AlgoRun { spec: AlgoSpec { name, ..base.spec() }, agent_cmd: Some(agent_cmd) })
        }
        other => Err(format!("an entry is a name or a table, not {other} ({})", known())),
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].bytes().filter(|&b| b == b'\n').count() + 1
}

fn at(origin: &str, text: &str, span: std::ops::Range<usize>, message: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::config(format!("{origin}:{}: {message}", line_of(text, span.start)))
}

/// Parses a configuration. `origin` names it in errors (a file name); `quick` applies `[quick]`.
pub fn parse_config(origin: &str, text: &str, quick: bool) -> Result<ExperimentConfig, ExperimentError> {
    let raw: RawConfig = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| format!(":{}", line_of(text, s.start))).unwrap_or_default();
        ExperimentError::config(format!("{origin}{line}: {}", e.message()))
    })?;
    let algos = match &raw.algos {
        None => agent::algorithms::BUILTIN.iter().map(|e| AlgoRun::registered(e.name)).collect(),
        Some(list) => {
            let mut algos: Vec<AlgoRun> = Vec::new();
            for entry in list {
                let algo =
                    parse_algo(entry.get_ref()).map_err(|e| at(origin, text, entry.span(), format!("algos: {e}")))?;
                if algos.iter().any(|a| a.name() == algo.name()) {
                    return Err(at(origin, text, entry.span(), format!("algos: {:?} is listed twice", algo.name())));
                }
                algos.push(algo);
            }
            if algos.is_empty() {
                return Err(ExperimentError::config(format!("{origin}: algos: the list is empty")));
            }
            algos
        }
    };
    let solver = match &raw.solver {
        None => "rhoca".to_string(),
        Some(name) => match tcgre::solvers::find(name.get_ref()) {
            Some(entry) => entry.name.to_string(),
            None => {
                return Err(at(
                    origin,
                    text,
                    name.span(),
                    format!("solver: unknown solver {:?} ({})", name.get_ref(), tcgre::solvers::names()),
                ))
            }
        },
    };
    let (mut graphs, mut seeds_list) = (raw.graphs, raw.seeds.clone());
    let mut sweep_raw = raw.sweep.clone();
    if quick {
        if let Some(q) = &raw.quick {
            if q.graphs.is_some() || q.seeds.is_some() {
                graphs = q.graphs;
                seeds_list = q.seeds.clone();
            }
            for (k, v) in &q.sweep {
                sweep_raw.insert(k.clone(), v.clone());
            }
        } else if let Some(seeds) = seeds_list.take() {
            seeds_list = Some(seeds.into_iter().take(2).collect());
        } else {
            graphs = Some(graphs.unwrap_or(10).min(2));
        }
    }
    let seeds = match (seeds_list, graphs) {
        (Some(_), Some(_)) => {
            return Err(ExperimentError::config(format!(
                "{origin}: give either graphs (with first_seed) or seeds, not both"
            )))
        }
        (Some(seeds), None) => seeds,
        (None, graphs) => {
            let first = raw.first_seed.unwrap_or(1);
            let graphs = graphs.unwrap_or(10);
            (0..graphs).map(|i| first.saturating_add(i)).collect()
        }
    };
    if seeds.is_empty() {
        return Err(ExperimentError::config(format!("{origin}: no graphs: graphs is 0 or seeds is empty")));
    }
    let mut unique = seeds.clone();
    unique.sort_unstable();
    unique.dedup();
    if unique.len() != seeds.len() {
        return Err(ExperimentError::config(format!("{origin}: seeds: a seed is listed twice")));
    }
    let families = families_of(origin, text, &raw.scenario, &sweep_raw)?;
    for (table, entries) in [("scenario", &raw.scenario), ("sweep", &sweep_raw)] {
        for (key, value) in entries.iter() {
            let Some((_, owner)) = FAMILY_SETTINGS.iter().find(|(name, _)| name == key) else { continue };
            if let Some(other) = families.iter().find(|f| *f != owner) {
                let message = format!(
                    "{table}.{key}: only used by family {:?}, but this configuration makes {:?} graphs (family)",
                    owner.name(),
                    other.name()
                );
                return Err(at(origin, text, value.span(), message));
            }
        }
    }
    let mut fixed = Vec::new();
    for (key, value) in &raw.scenario {
        check_key(origin, text, "scenario", key, value.span())?;
        if sweep_raw.contains_key(key) {
            return Err(at(
                origin,
                text,
                value.span(),
                format!("scenario.{key}: also swept in [sweep] or [quick.sweep]"),
            ));
        }
        fixed.push((key.clone(), to_json(origin, text, key, &format!("scenario.{key}"), value)?));
    }
    let mut sweep = Vec::new();
    for (key, value) in &sweep_raw {
        check_key(origin, text, "sweep", key, value.span())?;
        let values = sweep_values(origin, text, key, value)?;
        for (i, v) in values.iter().enumerate() {
            if values[..i]
                .iter()
                .any(|w| w.as_f64() == v.as_f64() && w.as_bool() == v.as_bool() && w.as_str() == v.as_str())
            {
                let message = format!("sweep.{key}: the value {} is listed twice", value_text(v));
                return Err(at(origin, text, value.span(), message));
            }
        }
        sweep.push((key.clone(), values));
    }
    let order = |k: &str| GENERATOR_KEYS.iter().chain(PARAM_KEYS.iter()).position(|g| *g == k).unwrap_or(usize::MAX);
    fixed.sort_by_key(|(k, _)| order(k));
    sweep.sort_by_key(|(k, _)| order(k));
    let config =
        ExperimentConfig { name: raw.name.unwrap_or_else(|| "experiment".into()), algos, solver, seeds, fixed, sweep };
    let settings: usize = config.sweep.iter().map(|(_, v)| v.len()).product();
    let runs = settings.saturating_mul(config.seeds.len()).saturating_mul(config.algos.len());
    if runs > MAX_RUNS {
        return Err(ExperimentError::config(format!("{origin}: {runs} runs planned, more than {MAX_RUNS}")));
    }
    Ok(config)
}

/// The families a configuration's graphs are of: its `family` setting or sweep, else
/// Erdős-Rényi.
fn families_of(
    origin: &str,
    text: &str,
    fixed: &BTreeMap<String, toml::Spanned<toml::Value>>,
    sweep: &BTreeMap<String, toml::Spanned<toml::Value>>,
) -> Result<Vec<GraphFamily>, ExperimentError> {
    let values = match (fixed.get("family"), sweep.get("family")) {
        (Some(value), None) => vec![to_json(origin, text, "family", "scenario.family", value)?],
        (None, Some(value)) => sweep_values(origin, text, "family", value)?,
        // Both: reported as "also swept" by the caller.
        _ => return Ok(vec![GraphFamily::ErdosRenyi]),
    };
    Ok(values.iter().filter_map(|v| v.as_str().and_then(GraphFamily::from_name)).collect())
}

fn check_key(
    origin: &str,
    text: &str,
    table: &str,
    key: &str,
    span: std::ops::Range<usize>,
) -> Result<(), ExperimentError> {
    if GENERATOR_KEYS.contains(&key) || PARAM_KEYS.contains(&key) {
        return Ok(());
    }
    let hint = if key == "seed" { " (graphs and seeds are set with graphs/first_seed or seeds)" } else { "" };
    Err(at(
        origin,
        text,
        span,
        format!(
            "{table}.{key}: not a scenario setting{hint}; known: {}, {}",
            GENERATOR_KEYS.join(", "),
            PARAM_KEYS.join(", ")
        ),
    ))
}

fn to_json(
    origin: &str,
    text: &str,
    key: &str,
    path: &str,
    value: &toml::Spanned<toml::Value>,
) -> Result<Value, ExperimentError> {
    if key == "loss_model" {
        return match value.get_ref() {
            toml::Value::String(name) if LossModel::from_name(name).is_some() => Ok(Value::from(name.as_str())),
            toml::Value::String(name) => Err(at(
                origin,
                text,
                value.span(),
                format!("{path}: unknown loss model {name:?} (known: {})", LossModel::names()),
            )),
            other => Err(at(
                origin,
                text,
                value.span(),
                format!("{path}: expected a loss model name ({}), found {}", LossModel::names(), other.type_str()),
            )),
        };
    }
    if key == "family" {
        return match value.get_ref() {
            toml::Value::String(name) if GraphFamily::from_name(name).is_some() => Ok(Value::from(name.as_str())),
            toml::Value::String(name) => Err(at(
                origin,
                text,
                value.span(),
                format!("{path}: unknown graph family {name:?} (known: {})", GraphFamily::names()),
            )),
            other => Err(at(
                origin,
                text,
                value.span(),
                format!("{path}: expected a graph family name ({}), found {}", GraphFamily::names(), other.type_str()),
            )),
        };
    }
    if key == "radio_budget_bytes" || key == "radio_delay_steps" {
        return match value.get_ref() {
            toml::Value::Integer(i) if *i >= 0 => Ok(Value::from(*i)),
            toml::Value::Integer(i) => Err(at(origin, text, value.span(), format!("{path}: {i} is negative"))),
            other => Err(at(
                origin,
                text,
                value.span(),
                format!("{path}: expected a whole number >= 0, found {}", other.type_str()),
            )),
        };
    }
    match value.get_ref() {
        toml::Value::Integer(i) => Ok(Value::from(*i)),
        toml::Value::Float(f) if f.is_finite() => Ok(Value::from(*f)),
        toml::Value::Boolean(b) => Ok(Value::from(*b)),
        other => Err(at(
            origin,
            text,
            value.span(),
            format!("{path}: expected a number or true/false, found {}", other.type_str()),
        )),
    }
}

/// Rounds away the binary noise of `from + i * step` (0.30000000000000004 -> 0.3).
fn tidy(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

fn sweep_values(
    origin: &str,
    text: &str,
    key: &str,
    value: &toml::Spanned<toml::Value>,
) -> Result<Vec<Value>, ExperimentError> {
    let path = format!("sweep.{key}");
    let err = |m: String| at(origin, text, value.span(), format!("{path}: {m}"));
    let values = match value.get_ref() {
        toml::Value::Table(_) if key == "loss_model" => return Err(err("a loss model is swept as a list".into())),
        toml::Value::Table(_) if key == "family" => return Err(err("a family is swept as a list".into())),
        toml::Value::Array(items) => {
            let mut out = Vec::new();
            for item in items {
                let spanned = toml::Spanned::new(value.span(), item.clone());
                out.push(to_json(origin, text, key, &path, &spanned)?);
            }
            out
        }
        toml::Value::Table(table) => {
            let number = |name: &str| -> Result<Option<f64>, ExperimentError> {
                match table.get(name) {
                    None => Ok(None),
                    Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
                    Some(toml::Value::Float(f)) if f.is_finite() => Ok(Some(*f)),
                    Some(_) => Err(err(format!("{name} must be a number"))),
                }
            };
            for k in table.keys() {
                if !["from", "to", "step", "count"].contains(&k.as_str()) {
                    return Err(err(format!("unknown range field {k:?} (from, to, step or count)")));
                }
            }
            let integers = ["from", "to", "step"].iter().all(|k| !matches!(table.get(*k), Some(toml::Value::Float(_))));
            let (Some(from), Some(to)) = (number("from")?, number("to")?) else {
                return Err(err("a range needs from and to".into()));
            };
            if to < from {
                return Err(err(format!("the range goes down (from {from} to {to})")));
            }
            let points: Vec<f64> = match (number("step")?, table.get("count")) {
                (Some(step), None) => {
                    if step <= 0.0 {
                        return Err(err("step must be greater than 0".into()));
                    }
                    let n = ((to - from) / step + 1e-9).floor() as usize + 1;
                    if n > MAX_RUNS {
                        return Err(err(format!("{n} values")));
                    }
                    (0..n).map(|i| tidy(from + i as f64 * step)).collect()
                }
                (None, Some(toml::Value::Integer(count))) if *count >= 1 && (*count as usize) <= MAX_RUNS => {
                    let count = *count as usize;
                    if count == 1 {
                        vec![from]
                    } else {
                        (0..count).map(|i| tidy(from + (to - from) * i as f64 / (count - 1) as f64)).collect()
                    }
                }
                (None, Some(_)) => return Err(err("count must be a whole number from 1".into())),
                (Some(_), Some(_)) => return Err(err("give step or count, not both".into())),
                (None, None) => return Err(err("a range needs step or count".into())),
            };
            let whole = integers && points.iter().all(|x| x.fract() == 0.0);
            points.into_iter().map(|x| if whole { Value::from(x as i64) } else { Value::from(x) }).collect()
        }
        other => {
            let spanned = toml::Spanned::new(value.span(), other.clone());
            vec![to_json(origin, text, key, &path, &spanned)?]
        }
    };
    if values.is_empty() {
        return Err(err("no values".into()));
    }
    Ok(values)
}

/// Reads a configuration file, or the built-in paper configuration for `None`.
pub fn load_config(path: Option<&Path>, quick: bool) -> Result<ExperimentConfig, ExperimentError> {
    let (origin, text) = read_config(path)?;
    parse_config(&origin, &text, quick)
}

/// The name errors give a configuration, and its text (the built-in one for `None`).
pub fn read_config(path: Option<&Path>) -> Result<(String, String), ExperimentError> {
    match path {
        None => Ok(("experiments/paper.toml (built in)".into(), PAPER_CONFIG.into())),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| ExperimentError::config(format!("{}: cannot read: {e}", path.display())))?;
            Ok((path.display().to_string(), text))
        }
    }
}

impl ExperimentConfig {
    /// Every combination of the swept values, the first key varying slowest.
    pub fn settings(&self) -> Vec<Setting> {
        let mut settings = vec![Setting { values: Vec::new() }];
        for (key, values) in &self.sweep {
            let mut next = Vec::with_capacity(settings.len() * values.len());
            for setting in &settings {
                for value in values {
                    let mut s = setting.clone();
                    s.values.push((key.clone(), value.clone()));
                    next.push(s);
                }
            }
            settings = next;
        }
        settings
    }

    /// The generator configuration of one setting and graph seed.
    pub fn generator(&self, setting: &Setting, seed: u64) -> Result<GeneratorConfig, String> {
        let mut value = serde_json::to_value(GeneratorConfig::default()).map_err(|e| e.to_string())?;
        for (key, v) in self.fixed.iter().chain(setting.values.iter()) {
            let target = if PARAM_KEYS.contains(&key.as_str()) { &mut value["params"] } else { &mut value };
            target[key.as_str()] = v.clone();
        }
        // A grid given as rows x columns has that many nodes unless n_nodes says otherwise.
        let given = |key: &str| self.fixed.iter().chain(setting.values.iter()).any(|(k, _)| k == key);
        if value["family"] == "grid" && !given("n_nodes") {
            if let (Some(rows), Some(cols)) = (value["grid_rows"].as_u64(), value["grid_cols"].as_u64()) {
                value["n_nodes"] = Value::from(rows.saturating_mul(cols));
            }
        }
        value["seed"] = Value::from(seed);
        value["params"]["seed"] = Value::from(seed);
        serde_json::from_value(value).map_err(|e| e.to_string())
    }

    /// Expands the configuration: generates every scenario (so a bad setting fails before any
    /// run) and lists the runs, setting by setting, seed by seed, algorithm by algorithm.
    pub fn plan(self) -> Result<Plan, ExperimentError> {
        let settings = self.settings();
        let mut scenarios = Vec::with_capacity(settings.len());
        for setting in &settings {
            let mut row = Vec::with_capacity(self.seeds.len());
            for &seed in &self.seeds {
                let generator = self.generator(setting, seed).map_err(|e| {
                    ExperimentError::config(format!("setting {}, graph seed {seed}: {e}", setting.label()))
                })?;
                let scenario = try_generate(&generator).map_err(|e| {
                    ExperimentError::config(format!("setting {}, graph seed {seed}: {e}", setting.label()))
                })?;
                row.push(scenario);
            }
            scenarios.push(row);
        }
        let hashes = scenarios.iter().map(|row| row.iter().map(Scenario::fingerprint).collect()).collect();
        let mut runs = Vec::new();
        for setting in 0..settings.len() {
            for (graph, &seed) in self.seeds.iter().enumerate() {
                for algo in 0..self.algos.len() {
                    runs.push(PlannedRun { index: runs.len(), setting, graph, seed, algo });
                }
            }
        }
        Ok(Plan { config: self, settings, scenarios, hashes, runs })
    }
}

#[cfg(test)]
mod tests;
