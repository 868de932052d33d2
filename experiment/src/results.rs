//! One row per run, the files they are written to (`results.jsonl`, `results.csv`), and the
//! statistics of `summary.md` (its paired tables are in `results/paired.rs`, their statistics in
//! [`super::stats`]).

use super::config::{describe, value_text, Style, GENERATOR_KEYS, PARAM_KEYS};
use super::stats::mean_sd;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::Path;

mod paired;

pub use paired::{paired_differences, Pairs};

/// What one run gave. Everything but `planning_ms` and `wall_ms` is the same every time the
/// same run is made. Written as a line of `results.jsonl` and of `results.csv`, with the same
/// columns in the same order (`columns`).
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// The setting: every swept key and its value, in sweep order (which is
    /// [`setting_keys`]' order). Its keys are columns of their own; `n_nodes`, `n_robots` and
    /// `n_types` are always columns, written from the fields below, so a row read back has
    /// only its other setting keys here (the outputs take every row's setting from the plan).
    pub setting: Vec<(String, Value)>,
    /// The graph's seed (also the run's seed).
    pub seed: u64,
    pub algo: String,
    pub solver: String,
    pub scenario: String,
    pub scenario_hash: String,
    pub n_nodes: u32,
    pub n_robots: u32,
    pub n_types: u32,
    pub total_cost: f64,
    pub total_cost_micro: i64,
    pub robots_at_goal: u32,
    pub success_rate: f64,
    pub steps: u32,
    /// Every robot at its goal at the end (written as 1 or 0).
    pub all_home: bool,
    /// The step at which the last robot arrived when every robot reached its goal, else
    /// `steps` (the run ended with robots out).
    pub makespan: u32,
    /// Flowtime: the sum over robots of the step at which each reached its goal, `steps` for a
    /// robot that did not.
    pub sum_of_arrival_steps: u64,
    pub end_reason: String,
    pub supports: u32,
    /// Planning time of all robots together (the agents' own measurement), ms.
    pub planning_ms: f64,
    /// The run from its first step to its last, ms.
    pub wall_ms: f64,
    /// Radio messages sent, deliveries, and bytes sent.
    pub messages: u64,
    pub delivered: u64,
    pub bytes: u64,
    /// This run's cost over the oracle's on the same scenario (filled in when the results
    /// are written; `None` without an oracle run or when it failed).
    pub ratio_to_oracle: Option<f64>,
    /// No plan of the scenario costs less: the relaxation bound (each robot's shortest path
    /// with every risky edge at its best supported cost), raised to the oracle's bound when an
    /// oracle ran on the scenario (filled in when the results are written).
    pub lower_bound: Option<f64>,
    /// Whether the oracle's cost on this scenario (`ratio_to_oracle`'s reference) is proven
    /// optimal; `None` without an oracle run.
    pub oracle_optimal: Option<bool>,
    /// The oracle's plan with the crossings whose supports the communication range would not
    /// allow paid alone (`world::report::OracleReport::beyond_range`): what the oracle's plan
    /// costs a team bound by the range. `None` without an oracle run or coordinates.
    pub oracle_in_range: Option<f64>,
    /// What the robots' walked paths would cost crossing every edge alone.
    pub alone_cost: f64,
    /// What supports saved: `alone_cost - total_cost`.
    pub support_savings: f64,
    /// The scenario's cost without coordination: every robot's shortest path alone.
    pub shortest_path_cost: f64,
    /// `multi-process` or `in-process`.
    pub mode: String,
    /// Why the run failed (then the numbers above are zero and it is left out of statistics).
    pub error: Option<String>,
}

impl Row {
    /// What identifies a run across invocations: the same scenario (hash covers every
    /// setting and the seed), algorithm and solver give the same result.
    pub fn key(&self) -> (String, String, String) {
        (self.scenario_hash.clone(), self.algo.clone(), self.solver.clone())
    }

    pub fn ok(&self) -> bool {
        self.error.is_none()
    }

    /// Fills in the run's outcome from its summary: costs, arrivals and counters.
    pub fn set_outcome(&mut self, s: &world::report::Summary) {
        self.total_cost = s.total_cost;
        self.total_cost_micro = s.total_cost_micro;
        self.robots_at_goal = s.robots_at_goal;
        self.success_rate = s.success_rate;
        self.steps = s.steps;
        let arrivals = arrivals(s);
        self.all_home = arrivals.all_home;
        self.makespan = arrivals.makespan;
        self.sum_of_arrival_steps = arrivals.sum_of_arrival_steps;
        self.end_reason = s.end_reason.name().to_string();
        self.supports = s.supports;
        self.planning_ms = s.timing.planning_ms;
        self.wall_ms = s.timing.wall_ms;
        self.messages = s.messages.sent;
        self.delivered = s.messages.delivered;
        self.bytes = s.messages.bytes;
        if let Some(oracle) = &s.oracle {
            self.lower_bound = Some(self.lower_bound.map_or(oracle.lower_bound, |b| b.max(oracle.lower_bound)));
            self.oracle_optimal = Some(oracle.optimal);
            self.oracle_in_range =
                oracle.beyond_range.map(|b| tcgre::cost_to_f64(s.total_cost_micro + b.savings_micro));
        }
    }

    /// Fills in the references of the scenario (`lower_bound` from the relaxation,
    /// `shortest_path_cost`) and, from the run's summary, how its cost splits (`alone_cost`,
    /// `support_savings`).
    pub fn set_references(&mut self, problem: &tcgre::Problem, summary: Option<&world::report::Summary>) {
        let mut cache = tcgre::DistanceCache::new();
        self.lower_bound = tcgre::exact::relaxation_bound(problem, &mut cache).ok().map(tcgre::cost_to_f64);
        self.shortest_path_cost = tcgre::nocoord::no_coordination_cost(problem).map_or(0.0, tcgre::cost_to_f64);
        let Some(summary) = summary else { return };
        let graph = &problem.graph;
        let alone: tcgre::Cost = summary
            .robots
            .iter()
            .filter_map(|robot| {
                let robot_type = problem.robots.get(robot.id as usize)?.robot_type;
                let walked = robot.path.windows(2).filter(|w| w[0] != w[1]);
                walked
                    .map(|w| Some(graph.edges[graph.edge_between(w[0], w[1], robot_type)? as usize].cost[robot_type]))
                    .sum::<Option<tcgre::Cost>>()
            })
            .sum();
        self.alone_cost = tcgre::cost_to_f64(alone);
        self.support_savings = tcgre::cost_to_f64(alone - summary.total_cost_micro);
    }
}

/// The MAPF measures of a run (docs/experiments.md).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Arrivals {
    pub all_home: bool,
    pub makespan: u32,
    pub sum_of_arrival_steps: u64,
}

/// A robot's arrival is the step from which on it stayed at its goal (MAPF's arrival time:
/// read from its path, so an `oracle` robot that waits at its goal for the team's plan to end
/// arrived when it got there, and one that passed through its goal and left arrived later);
/// a robot that did not reach its goal counts the run's steps.
pub fn arrivals(s: &world::report::Summary) -> Arrivals {
    let arrival = |r: &world::report::RobotReport| {
        if !r.reached {
            return s.steps;
        }
        match r.path.last() {
            Some(&last) if last == r.goal => {
                let stayed = r.path.iter().rev().take_while(|&&node| node == r.goal).count();
                (r.path.len() - stayed) as u32
            }
            _ => r.arrival_step.unwrap_or(s.steps),
        }
    };
    let all_home = s.robots.iter().all(|r| r.reached);
    Arrivals {
        all_home,
        makespan: if all_home { s.robots.iter().map(arrival).max().unwrap_or(0) } else { s.steps },
        sum_of_arrival_steps: s.robots.iter().map(|r| arrival(r) as u64).sum(),
    }
}

/// The setting keys in the order of their columns: the generator's settings, then the run
/// parameters ([`GENERATOR_KEYS`], [`PARAM_KEYS`]; the order a configuration's sweep is kept
/// in too).
fn setting_keys() -> impl Iterator<Item = &'static str> {
    GENERATOR_KEYS.iter().chain(PARAM_KEYS.iter()).copied()
}

/// The setting keys every row has a value of (the scenario's own numbers), swept or not: they
/// are always columns.
const ALWAYS_SETTINGS: [&str; 3] = ["n_nodes", "n_robots", "n_types"];

/// Where a setting key's column goes among the setting columns.
fn setting_rank(key: &str) -> usize {
    setting_keys().position(|k| k == key).unwrap_or(usize::MAX)
}

/// The setting columns of a file whose rows have the swept keys `keys`: [`ALWAYS_SETTINGS`]
/// and `keys`, each once, in [`setting_keys`]' order whatever order `keys` come in.
fn setting_columns<'a>(keys: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut columns: Vec<String> = ALWAYS_SETTINGS.iter().map(|k| k.to_string()).collect();
    for key in keys {
        if !columns.iter().any(|c| c == key) {
            columns.push(key.to_string());
        }
    }
    // Stable: keys outside the known ones (none in practice) stay in their order, last.
    columns.sort_by_key(|k| setting_rank(k));
    columns
}

/// A setting column's value in `row`: the row's own number for [`ALWAYS_SETTINGS`], else its
/// setting's (`None` when the row's setting lacks the key).
fn setting_value(row: &Row, key: &str) -> Option<Value> {
    match key {
        "n_nodes" => Some(Value::from(row.n_nodes)),
        "n_robots" => Some(Value::from(row.n_robots)),
        "n_types" => Some(Value::from(row.n_types)),
        _ => row.setting.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone()),
    }
}

/// A column of both files after the settings: its name, its JSON value and its CSV text.
struct Column {
    name: &'static str,
    json: fn(&Row) -> Value,
    csv: fn(&Row) -> String,
}

const fn column(name: &'static str, json: fn(&Row) -> Value, csv: fn(&Row) -> String) -> Column {
    Column { name, json, csv }
}

/// The columns after the settings, in order: the run (seed, algorithm, how it was made, the
/// scenario), then its measures.
const COLUMNS: [Column; 29] = [
    column("seed", |r| Value::from(r.seed), |r| r.seed.to_string()),
    column("algo", |r| Value::from(r.algo.as_str()), |r| csv_field(&r.algo)),
    column("solver", |r| Value::from(r.solver.as_str()), |r| csv_field(&r.solver)),
    column("mode", |r| Value::from(r.mode.as_str()), |r| csv_field(&r.mode)),
    column("scenario", |r| Value::from(r.scenario.as_str()), |r| csv_field(&r.scenario)),
    column("scenario_hash", |r| Value::from(r.scenario_hash.as_str()), |r| r.scenario_hash.clone()),
    column("total_cost", |r| Value::from(r.total_cost), |r| format!("{:.6}", r.total_cost)),
    column("total_cost_micro", |r| Value::from(r.total_cost_micro), |r| r.total_cost_micro.to_string()),
    column("success_rate", |r| Value::from(r.success_rate), |r| format!("{:.4}", r.success_rate)),
    column("robots_at_goal", |r| Value::from(r.robots_at_goal), |r| r.robots_at_goal.to_string()),
    column("all_home", |r| Value::from(u8::from(r.all_home)), |r| u8::from(r.all_home).to_string()),
    column("steps", |r| Value::from(r.steps), |r| r.steps.to_string()),
    column("makespan", |r| Value::from(r.makespan), |r| r.makespan.to_string()),
    column("sum_of_arrival_steps", |r| Value::from(r.sum_of_arrival_steps), |r| r.sum_of_arrival_steps.to_string()),
    column("end_reason", |r| Value::from(r.end_reason.as_str()), |r| csv_field(&r.end_reason)),
    column("supports", |r| Value::from(r.supports), |r| r.supports.to_string()),
    column("planning_ms", |r| Value::from(r.planning_ms), |r| format!("{:.3}", r.planning_ms)),
    column("wall_ms", |r| Value::from(r.wall_ms), |r| format!("{:.3}", r.wall_ms)),
    column("messages", |r| Value::from(r.messages), |r| r.messages.to_string()),
    column("delivered", |r| Value::from(r.delivered), |r| r.delivered.to_string()),
    column("bytes", |r| Value::from(r.bytes), |r| r.bytes.to_string()),
    column(
        "ratio_to_oracle",
        |r| r.ratio_to_oracle.map_or(Value::Null, Value::from),
        |r| r.ratio_to_oracle.map(|x| format!("{x:.6}")).unwrap_or_default(),
    ),
    column(
        "lower_bound",
        |r| r.lower_bound.map_or(Value::Null, Value::from),
        |r| r.lower_bound.map(|x| format!("{x:.6}")).unwrap_or_default(),
    ),
    column(
        "oracle_optimal",
        |r| r.oracle_optimal.map_or(Value::Null, |o| Value::from(u8::from(o))),
        |r| r.oracle_optimal.map(|o| u8::from(o).to_string()).unwrap_or_default(),
    ),
    column(
        "oracle_in_range",
        |r| r.oracle_in_range.map_or(Value::Null, Value::from),
        |r| r.oracle_in_range.map(|x| format!("{x:.6}")).unwrap_or_default(),
    ),
    column("alone_cost", |r| Value::from(r.alone_cost), |r| format!("{:.6}", r.alone_cost)),
    column("support_savings", |r| Value::from(r.support_savings), |r| format!("{:.6}", r.support_savings)),
    column("shortest_path_cost", |r| Value::from(r.shortest_path_cost), |r| format!("{:.6}", r.shortest_path_cost)),
    // Empty for a run without failure: a string column all the same (docs/experiments.md).
    column(
        "error",
        |r| r.error.as_deref().map_or(Value::Null, Value::from),
        |r| csv_field(r.error.as_deref().unwrap_or("")),
    ),
];

/// Every column name of a file whose rows have the swept keys `keys`, in order: the setting
/// columns ([`setting_columns`]), then [`COLUMNS`]. `results.csv`'s header; the keys of every
/// line of `results.jsonl`, in the same order.
fn columns<'a>(keys: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut names = setting_columns(keys);
    names.extend(COLUMNS.iter().map(|c| c.name.to_string()));
    names
}

/// A line of `results.jsonl`: one flat object, its keys [`columns`] of the row's setting, in
/// that order (`{"n_nodes": 20, "n_robots": 7, "n_types": 2, "comm_factor": 0.3, "seed": 1,
/// ...}`).
impl Serialize for Row {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let settings = setting_columns(self.setting.iter().map(|(k, _)| k.as_str()));
        let mut map = serializer.serialize_map(Some(settings.len() + COLUMNS.len()))?;
        for key in &settings {
            map.serialize_entry(key, &setting_value(self, key).unwrap_or(Value::Null))?;
        }
        for column in &COLUMNS {
            map.serialize_entry(column.name, &(column.json)(self))?;
        }
        map.end()
    }
}

/// A line as written now (setting keys as columns), or by an older hpr (a `setting` object of
/// the swept keys, or a list of pairs, beside the other fields).
#[derive(Deserialize)]
struct Line {
    #[serde(default, with = "setting_object")]
    setting: Option<Vec<(String, Value)>>,
    seed: u64,
    algo: String,
    solver: String,
    scenario: String,
    scenario_hash: String,
    n_nodes: u32,
    n_robots: u32,
    n_types: u32,
    total_cost: f64,
    total_cost_micro: i64,
    robots_at_goal: u32,
    success_rate: f64,
    steps: u32,
    #[serde(with = "zero_one")]
    all_home: bool,
    makespan: u32,
    sum_of_arrival_steps: u64,
    end_reason: String,
    supports: u32,
    planning_ms: f64,
    wall_ms: f64,
    messages: u64,
    delivered: u64,
    bytes: u64,
    ratio_to_oracle: Option<f64>,
    lower_bound: Option<f64>,
    #[serde(default, with = "zero_one_option")]
    oracle_optimal: Option<bool>,
    #[serde(default)]
    oracle_in_range: Option<f64>,
    alone_cost: f64,
    support_savings: f64,
    shortest_path_cost: f64,
    mode: String,
    error: Option<String>,
    /// The setting columns (and any column this version does not know).
    #[serde(flatten)]
    rest: BTreeMap<String, Value>,
}

impl<'de> Deserialize<'de> for Row {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Row, D::Error> {
        let line = Line::deserialize(deserializer)?;
        let setting = match line.setting {
            Some(setting) => setting,
            None => {
                let mut setting: Vec<(String, Value)> = line
                    .rest
                    .into_iter()
                    .filter(|(k, _)| setting_keys().any(|s| s == k) && !ALWAYS_SETTINGS.contains(&k.as_str()))
                    .collect();
                setting.sort_by_key(|(k, _)| setting_rank(k));
                setting
            }
        };
        Ok(Row {
            setting,
            seed: line.seed,
            algo: line.algo,
            solver: line.solver,
            scenario: line.scenario,
            scenario_hash: line.scenario_hash,
            n_nodes: line.n_nodes,
            n_robots: line.n_robots,
            n_types: line.n_types,
            total_cost: line.total_cost,
            total_cost_micro: line.total_cost_micro,
            robots_at_goal: line.robots_at_goal,
            success_rate: line.success_rate,
            steps: line.steps,
            all_home: line.all_home,
            makespan: line.makespan,
            sum_of_arrival_steps: line.sum_of_arrival_steps,
            end_reason: line.end_reason,
            supports: line.supports,
            planning_ms: line.planning_ms,
            wall_ms: line.wall_ms,
            messages: line.messages,
            delivered: line.delivered,
            bytes: line.bytes,
            ratio_to_oracle: line.ratio_to_oracle,
            lower_bound: line.lower_bound,
            oracle_optimal: line.oracle_optimal,
            oracle_in_range: line.oracle_in_range,
            alone_cost: line.alone_cost,
            support_savings: line.support_savings,
            shortest_path_cost: line.shortest_path_cost,
            mode: line.mode,
            error: line.error,
        })
    }
}

/// The `setting` of an older hpr's line: an object of the swept keys in sweep order
/// (`{"n_types": 2, "comm_factor": 0.3}`), read in the file's order, or a list of pairs.
mod setting_object {
    use serde::de::{MapAccess, SeqAccess, Visitor};
    use serde::Deserializer;
    use serde_json::Value;

    struct Pairs;

    impl<'de> Visitor<'de> for Pairs {
        type Value = Option<Vec<(String, Value)>>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object of swept keys and their values")
        }

        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some((key, value)) = map.next_entry::<String, Value>()? {
                out.push((key, value));
            }
            Ok(Some(out))
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(pair) = seq.next_element::<(String, Value)>()? {
                out.push(pair);
            }
            Ok(Some(out))
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Option<Vec<(String, Value)>>, D::Error> {
        deserializer.deserialize_any(Pairs)
    }
}

/// A flag written as 1 or 0 (pandas reads it as a number, as in the CSV).
mod zero_one {
    use serde::{Deserialize, Deserializer};

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<bool, D::Error> {
        match u8::deserialize(deserializer)? {
            0 => Ok(false),
            1 => Ok(true),
            other => Err(serde::de::Error::custom(format!("expected 0 or 1, found {other}"))),
        }
    }
}

mod zero_one_option {
    use serde::{Deserialize, Deserializer};

    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Option<bool>, D::Error> {
        match Option::<u8>::deserialize(deserializer)? {
            None => Ok(None),
            Some(0) => Ok(Some(false)),
            Some(1) => Ok(Some(true)),
            Some(other) => Err(serde::de::Error::custom(format!("expected 0 or 1, found {other}"))),
        }
    }
}

/// Columns added since the first `results.jsonl`: a row without one of them was written by an
/// older hpr and its run is made again.
const OUTDATED_WITHOUT: [&str; 2] = ["makespan", "alone_cost"];

/// What [`read_jsonl`] found.
#[derive(Debug, Default, PartialEq)]
pub struct ReadRows {
    pub rows: Vec<Row>,
    /// Rows written by an older version of hpr, without the measures this one writes
    /// (`makespan`, `alone_cost` and the rest): left out, so their runs are made again.
    pub outdated: usize,
}

/// Reads the rows of an earlier, possibly interrupted, invocation. A torn last line (the
/// process was killed while writing it) is skipped, and so are rows of an older version
/// (counted); any other unreadable line is an error.
pub fn read_jsonl(path: &Path) -> Result<ReadRows, String> {
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(ReadRows::default()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut read = ReadRows::default();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        // The row is read from the text, not from a `Value`, whose objects sort their keys:
        // the setting keeps the file's (sweep) order.
        let parsed = serde_json::from_str::<Value>(line).and_then(|value| {
            let outdated = value.as_object().is_some_and(|o| {
                o.contains_key("total_cost") && OUTDATED_WITHOUT.iter().any(|column| !o.contains_key(*column))
            });
            if outdated {
                Ok(None)
            } else {
                serde_json::from_str::<Row>(line).map(Some)
            }
        });
        match parsed {
            Ok(Some(row)) => read.rows.push(row),
            Ok(None) => read.outdated += 1,
            Err(_) if i + 1 == lines.len() => {}
            Err(e) => {
                return Err(format!(
                    "{}:{}: not a result row ({e}); move the file away to start the experiment afresh",
                    path.display(),
                    i + 1
                ))
            }
        }
    }
    Ok(read)
}

/// Fills in `ratio_to_oracle`, `oracle_optimal` and `oracle_in_range` from the oracle rows of
/// the same scenarios, and gives every row of a scenario the best `lower_bound` any of its rows
/// holds.
pub fn fill_ratios(rows: &mut [Row]) {
    let oracle: BTreeMap<String, (f64, Option<bool>, Option<f64>)> = rows
        .iter()
        .filter(|r| {
            agent::algorithms::is_full_knowledge(&r.algo) && r.ok() && r.success_rate == 1.0 && r.total_cost > 0.0
        })
        .map(|r| (r.scenario_hash.clone(), (r.total_cost, r.oracle_optimal, r.oracle_in_range)))
        .collect();
    let mut bounds: BTreeMap<String, f64> = BTreeMap::new();
    for row in rows.iter().filter(|r| r.ok()) {
        if let Some(bound) = row.lower_bound {
            let best = bounds.entry(row.scenario_hash.clone()).or_insert(bound);
            *best = best.max(bound);
        }
    }
    for row in rows {
        let reference = oracle.get(&row.scenario_hash);
        row.ratio_to_oracle = if row.ok() { reference.map(|&(o, _, _)| round6(row.total_cost / o)) } else { None };
        row.oracle_optimal = reference.and_then(|&(_, optimal, _)| optimal);
        row.oracle_in_range = reference.and_then(|&(_, _, in_range)| in_range);
        row.lower_bound = bounds.get(&row.scenario_hash).copied().or(row.lower_bound);
    }
}

fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The rows as JSON lines.
pub fn to_jsonl(rows: &[Row]) -> String {
    let mut out = String::new();
    for row in rows {
        out.push_str(&serde_json::to_string(row).expect("rows serialise"));
        out.push('\n');
    }
    out
}

fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The rows as CSV, one line per row under a header of [`columns`] of `sweep_keys` (every name
/// once: a swept `n_types` is the `n_types` column).
pub fn to_csv(rows: &[Row], sweep_keys: &[String]) -> String {
    let settings = setting_columns(sweep_keys.iter().map(String::as_str));
    let mut out = columns(settings.iter().map(String::as_str)).join(",");
    out.push('\n');
    for row in rows {
        let mut fields: Vec<String> = settings
            .iter()
            .map(|k| setting_value(row, k).map(|v| csv_field(&value_text(&v))).unwrap_or_default())
            .collect();
        fields.extend(COLUMNS.iter().map(|c| (c.csv)(row)));
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

/// Statistics of a set of rows of one algorithm.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub runs: usize,
    pub failed: usize,
    pub cost: Option<(f64, f64)>,
    pub planning_ms: Option<(f64, f64)>,
    pub wall_ms: Option<(f64, f64)>,
    pub success: Option<f64>,
    /// Share of runs in which every robot reached its goal.
    pub all_home: Option<f64>,
    pub steps: Option<f64>,
    /// Mean of `sum_of_arrival_steps`.
    pub flowtime: Option<f64>,
    pub supports: Option<f64>,
    pub messages: Option<f64>,
    pub ratio: Option<(f64, f64)>,
}

pub fn cell<'a>(rows: impl Iterator<Item = &'a Row>) -> Cell {
    let rows: Vec<&Row> = rows.collect();
    let ok: Vec<&&Row> = rows.iter().filter(|r| r.ok()).collect();
    let take = |f: &dyn Fn(&Row) -> f64| ok.iter().map(|r| f(r)).collect::<Vec<f64>>();
    let mean = |f: &dyn Fn(&Row) -> f64| mean_sd(&take(f)).map(|m| m.0);
    let ratios: Vec<f64> = ok.iter().filter_map(|r| r.ratio_to_oracle).collect();
    Cell {
        runs: rows.len(),
        failed: rows.len() - ok.len(),
        cost: mean_sd(&take(&|r| r.total_cost)),
        planning_ms: mean_sd(&take(&|r| r.planning_ms)),
        wall_ms: mean_sd(&take(&|r| r.wall_ms)),
        success: mean(&|r| r.success_rate),
        all_home: mean(&|r| f64::from(u8::from(r.all_home))),
        steps: mean(&|r| r.steps as f64),
        flowtime: mean(&|r| r.sum_of_arrival_steps as f64),
        supports: mean(&|r| r.supports as f64),
        messages: mean(&|r| r.messages as f64),
        ratio: mean_sd(&ratios),
    }
}

fn pm(value: Option<(f64, f64)>, digits: usize) -> String {
    match value {
        Some((m, sd)) => format!("{m:.digits$} ± {sd:.digits$}"),
        None => "-".into(),
    }
}

fn opt(value: Option<f64>, digits: usize) -> String {
    value.map(|v| format!("{v:.digits$}")).unwrap_or_else(|| "-".into())
}

/// A share as a percentage: `100%` only when it is all, never rounded up to it.
fn percent(value: Option<f64>) -> String {
    match value {
        None => "-".into(),
        Some(s) if s >= 1.0 => "100%".into(),
        Some(s) => {
            let text = format!("{:.1}%", s * 100.0);
            if text == "100.0%" {
                ">99.9%".into()
            } else {
                text
            }
        }
    }
}

fn table_header(out: &mut String, first: &str) {
    let _ = writeln!(
        out,
        "| {first} | runs | cost (mean ± sd) | cost / oracle | success | all home | steps | flowtime | supports | messages | planning ms (mean ± sd) | wall ms |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
}

fn table_row(out: &mut String, first: &str, c: &Cell) {
    let runs = if c.failed > 0 { format!("{} ({} failed)", c.runs, c.failed) } else { c.runs.to_string() };
    let _ = writeln!(
        out,
        "| {first} | {runs} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
        pm(c.cost, 3),
        c.ratio.map(|r| format!("{:.3}", r.0)).unwrap_or_else(|| "-".into()),
        percent(c.success),
        percent(c.all_home),
        opt(c.steps, 1),
        opt(c.flowtime, 1),
        opt(c.supports, 1),
        opt(c.messages, 0),
        pm(c.planning_ms, 2),
        opt(c.wall_ms.map(|w| w.0), 1),
    );
}

/// Everything `summary.md` needs to know besides the rows.
pub struct SummaryContext<'a> {
    pub name: &'a str,
    pub algos: &'a [String],
    pub sweep: &'a [(String, Vec<Value>)],
    pub settings: &'a [Vec<(String, Value)>],
    /// The runs the summary should cover (a shard's share, or the whole plan).
    pub planned: usize,
    /// How the rows were made, the end of the counts line: `in-process runs, 2 jobs` (the only
    /// words that differ between a sweep and the merge of its shards).
    pub made: &'a str,
    /// A paragraph after the counts line (a shard says which it is); empty for none.
    pub note: &'a str,
    /// What to do when runs are missing, after `**Partial:**`.
    pub partial: &'a str,
}

/// `summary.md`: pooled per algorithm, per value of every swept key, and per setting.
/// How far the oracle can be trusted as the optimum: on how many of its runs its cost is proven
/// optimal, and its mean cost over the scenarios' lower bounds. `None` without oracle runs.
fn reference_line(rows: &[Row]) -> Option<String> {
    let oracle: Vec<&Row> = rows.iter().filter(|r| agent::algorithms::is_full_knowledge(&r.algo) && r.ok()).collect();
    if oracle.is_empty() {
        return None;
    }
    let proven = oracle.iter().filter(|r| r.oracle_optimal == Some(true)).count();
    let ratios: Vec<f64> =
        oracle.iter().filter_map(|r| r.lower_bound.filter(|&b| b > 0.0).map(|b| r.total_cost / b)).collect();
    let ratio = mean_sd(&ratios).map_or("-".to_string(), |(m, _)| format!("{m:.3}"));
    Some(format!(
        "The oracle's cost is proven optimal on {proven} of its {} runs (JSG or the exact search over serial \
         plans finished); its mean cost over the scenario's lower bound (`lower_bound`) is {ratio}.",
        oracle.len()
    ))
}

pub fn summary_markdown(rows: &[Row], ctx: &SummaryContext<'_>) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Experiment `{}`\n", ctx.name);
    let done = rows.len();
    let failed = rows.iter().filter(|r| !r.ok()).count();
    let graphs: std::collections::BTreeSet<u64> = rows.iter().map(|r| r.seed).collect();
    let _ = writeln!(
        out,
        "{done} of {} planned runs ({} settings x {} graphs x {} algorithms), {failed} failed; {}.",
        ctx.planned,
        ctx.settings.len(),
        graphs.len(),
        ctx.algos.len(),
        ctx.made,
    );
    if !ctx.note.is_empty() {
        let _ = writeln!(out, "\n{}", ctx.note);
    }
    if done < ctx.planned {
        let _ = writeln!(out, "\n**Partial:** {}", ctx.partial);
    }
    if let Some(line) = reference_line(rows) {
        let _ = writeln!(out, "\n{line}");
    }
    let _ = writeln!(
        out,
        "\nCost: total over all robots (scenario units). Success: share of robots at their goal. \
         All home: share of runs in which every robot reached its goal. \
         Steps: the run's length (its makespan when all are home). \
         Flowtime: the sum over robots of the step each arrived at (the run's steps for a robot that did not). \
         cost / oracle: mean over runs of the run's cost over the oracle's (full knowledge, central plan) on the same graph. \
         Planning ms: the robots' planning time added up (wall-clock, machine-dependent). \
         Means ± sample standard deviation over the runs in the cell, descriptive: the runs of one graph \
         in different settings are not independent.\n"
    );
    let _ = writeln!(out, "## All settings pooled\n");
    table_header(&mut out, "algo");
    for algo in ctx.algos {
        table_row(&mut out, algo, &cell(rows.iter().filter(|r| &r.algo == algo)));
    }
    let setting_tests = (ctx.settings.len() > 1).then(|| paired::SettingTests::new(rows, ctx.settings, ctx.algos));
    paired::section(&mut out, rows, ctx.algos, setting_tests.as_ref());
    paired::gap_section(&mut out, rows, ctx.algos);
    for (key, values) in ctx.sweep {
        if values.len() < 2 {
            continue;
        }
        let _ = writeln!(out, "\n## By {key} (other settings pooled)\n");
        table_header(&mut out, &format!("{key} / algo"));
        for value in values {
            for algo in ctx.algos {
                let c = cell(
                    rows.iter().filter(|r| &r.algo == algo && r.setting.iter().any(|(k, v)| k == key && v == value)),
                );
                table_row(&mut out, &format!("{} / {algo}", value_text(value)), &c);
            }
        }
    }
    if let Some(setting_tests) = &setting_tests {
        let _ = writeln!(out, "\n## Every setting\n");
        for (s, setting) in ctx.settings.iter().enumerate() {
            let _ = writeln!(out, "### {}\n", describe(setting, Style::Heading));
            table_header(&mut out, "algo");
            for algo in ctx.algos {
                table_row(&mut out, algo, &cell(rows.iter().filter(|r| &r.algo == algo && &r.setting == setting)));
            }
            setting_tests.table(&mut out, s);
            out.push('\n');
        }
    }
    let errors: Vec<&Row> = rows.iter().filter(|r| !r.ok()).collect();
    if !errors.is_empty() {
        let _ = writeln!(out, "\n## Failed runs\n");
        for row in errors {
            let _ = writeln!(
                out,
                "- {} seed {} {}: {}",
                describe(&row.setting, Style::Label),
                row.seed,
                row.algo,
                row.error.as_deref().unwrap_or("")
            );
        }
    }
    out
}

#[cfg(test)]
mod tests;
