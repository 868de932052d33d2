//! The world process (`hpr world`, and `hpr serve`): creates the bus, waits for the agents,
//! runs the lockstep, writes the run's events and summary.

use crate::os::signalled;
use crate::ProcsError;
use bus::{BusOptions, IoxWorld, WorldLink};
use protocol::ToWorld;
use sim::drive::{drive_world, Control, Traffic, WorldDriveOptions};
use sim::output::{write_summary, EventWriter};
use sim::{prepare, RunOptions};
use std::io::BufRead;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

/// Arguments of the hidden `hpr world`.
#[derive(Clone, Debug)]
pub struct WorldProcessArgs {
    pub prefix: String,
    pub scenario: PathBuf,
    pub out: PathBuf,
    pub options: RunOptions,
    pub step_timeout: Duration,
    pub startup_timeout: Duration,
    pub transport: WorldTransport,
}

/// The bus a world process offers its agents.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum WorldTransport {
    /// iceoryx2 shared memory under the run's prefix; a launcher on stdin.
    Iox,
    /// Zenoh, listening on `endpoint`. Without `token`, a launcher on stdin gives each agent's
    /// secret; with it (`hpr serve`), every joining agent presents it, there is no launcher and
    /// a signal stops the run.
    Zenoh { endpoint: String, token: Option<u64> },
}

/// The world process: creates the bus, waits for the agents, runs the lockstep, writes the
/// run's events and summary.
pub fn world_process(args: WorldProcessArgs) -> Result<(), ProcsError> {
    let fail = |what: &str| {
        let what = what.to_string();
        move |e: bus::BusError| ProcsError::failed(format!("{what}: {e}"))
    };
    bus::init_iceoryx_logging();
    let scenario = scenarios::load(&args.scenario).map_err(|e| ProcsError::refused(e.to_string()))?;
    let n_robots = scenario.robots.len();
    // Control from the launcher arrives on stdin: "dead <i>" and "stop", from the start-up on;
    // "secrets <hex>,..." (one per agent) comes first, before the bus is made. A served world
    // (`hpr serve`) has no launcher: a signal stops it.
    let served = matches!(args.transport, WorldTransport::Zenoh { token: Some(_), .. });
    let (control_tx, control_rx) = mpsc::channel::<String>();
    let (secrets_tx, secrets_rx) = mpsc::channel::<Vec<u64>>();
    if served {
        // No launcher, so no secrets: the receive below ends at once.
        drop(secrets_tx);
        std::thread::spawn(move || {
            while !signalled() {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = control_tx.send("stop".into());
        });
    } else {
        std::thread::spawn(move || {
            let mut secrets_tx = Some(secrets_tx);
            for line in std::io::stdin().lock().lines().map_while(Result::ok) {
                if let Some(list) = line.strip_prefix("secrets ") {
                    let parsed: Vec<u64> = list.split(',').filter_map(|h| u64::from_str_radix(h, 16).ok()).collect();
                    if let Some(tx) = secrets_tx.take() {
                        let _ = tx.send(parsed);
                    }
                    continue;
                }
                secrets_tx = None;
                if control_tx.send(line).is_err() {
                    break;
                }
            }
        });
    }
    // A world started by hand, without secrets, runs without them.
    let secrets = secrets_rx.recv_timeout(Duration::from_secs(10));
    let secrets = match secrets {
        Ok(secrets) if secrets.len() == n_robots && !secrets.contains(&0) => Some(secrets),
        Ok(secrets) => {
            return Err(ProcsError::refused(format!("{} secrets for {n_robots} agents on stdin", secrets.len())))
        }
        Err(_) => None,
    };
    // Lines that are not about the start-up wait for the run.
    let mut held = Vec::new();
    let mut stop_early = false;
    let abandoned = || {
        let mut dead = Vec::new();
        while let Ok(line) = control_rx.try_recv() {
            if line == "stop" {
                // Stopped during the start-up: nobody else is waited for.
                stop_early = true;
                dead.extend(0..n_robots);
                held.push(line);
            } else if let Some(idx) = line.strip_prefix("dead ").and_then(|i| i.parse().ok()) {
                dead.push(idx);
            } else {
                held.push(line);
            }
        }
        dead
    };
    match &args.transport {
        WorldTransport::Iox => {
            let mut link = IoxWorld::create_with_secrets(&args.prefix, n_robots, BusOptions::default(), secrets)
                .map_err(fail("creating the bus"))?;
            println!("ready");
            tracing::info!(prefix = args.prefix, n_robots, "services created");
            let missing = link
                .wait_for_agents_or_give_up(args.startup_timeout, abandoned)
                .map_err(fail("waiting for the agents"))?;
            run_world(link, missing, stop_early, held, control_rx, &scenario, &args)
        }
        #[cfg(feature = "zenoh")]
        WorldTransport::Zenoh { endpoint, token } => {
            use bus::zenoh::{Admission, ZenohWorld};
            let admission = match (token, secrets) {
                (Some(token), _) => Admission::Token(*token),
                (None, Some(secrets)) => Admission::PerAgent(secrets),
                (None, None) => Admission::Open,
            };
            let mut link =
                ZenohWorld::listen(std::slice::from_ref(endpoint), n_robots, BusOptions::default(), admission)
                    .map_err(fail(&format!("listening on {endpoint}")))?;
            if !served {
                println!("ready");
            }
            tracing::info!(endpoint = endpoint.as_str(), n_robots, "listening");
            if served {
                println!("waiting for {n_robots} robots to join {endpoint} (for {} s)", args.startup_timeout.as_secs());
            }
            let missing = link
                .wait_for_agents_or_give_up(args.startup_timeout, abandoned, |joined, n| {
                    tracing::info!(joined, n_robots = n, "a robot joined");
                    if served {
                        println!("{joined} of {n} robots joined");
                    }
                })
                .map_err(fail("waiting for the agents"))?;
            if served && stop_early {
                println!("stopped while waiting for robots to join: {} of {n_robots} had joined", link.joined());
            } else if served && !missing.is_empty() {
                println!(
                    "starting without robots {missing:?}: they did not join within {} s",
                    args.startup_timeout.as_secs()
                );
            }
            run_world(link, missing, stop_early, held, control_rx, &scenario, &args)
        }
        #[cfg(not(feature = "zenoh"))]
        WorldTransport::Zenoh { .. } => Err(ProcsError::refused(
            "this hpr was built without the zenoh feature (cargo build --release --features zenoh)",
        )),
    }
}

/// The world's part after the barrier, over any bus.
fn run_world<L: WorldLink>(
    mut link: L,
    missing: Vec<usize>,
    stop_early: bool,
    held: Vec<String>,
    control_rx: mpsc::Receiver<String>,
    scenario: &scenarios::Scenario,
    args: &WorldProcessArgs,
) -> Result<(), ProcsError> {
    let served = matches!(args.transport, WorldTransport::Zenoh { token: Some(_), .. });
    let to_launcher = |line: &str| {
        if !served {
            println!("{line}");
        }
    };
    to_launcher("agents-ready");
    if missing.is_empty() {
        tracing::info!("every agent said hello");
    } else {
        tracing::warn!(missing = %json(&missing), "agents that did not say hello are failed; the others run");
    }
    let mut prepared = prepare(scenario, &args.options)?;
    if stop_early {
        // Stopped (a signal) before the run began: nothing ran and no robot failed; the
        // summary says so (`end_reason: interrupted`, no steps).
        let mut world = prepared.world;
        let _ = world.interrupt();
        let summary = world.summary(world::report::Timing::default());
        EventWriter::create(&args.out).map_err(|e| ProcsError::failed(format!("creating events.jsonl: {e}")))?;
        tracing::warn!("stopped before the run began");
        return conclude(link, &summary, &args.out, &to_launcher);
    }
    for &idx in &missing {
        prepared.world.mark_failed_because(
            idx,
            format!("agent failed before its hello (died, or silent for {:?})", args.startup_timeout),
        );
    }
    let mut held = held.into_iter();
    let mut events =
        EventWriter::create(&args.out).map_err(|e| ProcsError::failed(format!("creating events.jsonl: {e}")))?;
    let mut write_error = None;
    let options = WorldDriveOptions { step_timeout: args.step_timeout, ..WorldDriveOptions::default() };
    let result = drive_world(
        &mut link,
        prepared.world,
        &options,
        prepared.planning,
        |batch| {
            for event in batch {
                tracing::info!(step = event.step, cost = event.step_cost, groups = %json(&event.groups), messages = event.messages.sent, "step done");
            }
            crate::logs::flush();
            if let Err(e) = events.write(batch) {
                write_error.get_or_insert(e);
            }
        },
        || {
            let mut control = Control::default();
            while let Some(line) = held.next().or_else(|| control_rx.try_recv().ok()) {
                if line == "stop" {
                    control.stop = true;
                } else if let Some(idx) = line.strip_prefix("dead ").and_then(|i| i.parse().ok()) {
                    tracing::warn!(robot = idx, "the launcher reports this agent dead");
                    control.dead.push(idx);
                }
            }
            control
        },
        |robot, traffic| {
            // An action at `Act`, or given in a plan round's outbox (the step's if that round
            // ends the phase).
            if let Traffic::ToWorld(
                ToWorld::Action { step, action, .. } | ToWorld::Outbox { step, action: Some(action), .. },
            ) = traffic
            {
                tracing::debug!(
                    step,
                    robot,
                    move_to = action.move_to.map(|n| n.0),
                    supports = action.supports.map(|r| r.0),
                    "action"
                )
            }
        },
    );
    let output = match result {
        Ok(output) => output,
        Err(e) => {
            tracing::error!(error = %e, "the run failed");
            let _ = link.shutdown(Duration::from_secs(2));
            return Err(if matches!(e, sim::drive::DriveError::VersionMismatch { .. }) {
                ProcsError::Refused(e.to_string())
            } else {
                ProcsError::Failed(e.to_string())
            });
        }
    };
    if let Some(e) = write_error {
        return Err(written_error(&args.out, "events.jsonl", e));
    }
    conclude(link, &output.summary, &args.out, &to_launcher)
}

/// The end of a run that has its summary: writes it, then says goodbye to the agents.
fn conclude<L: WorldLink>(
    link: L,
    summary: &world::report::Summary,
    out: &std::path::Path,
    to_launcher: &dyn Fn(&str),
) -> Result<(), ProcsError> {
    write_summary(out, summary).map_err(|e| written_error(out, "summary.json", e))?;
    for robot in summary.robots.iter().filter(|r| r.failed) {
        tracing::warn!(robot = robot.id, "robot failed during the run");
    }
    tracing::info!(total_cost = summary.total_cost, steps = summary.steps, "run complete");
    crate::logs::flush();
    // The results are written: an agent that does not acknowledge the goodbye (a failed one
    // that is stopped, say) is the launcher's to kill, not a failure of the run.
    let any_failed = summary.robots.iter().any(|r| r.failed);
    let stopped = summary.end_reason == world::report::EndReason::Interrupted;
    let patience = if any_failed || stopped { Duration::from_millis(500) } else { Duration::from_secs(3) };
    // From here on agents leave because they were told to.
    to_launcher("finishing");
    if let Err(e) = link.shutdown(patience) {
        tracing::warn!(error = %e, "not every agent acknowledged the goodbye");
    }
    to_launcher("done");
    Ok(())
}

/// A file of the run that could not be written, by its path.
fn written_error(dir: &std::path::Path, file: &str, error: std::io::Error) -> ProcsError {
    ProcsError::failed(format!("writing {}: {error}", dir.join(file).display()))
}

/// A value as JSON text, for log fields that are lists.
fn json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string(value).unwrap_or_default()
}
