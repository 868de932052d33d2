//! `hpr soak`: many multi-process runs with random faults, each checked from outside.

use crate::exit::ExitError;
use anyhow::Context;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct SoakArgs {
    #[arg(long, default_value_t = 100)]
    runs: usize,
    /// Seed of the scenarios and the faults.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where the runs go (default: a temporary folder, removed when every run is accounted for).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Serve each run (`hpr serve` and one `hpr join` per robot, on loopback) while a stranger
    /// without the token attacks the port (a hostile Zenoh session replaying, altering and
    /// forging frames, flooding HELLOs; idle connections); each run must equal the in-process
    /// run byte for byte, every joiner exit 0, and no frame the stranger saw hold the token.
    #[arg(long)]
    network_faults: bool,
}

pub fn exec(args: SoakArgs) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("finding the hpr binary")?;
    let temporary = args.out.is_none();
    let out = args.out.unwrap_or_else(|| std::env::temp_dir().join(format!("hpr-soak-{}", std::process::id())));
    let options = procs::soak::SoakOptions {
        runs: args.runs,
        seed: args.seed,
        out: out.clone(),
        exe,
        run_timeout: std::time::Duration::from_secs(120),
        network_faults: args.network_faults,
    };
    if args.network_faults {
        return soak_network(&options, temporary, &out);
    }
    out!("run  robots  killed  stopped  world  exit  summary  end           stranded  orphans  leftovers");
    let totals = procs::soak::soak(&options, |run| {
        out!(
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
    out!(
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
    accounted(&totals, temporary, &out)
}

/// `hpr soak --network-faults`: served runs under a stranger's attack.
fn soak_network(options: &procs::soak::SoakOptions, temporary: bool, out: &std::path::Path) -> anyhow::Result<()> {
    out!("run  robots  idle  seen   put     token  joiners-failed  same-events  exit  summary  end           stranded  orphans");
    let totals = procs::soak::soak(options, |run| {
        let n = run.network.clone().unwrap_or_default();
        out!(
            "{:<4} {:<7} {:<5} {:<6} {:<7} {:<6} {:<15} {:<12} {:<5} {:<8} {:<13} {:<9} {}{}",
            run.index,
            run.robots,
            n.idle_connections,
            n.frames_seen,
            n.frames_put,
            n.token_seen,
            n.joiners_failed,
            if n.same_events { "yes" } else { "NO" },
            run.exit_code.map_or("-".to_string(), |c| c.to_string()),
            if run.summary { "yes" } else { "NO" },
            run.end_reason,
            format!("{:?}", run.stranded),
            run.orphans,
            if run.timed_out { "  TIMEOUT" } else { "" },
        );
    })?;
    out!(
        "{} served runs under network faults, {} accounted for (same events as in one process, every joiner 0, no \
         token seen): {} summaries, {} robots stranded, {} orphan processes, {} timeouts",
        totals.runs,
        totals.accounted,
        totals.summaries,
        totals.stranded,
        totals.orphans,
        totals.timeouts
    );
    accounted(&totals, temporary, out)
}

/// Exit 3 naming the folder when a run was not accounted for; else the temporary folder goes.
fn accounted(totals: &procs::soak::SoakTotals, temporary: bool, out: &std::path::Path) -> anyhow::Result<()> {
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
        let _ = std::fs::remove_dir_all(out);
    }
    Ok(())
}
