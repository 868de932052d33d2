//! `--in-process`: the world and every agent in this process, stepped by one loop (no thread
//! per robot, no timeouts). Each turn the world's frames go to their agents, each agent handles
//! its frames and encodes its answer, and the answers go back to the world sorted by robot; big
//! turns spread their agents over a pool of threads as wide as the machine. Every message is
//! encoded and decoded exactly as between processes, so a run gives the same bytes either way.

use crate::drive::{decode_answer, is_planning, run_timing, with_driver_counts, Answerer, DriveError};
pub use crate::drive::{RunOutput, Traffic};
use crate::external::ExternalAgent;
use agent::Agent;
use protocol::{decode_frame, encode, Frame, ToAgent};
use rayon::prelude::*;
use std::time::{Duration, Instant};
use world::report::StepEvent;
use world::{Answer, Next, World};

/// Turns smaller than this many bytes run on the calling thread: spreading them costs more than
/// it saves.
const PARALLEL_BYTES: usize = 64 << 10;

/// Runs `world` with one agent per robot until it is done. `on_events` sees each batch of
/// completed steps as soon as it exists (the caller may write them out); with `keep_events`
/// the output holds them too (a big run's events are better streamed than kept).
pub fn run_in_process(
    world: World,
    extra_planning: Duration,
    on_events: impl FnMut(&[StepEvent]),
    keep_events: bool,
) -> Result<RunOutput, DriveError> {
    step_all(world, extra_planning, on_events, |_, _| {}, keep_events, Vec::new(), None).map(|(output, _)| output)
}

/// As [`run_in_process`], with some robots driven by programs (`externals[robot]`; a shorter
/// list leaves the rest built in). Each turn the programs get their messages first and work
/// while the built-in agents do; their answers are then read in robot order. Once `stop` is
/// set (a signal), the run ends at the last completed step, as a stopped multi-process run.
pub fn run_in_process_with(
    world: World,
    extra_planning: Duration,
    on_events: impl FnMut(&[StepEvent]),
    keep_events: bool,
    externals: Vec<Option<ExternalAgent>>,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<RunOutput, DriveError> {
    step_all(world, extra_planning, on_events, |_, _| {}, keep_events, externals, stop).map(|(output, _)| output)
}

/// One robot's answerer and what the harness measures of it.
struct Slot {
    answerer: Answerer,
    /// Whether a program's answer due is to a planning message.
    program_planning: bool,
    planning: Duration,
    failed: bool,
}

impl Slot {
    fn program(&mut self) -> Option<&mut ExternalAgent> {
        match &mut self.answerer {
            Answerer::Program(program) => Some(program),
            Answerer::Agent(_) => None,
        }
    }
}

/// As [`run_in_process`], keeping the events; `tap(robot, traffic)` sees every message as the
/// world sends or receives it, and the agents are returned with the output (their maps, for
/// tests).
pub fn run_tapped(
    world: World,
    extra_planning: Duration,
    on_events: impl FnMut(&[StepEvent]),
    tap: impl FnMut(usize, Traffic<'_>),
) -> Result<(RunOutput, Vec<Agent>), DriveError> {
    step_all(world, extra_planning, on_events, tap, true, Vec::new(), None)
}

fn step_all(
    mut world: World,
    extra_planning: Duration,
    mut on_events: impl FnMut(&[StepEvent]),
    mut tap: impl FnMut(usize, Traffic<'_>),
    keep_events: bool,
    externals: Vec<Option<ExternalAgent>>,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<(RunOutput, Vec<Agent>), DriveError> {
    let started = Instant::now();
    let mut stopping = false;
    let n_robots = world.n_robots();
    // The agents of this process keep one copy of each edge description between them.
    let pool = agent::pool::EdgePool::new();
    let mut externals = externals.into_iter();
    let mut slots: Vec<Slot> = (0..n_robots)
        .map(|_| Slot {
            answerer: match externals.next().flatten() {
                Some(program) => Answerer::Program(Box::new(program)),
                None => Answerer::Agent(Box::new(Agent::with_pool(pool.clone()))),
            },
            program_planning: false,
            planning: Duration::ZERO,
            failed: false,
        })
        .collect();
    let mut events = Vec::new();
    let mut next = Next::Turn(world.start());
    while let Next::Turn(turn) = next {
        if !stopping && !turn.finishing && stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::SeqCst)) {
            // The turn is not played: the world ends at the last completed step.
            stopping = true;
            next = world.interrupt();
            continue;
        }
        let mut work: Vec<Option<Vec<Frame>>> = vec![None; n_robots];
        let mut bytes = 0;
        // Told, not asked: handled here, and what they answer is dropped.
        for (robot_idx, frames) in turn.told {
            if world.is_failed(robot_idx) {
                continue;
            }
            for frame in &frames {
                tap(robot_idx, Traffic::ToAgent(frame));
            }
            if let Some(slot) = slots.get_mut(robot_idx) {
                if slot.program().is_some() {
                    let _ = submit(slot, frames).map(|()| collect(slot));
                } else {
                    let _ = answer(slot, frames);
                }
            }
        }
        for (robot_idx, frames) in turn.messages {
            if world.is_failed(robot_idx) {
                continue;
            }
            for frame in &frames {
                tap(robot_idx, Traffic::ToAgent(frame));
                bytes += frame.len();
            }
            work[robot_idx] = Some(frames);
        }
        // Programs get their messages first, so that they work while the built-in agents do.
        let mut failures: Vec<(usize, String)> = Vec::new();
        for (robot_idx, slot) in slots.iter_mut().enumerate() {
            if slot.program().is_none() {
                continue;
            }
            if let Some(frames) = work[robot_idx].take() {
                if let Err(why) = submit(slot, frames) {
                    failures.push((robot_idx, why));
                }
            }
        }
        let step = |(slot, frames): (&mut Slot, Option<Vec<Frame>>)| frames.and_then(|frames| answer(slot, frames));
        let answers: Vec<Option<Result<Vec<u8>, String>>> = if bytes >= PARALLEL_BYTES && n_robots > 1 {
            slots.par_iter_mut().zip(work.into_par_iter()).map(step).collect()
        } else {
            slots.iter_mut().zip(work).map(step).collect()
        };
        let mut answers = answers;
        for (robot_idx, slot) in slots.iter_mut().enumerate() {
            if slot.program().is_some() && answers[robot_idx].is_none() {
                answers[robot_idx] = collect(slot);
            }
        }
        for (robot_idx, why) in failures {
            answers[robot_idx] = Some(Err(why));
        }
        let mut replies = Vec::new();
        for (robot_idx, answer) in answers.into_iter().enumerate() {
            match answer {
                Some(Ok(bytes)) => {
                    let answer = match decode_answer(&world, &bytes) {
                        Ok(message) => {
                            tap(robot_idx, Traffic::ToWorld(&message));
                            Answer::Message(message)
                        }
                        Err(error) => Answer::Garbled(error),
                    };
                    replies.push((robot_idx, answer));
                }
                Some(Err(why)) => {
                    tracing::error!(robot = robot_idx, why, "agent failed");
                    world.mark_failed(robot_idx);
                }
                None => {}
            }
        }
        next = world.on_replies(replies);
        let batch = world.take_events();
        if !batch.is_empty() {
            on_events(&batch);
            if keep_events {
                events.extend(batch);
            }
        }
    }
    let output = RunOutput { summary: world.summary(run_timing(&world, extra_planning, started)), events };
    // A robot a program drove has an agent that never saw a message.
    let agents = slots
        .into_iter()
        .map(|s| match s.answerer {
            Answerer::Agent(agent) => *agent,
            Answerer::Program(_) => Agent::with_pool(pool.clone()),
        })
        .collect();
    Ok((output, agents))
}

/// Writes a turn's messages to a robot's program.
fn submit(slot: &mut Slot, frames: Vec<Frame>) -> Result<(), String> {
    for frame in frames {
        let message: ToAgent =
            decode_frame(&frame).map_err(|e| format!("a message from the world did not decode: {e}"))?;
        slot.program_planning = is_planning(&message);
        slot.program().expect("a program").send(&message);
    }
    Ok(())
}

/// A program's encoded answer to its turn, if one is due.
fn collect(slot: &mut Slot) -> Option<Result<Vec<u8>, String>> {
    let t0 = Instant::now();
    let reply = slot.program()?.receive()?;
    if slot.program_planning {
        slot.planning += t0.elapsed();
    }
    Some(encode(&with_driver_counts(reply, slot.planning, 0)).map_err(|e| e.to_string()))
}

/// Hands an agent its frames and returns its encoded answer (`None` if the frames want none),
/// or why it failed (a frame that did not decode, a panic).
fn answer(slot: &mut Slot, frames: Vec<Frame>) -> Option<Result<Vec<u8>, String>> {
    if slot.failed {
        return None;
    }
    let mut reply = None;
    for frame in frames {
        let message: ToAgent = match decode_frame(&frame) {
            Ok(message) => message,
            Err(error) => {
                slot.failed = true;
                return Some(Err(format!("a message from the world did not decode: {error}")));
            }
        };
        let planning = is_planning(&message);
        let t0 = Instant::now();
        let answerer = &mut slot.answerer;
        let handled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| answerer.handle(message)));
        match handled {
            // One message of a turn's frames wants an answer; a refused `Setup`'s `Fault` comes
            // first and then nothing: the first answer is the turn's.
            Ok(answer) => reply = reply.or(answer),
            Err(_) => {
                slot.failed = true;
                return Some(Err("the agent panicked".into()));
            }
        }
        if planning {
            slot.planning += t0.elapsed();
        }
    }
    Some(encode(&with_driver_counts(reply?, slot.planning, 0)).map_err(|e| e.to_string()))
}
