//! One file per command (`run.rs` is `hpr run`, ...), each with its arguments and its `exec`;
//! what several share is here: the run-selecting flags, loading a scenario, a run's folder.

pub mod agent_json;
pub mod bench;
pub mod bench_scale;
pub mod experiment;
pub mod export;
pub mod generate;
pub mod import;
pub mod join;
pub mod logs;
pub mod processes;
pub mod recover;
pub mod render;
pub mod run;
pub mod serve;
pub mod soak;
pub mod solve;

use crate::exit::ExitError;
use anyhow::Context;
use clap::ValueEnum;
use scenarios::Scenario;
use sim::{MapRecording, RunOptions};
use std::path::{Path, PathBuf};

/// What selects a run besides the scenario: the flags `hpr run` and the world process share.
#[derive(clap::Args)]
pub struct RunSelect {
    /// The algorithm every robot runs (with --agent-cmd: what the world runs for it: rounds
    /// or none).
    #[arg(long, default_value = "hpr")]
    pub algo: String,
    /// TCGRE solver used inside Alg. 2.
    #[arg(long, default_value = "rhoca")]
    pub solver: String,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Record every robot's map in the events for the replay (auto: unless robots times nodes
    /// and edges exceed ten million).
    #[arg(long, value_enum, default_value_t = MapsArg::Auto)]
    pub maps: MapsArg,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum MapsArg {
    Auto,
    All,
    None,
}

impl RunSelect {
    pub fn options(&self) -> RunOptions {
        let maps = match self.maps {
            MapsArg::Auto => MapRecording::Auto,
            MapsArg::All => MapRecording::All,
            MapsArg::None => MapRecording::None,
        };
        // The value parsers only let registered names through.
        let algo = agent::algorithms::spec(&self.algo);
        RunOptions { algo, solver: self.solver.clone(), seed: self.seed, maps, ..sim::RunOptions::default() }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TransportArg {
    Iox,
    Zenoh,
}

/// The files a run writes (and `hpr render`'s page beside them): a folder holding any of them is
/// a run folder, and `--force` removes these and nothing else.
const RUN_FILES: [&str; 7] = [
    "summary.json",
    "events.jsonl",
    "scenario.toml",
    sim::output::RUN_INFO_FILE,
    "launcher.log",
    "world.log",
    "replay.html",
];

fn is_run_file(entry: &std::fs::DirEntry) -> bool {
    let name = entry.file_name().to_string_lossy().into_owned();
    let file = entry.file_type().is_ok_and(|t| t.is_file());
    file && (RUN_FILES.contains(&name.as_str()) || (name.starts_with("agent-") && name.ends_with(".log")))
}

/// The most names an error lists of a folder's other files.
const NAMES_LISTED: usize = 5;

/// An `--out` folder for a run: created if missing; an empty one is used as it is; a run folder
/// is refused (two runs' files would mix, and `hpr logs` would merge them) unless `force`, which
/// removes the run's files, and only if the folder holds nothing else (anything else is named
/// and the run refused: `--force` never removes what a run did not write).
pub fn prepare_out_dir(dir: &Path, force: bool) -> anyhow::Result<()> {
    let entries: Vec<std::fs::DirEntry> = match std::fs::read_dir(dir) {
        Ok(entries) => entries.collect::<Result<_, _>>().with_context(|| format!("reading {}", dir.display()))?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(anyhow::Error::new(e).context(format!("reading {}", dir.display()))),
    };
    if !entries.is_empty() {
        if !entries.iter().any(is_run_file) {
            return Err(ExitError::bad_input(format!(
                "--out {}: the folder is not empty and holds no run; choose an empty or new folder",
                dir.display()
            ))
            .into());
        }
        if !force {
            return Err(ExitError::bad_input(format!(
                "--out {}: the folder holds an earlier run; choose another folder, or --force to replace it",
                dir.display()
            ))
            .into());
        }
        let mut others: Vec<String> = entries
            .iter()
            .filter(|e| !is_run_file(e))
            .map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    format!("{name}/")
                } else {
                    name
                }
            })
            .collect();
        if !others.is_empty() {
            others.sort();
            let more = others.len().saturating_sub(NAMES_LISTED);
            others.truncate(NAMES_LISTED);
            let more = if more > 0 { format!(" and {more} more") } else { String::new() };
            return Err(ExitError::bad_input(format!(
                "--out {}: the folder holds an earlier run and files that are not a run's ({}{more}); \
                 --force removes only a run's files: move those, or choose another folder",
                dir.display(),
                others.join(", ")
            ))
            .into());
        }
        for entry in entries {
            std::fs::remove_file(entry.path()).with_context(|| format!("removing {}", entry.path().display()))?;
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(())
}

/// The end of `hpr run` and `hpr serve`: the summary and the folder on the terminal (unless
/// `quiet`), and exit 3 with the first reasons when every robot failed.
pub fn conclude(summary: &world::report::Summary, dir: &Path, quiet: bool) -> anyhow::Result<()> {
    if !quiet {
        out!("{}", sim::output::describe(summary));
        out!("wrote {}", dir.display());
    }
    match sim::output::all_failed(summary) {
        Some(message) => Err(ExitError::failed(message).into()),
        None => Ok(()),
    }
}

pub fn load(path: &Path) -> Result<Scenario, ExitError> {
    sim::limits::check_file_fits(path)?;
    scenarios::load(path).map_err(|e| ExitError::bad_input(e.to_string()))
}

/// The folder of a run (`--out`, checked, or a new one under runs/) with the scenario and how
/// the run is made (`run.json`, what `hpr recover` needs besides the events) written into it
/// before the run starts; returns the folder and the scenario file.
pub fn run_folder(
    out: Option<&Path>,
    force: bool,
    scenario: &Scenario,
    info: &sim::output::RunInfo,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let dir = match out {
        Some(dir) => {
            prepare_out_dir(dir, force)?;
            dir.to_path_buf()
        }
        None => {
            let name = format!("{}-{}", sanitize(&scenario.name), info.algo);
            sim::output::fresh_run_dir(Path::new("runs"), &name).context("creating a folder under runs/")?
        }
    };
    let scenario_file = dir.join("scenario.toml");
    std::fs::write(&scenario_file, scenarios::to_toml(scenario))
        .with_context(|| format!("writing {}", scenario_file.display()))?;
    sim::output::write_run_info(&dir, info)
        .with_context(|| format!("writing {}", dir.join(sim::output::RUN_INFO_FILE).display()))?;
    Ok((dir, scenario_file))
}

pub fn sanitize(name: &str) -> String {
    let cleaned: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    if cleaned.is_empty() {
        "run".into()
    } else {
        cleaned
    }
}

/// A join token: 16 hex digits, not all zero.
pub fn parse_token(text: &str, flag: &str) -> Result<u64, ExitError> {
    match u64::from_str_radix(text.trim(), 16) {
        Ok(token) if token != 0 && text.trim().len() == 16 => Ok(token),
        _ => Err(ExitError::bad_input(format!(
            "{flag}: a token is 16 hex digits (as hpr serve prints it), not {text:?}"
        ))),
    }
}

pub fn token_from(flag: Option<&str>) -> Result<Option<u64>, ExitError> {
    match flag {
        Some(text) => parse_token(text, "--token").map(Some),
        None => match std::env::var(JOIN_TOKEN_ENV) {
            Ok(text) => parse_token(&text, JOIN_TOKEN_ENV).map(Some),
            Err(_) => Ok(None),
        },
    }
}

/// The environment variable `hpr serve` and `hpr join` take the run's token from (never passed
/// on to a robot's program).
pub use sim::external::JOIN_TOKEN_ENV;
