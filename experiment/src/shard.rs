//! Sweeps on many machines: `hpr experiment CONFIG --shard I/N` makes shard I's share of the
//! plan, and `hpr experiment merge` ([`super::merge`]) combines the shards' folders into the
//! outputs one machine would have written.
//!
//! Shards are numbered from 0 to N - 1, as Slurm numbers the tasks of `--array=0-(N-1)`, so
//! `--shard $SLURM_ARRAY_TASK_ID/N` is a whole job array.
//!
//! **The share.** The runs are dealt to the shards like cards, in an order that depends only on
//! the plan's shape (the numbers of algorithms, settings and graphs): algorithm by algorithm,
//! setting by setting, the graphs of each (algorithm, setting) *block* in turn, each block
//! starting one graph further on than the one before; the k-th card goes to shard k mod N
//! ([`owner`]). So
//!
//! - every run belongs to exactly one shard, and shards differ by at most one run;
//! - every shard gets as many runs of each algorithm, and of each algorithm in each setting, as
//!   every other, give or take one. Algorithms are what differ most in the cost of a run (the
//!   oracle's central plan, processes that talk), and settings can differ by orders of
//!   magnitude (a sweep over the number of robots);
//! - the rotation spreads every graph over the shards: without it, when N divides the number
//!   of graphs, each shard would get the same few graphs in every block.
//!
//! Dealing in plan order (run index mod N) would be simpler but aliases with the plan's shape:
//! with the paper's 6 algorithms and 3 shards, each shard would make the same 2 algorithms on
//! every graph. Measured by giving each run of two paper sweeps (the committed one and a fresh
//! one, in-process, one job) to its shard, the slowest shard's wall time over the mean is 1.53
//! to 1.54 dealt by plan index against 1.02 to 1.04 dealt as here for 3 shards, 1.23 to 1.24
//! against 1.03 to 1.13 for 10 shards.
//!
//! **The folder's record.** Every sweep writes `sweep.json` beside `experiment.toml` (the
//! configuration's text): whether it was `--quick`, and its shard ([`SweepRecord`]). The
//! configuration and `--quick` decide the plan, so a merge compares both across its folders.

use super::config::{Plan, PlannedRun};
use crate::ExperimentError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One shard of a sweep: `index` of `count`, counted from 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole plan (no `--shard`, or `--shard 0/1`).
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn is_whole(&self) -> bool {
        self.count == 1
    }

    /// Whether `run` is this shard's.
    pub fn owns(&self, plan: &Plan, run: &PlannedRun) -> bool {
        owner(plan, run, self.count) == self.index
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N`, I from 0 to N - 1.
    fn from_str(text: &str) -> Result<Shard, String> {
        let form = "write I/N, shard I of N counted from 0 (0/4, 1/4, 2/4 and 3/4 make a sweep in four parts)";
        let (index, count) = text.split_once('/').ok_or_else(|| format!("not I/N; {form}"))?;
        let number = |part: &str, name: &str| {
            part.trim().parse::<usize>().map_err(|_| format!("{name} is not a whole number; {form}"))
        };
        let (index, count) = (number(index, "I")?, number(count, "N")?);
        if count == 0 {
            return Err("N must be at least 1".into());
        }
        if index >= count {
            return Err(format!(
                "I must be below N: shards are numbered 0 to {} (as Slurm's --array=0-{})",
                count - 1,
                count - 1
            ));
        }
        Ok(Shard { index, count })
    }
}

/// The shard of `shards` that owns `run` (see the module docs): the run's card is its place in
/// the deal, algorithm by algorithm, setting by setting, each block of graphs rotated by the
/// block's number.
pub fn owner(plan: &Plan, run: &PlannedRun, shards: usize) -> usize {
    let graphs = plan.config.seeds.len();
    let block = run.algo * plan.settings.len() + run.setting;
    let card = block * graphs + (run.graph + block) % graphs;
    card % shards
}

/// The file of a sweep folder that says which plan and share it holds.
pub const RECORD: &str = "sweep.json";

/// `sweep.json`: what decides a folder's plan besides `experiment.toml`, and its share.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// The configuration's `[quick]` plan.
    pub quick: bool,
    /// The shard this folder made; `None` for every run (no `--shard`, or a merge).
    pub shard: Option<usize>,
    /// How many shards the sweep is cut into (1 without `--shard`).
    pub shards: usize,
    /// The runs of this folder's share, and of the whole plan.
    pub runs: usize,
    pub planned: usize,
    /// The folders a merge combined, as given.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<String>,
}

impl SweepRecord {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a record serialises") + "\n"
    }

    /// Reads `dir/sweep.json`.
    pub fn read(dir: &Path) -> Result<SweepRecord, ExperimentError> {
        let path = dir.join(RECORD);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            let hint = if e.kind() == std::io::ErrorKind::NotFound {
                " (every `hpr experiment` writes it; in a folder of an older hpr, run the same \
                 `hpr experiment` command once more: it reuses every row and writes the file)"
            } else {
                ""
            };
            ExperimentError::config(format!("{}: cannot read: {e}{hint}", path.display()))
        })?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::config(format!("{}: {e}", path.display())))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_config;

    fn plan(algos: usize, settings: usize, graphs: usize) -> Plan {
        let names = ["naive", "no-c3", "eps", "hpr", "hpr-plus", "oracle"];
        let algos: Vec<String> = names[..algos].iter().map(|n| format!("{n:?}")).collect();
        let values: Vec<String> = (0..settings).map(|i| format!("0.{}", 10 + i)).collect();
        let text = format!(
            "algos = [{}]\ngraphs = {graphs}\n[scenario]\nn_nodes = 8\nn_robots = 2\n[sweep]\ncomm_factor = [{}]\n",
            algos.join(", "),
            values.join(", ")
        );
        parse_config("x.toml", &text, false).unwrap().plan().unwrap()
    }

    #[test]
    fn shards_are_read_as_i_of_n_from_zero_and_bad_ones_say_why() {
        assert_eq!("2/10".parse::<Shard>(), Ok(Shard { index: 2, count: 10 }));
        assert_eq!("0/1".parse::<Shard>(), Ok(Shard::WHOLE));
        assert_eq!(Shard { index: 3, count: 4 }.to_string(), "3/4");
        let cases = [
            ("3/3", "I must be below N: shards are numbered 0 to 2 (as Slurm's --array=0-2)"),
            ("1/0", "N must be at least 1"),
            ("3", "not I/N"),
            ("-1/3", "I is not a whole number"),
            ("1/three", "N is not a whole number"),
        ];
        for (text, expected) in cases {
            let error = text.parse::<Shard>().expect_err(text);
            assert!(error.contains(expected), "{text}: {error}");
        }
    }

    /// Every run in one shard; shards, algorithms per shard and (algorithm, setting) blocks per
    /// shard within one run of each other, for shapes that alias with plan-order dealing.
    #[test]
    fn every_run_is_in_one_shard_and_shards_are_balanced_by_algorithm_and_setting() {
        for (algos, settings, graphs) in [(6, 3, 10), (3, 4, 2), (2, 1, 1), (1, 5, 3), (6, 2, 6)] {
            let plan = plan(algos, settings, graphs);
            for n in 1..=13 {
                let owners: Vec<usize> = plan.runs.iter().map(|run| owner(&plan, run, n)).collect();
                assert!(owners.iter().all(|&o| o < n));
                let spread = |filter: &dyn Fn(&PlannedRun) -> bool| {
                    let mut counts = vec![0usize; n];
                    for (run, &o) in plan.runs.iter().zip(&owners) {
                        if filter(run) {
                            counts[o] += 1;
                        }
                    }
                    counts.iter().max().unwrap() - counts.iter().min().unwrap()
                };
                let shape = format!("{algos} algos x {settings} settings x {graphs} graphs, {n} shards");
                assert!(spread(&|_| true) <= 1, "{shape}");
                for a in 0..algos {
                    assert!(spread(&|r| r.algo == a) <= 1, "{shape}: algorithm {a}");
                    for s in 0..settings {
                        assert!(spread(&|r| r.algo == a && r.setting == s) <= 1, "{shape}: block {a}, {s}");
                    }
                }
                let shards: Vec<Shard> = (0..n).map(|index| Shard { index, count: n }).collect();
                for run in &plan.runs {
                    assert_eq!(shards.iter().filter(|s| s.owns(&plan, run)).count(), 1, "{shape}");
                }
            }
        }
    }

    #[test]
    fn the_rotation_gives_every_shard_every_graph_when_n_divides_the_graphs() {
        let plan = plan(6, 3, 10);
        for shard in 0..10 {
            let graphs: std::collections::BTreeSet<usize> =
                plan.runs.iter().filter(|run| owner(&plan, run, 10) == shard).map(|run| run.graph).collect();
            assert_eq!(graphs.len(), 10, "shard {shard}: {graphs:?}");
        }
    }

    #[test]
    fn the_paper_preset_deals_every_shard_the_same_runs_of_every_algorithm() {
        let config = parse_config("paper", crate::config::PAPER_CONFIG, false).unwrap();
        let plan = config.plan().unwrap();
        assert_eq!(plan.runs.len(), 1890, "27 settings x 10 graphs x 7 algorithms");
        for n in [3, 10] {
            for shard in 0..n {
                let mine: Vec<&PlannedRun> = plan.runs.iter().filter(|run| owner(&plan, run, n) == shard).collect();
                assert_eq!(mine.len(), 1890 / n);
                for algo in 0..7 {
                    assert_eq!(mine.iter().filter(|r| r.algo == algo).count(), 270 / n, "{n} shards");
                }
            }
        }
    }
}
