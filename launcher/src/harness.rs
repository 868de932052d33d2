//! `--in-process`: the world's driver on this thread and one agent driver per robot on its own
//! thread, connected by the in-memory bus. The drivers are the ones the world and agent
//! processes run; only the transport differs.

use crate::drive::{drive_agent, drive_world, AgentDriveOptions, Control, DriveError, WorldDriveOptions};
pub use crate::drive::{RunOutput, Traffic};
use bus::WorldLink;
use std::time::Duration;
use world::report::StepEvent;
use world::World;

/// Threads cannot be stopped one by one, so an in-process agent is only declared failed when
/// something is badly wrong; heartbeats keep slow planners alive anyway.
const IN_PROCESS_STEP_TIMEOUT: Duration = Duration::from_secs(120);

/// Runs `world` with one agent thread per robot until it is done. `on_events` sees each batch
/// of completed steps as soon as it exists (the caller may write them out).
pub fn run_in_process(
    world: World,
    extra_planning: Duration,
    on_events: impl FnMut(&[StepEvent]),
) -> Result<RunOutput, DriveError> {
    run_tapped(world, extra_planning, on_events, |_, _| {})
}

/// As [`run_in_process`], and `tap(robot, traffic)` sees every message as the world sends or
/// receives it.
pub fn run_tapped(
    world: World,
    extra_planning: Duration,
    on_events: impl FnMut(&[StepEvent]),
    tap: impl FnMut(usize, Traffic<'_>),
) -> Result<RunOutput, DriveError> {
    let (mut world_link, agent_links) = bus::memory::pair(world.n_robots());
    let options = WorldDriveOptions { step_timeout: IN_PROCESS_STEP_TIMEOUT, ..WorldDriveOptions::default() };
    std::thread::scope(|scope| {
        for (robot_idx, mut link) in agent_links.into_iter().enumerate() {
            std::thread::Builder::new()
                .name(format!("agent-{robot_idx}"))
                .spawn_scoped(scope, move || drive_agent(&mut link, &AgentDriveOptions::default(), || true, |_| {}))
                .expect("spawning an agent thread");
        }
        let output = drive_world(&mut world_link, world, &options, extra_planning, on_events, Control::default, tap);
        // Saying goodbye ends every agent thread; dropping the link would too.
        let _ = world_link.shutdown(Duration::from_secs(5));
        output
    })
}
