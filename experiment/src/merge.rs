//! `hpr experiment merge OUT DIR...`: the folders of a sharded sweep (`--shard I/N`, see
//! [`super::shard`]) combined into the outputs one invocation would have written.
//!
//! The folders must hold one sweep: the same `experiment.toml`, byte for byte, and the same
//! `--quick` and shard count in `sweep.json`; otherwise nothing is written and the error names
//! the folders that differ (exit 2). The merge plans the configuration again and takes, for
//! every planned run, one row from the folders' `all-runs.jsonl` and `results.jsonl`, then from
//! OUT's own (so a merge into a folder loses nothing there and can be repeated):
//!
//! - rows are keyed as resuming keys them: (scenario fingerprint, algorithm, solver);
//! - a row without failure beats a failed one; otherwise the first row wins, in the order the
//!   folders were given (OUT last), `all-runs.jsonl` before `results.jsonl`, file order within.
//!   Two rows of one run that differ in more than the wall-clock columns (folders made by
//!   different versions of hpr?) are counted and reported;
//! - a run no folder holds is *missing*: it is reported with the shard that owns it, the
//!   outputs are written with the rows there are (`summary.md` marked partial), and the
//!   command fails (exit 3) so a job script notices.
//!
//! OUT then holds what `hpr experiment CONFIG --out OUT` on one machine would have written,
//! byte for byte but the wall-clock parts ([`super`]'s docs) and the end of `summary.md`'s
//! counts line (`merged from 3 folders` for the number of jobs): `results.jsonl`,
//! `results.csv`, `summary.md`, the charts and `experiment.toml`; with `all-runs.jsonl` holding
//! the plan's rows in plan order (then any rows OUT held of other runs) and `sweep.json`. It is
//! a sweep folder like any other: `hpr experiment CONFIG --out OUT` resumes it, and it can be
//! merged again.

use super::config::{self, Plan, PlannedRun};
use super::results::{self, Row};
use super::shard::{self, SweepRecord};
use super::{io_error, plan_rows, run_key, write_atomically, write_outputs, Provenance, RunKey, ALL_RUNS, CONFIG_COPY};
use crate::ExperimentError;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What to merge, and where.
#[derive(Clone, Debug)]
pub struct MergeOptions {
    pub out: PathBuf,
    /// The shards' folders, in the order rows are preferred.
    pub dirs: Vec<PathBuf>,
}

/// The runs of one shard that no folder holds.
#[derive(Clone, Debug, PartialEq)]
pub struct MissingShard {
    pub shard: usize,
    /// The runs of the shard's share, and how many of them are missing.
    pub runs: usize,
    pub missing: usize,
    /// The folders that say they made this shard.
    pub folders: Vec<PathBuf>,
    /// The first few missing runs (`n_types=1 comm_factor=0.2, seed 3, hpr`).
    pub examples: Vec<String>,
}

/// What a merge did.
#[derive(Clone, Debug, PartialEq)]
pub struct MergeReport {
    pub name: String,
    pub quick: bool,
    pub shards: usize,
    pub planned: usize,
    /// Runs with a row.
    pub found: usize,
    pub failed: usize,
    /// Per shard with missing runs, by shard.
    pub missing: Vec<MissingShard>,
    /// Runs whose rows in two folders differ in more than the wall-clock columns, and one
    /// of them as an example ([`MergeReport::conflict_message`]).
    pub conflicts: usize,
    pub conflict_example: Option<String>,
    /// Rows of an older hpr, left out.
    pub outdated: usize,
    pub files: Vec<PathBuf>,
}

impl MergeReport {
    pub fn missing_runs(&self) -> usize {
        self.missing.iter().map(|m| m.missing).sum()
    }

    /// What to tell a user when two folders hold different results for one run; `None` when
    /// every duplicate agrees.
    pub fn conflict_message(&self) -> Option<String> {
        let example = self.conflict_example.as_ref()?;
        let (count, verb) = if self.conflicts == 1 { (runs(1), "has") } else { (runs(self.conflicts), "have") };
        Some(format!(
            "{count} {verb} rows that differ in more than the wall-clock columns (made by another version of hpr?); \
             the first folder's row is kept, e.g. {example}"
        ))
    }

    /// What to tell a user whose merge into `out` lacks runs: for every shard with missing
    /// runs, how many, a few of them, and the command that makes them (in the folder that made
    /// the shard, which resumes, or a new one); `None` when no run is missing.
    pub fn missing_message(&self, out: &Path) -> Option<String> {
        if self.missing.is_empty() {
            return None;
        }
        let quick = if self.quick { " --quick" } else { "" };
        let config = out.join(CONFIG_COPY);
        let mut message =
            format!("{} of the plan's {} runs are in none of the folders:", self.missing_runs(), self.planned);
        for missing in &self.missing {
            let (made, folder) = match missing.folders.first() {
                None => (format!("no folder made shard {}", missing.shard), "DIR".to_string()),
                Some(first) => {
                    let folders: Vec<String> = missing.folders.iter().map(|f| f.display().to_string()).collect();
                    (format!("{} stopped early", folders.join(", ")), first.display().to_string())
                }
            };
            message.push_str(&format!(
                "\n  shard {i} of {n}: {} of its {} runs, e.g. {}; {made}: hpr experiment {}{quick} --shard {i}/{n} --out {folder}",
                missing.missing,
                missing.runs,
                missing.examples.join("; "),
                config.display(),
                i = missing.shard,
                n = self.shards,
            ));
        }
        message.push_str("\nthen merge again (a shard's folder resumes where it stopped)");
        Some(message)
    }
}

/// A folder to merge: its configuration's text and its record.
struct Folder {
    dir: PathBuf,
    config: String,
    record: SweepRecord,
}

fn read_folder(dir: &Path) -> Result<Folder, ExperimentError> {
    if !dir.is_dir() {
        return Err(ExperimentError::config(format!("{}: not a folder", dir.display())));
    }
    let path = dir.join(CONFIG_COPY);
    let config = std::fs::read_to_string(&path).map_err(|e| {
        ExperimentError::config(format!(
            "{}: cannot read: {e} (is {} a sweep's folder?)",
            path.display(),
            dir.display()
        ))
    })?;
    Ok(Folder { dir: dir.to_path_buf(), config, record: SweepRecord::read(dir)? })
}

/// Refuses folders that do not hold one sweep, naming each group of alike folders.
fn check_one_sweep(folders: &[Folder]) -> Result<(), ExperimentError> {
    let mut groups: Vec<(&Folder, Vec<&Folder>)> = Vec::new();
    for folder in folders {
        let alike = |first: &Folder| {
            first.config == folder.config
                && first.record.quick == folder.record.quick
                && first.record.shards == folder.record.shards
        };
        match groups.iter_mut().find(|(first, _)| alike(first)) {
            Some((_, members)) => members.push(folder),
            None => groups.push((folder, vec![folder])),
        }
    }
    if groups.len() == 1 {
        return Ok(());
    }
    let reference = &folders[0];
    let described: Vec<String> = groups
        .iter()
        .map(|(first, members)| {
            let dirs: Vec<String> = members.iter().map(|f| f.dir.display().to_string()).collect();
            let config = if first.config == reference.config {
                format!("the experiment.toml of {}", reference.dir.display())
            } else {
                format!("an experiment.toml unlike {}'s", reference.dir.display())
            };
            let quick = if first.record.quick { "--quick" } else { "not --quick" };
            let shards = first.record.shards;
            format!("{}: {config}, {quick}, {shards} shard{}", dirs.join(", "), if shards == 1 { "" } else { "s" })
        })
        .collect();
    Err(ExperimentError::config(format!(
        "the folders are not shards of one sweep (one experiment.toml, --quick or not, one shard count): {}",
        described.join("; ")
    )))
}

/// The rows of a folder's `all-runs.jsonl` then `results.jsonl`; rows of an older hpr counted.
fn read_rows(dir: &Path, outdated: &mut usize) -> Result<Vec<Row>, ExperimentError> {
    let mut rows = Vec::new();
    for name in [ALL_RUNS, "results.jsonl"] {
        let read = results::read_jsonl(&dir.join(name)).map_err(ExperimentError::Config)?;
        *outdated += read.outdated;
        rows.extend(read.rows);
    }
    Ok(rows)
}

/// A row without what differs between two makings of one run: the wall clock, the mode,
/// and what the outputs fill in from other rows (the setting's listing, the ratio to the
/// oracle, the scenario's best lower bound and whether the oracle is optimal).
fn deterministic(row: &Row) -> Row {
    Row {
        setting: Vec::new(),
        planning_ms: 0.0,
        wall_ms: 0.0,
        mode: String::new(),
        ratio_to_oracle: None,
        lower_bound: None,
        oracle_optimal: None,
        oracle_in_range: None,
        ..row.clone()
    }
}

fn describe_run(plan: &Plan, run: &PlannedRun) -> String {
    format!("{}, seed {}, {}", plan.settings[run.setting].label(), run.seed, plan.algo(run).name())
}

/// Merges `options.dirs` into `options.out`.
pub fn merge(options: &MergeOptions) -> Result<MergeReport, ExperimentError> {
    let folders: Vec<Folder> = options.dirs.iter().map(|dir| read_folder(dir)).collect::<Result<_, _>>()?;
    let first = folders.first().ok_or_else(|| ExperimentError::config("merge: no folders to merge"))?;
    check_one_sweep(&folders)?;
    let (quick, shards) = (first.record.quick, first.record.shards);
    let origin = first.dir.join(CONFIG_COPY).display().to_string();
    let plan = config::parse_config(&origin, &first.config, quick)?.plan()?;
    let keys: Vec<RunKey> = plan.runs.iter().map(|run| run_key(&plan, run)).collect();
    let planned_keys: BTreeSet<&RunKey> = keys.iter().collect();

    // Rows of the folders as given, then OUT's (read before anything is written there).
    let mut outdated = 0;
    let mut sources: Vec<Vec<Row>> = Vec::new();
    for folder in &folders {
        sources.push(read_rows(&folder.dir, &mut outdated)?);
    }
    let out = &options.out;
    let out_rows = if out.is_dir() { read_rows(out, &mut outdated)? } else { Vec::new() };
    let mut other_keys: BTreeSet<RunKey> = BTreeSet::new();
    let others: Vec<Row> = out_rows
        .iter()
        .filter(|r| r.ok() && !planned_keys.contains(&r.key()) && other_keys.insert(r.key()))
        .cloned()
        .collect();
    sources.push(out_rows);

    let Choice { chosen, conflicts, conflict_example } = choose(sources.into_iter().flatten(), &planned_keys);
    let all: Vec<&PlannedRun> = plan.runs.iter().collect();
    let rows = plan_rows(&plan, &all, &keys, &chosen);
    let missing = missing_by_shard(&plan, &keys, &chosen, &folders, shards);

    std::fs::create_dir_all(out).map_err(io_error(out))?;
    let config_copy = out.join(CONFIG_COPY);
    std::fs::write(&config_copy, &first.config).map_err(io_error(&config_copy))?;
    let record = SweepRecord {
        quick,
        shard: None,
        shards,
        runs: plan.runs.len(),
        planned: plan.runs.len(),
        merged_from: folders.iter().map(|f| f.dir.display().to_string()).collect(),
    };
    write_atomically(out, shard::RECORD, record.to_json().as_bytes())?;
    let log = merged_log(&plan, &keys, &chosen, others);
    write_atomically(out, ALL_RUNS, results::to_jsonl(&log).as_bytes())?;
    let provenance = provenance(plan.runs.len(), &rows, folders.len(), &missing, shards);
    let files = write_outputs(&plan, &rows, out, &provenance)?;
    Ok(MergeReport {
        name: plan.config.name.clone(),
        quick,
        shards,
        planned: plan.runs.len(),
        found: rows.len(),
        failed: rows.iter().filter(|r| !r.ok()).count(),
        missing,
        conflicts,
        conflict_example,
        outdated,
        files,
    })
}

/// The row chosen for every planned run that a source holds (the rules are in the module
/// docs), and the runs whose rows disagree.
struct Choice {
    chosen: BTreeMap<RunKey, Row>,
    conflicts: usize,
    conflict_example: Option<String>,
}

fn choose(rows: impl Iterator<Item = Row>, planned: &BTreeSet<&RunKey>) -> Choice {
    let mut chosen: BTreeMap<RunKey, Row> = BTreeMap::new();
    let (mut conflicts, mut conflict_example) = (BTreeSet::new(), None);
    for row in rows {
        let key = row.key();
        if !planned.contains(&key) {
            continue;
        }
        match chosen.get(&key) {
            None => {
                chosen.insert(key, row);
            }
            Some(kept) if !kept.ok() && row.ok() => {
                chosen.insert(key, row);
            }
            Some(kept) => {
                if kept.ok() && row.ok() && deterministic(kept) != deterministic(&row) && conflicts.insert(key) {
                    conflict_example.get_or_insert_with(|| {
                        format!(
                            "{} seed {} {}: total cost {} and {}",
                            kept.scenario, kept.seed, kept.algo, kept.total_cost, row.total_cost
                        )
                    });
                }
            }
        }
    }
    Choice { chosen, conflicts: conflicts.len(), conflict_example }
}

/// OUT's `all-runs.jsonl`: the plan's rows, each once, in plan order, as a sweep logs them
/// (this plan's setting, no ratio: that is filled in for the outputs); then `others`, OUT's
/// rows of runs outside the plan.
fn merged_log(plan: &Plan, keys: &[RunKey], chosen: &BTreeMap<RunKey, Row>, others: Vec<Row>) -> Vec<Row> {
    let mut written: BTreeSet<&RunKey> = BTreeSet::new();
    let mut log: Vec<Row> = Vec::new();
    for run in &plan.runs {
        let key = &keys[run.index];
        if let Some(row) = chosen.get(key).filter(|_| written.insert(key)) {
            log.push(Row { setting: plan.settings[run.setting].values.clone(), ratio_to_oracle: None, ..row.clone() });
        }
    }
    log.extend(others);
    log
}

/// What the merged `summary.md` says of its rows: their modes and the folders they came from
/// (where a sweep names its number of jobs), and the shards to make when runs are missing.
fn provenance(planned: usize, rows: &[Row], folders: usize, missing: &[MissingShard], shards: usize) -> Provenance {
    let mut modes: Vec<&str> = Vec::new();
    for row in rows {
        if !modes.contains(&row.mode.as_str()) {
            modes.push(&row.mode);
        }
    }
    let from = format!("merged from {folders} folder{}", if folders == 1 { "" } else { "s" });
    let made = if modes.is_empty() { from } else { format!("{} runs, {from}", modes.join(" and ")) };
    let shard_list: Vec<String> =
        missing.iter().map(|m| format!("shard {} of {shards} ({})", m.shard, runs(m.missing))).collect();
    let partial = format!(
        "{} of the plan's runs are in none of the merged folders: {}; make them \
         (`hpr experiment CONFIG --shard I/{shards}` resumes a shard's folder) and merge again.",
        missing.iter().map(|m| m.missing).sum::<usize>(),
        shard_list.join(", ")
    );
    Provenance { planned, made, note: String::new(), partial }
}

/// `1 run`, `2 runs`.
fn runs(count: usize) -> String {
    if count == 1 {
        "1 run".into()
    } else {
        format!("{count} runs")
    }
}

/// The planned runs without a row, by the shard that owns them.
fn missing_by_shard(
    plan: &Plan,
    keys: &[RunKey],
    chosen: &BTreeMap<RunKey, Row>,
    folders: &[Folder],
    shards: usize,
) -> Vec<MissingShard> {
    let mut by_shard: BTreeMap<usize, MissingShard> = BTreeMap::new();
    for run in &plan.runs {
        let owner = shard::owner(plan, run, shards);
        let entry = by_shard.entry(owner).or_insert_with(|| MissingShard {
            shard: owner,
            runs: 0,
            missing: 0,
            folders: folders.iter().filter(|f| f.record.shard == Some(owner)).map(|f| f.dir.clone()).collect(),
            examples: Vec::new(),
        });
        entry.runs += 1;
        if !chosen.contains_key(&keys[run.index]) {
            entry.missing += 1;
            if entry.examples.len() < 3 {
                entry.examples.push(describe_run(plan, run));
            }
        }
    }
    by_shard.into_values().filter(|m| m.missing > 0).collect()
}
