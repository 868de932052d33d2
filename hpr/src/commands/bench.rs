//! `hpr bench bus`, `hpr bench run` and `hpr bench scale`: the speed figures.

use super::load;
use crate::exit::ExitError;
use clap::{Subcommand, ValueEnum};
use experiment::stats::median;
use std::path::PathBuf;

#[derive(Subcommand)]
pub enum BenchCommand {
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
        /// The buses to measure: iox (iceoryx2 processes), zenoh (processes over loopback
        /// TCP), memory (threads).
        #[arg(long, value_delimiter = ',', default_value = "iox,memory")]
        transport: Vec<String>,
    },
    /// Agent processes that wait (for START, then with nothing to do): their CPU and context
    /// switches per second, which should be about zero.
    Idle {
        /// Numbers of agents.
        #[arg(long, value_delimiter = ',', default_value = "64,256")]
        agents: Vec<usize>,
        /// Seconds each phase is measured.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// The agents of another hpr binary (before/after; only the wait for START, since
        /// builds with another bus version do not start together).
        #[arg(long)]
        hpr: Option<PathBuf>,
        /// Print JSON lines instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// A scenario in one process and in processes: wall time without start-up.
    Run {
        scenario: Option<PathBuf>,
        #[arg(long, default_value = "hpr")]
        algo: String,
        #[arg(long, default_value_t = 10)]
        repeat: usize,
    },
    /// A ladder of generated scenarios (3 types) on several graph families: wall, CPU, peak
    /// memory, radio bytes and messages, bytes per robot per map item, in one process and as
    /// processes.
    Scale {
        /// Cases: NODES/ROBOTS[@EDGE_PROB] (Erdős-Rényi; edge probability ten over the nodes by
        /// default), gridSIDE/ROBOTS or gridROWSxCOLS/ROBOTS (30% of the edges removed),
        /// geometricNODES/ROBOTS, voronoiNODES/ROBOTS (the map-like families sense 5 and hear 10
        /// node spacings).
        #[arg(long, value_delimiter = ',', default_value = super::bench_scale::LADDER)]
        cases: Vec<super::bench_scale::Case>,
        /// The algorithm of every run.
        #[arg(long, default_value = "hpr")]
        algo: String,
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
pub enum WhenArg {
    Auto,
    Always,
    Never,
}

pub fn exec(command: BenchCommand) -> anyhow::Result<()> {
    match command {
        BenchCommand::Bus { agents, ticks, payload, json, transport } => bus(agents, ticks, payload, json, transport),
        BenchCommand::Scale { cases, algo, processes, max_processes, seed, types, out, hpr, timeout_s, json } => {
            if agent::algorithms::find(&algo).is_none() {
                return Err(ExitError::bad_input(format!(
                    "--algo {algo:?}: no such algorithm (one of {})",
                    agent::algorithms::names()
                ))
                .into());
            }
            let ladder = super::bench_scale::Ladder {
                cases,
                algo,
                seed,
                types,
                processes: match processes {
                    WhenArg::Auto => None,
                    WhenArg::Always => Some(true),
                    WhenArg::Never => Some(false),
                },
                auto_processes: max_processes,
                binary: hpr,
                timeout: timeout_s.map(std::time::Duration::from_secs),
            };
            scale(&ladder, out, json)
        }
        BenchCommand::Run { scenario, algo, repeat } => run(scenario, algo, repeat),
        BenchCommand::Idle { agents, seconds, hpr, json } => idle(agents, seconds, hpr, json),
    }
}

/// `hpr bench idle`.
fn idle(agents: Vec<usize>, seconds: f64, hpr: Option<PathBuf>, json: bool) -> anyhow::Result<()> {
    if !(seconds > 0.0 && seconds.is_finite()) {
        return Err(ExitError::bad_input(format!("--seconds {seconds}: a positive number")).into());
    }
    if !json {
        out!(
            "{:>7} {:<13} {:>8} {:>14} {:>18} {:>12}",
            "agents",
            "phase",
            "seconds",
            "CPU ms/s",
            "CPU us/s/agent",
            "switches/s"
        );
    }
    for n in agents {
        for row in procs::bench::bench_idle(n, seconds, hpr.as_deref())? {
            if json {
                out!("{}", serde_json::to_string(&row)?);
            } else {
                out!(
                    "{:>7} {:<13} {:>8.1} {:>14.2} {:>18.1} {:>12.0}",
                    row.n_agents,
                    row.phase,
                    row.seconds,
                    row.cpu_ms_per_s,
                    row.cpu_ms_per_s * 1e3 / row.n_agents.max(1) as f64,
                    row.switches_per_s
                );
            }
        }
    }
    Ok(())
}

/// `hpr bench bus`.
fn bus(agents: Vec<usize>, ticks: usize, payload: usize, json: bool, transport: Vec<String>) -> anyhow::Result<()> {
    if !json {
        out!("{:<20} {:>7} {:>8} {:>12} {:>11}", "transport", "agents", "ticks", "ticks/s", "startup ms");
    }
    for n in agents {
        let mut rows = Vec::new();
        for name in &transport {
            rows.push(match name.as_str() {
                "iox" => procs::bench::bench_iox(n, ticks, payload)?,
                "memory" => procs::bench::bench_memory(n, ticks, payload)?,
                #[cfg(feature = "zenoh")]
                "zenoh" => procs::bench::bench_zenoh(n, ticks, payload)?,
                other => return Err(ExitError::bad_input(format!("--transport {other}: iox, zenoh or memory")).into()),
            });
        }
        for row in rows {
            if json {
                out!("{}", serde_json::to_string(&row)?);
            } else {
                let startup = row.startup_ms.map_or_else(|| "-".to_string(), |s| format!("{s:.1}"));
                out!(
                    "{:<20} {:>7} {:>8} {:>12.0} {:>11}",
                    row.transport,
                    row.n_agents,
                    row.ticks,
                    row.ticks_per_second,
                    startup
                );
            }
        }
    }
    Ok(())
}

/// `hpr bench scale`: the ladder, into `out` (default: a temporary folder removed afterwards).
fn scale(ladder: &super::bench_scale::Ladder, out: Option<PathBuf>, json: bool) -> anyhow::Result<()> {
    let dir = out.clone().unwrap_or_else(super::bench_scale::default_dir);
    if !json {
        out!("{}", super::bench_scale::header());
    }
    let result = super::bench_scale::run_ladder(ladder, &dir, |row| {
        if json {
            out!("{}", serde_json::to_string(row).unwrap_or_default());
        } else {
            out!("{}", super::bench_scale::line(row));
        }
    });
    if out.is_none() {
        let _ = std::fs::remove_dir_all(&dir);
    }
    result?;
    Ok(())
}

/// `hpr bench run`.
fn run(scenario: Option<PathBuf>, algo: String, repeat: usize) -> anyhow::Result<()> {
    let scenario = match &scenario {
        Some(path) => load(path)?,
        None => scenarios::builtin_default(),
    };
    let options = sim::RunOptions { algo: agent::algorithms::spec(&algo), ..sim::RunOptions::default() };
    let base = std::env::temp_dir().join(format!("hpr-bench-{}", std::process::id()));
    std::fs::create_dir_all(&base)?;
    let scenario_file = base.join("scenario.toml");
    std::fs::write(&scenario_file, scenarios::to_toml(&scenario))?;
    let (mut in_process, mut processes, mut startup) = (Vec::new(), Vec::new(), Vec::new());
    let (mut zenoh, mut zenoh_startup): (Vec<f64>, Vec<f64>) = (Vec::new(), Vec::new());
    for i in 0..repeat {
        let result = sim::run_scenario(&scenario, &options, |_| {})?;
        in_process.push(result.summary.timing.wall_ms);
        let dir = base.join(format!("run-{i}"));
        std::fs::create_dir_all(&dir)?;
        let report =
            procs::launch(&scenario_file, scenario.robots.len(), &options, &dir, &procs::LaunchOptions::default())?;
        processes.push(report.summary.timing.wall_ms);
        startup.push(report.summary.timing.startup_ms);
        #[cfg(feature = "zenoh")]
        {
            let dir = base.join(format!("zenoh-{i}"));
            std::fs::create_dir_all(&dir)?;
            let launch = procs::LaunchOptions { transport: procs::Transport::Zenoh, ..procs::LaunchOptions::default() };
            let report = procs::launch(&scenario_file, scenario.robots.len(), &options, &dir, &launch)?;
            zenoh.push(report.summary.timing.wall_ms);
            zenoh_startup.push(report.summary.timing.startup_ms);
        }
    }
    let _ = std::fs::remove_dir_all(&base);
    let (a, b) = (median(&mut in_process), median(&mut processes));
    out!(
        "scenario {} ({} robots), algo {}, {repeat} runs each (medians)",
        scenario.name,
        scenario.robots.len(),
        options.algo.name
    );
    out!("in-process wall       {a:.2} ms");
    out!("processes wall        {b:.2} ms  ({:.2}x in-process, start-up excluded)", b / a);
    out!("processes start-up    {:.2} ms", median(&mut startup));
    if !zenoh.is_empty() {
        let z = median(&mut zenoh);
        out!("zenoh processes wall  {z:.2} ms  ({:.2}x in-process, start-up excluded)", z / a);
        out!("zenoh start-up        {:.2} ms", median(&mut zenoh_startup));
    }
    Ok(())
}
