//! The paired parts of `summary.md`: every algorithm against every reference, per graph (the
//! independent unit) and per run (descriptive), the per-setting tests with Benjamini and
//! Hochberg's q, and the share of the gap to the oracle an algorithm closes.

use super::Row;
use crate::config::{describe, Style};
use crate::stats;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// A run's place in the design: its setting (as a label) and its graph seed.
type RunKey = (String, u64);

fn run_key(row: &Row) -> RunKey {
    (describe(&row.setting, Style::Label), row.seed)
}

/// The runs of `algo` in `rows` that did not fail, by setting and graph seed.
fn runs_of<'a>(rows: &[&'a Row], algo: &str) -> BTreeMap<RunKey, &'a Row> {
    rows.iter().filter(|r| r.algo == algo && r.ok()).map(|r| (run_key(r), *r)).collect()
}

/// The pairs of an algorithm and a reference: the two runs of one setting and graph seed,
/// both without failure.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pairs {
    /// The graph seed and the difference `algo - reference` of total cost (micro-units) of
    /// every pair, in the order of the algorithm's rows.
    pub diffs: Vec<(u64, i64)>,
    /// Pairs with a run that did not bring every robot home.
    pub not_home: usize,
}

impl Pairs {
    pub fn differences(&self) -> Vec<i64> {
        self.diffs.iter().map(|&(_, d)| d).collect()
    }

    /// Each graph's mean difference, in the order of the seeds.
    pub fn graph_means(&self) -> Vec<stats::ExactMean> {
        stats::unit_means(self.diffs.iter().copied())
    }
}

/// The pairs of `algo` against `reference` among `rows`.
pub fn paired_differences(rows: &[&Row], algo: &str, reference: &str) -> Pairs {
    let references = runs_of(rows, reference);
    let mut pairs = Pairs::default();
    for row in rows.iter().filter(|r| r.algo == algo && r.ok()) {
        if let Some(base) = references.get(&run_key(row)) {
            pairs.diffs.push((row.seed, row.total_cost_micro - base.total_cost_micro));
            if !(row.all_home && base.all_home) {
                pairs.not_home += 1;
            }
        }
    }
    pairs
}

/// Every algorithm of `algos` against every reference among them, `(algo, reference)`,
/// reference by reference in their rank order; none without a reference or a second algorithm.
fn comparisons(algos: &[String]) -> Vec<(&str, &str)> {
    if algos.len() < 2 {
        return Vec::new();
    }
    agent::algorithms::references()
        .into_iter()
        .filter_map(|r| algos.iter().find(|a| *a == r).map(String::as_str))
        .flat_map(|reference| algos.iter().filter(move |a| *a != reference).map(move |a| (a.as_str(), reference)))
        .collect()
}

/// One comparison on a set of rows, per graph.
struct Test {
    by_graph: Option<stats::ByUnit>,
    not_home: usize,
    /// Benjamini and Hochberg's q in its family (the per-setting tests of the comparison).
    q: Option<f64>,
}

impl Test {
    fn new(rows: &[&Row], algo: &str, reference: &str) -> Test {
        let pairs = paired_differences(rows, algo, reference);
        Test { by_graph: stats::paired_by_unit(&pairs.graph_means()), not_home: pairs.not_home, q: None }
    }

    fn p(&self) -> Option<f64> {
        Some(self.by_graph.as_ref()?.wilcoxon.as_ref()?.p)
    }
}

/// The tests of every comparison in every setting, with q over the settings of each
/// comparison.
pub(super) struct SettingTests<'a> {
    comparisons: Vec<(&'a str, &'a str)>,
    /// `tests[setting][comparison]`.
    tests: Vec<Vec<Test>>,
}

impl<'a> SettingTests<'a> {
    pub(super) fn new(rows: &[Row], settings: &[Vec<(String, Value)>], algos: &'a [String]) -> SettingTests<'a> {
        let comparisons = comparisons(algos);
        let mut tests: Vec<Vec<Test>> = settings
            .iter()
            .map(|setting| {
                let in_setting: Vec<&Row> = rows.iter().filter(|r| &r.setting == setting).collect();
                comparisons.iter().map(|&(algo, reference)| Test::new(&in_setting, algo, reference)).collect()
            })
            .collect();
        for c in 0..comparisons.len() {
            let family: Vec<(usize, f64)> =
                tests.iter().enumerate().filter_map(|(s, row)| Some((s, row[c].p()?))).collect();
            let q = stats::benjamini_hochberg(&family.iter().map(|&(_, p)| p).collect::<Vec<_>>());
            for (&(s, _), q) in family.iter().zip(q) {
                tests[s][c].q = Some(q);
            }
        }
        SettingTests { comparisons, tests }
    }

    /// The paired table of setting `s` (nothing without comparisons).
    pub(super) fn table(&self, out: &mut String, s: usize) {
        if self.comparisons.is_empty() {
            return;
        }
        out.push('\n');
        test_header(out, "paired per graph: algo − reference", true);
        for (&(algo, reference), test) in self.comparisons.iter().zip(&self.tests[s]) {
            test_row(out, &format!("{algo} − {reference}"), test, true);
        }
    }

    /// How many of the per-setting tests of each comparison survive Benjamini-Hochberg.
    fn discoveries(&self, out: &mut String) {
        let _ = writeln!(out, "\n### Per-setting tests after Benjamini-Hochberg\n");
        let _ = writeln!(
            out,
            "Each comparison is a family of its own: its per-setting tests (one per setting with a p value); \
             q < 0.05 keeps the expected share of false discoveries among a comparison's settings at 5% or below. \
             Cheaper / dearer: the sign of the mean difference of the settings with q < 0.05.\n"
        );
        let _ = writeln!(out, "| comparison | settings tested | p < 0.05 | q < 0.05 | cheaper | dearer |");
        let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|");
        let (mut tested_all, mut found_all) = (0, 0);
        for (c, &(algo, reference)) in self.comparisons.iter().enumerate() {
            let tests: Vec<&Test> = self.tests.iter().map(|row| &row[c]).filter(|t| t.q.is_some()).collect();
            let found: Vec<&Test> = tests.iter().copied().filter(|t| t.q.is_some_and(|q| q < 0.05)).collect();
            let sign = |side: fn(f64) -> bool| {
                found.iter().filter(|t| t.by_graph.as_ref().is_some_and(|g| side(g.mean))).count()
            };
            let _ = writeln!(
                out,
                "| {algo} − {reference} | {} | {} | {} | {} | {} |",
                tests.len(),
                tests.iter().filter(|t| t.p().is_some_and(|p| p < 0.05)).count(),
                found.len(),
                sign(|mean| mean < 0.0),
                sign(|mean| mean > 0.0)
            );
            // b − a is a − b reversed: the same test.
            if !self.comparisons[..c].contains(&(reference, algo)) {
                tested_all += tests.len();
                found_all += found.len();
            }
        }
        let _ = writeln!(
            out,
            "\nIn all, counting a comparison and its reverse once, {found_all} of {tested_all} per-setting tests have q < 0.05."
        );
    }
}

fn signed(x: f64) -> String {
    // No "-0.000": a mean that rounds to zero is written as zero.
    let text = format!("{x:+.3}");
    if text == "-0.000" || text == "+0.000" {
        "0.000".into()
    } else {
        text
    }
}

fn p_value(p: f64) -> String {
    if p >= 0.001 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}

fn interval(ci: Option<(f64, f64)>, text: impl Fn(f64) -> String) -> String {
    ci.map(|(lo, hi)| format!("[{}, {}]", text(lo), text(hi))).unwrap_or_else(|| "-".into())
}

fn test_header(out: &mut String, first: &str, with_q: bool) {
    let (q, align) = if with_q { (" q |", "---:|") } else { ("", "") };
    let _ = writeln!(
        out,
        "| {first} | graphs (pairs) | mean difference | 95% bootstrap CI | better | equal | worse | Wilcoxon p |{q} pairs not all home |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|{align}---:|");
}

fn test_row(out: &mut String, first: &str, test: &Test, with_q: bool) {
    let q = if with_q { format!(" {} |", test.q.map(p_value).unwrap_or_else(|| "-".into())) } else { String::new() };
    let Some(g) = &test.by_graph else {
        let _ = writeln!(out, "| {first} | 0 | - | - | - | - | - | - |{q} - |");
        return;
    };
    let wilcoxon = g.wilcoxon.as_ref().map(|w| p_value(w.p)).unwrap_or_else(|| "-".into());
    let _ = writeln!(
        out,
        "| {first} | {} ({}) | {} | {} | {} | {} | {} | {wilcoxon} |{q} {} |",
        g.units,
        g.pairs,
        signed(g.mean),
        interval(g.ci, signed),
        g.better,
        g.equal,
        g.worse,
        test.not_home
    );
}

fn paired_header(out: &mut String, first: &str) {
    let _ = writeln!(
        out,
        "| {first} | pairs | mean difference | 95% CI | better | equal | worse | Wilcoxon p | pairs not all home |"
    );
    let _ = writeln!(out, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
}

fn paired_row(out: &mut String, first: &str, pairs: &Pairs) {
    let Some(p) = stats::paired(&pairs.differences()) else {
        let _ = writeln!(out, "| {first} | 0 | - | - | - | - | - | - | - |");
        return;
    };
    let wilcoxon = p.wilcoxon.as_ref().map(|w| p_value(w.p)).unwrap_or_else(|| "-".into());
    let _ = writeln!(
        out,
        "| {first} | {} | {} | {} | {} | {} | {} | {wilcoxon} | {} |",
        p.pairs,
        signed(p.mean),
        interval(p.ci, signed),
        p.better,
        p.equal,
        p.worse,
        pairs.not_home
    );
}

/// `a`, `a and b`, `a, b and c`.
fn and_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// `## Paired comparisons`: its explanation, the pooled tables of every reference per graph
/// and per run, and the survivors of the per-setting tests (`settings`, when there are
/// several settings). Nothing without a reference and a second algorithm.
pub(super) fn section(out: &mut String, rows: &[Row], algos: &[String], settings: Option<&SettingTests<'_>>) {
    let comparisons = comparisons(algos);
    if comparisons.is_empty() {
        return;
    }
    let mut references: Vec<&str> = comparisons.iter().map(|&(_, r)| r).collect();
    references.dedup();
    let against: Vec<String> = references.iter().map(|r| format!("`{r}`")).collect();
    let _ = writeln!(out, "\n## Paired comparisons\n");
    let _ = writeln!(
        out,
        "Each algorithm against {} (where they ran), on the same graphs. \
         A pair is the two runs of one setting and graph seed, both without failure; its difference is the algorithm's \
         total cost minus the reference's (negative: the algorithm is cheaper), exact in fixed point (10^-6 units, \
         as `total_cost_micro`; the same as equal in `results.csv`'s six decimals). \
         A graph seed gives the same graph, starts and goals in every setting that keeps the generator's numbers \
         (the number of types changes only the robots' types, the factors only the radii), so the pairs of one graph \
         in different settings are not independent: the graph is the unit of the tests \
         (where a sweep changes the generator's numbers, a seed's graphs still count as one unit, which only makes the tests more cautious).",
        and_list(&against)
    );
    let _ = writeln!(
        out,
        "\nPer graph: each graph's mean difference over its pairs, then over the graphs. \
         Graphs (pairs): the graphs and the pairs they hold. Mean difference: the mean over graphs of the graphs' means. \
         95% bootstrap CI: the percentile interval of that mean over {} resamples of the graphs (with replacement, \
         from a fixed-seed generator: the same interval every time); - for a single graph. \
         Better / equal / worse: graphs whose mean difference is negative, exactly zero, positive. \
         Wilcoxon p: the two-sided signed-rank test of the graphs' means, zero means dropped, tied magnitudes given \
         their average rank; a mean is kept as the exact fraction (sum of its pairs' micro-unit differences over their count), \
         so ties are exact; exact for up to {} non-zero means (the exact distribution of the rank sum given the ranks), \
         above that the normal approximation with the variance corrected for ties and a continuity correction; \
         - when every mean is zero. \
         Pairs not all home: pairs in which at least one of the runs ended with a robot away from its goal \
         (its cost is what it spent until it ended, so it can look cheap). \
         In a single setting a graph has one pair, so there a graph's mean is its pair's difference.",
        stats::BOOTSTRAP_RESAMPLES,
        stats::WILCOXON_EXACT_MAX
    );
    let _ = writeln!(
        out,
        "\nPer run (descriptive): the pooled pairs as if they were independent, with the 95% interval from \
         Student's t distribution (pairs - 1 degrees of freedom) and the signed-rank test of the pairs' differences. \
         They are not independent (the pooled pairs come from far fewer graphs than pairs), so these intervals \
         and p values describe the runs and are no tests. \
         q (per setting): Benjamini and Hochberg's adjusted p value, the family being the per-setting tests \
         of one comparison (one algorithm against one reference, one test per setting with a p value; \
         a setting where every difference is zero has none)."
    );
    let all: Vec<&Row> = rows.iter().collect();
    for reference in references {
        let others = || comparisons.iter().filter(move |&&(_, r)| r == reference).map(|&(a, _)| a);
        let _ = writeln!(out, "\n### All settings pooled, per graph, against `{reference}`\n");
        test_header(out, &format!("algo − {reference}"), false);
        for algo in others() {
            test_row(out, algo, &Test::new(&all, algo, reference), false);
        }
        let _ = writeln!(out, "\n### All settings pooled, per run (descriptive), against `{reference}`\n");
        paired_header(out, &format!("algo − {reference}"));
        for algo in others() {
            paired_row(out, algo, &paired_differences(&all, algo, reference));
        }
    }
    if let Some(settings) = settings {
        settings.discoveries(out);
    }
}

/// The references the gap to the oracle is measured against, with their labels.
const GAP_REFERENCES: [(&str, &str); 2] = [("hpr-stay", " (the fair baseline)"), ("hpr", " (the paper's)")];

/// `(graph seed, reference - algo, reference - target)` of every run of `algo` in `rows`
/// with a run of the reference and of the oracle on the same setting and graph seed, none of
/// the three failed; micro-units. The target is the oracle's cost, or with `in_range` its
/// `oracle_in_range` (runs without one are left out).
fn gap_runs(rows: &[&Row], algo: &str, reference: &str, oracle: &str, in_range: bool) -> Vec<(u64, i64, i64)> {
    let (references, oracles) = (runs_of(rows, reference), runs_of(rows, oracle));
    rows.iter()
        .filter(|r| r.algo == algo && r.ok())
        .filter_map(|row| {
            let key = run_key(row);
            let (base, best) = (references.get(&key)?, oracles.get(&key)?);
            let target = if in_range { tcgre::cost_from_f64(best.oracle_in_range?) } else { best.total_cost_micro };
            Some((row.seed, base.total_cost_micro - row.total_cost_micro, base.total_cost_micro - target))
        })
        .collect()
}

fn share(value: Option<f64>) -> String {
    value.map(|s| format!("{:.1}%", s * 100.0)).unwrap_or_else(|| "no gap".into())
}

/// `## Gap to the oracle closed`, for the references of [`GAP_REFERENCES`] that ran, when the
/// oracle (a full-knowledge algorithm) ran too.
pub(super) fn gap_section(out: &mut String, rows: &[Row], algos: &[String]) {
    let Some(oracle) = algos.iter().find(|a| agent::algorithms::is_full_knowledge(a)) else {
        return;
    };
    let references: Vec<(&str, &str)> =
        GAP_REFERENCES.into_iter().filter(|(r, _)| algos.iter().any(|a| a == r)).collect();
    if references.is_empty() {
        return;
    }
    let _ = writeln!(out, "\n## Gap to the oracle closed\n");
    let _ = writeln!(
        out,
        "The share of the gap between a reference and `{oracle}` that an algorithm closes, \
         (reference − algorithm) / (reference − {oracle}) on mean cost: 100% is the oracle's cost, 0% the reference's, \
         below 0% dearer than the reference. Against `hpr-stay`, the fair baseline (hpr with finished robots staying \
         in the team, as hpr-plus's do), and against `hpr`, where they ran. \
         Over the runs where the algorithm, the reference and the oracle all ran without failure on the same setting and graph. \
         Gap: the mean of reference − {oracle} over those runs. Pooled: the share on the means over the runs (descriptive). \
         Per graph: the share on the means over graphs of each graph's mean differences, with its 95% percentile \
         bootstrap interval over {} resamples of the graphs (each resample's share of its own means; \
         - for a single graph or when the gap of a resample is not positive). \
         No gap: the reference is not dearer than the oracle, so there is nothing to close. \
         Rows *to the oracle in range* measure the gap to `oracle_in_range` instead: the oracle's plan with the \
         crossings whose supports the communication range would not allow (no chain of robots in range from the \
         receiver to the supporter at that step) paid alone, a plan a team bound by the range could walk knowing \
         the graph.\n",
        stats::BOOTSTRAP_RESAMPLES
    );
    let _ = writeln!(
        out,
        "| algo | against | graphs (runs) | gap | closed, pooled | closed, per graph | 95% bootstrap CI |"
    );
    let _ = writeln!(out, "|---|---|---:|---:|---:|---:|---:|");
    let all: Vec<&Row> = rows.iter().collect();
    for (reference, label) in references {
        let others = algos.iter().filter(|a| *a != reference && !agent::algorithms::is_full_knowledge(a));
        for algo in others {
            let against = format!("`{reference}`{label}");
            gap_row(out, algo, &against, &gap_runs(&all, algo, reference, oracle, false));
            let in_range = gap_runs(&all, algo, reference, oracle, true);
            if !in_range.is_empty() {
                gap_row(out, algo, &format!("{against}, to the oracle in range"), &in_range);
            }
        }
    }
}

/// One row of the gap table: what `algo` closes of the gap in `runs` ([`gap_runs`]).
fn gap_row(out: &mut String, algo: &str, against: &str, runs: &[(u64, i64, i64)]) {
    let _ = match stats::gap_closed(runs) {
        None => writeln!(out, "| {algo} | {against} | 0 | - | - | - | - |"),
        Some(g) => writeln!(
            out,
            "| {algo} | {against} | {} ({}) | {:.3} | {} | {} | {} |",
            g.units,
            g.runs,
            g.gap,
            share(g.pooled),
            share(g.per_unit),
            interval(g.ci, |s| format!("{:.1}%", s * 100.0))
        ),
    };
}
