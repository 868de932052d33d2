//! `hpr`: run, solve and generate HPR-TCGRE scenarios.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use launcher::run::{run_scenario, run_scenario_streamed, MapRecording, RunOptions};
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
    /// Generate a random scenario (SPEC section 7, or another graph family) as TOML.
    Generate(Box<GenerateArgs>),
    /// A scenario from a graph file (networkx node-link JSON, GraphML, osmnx road graphs).
    Import(Box<launcher::interchange::ImportArgs>),
    /// A scenario's graph as networkx node-link JSON or GraphML.
    Export(launcher::interchange::ExportArgs),
    /// A sweep of generated scenarios x graphs x algorithms (the paper's experiment by default).
    Experiment(ExperimentArgs),
    /// A run folder as a self-contained replay page, or one step as SVG and PNG.
    Render(RenderArgs),
    /// Print a run's logs merged in step order.
    Logs(LogsArgs),
    /// Many multi-process runs with random faults (agents killed or stopped, the world killed,
    /// radio loss 0.3), each checked: a summary, survivors home, no process or shared memory left.
    Soak(SoakArgs),
    /// Speed figures: `bus` (lockstep ticks/s, start-up) or `run` (in-process vs processes).
    #[command(subcommand)]
    Bench(BenchCommand),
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
    World(WorldArgs),
    /// An agent process of a multi-process run (started by `hpr run`).
    #[command(hide = true)]
    Agent(AgentArgs),
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Lockstep ticks per second with idle robots over iceoryx2 processes and the in-memory bus.
    Bus {
        /// Numbers of agents.
        #[arg(long, value_delimiter = ',', default_value = "2,8,32,64")]
        agents: Vec<usize>,
        /// Timed ticks per row.
        #[arg(long, default_value_t = 2000)]
        ticks: usize,
        /// Bytes each message carries.
        #[arg(long, default_value_t = 1024)]
        payload: usize,
        /// Print JSON lines instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// A scenario in one process and in processes: wall time without start-up.
    Run {
        scenario: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = AlgoArg::Hpr)]
        algo: AlgoArg,
        #[arg(long, default_value_t = 10)]
        repeat: usize,
    },
    /// A ladder of generated scenarios (hpr, 3 types): wall, CPU, peak memory, radio bytes and
    /// messages, bytes per robot per map item, in one process and as processes.
    Scale {
        /// NODES/ROBOTS[@EDGE_PROB] cases (edge probability: ten over the nodes by default).
        #[arg(long, value_delimiter = ',', default_value = launcher::bench_scale::LADDER)]
        cases: Vec<launcher::bench_scale::Case>,
        /// Also as processes: always, never, or (auto) up to --max-processes robots.
        #[arg(long, value_enum, default_value_t = WhenArg::Auto)]
        processes: WhenArg,
        /// The most robots `--processes auto` runs as processes.
        #[arg(long, default_value_t = 512)]
        max_processes: usize,
        #[arg(long, default_value_t = 3)]
        seed: u64,
        #[arg(long, default_value_t = 3)]
        types: usize,
        /// Where scenarios and runs go (default: a temporary folder, removed afterwards).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Measure another hpr binary's runs (on scenarios this one generates): before/after.
        #[arg(long)]
        hpr: Option<PathBuf>,
        /// Kill a run still going after this many seconds (reported as `timeout`).
        #[arg(long)]
        timeout_s: Option<u64>,
        /// Print JSON lines instead of a table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum WhenArg {
    Auto,
    Always,
    Never,
}

#[derive(clap::Args)]
struct LogsArgs {
    run_dir: PathBuf,
    /// Only this robot's lines (its own log and lines about it).
    #[arg(long)]
    agent: Option<u64>,
    /// Only this step.
    #[arg(long)]
    step: Option<u64>,
    /// Only lines containing TEXT.
    #[arg(long)]
    grep: Option<String>,
}

#[derive(clap::Args)]
struct ExperimentArgs {
    /// Experiment configuration (default: the paper's, experiments/paper.toml).
    config: Option<PathBuf>,
    /// A small subset of the configuration (its [quick] table) with the same outputs.
    #[arg(long)]
    quick: bool,
    /// Every run as real world and agent processes (default: each run in one process).
    #[arg(long)]
    processes: bool,
    /// Runs at once (default: the number of cores).
    #[arg(long, short)]
    jobs: Option<usize>,
    /// Output folder; an unfinished sweep in it is resumed (default: results/<name>[-quick]).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep every run's folder (scenario, summary, events) under OUT/runs/ for `hpr render`.
    #[arg(long)]
    keep_runs: bool,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// A folder written by `hpr run`.
    run_dir: PathBuf,
    /// Output file (default: RUN_DIR/replay.html, or RUN_DIR/step-TTT.svg with --step).
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
    /// Draw this step only, as SVG and PNG (the PNG beside the SVG).
    #[arg(long)]
    step: Option<u32>,
}

#[derive(clap::Args)]
struct WorldArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    scenario: PathBuf,
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    select: RunSelect,
    #[arg(long, default_value_t = 2000)]
    step_timeout_ms: u64,
    #[arg(long, default_value_t = 30000)]
    startup_timeout_ms: u64,
}

#[derive(clap::Args)]
struct AgentArgs {
    #[arg(long)]
    prefix: String,
    #[arg(long)]
    id: usize,
    #[arg(long)]
    world_pid: Option<u32>,
    #[arg(long)]
    log: Option<PathBuf>,
    /// Pretend to speak another protocol version (tests).
    #[arg(long, default_value_t = protocol::PROTOCOL_VERSION)]
    protocol_version: u32,
    /// Heartbeat period while computing (the launcher sets a quarter of the step timeout).
    #[arg(long, default_value_t = 250)]
    heartbeat_ms: u64,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (.toml, or TCGRE instance .json with coordinates).
    scenario: Option<PathBuf>,
    /// Run world and agents in this one process.
    #[arg(long)]
    in_process: bool,
    #[command(flatten)]
    select: RunSelect,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
    /// Multi-process runs: an agent silent this long (no answer, no heartbeat) is failed.
    #[arg(long, default_value_t = 2000)]
    step_timeout_ms: u64,
    /// Multi-process runs: an agent that has not said hello this long (plus 60 ms per robot)
    /// after the world is ready is failed, and the others run.
    #[arg(long, default_value_t = 30000)]
    startup_timeout_ms: u64,
    /// Replace the run already in --out (without it, a folder holding a run is refused).
    #[arg(long)]
    force: bool,
}

/// What selects a run besides the scenario: the flags `hpr run` and the world process share.
#[derive(clap::Args)]
struct RunSelect {
    #[arg(long, value_enum, default_value_t = AlgoArg::Hpr)]
    algo: AlgoArg,
    /// TCGRE solver used inside Alg. 2.
    #[arg(long, value_enum, default_value_t = SolverArg::Rhoca)]
    solver: SolverArg,
    /// Seed (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Record every robot's map in the events for the replay (auto: unless robots times nodes
    /// and edges exceed ten million).
    #[arg(long, value_enum, default_value_t = MapsArg::Auto)]
    maps: MapsArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum MapsArg {
    Auto,
    All,
    None,
}

impl RunSelect {
    fn options(&self) -> RunOptions {
        let maps = match self.maps {
            MapsArg::Auto => MapRecording::Auto,
            MapsArg::All => MapRecording::All,
            MapsArg::None => MapRecording::None,
        };
        RunOptions { algo: self.algo.into(), solver: self.solver.choice(), seed: self.seed, maps }
    }
}

#[derive(clap::Args)]
struct SolveArgs {
    file: PathBuf,
    /// auto: JSG (optimal) where it fits, otherwise the better of CES and RHOC-A*.
    #[arg(long, value_enum, default_value_t = SolveSolverArg::Auto)]
    solver: SolveSolverArg,
    /// RHOC-A* horizon (default: the scenario's).
    #[arg(long)]
    horizon: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// JSG: joint states it may expand before giving up (auto: then CES and RHOC-A*; jsg: exit
    /// code 1). Default: 5,000,000 for auto, 20,000,000 for jsg.
    #[arg(long)]
    max_states: Option<usize>,
}

#[derive(clap::Args)]
struct SoakArgs {
    #[arg(long, default_value_t = 100)]
    runs: usize,
    /// Seed of the scenarios and the faults.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where the runs go (default: a temporary folder, removed when every run is accounted for).
    #[arg(long)]
    out: Option<PathBuf>,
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
enum SolveSolverArg {
    Auto,
    Jsg,
    Ces,
    Rhoca,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlgoArg {
    Hpr,
    #[value(name = "no-c3")]
    NoC3,
    Eps,
    Naive,
    Oracle,
    /// This project's own algorithm (ARCHITECTURE.md, "hpr-plus").
    #[value(name = "hpr-plus")]
    HprPlus,
}

impl From<AlgoArg> for Algo {
    fn from(a: AlgoArg) -> Algo {
        match a {
            AlgoArg::Hpr => Algo::Hpr,
            AlgoArg::NoC3 => Algo::NoC3,
            AlgoArg::Eps => Algo::Eps,
            AlgoArg::Naive => Algo::Naive,
            AlgoArg::Oracle => Algo::Oracle,
            AlgoArg::HprPlus => Algo::HprPlus,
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
        Command::Import(args) => launcher::interchange::import(&args),
        Command::Export(args) => launcher::interchange::export(&args),
        Command::Experiment(args) => cmd_experiment(args),
        Command::Render(args) => cmd_render(args),
        Command::Logs(args) => cmd_logs(args),
        Command::Bench(command) => cmd_bench(command),
        Command::Soak(args) => cmd_soak(args),
        Command::BenchAgent { prefix, id } => {
            launcher::procs::die_with_parent();
            launcher::bench::bench_agent_process(&prefix, id).map_err(Into::into)
        }
        Command::World(args) => cmd_world(args),
        Command::Agent(args) => cmd_agent(args),
    };
    launcher::logs::flush();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            // Anything that is not one of ours (an I/O error with its context, say) is a failure
            // of the command, not an answer about the input.
            let code = error.downcast_ref::<ExitError>().map_or(exit::RUN_FAILED, |e| e.code);
            eprintln!("hpr: {error:#}");
            ExitCode::from(code as u8)
        }
    }
}

/// The files a run writes: a folder holding any of them is a run folder.
const RUN_FILES: [&str; 5] = ["summary.json", "events.jsonl", "scenario.toml", "launcher.log", "world.log"];

/// An `--out` folder for a run: created if missing; an empty one is used as it is; a run folder
/// is refused (two runs' files would mix, and `hpr logs` would merge them) unless `force`, which
/// clears it; anything else is refused, `force` or not.
fn prepare_out_dir(dir: &Path, force: bool) -> anyhow::Result<()> {
    let entries: Vec<std::fs::DirEntry> = match std::fs::read_dir(dir) {
        Ok(entries) => entries.collect::<Result<_, _>>().with_context(|| format!("reading {}", dir.display()))?,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
        Err(e) => return Err(anyhow::Error::new(e).context(format!("reading {}", dir.display()))),
    };
    if !entries.is_empty() {
        let is_run = |e: &std::fs::DirEntry| {
            let name = e.file_name().to_string_lossy().into_owned();
            RUN_FILES.contains(&name.as_str()) || (name.starts_with("agent-") && name.ends_with(".log"))
        };
        if !entries.iter().any(is_run) {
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
        std::fs::remove_dir_all(dir).with_context(|| format!("clearing {}", dir.display()))?;
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(())
}

fn load(path: &Path) -> Result<Scenario, ExitError> {
    launcher::limits::check_file_fits(path)?;
    scenarios::load(path).map_err(|e| ExitError::bad_input(e.to_string()))
}

fn cmd_run(args: RunArgs) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => load(path)?,
        None => scenarios::builtin_default(),
    };
    let options = args.select.options();
    if !args.in_process && args.step_timeout_ms < launcher::procs::MIN_STEP_TIMEOUT_MS {
        return Err(ExitError::bad_input(format!(
            "--step-timeout-ms {}: at least {} ms (agents send a heartbeat every quarter of it)",
            args.step_timeout_ms,
            launcher::procs::MIN_STEP_TIMEOUT_MS
        ))
        .into());
    }
    launcher::limits::check_fits(&scenario, !args.in_process)?;
    let dir = match &args.out {
        Some(dir) => {
            prepare_out_dir(dir, args.force)?;
            dir.clone()
        }
        None => {
            let name = format!("{}-{}", sanitize(&scenario.name), options.algo.name());
            output::fresh_run_dir(Path::new("runs"), &name).context("creating a folder under runs/")?
        }
    };
    let scenario_file = dir.join("scenario.toml");
    std::fs::write(&scenario_file, scenarios::to_toml(&scenario))
        .with_context(|| format!("writing {}", scenario_file.display()))?;
    let summary = if args.in_process {
        let mut events =
            output::EventWriter::create(&dir).with_context(|| format!("creating {}/events.jsonl", dir.display()))?;
        let mut write_error = None;
        let result = run_scenario_streamed(&scenario, &options, |batch| {
            if let Err(e) = events.write(batch) {
                write_error.get_or_insert(e);
            }
        })?;
        if let Some(e) = write_error {
            return Err(anyhow::Error::new(e).context(format!("writing {}/events.jsonl", dir.display())));
        }
        output::write_summary(&dir, &result.summary)
            .with_context(|| format!("writing {}/summary.json", dir.display()))?;
        result.summary
    } else {
        launcher::logs::init_file_log(&dir.join("launcher.log")).context("opening launcher.log")?;
        launcher::procs::install_signal_flag();
        let launch = launcher::procs::LaunchOptions {
            step_timeout: std::time::Duration::from_millis(args.step_timeout_ms),
            startup_timeout: std::time::Duration::from_millis(args.startup_timeout_ms),
            ..Default::default()
        };
        launcher::procs::launch(&scenario_file, scenario.robots.len(), &options, &dir, &launch)?.summary
    };
    if !args.quiet {
        println!("{}", output::describe(&summary));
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
    let (choice, default_states) = match args.solver {
        SolveSolverArg::Auto => (solve::SolveChoice::Auto, tcgre::auto::AUTO_JSG_LIMIT),
        SolveSolverArg::Jsg => (solve::SolveChoice::Only(tcgre::SolverKind::Jsg), 20_000_000),
        SolveSolverArg::Ces => (solve::SolveChoice::Only(tcgre::SolverKind::Ces), 0),
        SolveSolverArg::Rhoca => (solve::SolveChoice::Only(tcgre::SolverKind::Rhoca), 0),
    };
    let max_states = args.max_states.unwrap_or(default_states);
    let report = solve::solve_scenario(&scenario, choice, horizon, max_states)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", solve::describe(&report));
    }
    Ok(())
}

fn cmd_soak(args: SoakArgs) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("finding the hpr binary")?;
    let temporary = args.out.is_none();
    let out = args.out.unwrap_or_else(|| std::env::temp_dir().join(format!("hpr-soak-{}", std::process::id())));
    let options = launcher::soak::SoakOptions {
        runs: args.runs,
        seed: args.seed,
        out: out.clone(),
        exe,
        run_timeout: std::time::Duration::from_secs(120),
    };
    println!("run  robots  killed  stopped  world  exit  summary  end           stranded  orphans  leftovers");
    let totals = launcher::soak::soak(&options, |run| {
        println!(
            "{:<4} {:<7} {:<7} {:<8} {:<6} {:<5} {:<8} {:<13} {:<9} {:<8} {}{}",
            run.index,
            run.robots,
            format!("{:?}", run.killed),
            format!("{:?}", run.stopped),
            if run.world_killed { "killed" } else { "-" },
            run.exit_code.map_or("-".to_string(), |c| c.to_string()),
            if run.summary { "yes" } else { "NO" },
            run.end_reason,
            format!("{:?}", run.stranded),
            run.orphans,
            run.leftovers,
            if run.timed_out { "  TIMEOUT" } else { "" },
        );
    })?;
    println!(
        "{} runs, {} accounted for: {} agents killed, {} stopped, {} worlds killed; {} summaries, {} robots stranded, \
         {} orphan processes, {} files left in /dev/shm, {} timeouts",
        totals.runs,
        totals.accounted,
        totals.agents_killed,
        totals.agents_stopped,
        totals.worlds_killed,
        totals.summaries,
        totals.stranded,
        totals.orphans,
        totals.leftovers,
        totals.timeouts
    );
    if totals.accounted != totals.runs {
        return Err(ExitError::failed(format!(
            "{} of {} runs not accounted for; their folders are in {}",
            totals.runs - totals.accounted,
            totals.runs,
            out.display()
        ))
        .into());
    }
    if temporary {
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(())
}

fn cmd_generate(args: GenerateArgs) -> anyhow::Result<()> {
    let config = args.generator.to_config()?;
    let scenario = scenarios::generate::try_generate(&config).map_err(|e| ExitError::bad_input(e.to_string()))?;
    let text = scenarios::to_toml(&scenario);
    match &args.output {
        Some(path) => std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}

fn cmd_experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if jobs == 0 {
        return Err(ExitError::bad_input("--jobs must be at least 1").into());
    }
    let out = match &args.out {
        Some(out) => out.clone(),
        None => {
            let config = launcher::experiment::config::load_config(args.config.as_deref(), args.quick)?;
            let name = sanitize(&config.name);
            PathBuf::from("results").join(if args.quick { format!("{name}-quick") } else { name })
        }
    };
    let progress = std::io::stdout().is_terminal() && std::env::var_os("CI").is_none();
    launcher::procs::install_signal_flag();
    let options = launcher::experiment::ExperimentOptions {
        config: args.config,
        quick: args.quick,
        processes: args.processes,
        jobs,
        out: out.clone(),
        keep_runs: args.keep_runs,
        progress,
        exe: None,
    };
    let report = launcher::experiment::run_experiment(&options)?;
    let say = launcher::experiment::say;
    say(&format!(
        "{} runs: {} reused, {} ran, {} failed, in {:.1} s",
        report.planned, report.reused, report.ran, report.failed, report.seconds
    ));
    say(&format!("wrote {} ({} files)", out.display(), report.files.len()));
    if report.failed > 0 {
        say("failed runs are listed at the end of summary.md; the next invocation tries them again");
    }
    if report.interrupted {
        let message = format!("interrupted: run the same command again to finish the sweep in {}", out.display());
        return Err(ExitError::failed(message).into());
    }
    Ok(())
}

fn cmd_render(args: RenderArgs) -> anyhow::Result<()> {
    let request = launcher::render::RenderRequest { run_dir: args.run_dir, output: args.output, step: args.step };
    for path in launcher::render::render(&request)? {
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn cmd_logs(args: LogsArgs) -> anyhow::Result<()> {
    let lines = launcher::logs::read_logs(&args.run_dir)
        .map_err(|e| ExitError::bad_input(format!("reading logs in {}: {e}", args.run_dir.display())))?;
    if lines.is_empty() {
        let message = format!("{} holds no logs (in-process runs write none)", args.run_dir.display());
        return Err(ExitError::bad_input(message).into());
    }
    let filter = launcher::logs::LogFilter { agent: args.agent, step: args.step, grep: args.grep };
    let mut out = std::io::stdout().lock();
    for line in lines.iter().filter(|l| filter.keeps(l)) {
        use std::io::Write;
        if writeln!(out, "{}", launcher::logs::format_line(line)).is_err() {
            break;
        }
    }
    Ok(())
}

fn cmd_world(args: WorldArgs) -> anyhow::Result<()> {
    launcher::procs::die_with_parent();
    launcher::logs::init_file_log(&args.out.join("world.log")).context("opening world.log")?;
    let result = launcher::procs::world_process(launcher::procs::WorldProcessArgs {
        prefix: args.prefix,
        scenario: args.scenario,
        out: args.out,
        options: args.select.options(),
        step_timeout: std::time::Duration::from_millis(args.step_timeout_ms),
        startup_timeout: std::time::Duration::from_millis(args.startup_timeout_ms),
    });
    if let Err(e) = &result {
        tracing::error!(error = %e, "world failed");
    }
    Ok(result?)
}

fn cmd_agent(args: AgentArgs) -> anyhow::Result<()> {
    launcher::procs::die_with_parent();
    if let Some(log) = &args.log {
        launcher::logs::init_file_log(log).context("opening the agent log")?;
    }
    let result = launcher::procs::agent_process(launcher::procs::AgentProcessArgs {
        prefix: args.prefix,
        id: args.id,
        world_pid: args.world_pid,
        protocol_version: args.protocol_version,
        heartbeat: std::time::Duration::from_millis(args.heartbeat_ms.max(1)),
    });
    Ok(result?)
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}

fn cmd_bench(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Bus { agents, ticks, payload, json } => {
            if !json {
                println!("{:<20} {:>7} {:>8} {:>12} {:>11}", "transport", "agents", "ticks", "ticks/s", "startup ms");
            }
            for n in agents {
                for row in
                    [launcher::bench::bench_iox(n, ticks, payload)?, launcher::bench::bench_memory(n, ticks, payload)?]
                {
                    if json {
                        println!("{}", serde_json::to_string(&row)?);
                    } else {
                        let startup = row.startup_ms.map_or_else(|| "-".to_string(), |s| format!("{s:.1}"));
                        println!(
                            "{:<20} {:>7} {:>8} {:>12.0} {:>11}",
                            row.transport, row.n_agents, row.ticks, row.ticks_per_second, startup
                        );
                    }
                }
            }
            Ok(())
        }
        BenchCommand::Scale { cases, processes, max_processes, seed, types, out, hpr, timeout_s, json } => {
            let processes = match processes {
                WhenArg::Auto => None,
                WhenArg::Always => Some(true),
                WhenArg::Never => Some(false),
            };
            let ladder = launcher::bench_scale::Ladder {
                cases,
                seed,
                types,
                processes,
                auto_processes: max_processes,
                binary: hpr,
                timeout: timeout_s.map(std::time::Duration::from_secs),
            };
            let dir = out.clone().unwrap_or_else(launcher::bench_scale::default_dir);
            if !json {
                println!("{}", launcher::bench_scale::header());
            }
            let result = launcher::bench_scale::run_ladder(&ladder, &dir, |row| {
                if json {
                    println!("{}", serde_json::to_string(row).unwrap_or_default());
                } else {
                    println!("{}", launcher::bench_scale::line(row));
                }
            });
            if out.is_none() {
                let _ = std::fs::remove_dir_all(&dir);
            }
            result?;
            Ok(())
        }
        BenchCommand::Run { scenario, algo, repeat } => {
            let scenario = match &scenario {
                Some(path) => load(path)?,
                None => scenarios::builtin_default(),
            };
            let options = RunOptions { algo: algo.into(), ..RunOptions::default() };
            let base = std::env::temp_dir().join(format!("hpr-bench-{}", std::process::id()));
            std::fs::create_dir_all(&base)?;
            let scenario_file = base.join("scenario.toml");
            std::fs::write(&scenario_file, scenarios::to_toml(&scenario))?;
            let (mut in_process, mut processes, mut startup) = (Vec::new(), Vec::new(), Vec::new());
            for i in 0..repeat {
                let result = run_scenario(&scenario, &options, |_| {})?;
                in_process.push(result.summary.timing.wall_ms);
                let dir = base.join(format!("run-{i}"));
                std::fs::create_dir_all(&dir)?;
                let report = launcher::procs::launch(
                    &scenario_file,
                    scenario.robots.len(),
                    &options,
                    &dir,
                    &launcher::procs::LaunchOptions::default(),
                )?;
                processes.push(report.summary.timing.wall_ms);
                startup.push(report.summary.timing.startup_ms);
            }
            let _ = std::fs::remove_dir_all(&base);
            let (a, b) = (median(&mut in_process), median(&mut processes));
            println!(
                "scenario {} ({} robots), algo {}, {repeat} runs each (medians)",
                scenario.name,
                scenario.robots.len(),
                options.algo.name()
            );
            println!("in-process wall       {a:.2} ms");
            println!("processes wall        {b:.2} ms  ({:.2}x in-process, start-up excluded)", b / a);
            println!("processes start-up    {:.2} ms", median(&mut startup));
            Ok(())
        }
    }
}
