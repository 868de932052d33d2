//! `hpr run`: a scenario simulated in one process or as processes, into a run folder.

use super::{conclude, load, run_folder, RunSelect, TransportArg};
use crate::exit::ExitError;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct RunArgs {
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
    /// Drive robots with a program of your own instead of the built-in agent: CMD drives
    /// every robot, 0,2=CMD only robots 0 and 2 (repeatable). The program speaks JSON lines on
    /// stdin and stdout (docs/agent-protocol.md); its stderr goes to agent-<i>.log. It is run
    /// as `sh -c 'exec CMD'` here, with HPR_ROBOT=<i> in its environment; --step-timeout-ms
    /// bounds each of its answers.
    #[arg(long, value_name = "[ROBOTS=]CMD")]
    agent_cmd: Vec<String>,
    /// The bus between the processes: iceoryx2 shared memory, or Zenoh over loopback TCP (as
    /// `hpr serve` and `hpr join` across hosts).
    #[arg(long, value_enum, default_value_t = TransportArg::Iox)]
    transport: TransportArg,
}

pub fn exec(args: RunArgs) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => load(path)?,
        None => scenarios::builtin_default(),
    };
    let mut options = args.select.options();
    if args.in_process && args.transport != TransportArg::Iox {
        return Err(ExitError::bad_input("--transport: an --in-process run has no bus between processes").into());
    }
    for value in &args.agent_cmd {
        options.agents.add(value).map_err(ExitError::bad_input)?;
    }
    options.agents.check(scenario.robots.len()).map_err(ExitError::bad_input)?;
    options.reply_timeout = std::time::Duration::from_millis(args.step_timeout_ms);
    if (!args.in_process || !options.agents.is_empty()) && args.step_timeout_ms < procs::MIN_STEP_TIMEOUT_MS {
        return Err(ExitError::bad_input(format!(
            "--step-timeout-ms {}: at least {} ms (agents send a heartbeat every quarter of it)",
            args.step_timeout_ms,
            procs::MIN_STEP_TIMEOUT_MS
        ))
        .into());
    }
    sim::limits::check_fits(&scenario, !args.in_process)?;
    if let (Some(note), false) = (options.maps.auto_note(&scenario), args.quiet) {
        eprintln!("hpr run: {note}");
    }
    let mode = if args.in_process { "in-process" } else { "processes" };
    let info = sim::output::RunInfo::new(&scenario, &options, mode);
    let (dir, scenario_file) = run_folder(args.out.as_deref(), args.force, &scenario, &info)?;
    let goals: Vec<u32> = scenario.robots.iter().map(|r| r.goal as u32).collect();
    let mut progress = crate::progress::Progress::new(!args.quiet, goals);
    let summary = if args.in_process {
        options.log_dir = Some(dir.clone());
        // Ctrl-C and SIGTERM end the run at the last completed step, with its summary.
        procs::os::install_signal_flag();
        options.stop = Some(procs::os::signal_flag());
        let mut events = sim::output::EventWriter::create(&dir)
            .with_context(|| format!("creating {}/events.jsonl", dir.display()))?;
        let mut write_error = None;
        let result = sim::run_scenario_streamed(&scenario, &options, |batch| {
            if let Err(e) = events.write(batch) {
                write_error.get_or_insert(e);
            }
            for event in batch {
                progress.step(event.step, &event.next_positions, event.messages.sent);
            }
        })?;
        progress.finish();
        if let Some(e) = write_error {
            return Err(anyhow::Error::new(e).context(format!("writing {}/events.jsonl", dir.display())));
        }
        sim::output::write_summary(&dir, &result.summary)
            .with_context(|| format!("writing {}/summary.json", dir.display()))?;
        result.summary
    } else {
        procs::logs::init_file_log(&dir.join("launcher.log")).context("opening launcher.log")?;
        procs::os::install_signal_flag();
        let launch = procs::LaunchOptions {
            step_timeout: std::time::Duration::from_millis(args.step_timeout_ms),
            startup_timeout: std::time::Duration::from_millis(args.startup_timeout_ms),
            transport: match args.transport {
                TransportArg::Iox => procs::Transport::Iox,
                TransportArg::Zenoh => procs::Transport::Zenoh,
            },
            ..Default::default()
        };
        let follow = crate::progress::follow_events(&dir.join("events.jsonl"), progress);
        let report = procs::launch(&scenario_file, scenario.robots.len(), &options, &dir, &launch);
        drop(follow);
        report?.summary
    };
    conclude(&summary, &dir, args.quiet)
}
