//! `hpr`: run, solve and generate HPR-TCGRE scenarios.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use launcher::run::{run_scenario, RunOptions};
use launcher::{exit, output, solve, ExitError};
use protocol::{Algo, SolverChoice};
use scenarios::Scenario;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "hpr", version, about = "Heterogeneous robot teams on graphs with risky edges (HPR-TCGRE)")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a scenario (the built-in default without SCENARIO).
    Run(RunArgs),
    /// Solve a scenario or TCGRE instance with full knowledge.
    Solve(SolveArgs),
    /// Generate a random scenario (SPEC section 7) as TOML.
    Generate(Box<GenerateArgs>),
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (.toml, or TCGRE instance .json with coordinates).
    scenario: Option<PathBuf>,
    /// Run world and agents in this one process.
    #[arg(long)]
    in_process: bool,
    #[arg(long, value_enum, default_value_t = AlgoArg::Hpr)]
    algo: AlgoArg,
    /// TCGRE solver used inside Alg. 2.
    #[arg(long, value_enum, default_value_t = SolverArg::Rhoca)]
    solver: SolverArg,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args)]
struct SolveArgs {
    file: PathBuf,
    #[arg(long, value_enum, default_value_t = SolverArg::Jsg)]
    solver: SolverArg,
    /// RHOC-A* horizon (default: the scenario's).
    #[arg(long)]
    horizon: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct GenerateArgs {
    #[command(flatten)]
    generator: launcher::generate_args::GeneratorArgs,
    /// Write to FILE instead of stdout.
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlgoArg {
    Hpr,
    #[value(name = "no-c3")]
    NoC3,
    Eps,
    Naive,
    Oracle,
}

impl From<AlgoArg> for Algo {
    fn from(a: AlgoArg) -> Algo {
        match a {
            AlgoArg::Hpr => Algo::Hpr,
            AlgoArg::NoC3 => Algo::NoC3,
            AlgoArg::Eps => Algo::Eps,
            AlgoArg::Naive => Algo::Naive,
            AlgoArg::Oracle => Algo::Oracle,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum SolverArg {
    Jsg,
    Ces,
    Rhoca,
}

impl SolverArg {
    fn kind(self) -> tcgre::SolverKind {
        match self {
            SolverArg::Jsg => tcgre::SolverKind::Jsg,
            SolverArg::Ces => tcgre::SolverKind::Ces,
            SolverArg::Rhoca => tcgre::SolverKind::Rhoca,
        }
    }

    fn choice(self) -> SolverChoice {
        match self {
            SolverArg::Jsg => SolverChoice::Jsg,
            SolverArg::Ces => SolverChoice::Ces,
            SolverArg::Rhoca => SolverChoice::Rhoca,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => cmd_run(args),
        Command::Solve(args) => cmd_solve(args),
        Command::Generate(args) => cmd_generate(*args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            let code = error.downcast_ref::<ExitError>().map_or(exit::UNSOLVABLE, |e| e.code);
            eprintln!("hpr: {error:#}");
            ExitCode::from(code as u8)
        }
    }
}

fn load(path: &Path) -> Result<Scenario, ExitError> {
    scenarios::load(path).map_err(|e| ExitError::bad_input(e.to_string()))
}

fn cmd_run(args: RunArgs) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => load(path)?,
        None => scenarios::builtin_default(),
    };
    let options = RunOptions { algo: args.algo.into(), solver: args.solver.choice(), seed: args.seed };
    let dir = match &args.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            dir.clone()
        }
        None => {
            let name = format!("{}-{}", sanitize(&scenario.name), options.algo.name());
            output::fresh_run_dir(Path::new("runs"), &name).context("creating a folder under runs/")?
        }
    };
    let mut events =
        output::EventWriter::create(&dir).with_context(|| format!("creating {}/events.jsonl", dir.display()))?;
    let mut write_error = None;
    let result = run_scenario(&scenario, &options, |batch| {
        if let Err(e) = events.write(batch) {
            write_error.get_or_insert(e);
        }
    })?;
    if let Some(e) = write_error {
        return Err(anyhow::Error::new(e).context(format!("writing {}/events.jsonl", dir.display())));
    }
    output::write_summary(&dir, &result.summary).with_context(|| format!("writing {}/summary.json", dir.display()))?;
    if !args.quiet {
        println!("{}", output::describe(&result.summary));
        println!("wrote {}", dir.display());
    }
    Ok(())
}

fn sanitize(name: &str) -> String {
    let cleaned: String =
        name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    if cleaned.is_empty() {
        "run".into()
    } else {
        cleaned
    }
}

fn cmd_solve(args: SolveArgs) -> anyhow::Result<()> {
    let scenario = load(&args.file)?;
    let horizon = args.horizon.unwrap_or(scenario.params.horizon);
    let report = solve::solve_scenario(&scenario, args.solver.kind(), horizon)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", solve::describe(&report));
    }
    Ok(())
}

fn cmd_generate(args: GenerateArgs) -> anyhow::Result<()> {
    let config = args.generator.to_config();
    let scenario = scenarios::generate::try_generate(&config).map_err(|e| ExitError::bad_input(e.to_string()))?;
    let text = scenarios::to_toml(&scenario);
    match &args.output {
        Some(path) => std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}
