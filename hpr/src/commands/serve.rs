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
    let info = sim::output::RunInfo::new(&scenario, &options, "serve");
    let (dir, scenario_file) = run_folder(args.out.as_deref(), args.force, &scenario, &info)?;
    procs::logs::init_file_log(&dir.join("world.log")).context("opening world.log")?;
    procs::os::install_signal_flag();
    out!("serving {} ({} robots) on {}", scenario.name, scenario.robots.len(), args.listen);
    if let Some(warning) = all_interfaces_warning(&args.listen) {
        eprintln!("{warning}");
        tracing::warn!(listen = args.listen.as_str(), "listening on every interface");
    }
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

/// What `hpr serve` says when it listens on every interface (the default): who can connect,
/// and what such a stranger can and cannot do.
fn all_interfaces_warning(listen: &str) -> Option<String> {
    let host = listen.split_once('/').map_or(listen, |(_, rest)| rest);
    let host = host.rsplit_once(':').map_or(host, |(host, _)| host);
    let everywhere = matches!(host, "0.0.0.0" | "[::]" | "::");
    let tls = listen.starts_with("tls/") || listen.starts_with("quic/");
    everywhere.then(|| {
        let seen = if tls { "" } else { ", the robots' key names and their frames' sizes and times" };
        format!(
            "warning: listening on every interface ({listen}): any host that reaches this port can connect; \
             without the token it cannot join, read or alter a robot's frames (each robot's are sealed with its own \
             key) but it sees that a run is here{seen}; on one machine use --listen tcp/127.0.0.1:PORT, across \
             hosts a trusted network or a tls/ endpoint (docs/hosts.md)"
        )
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_interface_is_warned_about_and_one_is_not() {
        for listen in ["tcp/0.0.0.0:7447", "tcp/[::]:7447", "udp/0.0.0.0:9"] {
            let warning = super::all_interfaces_warning(listen).unwrap_or_default();
            assert!(warning.contains(listen) && warning.contains("frames' sizes"), "{listen}: {warning}");
        }
        let tls = super::all_interfaces_warning("tls/0.0.0.0:7447").unwrap_or_default();
        assert!(tls.contains("any host") && !tls.contains("frames' sizes"), "{tls}");
        for listen in ["tcp/127.0.0.1:7447", "tcp/192.168.1.5:7447", "tls/robots.example.org:7447"] {
            assert!(super::all_interfaces_warning(listen).is_none(), "{listen}");
        }
    }
}
