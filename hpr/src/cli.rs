//! The `hpr` command line. `hpr` itself is [`main_with`] with no extra algorithms; a program
//! that embeds hpr with algorithms of its own passes them (`examples/rust/share_only.rs`),
//! and gets every command, its processes included, with them.
//!
//! The algorithm and solver values of `--algo` and `--solver`, and their one-line help, come
//! from the registries (`agent::algorithms`, `tcgre::solvers`).

use crate::commands::{self, *};
use crate::exit;
use clap::builder::{PossibleValue, PossibleValuesParser};
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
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
    Run(run::RunArgs),
    /// Solve a scenario or TCGRE instance with full knowledge.
    Solve(solve::SolveArgs),
    /// Generate a random scenario (docs/model.md section 7, or another graph family) as TOML.
    Generate(Box<generate::GenerateArgs>),
    /// A scenario from a graph file (networkx node-link JSON, GraphML, osmnx road graphs, MovingAI .map).
    Import(Box<import::ImportArgs>),
    /// A scenario's graph as networkx node-link JSON or GraphML.
    Export(export::ExportArgs),
    /// A sweep of generated scenarios x graphs x algorithms (the paper's experiment by default).
    Experiment(experiment::ExperimentArgs),
    /// A run folder as a self-contained replay page, or one step as SVG and PNG.
    Render(render::RenderArgs),
    /// Rebuild the summary.json of a run that ended without one (killed) from its folder.
    Recover(recover::RecoverArgs),
    /// Print a run's logs merged in step order.
    Logs(logs::LogsArgs),
    /// Many multi-process runs with random faults (agents killed or stopped, the world killed,
    /// radio loss 0.3), each checked: a summary, survivors home, no process or shared memory left.
    Soak(soak::SoakArgs),
    /// Speed figures: `bus` (lockstep ticks/s, start-up) or `run` (in-process vs processes).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// An echoing agent process of `hpr bench bus`.
    #[command(hide = true)]
    BenchAgent {
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        id: usize,
    },
    /// The world process of a multi-process run (started by `hpr run`).
    #[command(hide = true)]
    World(processes::WorldArgs),
    /// An agent process of a multi-process run (started by `hpr run`).
    #[command(hide = true)]
    Agent(processes::AgentArgs),
    /// Run a scenario's world for robots that join over the network (`hpr join`, any host).
    Serve(Box<serve::ServeArgs>),
    /// Drive one robot of a world served elsewhere (`hpr serve`), with the built-in agent or
    /// a program of your own.
    Join(join::JoinArgs),
    /// The built-in agent as an external program: JSON lines on stdin and stdout
    /// (docs/agent-protocol.md). `hpr run --agent-cmd "hpr agent-json"` gives the built-in
    /// run's results; a reference for agents in other languages.
    AgentJson {
        /// Run this built-in algorithm whatever `Setup` names (for an external algorithm of a
        /// sweep, whose `Setup` carries its own name).
        #[arg(long)]
        algo: Option<String>,
    },
}

/// `--algo` and `--solver` values with their one line of help, from the registries.
fn algo_values() -> PossibleValuesParser {
    PossibleValuesParser::new(agent::algorithms::all().map(|e| PossibleValue::new(e.name).help(e.summary)))
}

fn solver_values(with_auto: bool) -> PossibleValuesParser {
    let auto = with_auto.then(|| {
        PossibleValue::new("auto")
            .help("JSG (optimal) where it fits (3 robots, 5 million states), else the better of CES and RHOC-A*, improved on or proven optimal by the exact search (2 million states)")
    });
    PossibleValuesParser::new(
        auto.into_iter().chain(tcgre::solvers::SOLVERS.iter().map(|s| PossibleValue::new(s.name).help(s.summary))),
    )
}

/// The algorithms and solvers, one line each (the help of `hpr experiment`).
fn registry_help() -> String {
    let mut text = String::from("Algorithms (an `algos` entry of the config):\n");
    for e in agent::algorithms::all() {
        text.push_str(&format!("  {:<10} {}\n", e.name, e.summary));
    }
    text.push_str("  or { name = \"mine\", agent_cmd = \"python3 my_agent.py\", like = \"hpr\" }: a program drives every robot (docs/agent-protocol.md)\n");
    text.push_str("\nSolvers (`solver` of the config):\n");
    for s in tcgre::solvers::SOLVERS {
        text.push_str(&format!("  {:<10} {}\n", s.name, s.summary));
    }
    text
}

/// The command line with the registries' values in it.
fn command() -> clap::Command {
    let select = |c: clap::Command| {
        c.mut_arg("algo", |a| a.value_parser(algo_values())).mut_arg("solver", |a| a.value_parser(solver_values(false)))
    };
    Cli::command()
        .mut_subcommand("run", select)
        .mut_subcommand("world", select)
        .mut_subcommand("serve", select)
        .mut_subcommand("recover", select)
        .mut_subcommand("solve", |c| c.mut_arg("solver", |a| a.value_parser(solver_values(true))))
        .mut_subcommand("experiment", |c| c.after_help(registry_help()))
        .mut_subcommand("bench", |c| c.mut_subcommand("run", |r| r.mut_arg("algo", |a| a.value_parser(algo_values()))))
}

/// Runs the `hpr` command line with `extra` algorithms besides the built-in ones. Call it first
/// thing in `main`, before the process starts threads of its own: it may set `ZENOH_RUNTIME`
/// (`bus::zenoh::prefer_runtime`).
pub fn main_with(extra: Vec<agent::algorithms::AlgorithmEntry>) -> ExitCode {
    if !extra.is_empty() && !agent::algorithms::install(extra) {
        eprintln!("hpr: an added algorithm has the name of another ({})", agent::algorithms::names());
        return ExitCode::from(exit::BAD_INPUT as u8);
    }
    let cli = match Cli::from_arg_matches(&command().get_matches()) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    // Zenoh's threads for this process's end of the bus (fewer than Zenoh's default). Still
    // the only thread here: it sets an environment variable.
    #[cfg(feature = "zenoh")]
    match &cli.command {
        Command::Agent(_) | Command::Join(_) | Command::BenchAgent { .. } => {
            bus::zenoh::prefer_runtime(bus::zenoh::End::Agent)
        }
        Command::World(_) | Command::Serve(_) | Command::Bench(_) => bus::zenoh::prefer_runtime(bus::zenoh::End::World),
        _ => {}
    }
    let result = match cli.command {
        Command::Run(args) => run::exec(args),
        Command::Solve(args) => solve::exec(args),
        Command::Generate(args) => generate::exec(*args),
        Command::Import(args) => import::exec(&args),
        Command::Export(args) => export::exec(&args),
        Command::Experiment(args) => commands::experiment::exec(args),
        Command::Render(args) => render::exec(args),
        Command::Logs(args) => logs::exec(args),
        Command::Recover(args) => recover::exec(args),
        Command::Bench(command) => bench::exec(command),
        Command::Soak(args) => soak::exec(args),
        Command::BenchAgent { prefix, id } => processes::bench_agent(&prefix, id),
        Command::World(args) => processes::world(args),
        Command::Agent(args) => processes::agent(args),
        Command::Serve(args) => serve::exec(*args),
        Command::Join(args) => join::exec(args),
        Command::AgentJson { algo } => agent_json::exec(algo),
    };
    procs::logs::flush();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // Not eprintln!: a stderr that cannot be written (a full disk under the log it
            // goes to) must not turn an error into a panic.
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), "hpr: {error:#}");
            ExitCode::from(exit::code_of(&error) as u8)
        }
    }
}
