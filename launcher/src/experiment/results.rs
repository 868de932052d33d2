//! One row per run, the files they are written to (`results.jsonl`, `results.csv`), and the
//! statistics of `summary.md`.

use super::config::{describe, value_text, Style};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::BufRead;
use std::path::Path;

/// What one run gave. Everything but `planning_ms` and `wall_ms` is the same every time the
/// same run is made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The setting: every swept key and its value, in sweep order.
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
}

/// Reads the rows of an earlier, possibly interrupted, invocation. A torn last line (the
/// process was killed while writing it) is skipped; any other unreadable line is an error.
pub fn read_jsonl(path: &Path) -> Result<Vec<Row>, String> {
    let file = match std::fs::File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let lines: Vec<String> = std::io::BufReader::new(file)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let mut rows = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<Row>(line) {
            Ok(row) => rows.push(row),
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
    Ok(rows)
}

/// Fills in `ratio_to_oracle` from the oracle rows of the same scenarios.
pub fn fill_ratios(rows: &mut [Row]) {
    let oracle: BTreeMap<String, f64> = rows
        .iter()
        .filter(|r| r.algo == "oracle" && r.ok() && r.success_rate == 1.0 && r.total_cost > 0.0)
        .map(|r| (r.scenario_hash.clone(), r.total_cost))
        .collect();
    for row in rows {
        row.ratio_to_oracle =
            if row.ok() { oracle.get(&row.scenario_hash).map(|&o| round6(row.total_cost / o)) } else { None };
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

/// The rows as CSV: the swept keys first, then the fixed columns.
pub fn to_csv(rows: &[Row], sweep_keys: &[String]) -> String {
    let mut out = String::new();
    let mut header: Vec<String> = sweep_keys.to_vec();
    header.extend(
        [
            "seed",
            "algo",
            "solver",
            "mode",
            "scenario",
            "scenario_hash",
            "n_nodes",
            "n_robots",
            "n_types",
            "total_cost",
            "success_rate",
            "robots_at_goal",
            "steps",
            "end_reason",
            "supports",
            "planning_ms",
            "wall_ms",
            "messages",
            "delivered",
            "bytes",
            "ratio_to_oracle",
            "error",
        ]
        .map(String::from),
    );
    out.push_str(&header.join(","));
    out.push('\n');
    for row in rows {
        let mut fields: Vec<String> = sweep_keys
            .iter()
            .map(|k| row.setting.iter().find(|(key, _)| key == k).map(|(_, v)| value_text(v)).unwrap_or_default())
            .collect();
        fields.extend([
            row.seed.to_string(),
            row.algo.clone(),
            row.solver.clone(),
            row.mode.clone(),
            csv_field(&row.scenario),
            row.scenario_hash.clone(),
            row.n_nodes.to_string(),
            row.n_robots.to_string(),
            row.n_types.to_string(),
            format!("{:.6}", row.total_cost),
            format!("{:.4}", row.success_rate),
            row.robots_at_goal.to_string(),
            row.steps.to_string(),
            row.end_reason.clone(),
            row.supports.to_string(),
            format!("{:.3}", row.planning_ms),
            format!("{:.3}", row.wall_ms),
            row.messages.to_string(),
            row.delivered.to_string(),
            row.bytes.to_string(),
            row.ratio_to_oracle.map(|r| format!("{r:.6}")).unwrap_or_default(),
            csv_field(row.error.as_deref().unwrap_or("")),
        ]);
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    out
}

/// Mean and sample standard deviation (0 for a single value); `None` for no values.
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return Some((mean, 0.0));
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    Some((mean, var.sqrt()))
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
    pub steps: Option<f64>,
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
        steps: mean(&|r| r.steps as f64),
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

fn table_header(out: &mut String, first: &str) {
    let _ = writeln!(
        out,
        "| {first} | runs | cost (mean ± sd) | cost / oracle | success | steps | supports | messages | planning ms (mean ± sd) | wall ms |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
}

fn table_row(out: &mut String, first: &str, c: &Cell) {
    let runs = if c.failed > 0 { format!("{} ({} failed)", c.runs, c.failed) } else { c.runs.to_string() };
    let _ = writeln!(
        out,
        "| {first} | {runs} | {} | {} | {} | {} | {} | {} | {} | {} |",
        pm(c.cost, 3),
        c.ratio.map(|r| format!("{:.3}", r.0)).unwrap_or_else(|| "-".into()),
        c.success.map(|s| format!("{:.0}%", s * 100.0)).unwrap_or_else(|| "-".into()),
        opt(c.steps, 1),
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
    pub planned: usize,
    pub mode: &'a str,
    pub jobs: usize,
}

/// `summary.md`: pooled per algorithm, per value of every swept key, and per setting.
pub fn summary_markdown(rows: &[Row], ctx: &SummaryContext<'_>) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Experiment `{}`\n", ctx.name);
    let done = rows.len();
    let failed = rows.iter().filter(|r| !r.ok()).count();
    let graphs: std::collections::BTreeSet<u64> = rows.iter().map(|r| r.seed).collect();
    let _ = writeln!(
        out,
        "{done} of {} planned runs ({} settings x {} graphs x {} algorithms), {failed} failed; {} runs, {} jobs.",
        ctx.planned,
        ctx.settings.len(),
        graphs.len(),
        ctx.algos.len(),
        ctx.mode,
        ctx.jobs
    );
    if done < ctx.planned {
        let _ = writeln!(out, "\n**Partial:** the sweep was interrupted; run the same command again to finish it.");
    }
    let _ = writeln!(
        out,
        "\nCost: total over all robots (scenario units). Success: share of robots at their goal. \
         cost / oracle: mean over runs of the run's cost over the oracle's (full knowledge, central plan) on the same graph. \
         Planning ms: the robots' planning time added up (wall-clock, machine-dependent). \
         Means ± sample standard deviation over the runs in the cell.\n"
    );
    let _ = writeln!(out, "## All settings pooled\n");
    table_header(&mut out, "algo");
    for algo in ctx.algos {
        table_row(&mut out, algo, &cell(rows.iter().filter(|r| &r.algo == algo)));
    }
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
    if ctx.settings.len() > 1 {
        let _ = writeln!(out, "\n## Every setting\n");
        for setting in ctx.settings {
            let _ = writeln!(out, "### {}\n", describe(setting, Style::Heading));
            table_header(&mut out, "algo");
            for algo in ctx.algos {
                table_row(&mut out, algo, &cell(rows.iter().filter(|r| &r.algo == algo && &r.setting == setting)));
            }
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
mod tests {
    use super::*;

    pub(crate) fn row(algo: &str, hash: &str, cost: f64) -> Row {
        Row {
            setting: vec![("comm_factor".into(), Value::from(0.3))],
            seed: 1,
            algo: algo.into(),
            solver: "rhoca".into(),
            scenario: "s, \"quoted\"".into(),
            scenario_hash: hash.into(),
            n_nodes: 20,
            n_robots: 7,
            n_types: 2,
            total_cost: cost,
            total_cost_micro: (cost * 1e6) as i64,
            robots_at_goal: 7,
            success_rate: 1.0,
            steps: 4,
            end_reason: "all_home".into(),
            supports: 1,
            planning_ms: 1.5,
            wall_ms: 3.0,
            messages: 10,
            delivered: 20,
            bytes: 300,
            ratio_to_oracle: None,
            mode: "in-process".into(),
            error: None,
        }
    }

    #[test]
    fn mean_and_sample_sd() {
        assert_eq!(mean_sd(&[]), None);
        assert_eq!(mean_sd(&[3.0]), Some((3.0, 0.0)));
        let (m, sd) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
        assert_eq!(m, 5.0);
        assert!((sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn ratios_come_from_the_oracle_of_the_same_scenario() {
        let mut rows =
            vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0), row("naive", "a", 8.0)];
        rows[3].error = Some("boom".into());
        fill_ratios(&mut rows);
        assert_eq!(rows[0].ratio_to_oracle, Some(1.5));
        assert_eq!(rows[1].ratio_to_oracle, Some(1.0));
        assert_eq!(rows[2].ratio_to_oracle, None, "no oracle ran on b");
        assert_eq!(rows[3].ratio_to_oracle, None, "failed runs have no ratio");
    }

    #[test]
    fn csv_quotes_what_needs_quoting_and_has_one_column_per_header() {
        let text = to_csv(&[row("hpr", "a", 6.0)], &["comm_factor".into()]);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("comm_factor,seed,algo,"));
        assert!(lines[1].contains("\"s, \"\"quoted\"\"\""), "{}", lines[1]);
        assert!(lines[1].starts_with("0.3,1,hpr,rhoca,in-process,"));
    }

    #[test]
    fn jsonl_round_trips_and_a_torn_last_line_is_skipped() {
        let dir = std::env::temp_dir().join(format!("hpr-results-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("results.jsonl");
        let rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0)];
        let mut text = to_jsonl(&rows);
        text.push_str("{\"setting\":[[\"comm");
        std::fs::write(&path, &text).unwrap();
        assert_eq!(read_jsonl(&path).unwrap(), rows);
        std::fs::write(&path, format!("garbage\n{text}")).unwrap();
        let error = read_jsonl(&path).unwrap_err();
        assert!(error.contains("results.jsonl:1: not a result row"), "{error}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_summary_has_a_row_per_algorithm_and_marks_partial_sweeps() {
        let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0)];
        fill_ratios(&mut rows);
        let algos = vec!["hpr".to_string(), "oracle".to_string()];
        let sweep = vec![("comm_factor".to_string(), vec![Value::from(0.3)])];
        let settings = vec![vec![("comm_factor".to_string(), Value::from(0.3))]];
        let ctx = SummaryContext {
            name: "t",
            algos: &algos,
            sweep: &sweep,
            settings: &settings,
            planned: 4,
            mode: "in-process",
            jobs: 2,
        };
        let md = summary_markdown(&rows, &ctx);
        assert!(md.contains("| hpr | 2 | 5.500 ± 0.707 | 1.500 | 100% |"), "{md}");
        assert!(md.contains("| oracle | 1 | 4.000 ± 0.000 | 1.000 |"), "{md}");
        assert!(md.contains("**Partial:**"));
    }
}
