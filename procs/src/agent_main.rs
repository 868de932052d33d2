//! An agent process (`hpr agent`, and `hpr join`): opens its bus, closes the file system to
//! itself, and runs its robot (the built-in agent or a program) until the world says goodbye.

use crate::os::WorldWatch;
use crate::ProcsError;
use bus::{BusOptions, IoxAgent};
use protocol::{ToAgent, ToWorld};
use sim::drive::{drive_agent, radio_kind, AgentDriveOptions, AgentExit, AgentNote};
use sim::external::AGENT_SECRET_ENV;
use std::time::Duration;

/// Arguments of the hidden `hpr agent`.
#[derive(Clone, Debug)]
pub struct AgentProcessArgs {
    pub prefix: String,
    pub id: usize,
    pub world_pid: Option<u32>,
    pub protocol_version: u32,
    pub heartbeat: Duration,
    /// The program that drives this robot (an external agent), bridged to the bus.
    pub agent_cmd: Option<String>,
    /// How long the program may take to answer one message.
    pub reply_timeout: Duration,
    /// The bus: iceoryx2 under `prefix`, or Zenoh to a world at an endpoint.
    pub transport: AgentTransport,
    /// The secret to present (`hpr join`'s token); `None`: the one in the environment.
    pub secret: Option<u64>,
    /// How long to wait for the world to answer (default: 600 s).
    pub open_timeout: Option<Duration>,
    /// Say on stdout, once attached, which robot of which world this process drives
    /// (`hpr join`, which a person starts and watches).
    pub announce: bool,
}

/// The bus an agent process uses.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum AgentTransport {
    Iox,
    /// Zenoh, joining the world listening at `endpoint` (`tcp/HOST:7447`).
    Zenoh {
        endpoint: String,
    },
}

/// An agent process: opens the bus and runs its robot until the world says goodbye; exits
/// when the world's process is gone.
pub fn agent_process(args: AgentProcessArgs) -> Result<(), ProcsError> {
    bus::init_iceoryx_logging();
    // START comes once every agent said hello, which for a thousand agents takes a while, and a
    // world busy with a thousand agents may leave a reply waiting for room for long: giving up
    // would only fail this robot. A world that dies ends either wait (the launcher stops the
    // agents, and they die with it).
    // The secret is read and dropped from the environment, and the process made non-dumpable,
    // so that other processes cannot read it from /proc.
    let secret = args.secret.unwrap_or_else(|| {
        std::env::var(AGENT_SECRET_ENV).ok().and_then(|h| u64::from_str_radix(&h, 16).ok()).unwrap_or(0)
    });
    // SAFETY: prctl(PR_SET_DUMPABLE) only changes this process's dumpable flag.
    unsafe { libc::prctl(libc::PR_SET_DUMPABLE, 0, 0, 0, 0) };
    let options = BusOptions {
        secret,
        send_timeout: Duration::from_secs(600),
        open_timeout: args.open_timeout.unwrap_or(Duration::from_secs(600)),
        ..BusOptions::default()
    };
    // The world's liveness through a descriptor (a pidfd), which needs no file system later;
    // over iceoryx2 every wait of the link also ends when it becomes readable.
    let world = args.world_pid.map(WorldWatch::new);
    match &args.transport {
        AgentTransport::Iox => {
            let watch = world.as_ref().and_then(WorldWatch::fd);
            let link = IoxAgent::open_watching(&args.prefix, args.id, options, watch)
                .map_err(|e| ProcsError::failed(format!("agent {}: opening the bus: {e}", args.id)))?;
            run_agent(link, &args, world.as_ref())
        }
        #[cfg(feature = "zenoh")]
        AgentTransport::Zenoh { endpoint } => {
            let link = bus::zenoh::ZenohAgent::join(endpoint, args.id, options).map_err(|e| match e {
                bus::BusError::Protocol { detail, .. } => ProcsError::refused(format!("robot {}: {detail}", args.id)),
                other => ProcsError::failed(format!("robot {}: joining {endpoint}: {other}", args.id)),
            })?;
            if args.announce {
                let driver = args.agent_cmd.as_deref().map_or("the built-in agent".to_string(), |c| format!("`{c}`"));
                println!("joined {endpoint} as robot {}, driven by {driver}", args.id);
            }
            run_agent(link, &args, world.as_ref())
        }
        #[cfg(not(feature = "zenoh"))]
        AgentTransport::Zenoh { .. } => Err(ProcsError::refused(
            "this hpr was built without the zenoh feature (cargo build --release --features zenoh)",
        )),
    }
}

/// An agent process's part once its bus is open, over any bus.
fn run_agent<L: bus::AgentLink>(
    mut link: L,
    args: &AgentProcessArgs,
    world: Option<&WorldWatch>,
) -> Result<(), ProcsError> {
    tracing::info!(robot = args.id, "attached to the world");
    // An external agent's program starts before the file system is closed: it needs its
    // interpreter and its files, and is not confined (ARCHITECTURE.md).
    let external = match &args.agent_cmd {
        Some(command) => {
            let started = sim::external::ExternalAgent::spawn(
                args.id,
                command,
                args.reply_timeout,
                sim::external::StderrSink::Tracing,
            )
            .map_err(|e| ProcsError::Sim(sim::SimError::AgentProgram(e)))?;
            tracing::info!(robot = args.id, command = command.as_str(), "external agent started");
            Some(started)
        }
        None => None,
    };
    // From here on the agent needs its bus and nothing else of the file system.
    match crate::sandbox::close_file_system(&["/dev/shm"]) {
        crate::sandbox::Sandbox::Closed { abi } => {
            let parent = std::os::unix::process::parent_id();
            let parent_readable = std::fs::read(format!("/proc/{parent}/cmdline")).is_ok();
            tracing::info!(
                robot = args.id,
                landlock_abi = abi,
                parent_cmdline_readable = parent_readable,
                "file system closed: only /dev/shm is reachable"
            );
        }
        crate::sandbox::Sandbox::Unavailable(why) => {
            tracing::warn!(
                robot = args.id,
                why,
                "file system left open (no Landlock): this agent could read the scenario"
            )
        }
    }
    let options = AgentDriveOptions {
        protocol_version: args.protocol_version,
        heartbeat: args.heartbeat,
        // One robot per process: its memory is what it holds, not its largest message.
        release_after: Some(1 << 20),
        ..AgentDriveOptions::default()
    };
    let robot = args.id;
    let handler = match external {
        Some(program) => sim::drive::Answerer::Program(Box::new(program)),
        None => sim::drive::Answerer::Agent(Box::default()),
    };
    // The action last given early (in a plan round's outbox), logged once while it stands.
    let mut given: Option<(u32, protocol::Action)> = None;
    let exit = drive_agent(
        &mut link,
        &options,
        handler,
        || world.is_none_or(WorldWatch::alive),
        move |note| match note {
            AgentNote::Received(ToAgent::Observe { step, node, view: sensed }) => {
                tracing::info!(step, robot, node = node.0, sensed_nodes = sensed.sensed.len(), "observe")
            }
            AgentNote::Round { step, phase, round, kinds } if !kinds.is_empty() => {
                let kinds = count_kinds(kinds.iter().copied());
                tracing::info!(step, robot, phase = phase_name(phase), round, inbox = kinds, "round")
            }
            AgentNote::Answered(ToWorld::Outbox { step, round, radio, .. }) if !radio.is_empty() => {
                let kinds = count_kinds(radio.iter().map(|m| radio_kind(&m.body)));
                tracing::info!(step, robot, round, sent = kinds, "sent")
            }
            // An action given in a plan round: the step's, if that round ends the phase.
            AgentNote::Answered(ToWorld::Outbox { step, round, action: Some(action), .. })
                if given != Some((*step, *action)) =>
            {
                given = Some((*step, *action));
                log_action(*step, robot, Some(*round), action);
            }
            AgentNote::Answered(ToWorld::Action { step, action, .. }) => log_action(*step, robot, None, action),
            AgentNote::Answered(ToWorld::Done { stats, map }) => tracing::info!(
                robot,
                replans_individual = stats.replans_individual,
                replans_group = stats.replans_group,
                planning_us = stats.planning_us,
                map_nodes = map.nodes,
                "finished"
            ),
            AgentNote::BadMessage(detail) => tracing::warn!(robot, detail, "undecodable message dropped"),
            _ => {}
        },
    );
    match exit {
        Ok(AgentExit::Finished) => {
            tracing::info!(robot, "the world said goodbye");
            Ok(())
        }
        Ok(AgentExit::EndedEarly) => {
            tracing::error!(robot, "the world said goodbye before the run was over");
            Err(ProcsError::failed(format!("agent {robot}: the world ended before the run was over")))
        }
        Ok(AgentExit::WorldLost) => {
            tracing::error!(robot, "the world is gone: exiting");
            Err(ProcsError::failed(format!("agent {robot}: the world is gone")))
        }
        Err(e) => {
            tracing::error!(robot, error = %e, "agent failed");
            let message = format!("agent {robot}: {e}");
            Err(if matches!(e, sim::drive::DriveError::WorldVersionMismatch { .. }) {
                ProcsError::Refused(message)
            } else {
                ProcsError::Failed(message)
            })
        }
    }
}

fn phase_name(phase: protocol::Phase) -> &'static str {
    match phase {
        protocol::Phase::Exchange => "exchange",
        protocol::Phase::Plan => "plan",
    }
}

/// `"hello:3 map:1"`: how many messages of each kind, in a fixed order.
fn count_kinds<'a>(kinds: impl Iterator<Item = &'a str>) -> String {
    let mut counts: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for kind in kinds {
        *counts.entry(kind).or_default() += 1;
    }
    counts.iter().map(|(k, n)| format!("{k}:{n}")).collect::<Vec<_>>().join(" ")
}

/// One line for an action the agent gave, in answer to `Act` or (`round`) in a plan round's
/// outbox; flushed, so that a log cut short still shows the robot's last decision.
fn log_action(step: u32, robot: usize, round: Option<u32>, action: &protocol::Action) {
    tracing::info!(
        step,
        robot,
        round,
        move_to = action.move_to.map(|n| n.0),
        supports = action.supports.map(|r| r.0),
        "action"
    );
    crate::logs::flush();
}
