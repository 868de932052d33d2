//! `hpr serve`: the world of a run whose robots join over the network (Zenoh).

use super::{conclude, load, run_folder, token_from, RunSelect, JOIN_TOKEN_ENV};
use crate::exit::ExitError;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct ServeArgs {
    /// Scenario file (default: the built-in default scenario).
    scenario: Option<PathBuf>,
    /// The Zenoh endpoint to listen on (docs/hosts.md).
    #[arg(long, default_value = "tcp/0.0.0.0:7447")]
    listen: String,
    #[command(flatten)]
    select: RunSelect,
    /// Output folder (default: a new folder under runs/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace the run already in --out.
    #[arg(long)]
    force: bool,
    /// How long to wait for every robot to join; the run starts without the missing ones.
    #[arg(long, default_value_t = 300)]
    join_timeout_s: u64,
    /// A joined agent silent this long (no answer, no heartbeat) is failed.
    #[arg(long, default_value_t = 2000)]
    step_timeout_ms: u64,
    /// The token every `hpr join` must present (16 hex digits; default: $HPR_JOIN_TOKEN, or a
    /// new random one, printed).
    #[arg(long)]
    token: Option<String>,
    /// Print nothing but errors and the token.
    #[arg(long, short)]
    quiet: bool,
}

pub fn exec(args: ServeArgs) -> anyhow::Result<()> {
    let scenario = match &args.scenario {
        Some(path) => load(path)?,
        None => scenarios::builtin_default(),
    };
    let options = args.select.options();
    if args.step_timeout_ms < procs::MIN_STEP_TIMEOUT_MS {
        return Err(
            ExitError::bad_input(format!("--step-timeout-ms: at least {} ms", procs::MIN_STEP_TIMEOUT_MS)).into()
        );
    }
    let token = token_from(args.token.as_deref())?.unwrap_or_else(|| bus::iox::random_u64() | 1);
    if let (Some(note), false) = (options.maps.auto_note(&scenario), args.quiet) {
        eprintln!("hpr serve: {note}");
    }
    let (dir, scenario_file) = run_folder(args.out.as_deref(), args.force, &scenario, &options.algo.name)?;
    procs::logs::init_file_log(&dir.join("world.log")).context("opening world.log")?;
    procs::os::install_signal_flag();
    out!("serving {} ({} robots) on {}", scenario.name, scenario.robots.len(), args.listen);
    out!("token {token:016x}");
    if !args.quiet {
        out!(
            "join each robot with: {JOIN_TOKEN_ENV}={token:016x} hpr join tcp/THIS_HOST:{} --robot I",
            args.listen.rsplit(':').next().unwrap_or("7447")
        );
    }
    let result = procs::world_process(procs::WorldProcessArgs {
        prefix: String::new(),
        scenario: scenario_file,
        out: dir.clone(),
        options,
        step_timeout: std::time::Duration::from_millis(args.step_timeout_ms),
        startup_timeout: std::time::Duration::from_secs(args.join_timeout_s),
        transport: procs::WorldTransport::Zenoh { endpoint: args.listen.clone(), token: Some(token) },
    });
    if let Err(e) = &result {
        tracing::error!(error = %e, "world failed");
    }
    result?;
    let summary: world::report::Summary =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).context("reading summary.json")?)?;
    conclude(&summary, &dir, args.quiet)
}
