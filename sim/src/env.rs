//! A run stepped from outside, one step at a time: some robots' moves come from the caller (a
//! policy in Python, a training loop), the others are built-in agents. This is what the Python
//! package (`python/`, `hpr_sim`) is built on.
//!
//! Every robot has a built-in [`Agent`], and every one of them takes part in the run as in
//! `hpr run --in-process`: it merges its observations, shakes hands, exchanges maps, rosters
//! and joint steps with the robots in range (the built-in exchange of the run's algorithm), and
//! a group's leader runs that algorithm's Alg. 2 for its group, whoever drives the members. For
//! a *driven* robot the caller only chooses the move of each step: [`Env::asked`] lists the
//! driven robots that must act, with their options (the known neighbours of their node),
//! [`Env::advise`] asks their built-in agents what they would do (the *advice*: the group's
//! joint step, or Alg. 1 alone; computed only when asked for, since it is most of a step's
//! work), [`Env::knowledge`] and [`Env::observation`] give what such a robot knows and nothing
//! else, and [`Env::act`] plays the step. A driven robot whose move is its advice's move sends
//! exactly the advice (a stay with the support its joint step gives, say), so a caller that
//! always takes the advice makes the built-in run, byte for byte; a robot given no move follows
//! its advice. A robot whose advice was not asked for never hands its agent that step's `Act`:
//! its agent keeps no sub-goal for it.
//!
//! Costs are the world's, from the executed step; nothing of the ground truth reaches the
//! caller through an observation. Deterministic: the same scenario, options and moves give the
//! same steps.

use crate::drive::{is_planning, run_timing, with_driver_counts};
use crate::{prepare, RunOptions, SimError};
use agent::{Agent, Knowledge};
use protocol::{decode_frame, Action, Frame, NodeId, ToAgent, ToWorld};
use rayon::prelude::*;
use scenarios::Scenario;
use std::time::{Duration, Instant};
use world::report::{StepEvent, Summary, Violation};
use world::{Answer, Next, World};

/// Turns smaller than this many bytes and robots run on the calling thread: spreading them
/// costs more than it saves.
const PARALLEL_BYTES: usize = 64 << 10;
const PARALLEL_ROBOTS: usize = 16;

/// A driven robot that must act in the current step.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Asked {
    pub robot: usize,
    pub step: u32,
    /// Its node.
    pub node: NodeId,
    /// Where it may move: the neighbours of its node in its map, by id. A move is one of them.
    pub options: Vec<NodeId>,
    /// What its built-in agent would do (its group's joint step, or Alg. 1 alone), once
    /// [`Env::advise`] asked for it.
    pub advice: Option<Action>,
}

impl Asked {
    /// The advice as an action index (0 stays, `i + 1` moves to `options[i]`), once asked for.
    pub fn advice_index(&self) -> Option<u32> {
        let advice = self.advice?;
        Some(advice.move_to.and_then(|to| self.options.iter().position(|&o| o == to)).map_or(0, |i| i as u32 + 1))
    }
}

/// Why a step could not be played. Nothing was played: the step can be asked again.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum EnvError {
    /// The run is over.
    #[error("the run is over")]
    Over,
    /// A move for a robot that is not asked to act this step.
    #[error("robot {robot} is not asked to act in step {step}")]
    NotAsked { robot: usize, step: u32 },
    /// A move to a node that is not a neighbour of the robot's node in its map.
    #[error("robot {robot} at node {at} cannot move to node {to}: its options are {options:?}")]
    NotAnOption { robot: usize, at: u32, to: u32, options: Vec<u32> },
    /// Two moves for one robot.
    #[error("two moves for robot {robot}")]
    Twice { robot: usize },
}

/// What one step did.
#[derive(Clone, Debug)]
pub struct Stepped {
    /// The world's account of the steps played (positions, actions, the cost charged to every
    /// robot, supports, groups): the step the moves were for, and any steps after it that no
    /// driven robot took part in (once every driven robot is home, the rest of the run).
    pub events: Vec<StepEvent>,
    /// Violations recorded while playing them.
    pub violations: Vec<Violation>,
}

/// One robot's agent and what is measured of it.
struct Slot {
    agent: Agent,
    driven: bool,
    /// A driven robot's `Act` of this step, until its advice is asked for.
    pending: Option<ToAgent>,
    planning: Duration,
    failed: bool,
}

/// How an [`Env`] differs from a run of built-in agents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvOptions {
    /// Leaders run Alg. 2 for their groups (default). Off for a caller that drives every robot
    /// and never asks for advice, whom no joint step would serve: the exchange still runs (maps,
    /// rosters), the plan phase carries nothing.
    pub group_plans: bool,
    /// A driven robot whose move the caller chose (not its advice) and that stays supports,
    /// when it can, a robot of its group crossing a risky edge from one of whose support nodes
    /// it stands ([`world::World::auto_supports`]); off (default), such a robot supports nobody.
    pub auto_supports: bool,
    /// Keeps every step's events, for [`Env::write_run`] (a run folder `hpr render` replays).
    pub record: bool,
}

impl Default for EnvOptions {
    fn default() -> Self {
        EnvOptions { group_plans: true, auto_supports: false, record: false }
    }
}

/// A run whose driven robots' moves come from the caller.
pub struct Env {
    auto_supports: bool,
    /// With [`EnvOptions::record`]: the scenario and every step's events so far.
    record: Option<(Scenario, Vec<StepEvent>)>,
    world: World,
    slots: Vec<Slot>,
    extra_planning: Duration,
    started: Instant,
    /// The built-in robots' answers to the turn in progress (an `Act` some driven robots must
    /// answer), kept until the caller's moves come.
    held: Vec<(usize, Answer)>,
    asked: Vec<Asked>,
    /// Where each robot is in `asked`, by robot: lookups stay O(1) whatever the team's size.
    asked_at: Vec<Option<usize>>,
    over: bool,
    /// Events and violations of turns played since the last `act` returned.
    events: Vec<StepEvent>,
    violations_seen: usize,
}

impl Env {
    /// A run of `scenario` with `options` (programs as agents are not for this: `agents` must
    /// be empty) in which the robots `driven[r]` are moved by the caller. Plays up to the first
    /// step a driven robot must act in.
    pub fn new(scenario: &Scenario, options: &RunOptions, driven: &[bool]) -> Result<Env, SimError> {
        Env::with_options(scenario, options, driven, EnvOptions::default())
    }

    /// As [`Env::new`], with [`EnvOptions`].
    pub fn with_options(
        scenario: &Scenario,
        options: &RunOptions,
        driven: &[bool],
        env_options: EnvOptions,
    ) -> Result<Env, SimError> {
        let group_plans = env_options.group_plans;
        if !options.agents.is_empty() {
            return Err(SimError::BadOptions(
                "an environment's robots are built-in agents or driven by its caller".into(),
            ));
        }
        let n_robots = scenario.robots.len();
        if driven.len() != n_robots {
            return Err(SimError::BadOptions(format!(
                "{} driven flags for a scenario of {n_robots} robots",
                driven.len()
            )));
        }
        let prepared = prepare(scenario, options)?;
        let pool = agent::pool::EdgePool::new();
        let slots = driven
            .iter()
            .map(|&driven| Slot {
                agent: {
                    let mut agent = Agent::with_pool(pool.clone());
                    agent.set_leads(group_plans);
                    // A driven robot's decision is made only when its advice is asked for.
                    agent.set_acts_early(!driven);
                    agent
                },
                driven,
                pending: None,
                planning: Duration::ZERO,
                failed: false,
            })
            .collect();
        let mut env = Env {
            auto_supports: env_options.auto_supports,
            record: env_options.record.then(|| (scenario.clone(), Vec::new())),
            world: prepared.world,
            slots,
            extra_planning: prepared.planning,
            started: Instant::now(),
            held: Vec::new(),
            asked: Vec::new(),
            asked_at: vec![None; n_robots],
            over: false,
            events: Vec::new(),
            violations_seen: 0,
        };
        let first = env.world.start();
        env.play(Next::Turn(first));
        env.events.clear();
        env.violations_seen = env.world.violations().len();
        Ok(env)
    }

    pub fn n_robots(&self) -> usize {
        self.slots.len()
    }

    /// The step being played (the next one once the run is over).
    pub fn step(&self) -> u32 {
        self.world.step()
    }

    /// Whether the run is over (every robot home, failed, stalled or at the step limit).
    pub fn is_over(&self) -> bool {
        self.over
    }

    /// The driven robots that must act in this step, by robot id (empty once the run is over).
    pub fn asked(&self) -> &[Asked] {
        &self.asked
    }

    /// Robot `robot`'s turn to act this step, if it has one.
    fn asked_of(&self, robot: usize) -> Option<&Asked> {
        self.asked.get((*self.asked_at.get(robot)?)?)
    }

    /// Whether a robot is failed (its agent panicked, say): it stays where it is.
    pub fn is_failed(&self, robot: usize) -> bool {
        self.world.is_failed(robot)
    }

    /// What robot `robot` knows now: its map, this step's exchange.
    pub fn knowledge(&self, robot: usize) -> Option<Knowledge<'_>> {
        self.slots.get(robot)?.agent.knowledge()
    }

    /// What robot `robot` knows now, as flat arrays ([`Observation`]).
    pub fn observation(&self, robot: usize) -> Option<Observation> {
        let knowledge = self.knowledge(robot)?;
        let mut obs = Observation::of(&knowledge, self.asked_of(robot), None);
        self.bring_up_to_date(&mut obs, robot);
        Some(obs)
    }

    /// Hands driven robots back to their built-in agents: from now on they act as the agents
    /// decide (a robot at its goal that its team keeps as a supporter, say, once no policy
    /// drives it). If no robot the caller drives is left asked this step, the step is played
    /// and the run goes on to the next step a driven robot must act in, or to its end.
    pub fn release(&mut self, robots: &[usize]) {
        for &robot in robots {
            if let Some(slot) = self.slots.get_mut(robot) {
                slot.driven = false;
                slot.agent.set_acts_early(true);
            }
        }
        let waiting = self.asked.iter().any(|a| self.slots[a.robot].driven);
        if !self.over && !self.asked.is_empty() && !waiting {
            let _ = self.act(&[]);
        }
    }

    /// The observations of `robots` (`None` for a robot that is not one), built across the
    /// machine's cores. `since[i]`, when given, is the map robot `robots[i]` had at the
    /// caller's last look: its observation then carries only what the map gained since
    /// ([`Observation::map_from`]), nothing when it did not grow.
    pub fn observations(&self, robots: &[usize], since: &[Option<MapCursor>]) -> Vec<Option<Observation>> {
        let inputs: Vec<Option<ObservationInput<'_>>> = robots
            .iter()
            .enumerate()
            .map(|(i, &robot)| Some((self.knowledge(robot)?, self.asked_of(robot), since.get(i).copied().flatten())))
            .collect();
        let mut built: Vec<Option<Observation>> = inputs
            .into_par_iter()
            .map(|input| input.map(|(knowledge, asked, since)| Observation::of(&knowledge, asked, since)))
            .collect();
        for (obs, &robot) in built.iter_mut().zip(robots) {
            if let Some(obs) = obs {
                self.bring_up_to_date(obs, robot);
            }
        }
        built
    }

    /// Writes the run so far as a run folder, as `hpr run` does (`scenario.toml`,
    /// `summary.json`, `events.jsonl`), for `hpr render` and `hpr logs`' readers. Needs
    /// [`EnvOptions::record`]. `dir` is created; one that holds a run already is refused.
    pub fn write_run(&self, dir: &std::path::Path) -> Result<(), SimError> {
        let Some((scenario, events)) = &self.record else {
            return Err(SimError::BadOptions("the run was not recorded (EnvOptions::record)".into()));
        };
        let shown = dir.display().to_string();
        if dir.join("summary.json").exists() || dir.join("events.jsonl").exists() {
            return Err(SimError::BadOptions(format!("{shown} holds a run already")));
        }
        std::fs::create_dir_all(dir).map_err(SimError::io(format!("creating {shown}")))?;
        let scenario_path = dir.join("scenario.toml");
        crate::output::write_atomically(&scenario_path, scenarios::to_toml(scenario).as_bytes())
            .map_err(SimError::io(format!("writing {}", scenario_path.display())))?;
        crate::output::EventWriter::create(dir)
            .and_then(|mut writer| writer.write(events))
            .map_err(SimError::io(format!("writing {}", dir.join("events.jsonl").display())))?;
        crate::output::write_summary(dir, &self.summary())
            .map_err(SimError::io(format!("writing {}", dir.join("summary.json").display())))
    }

    /// A robot that is not asked to act (home, failed, or the run over) hears of no later step
    /// from the world, so its agent still stands where its last observation put it: its
    /// observation says where the world put it (its node, position, whether at its goal, the
    /// step), its map stays as it was.
    fn bring_up_to_date(&self, obs: &mut Observation, robot: usize) {
        if self.asked_of(robot).is_some() {
            return;
        }
        let Some(node) = self.world.position(robot) else { return };
        obs.step = self.world.step();
        if node == obs.node {
            return;
        }
        let Some(knowledge) = self.knowledge(robot) else { return };
        obs.node = node;
        obs.finished = node == obs.goal;
        if let Some((x, y)) = knowledge.map.point(NodeId(node)) {
            obs.position = [x, y];
        }
        obs.options.clear();
        obs.advice = None;
    }

    /// The summary of the run so far (its end once [`Env::is_over`]).
    pub fn summary(&self) -> Summary {
        self.world.summary(run_timing(&self.world, self.extra_planning, self.started))
    }

    /// Plays the step with these moves of the asked robots (`None`: stay). An asked robot
    /// without a move does what its built-in agent would (a driven robot at its goal that its
    /// team keeps as a supporter, say). Returns what was played: this step, and the steps after it up to
    /// the next one a driven robot must act in.
    pub fn act(&mut self, moves: &[(usize, Option<NodeId>)]) -> Result<Stepped, EnvError> {
        self.check_moves(moves)?;
        // Each robot's move, by robot (checked: asked robots, once each).
        let mut move_of: Vec<Option<Option<NodeId>>> = vec![None; self.slots.len()];
        for &(robot, to) in moves {
            move_of[robot] = Some(to);
        }
        let unmoved: Vec<usize> = self.asked.iter().map(|a| a.robot).filter(|&r| move_of[r].is_none()).collect();
        self.advise(&unmoved);
        let mut replies = std::mem::take(&mut self.held);
        let mut chosen = vec![false; self.slots.len()];
        let mut actions = vec![Action::STAY; self.slots.len()];
        let mut steps = Vec::new();
        self.asked_at.fill(None);
        for asked in std::mem::take(&mut self.asked) {
            let to = move_of[asked.robot];
            self.slots[asked.robot].pending = None;
            let action = match (to, asked.advice) {
                (None, advice) => advice.unwrap_or(Action::STAY),
                (Some(to), Some(advice)) if to == advice.move_to => advice,
                (Some(to), _) => {
                    chosen[asked.robot] = true;
                    Action { move_to: to, supports: None }
                }
            };
            actions[asked.robot] = action;
            steps.push((asked.robot, asked.step));
        }
        if self.auto_supports && chosen.iter().any(|c| *c) {
            // The built-in robots' actions: given early in the last plan round, or at `Act`.
            for (robot, action) in self.world.early_actions() {
                actions[robot] = action;
            }
            for (robot, reply) in &replies {
                if let Answer::Message(ToWorld::Action { action, .. }) = reply {
                    actions[*robot] = *action;
                }
            }
            self.world.auto_supports(&mut actions, &chosen);
        }
        for (robot, step) in steps {
            replies.push((robot, Answer::Message(ToWorld::Action { step, action: actions[robot], tally: None })));
        }
        replies.sort_by_key(|(r, _)| *r);
        let next = self.world.on_replies(replies);
        self.events.extend(self.world.take_events());
        self.play(next);
        let violations = self.world.violations()[self.violations_seen..].to_vec();
        self.violations_seen = self.world.violations().len();
        if let Some((_, recorded)) = &mut self.record {
            recorded.extend(self.events.iter().cloned());
        }
        Ok(Stepped { events: std::mem::take(&mut self.events), violations })
    }

    /// Asks the built-in agents of these asked robots for their advice (those that have it
    /// already are left as they are), across the machine's cores.
    pub fn advise(&mut self, robots: &[usize]) {
        let mut wanted = vec![false; self.slots.len()];
        for &robot in robots {
            if self.asked_of(robot).is_some_and(|a| a.advice.is_none()) {
                wanted[robot] = true;
            }
        }
        let count = wanted.iter().filter(|w| **w).count();
        if count == 0 {
            return;
        }
        let take = |(slot, wanted): (&mut Slot, bool)| if wanted { slot.advice() } else { None };
        let advice: Vec<Option<Result<Action, String>>> = if count >= 2 {
            self.slots.par_iter_mut().zip(wanted.into_par_iter()).map(take).collect()
        } else {
            self.slots.iter_mut().zip(wanted).map(take).collect()
        };
        for (robot, advice) in advice.into_iter().enumerate() {
            let Some(advice) = advice else { continue };
            let action = advice.unwrap_or_else(|why| {
                tracing::error!(robot, why, "agent failed");
                self.world.mark_failed_because(robot, why);
                Action::STAY
            });
            if let Some(i) = self.asked_at[robot] {
                self.asked[i].advice = Some(action);
            }
        }
    }

    /// The moves are of asked robots, each once, to options.
    fn check_moves(&self, moves: &[(usize, Option<NodeId>)]) -> Result<(), EnvError> {
        if self.over {
            return Err(EnvError::Over);
        }
        let step = self.world.step();
        let mut seen = vec![false; self.slots.len()];
        for &(robot, to) in moves {
            let Some(asked) = self.asked_of(robot) else {
                return Err(EnvError::NotAsked { robot, step });
            };
            if std::mem::replace(&mut seen[robot], true) {
                return Err(EnvError::Twice { robot });
            }
            if let Some(to) = to {
                if !asked.options.contains(&to) {
                    return Err(EnvError::NotAnOption {
                        robot,
                        at: asked.node.0,
                        to: to.0,
                        options: asked.options.iter().map(|n| n.0).collect(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Plays turns from `next` until driven robots must act or the run is over.
    fn play(&mut self, mut next: Next) {
        loop {
            let Next::Turn(turn) = next else {
                self.over = true;
                return;
            };
            let mut work: Vec<Option<Vec<Frame>>> = vec![None; self.slots.len()];
            let mut bytes = 0;
            // Told, not asked: handled, and what they answer is dropped.
            for (robot, frames) in turn.told {
                if !self.world.is_failed(robot) {
                    if let Some(slot) = self.slots.get_mut(robot) {
                        let _ = slot.handle(frames);
                    }
                }
            }
            for (robot, frames) in turn.messages {
                if self.world.is_failed(robot) {
                    continue;
                }
                bytes += frames.iter().map(Frame::len).sum::<usize>();
                work[robot] = Some(frames);
            }
            let handle = |(slot, frames): (&mut Slot, Option<Vec<Frame>>)| frames.map(|frames| slot.handle(frames));
            let busy = work.iter().filter(|w| w.is_some()).count();
            let outcomes: Vec<Option<Outcome>> = if busy > 1 && (bytes >= PARALLEL_BYTES || busy >= PARALLEL_ROBOTS) {
                self.slots.par_iter_mut().zip(work.into_par_iter()).map(handle).collect()
            } else {
                self.slots.iter_mut().zip(work).map(handle).collect()
            };
            let mut replies = Vec::new();
            for (robot, outcome) in outcomes.into_iter().enumerate() {
                match outcome {
                    None | Some(Outcome::Silent) => {}
                    Some(Outcome::Reply(message)) => replies.push((robot, Answer::Message(message))),
                    Some(Outcome::Failed(why)) => {
                        tracing::error!(robot, why, "agent failed");
                        self.world.mark_failed_because(robot, why);
                    }
                    Some(Outcome::Asked { step }) => {
                        let knowledge =
                            self.slots[robot].agent.knowledge().expect("an agent asked to act has its setup");
                        let options = neighbours(&knowledge);
                        self.asked_at[robot] = Some(self.asked.len());
                        self.asked.push(Asked { robot, step, node: knowledge.node, options, advice: None });
                    }
                }
            }
            if !self.asked.is_empty() {
                self.held = replies;
                return;
            }
            next = self.world.on_replies(replies);
            self.events.extend(self.world.take_events());
        }
    }
}

/// What an agent made of its frames of one turn.
enum Outcome {
    /// Nothing to say (frames that want no answer).
    Silent,
    Reply(ToWorld),
    /// A driven robot's `Act`, held for the caller (and the advice, if asked for).
    Asked {
        step: u32,
    },
    Failed(String),
}

impl Slot {
    fn handle(&mut self, frames: Vec<Frame>) -> Outcome {
        if self.failed {
            return Outcome::Silent;
        }
        let mut outcome = Outcome::Silent;
        for frame in frames {
            let message: ToAgent = match decode_frame(&frame) {
                Ok(message) => message,
                Err(error) => {
                    self.failed = true;
                    return Outcome::Failed(format!("a message from the world did not decode: {error}"));
                }
            };
            if self.driven {
                if let ToAgent::Act { step } = message {
                    self.pending = Some(message);
                    outcome = Outcome::Asked { step };
                    continue;
                }
            }
            let planning = is_planning(&message);
            let t0 = Instant::now();
            let agent = &mut self.agent;
            let handled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| agent.handle(message)));
            if planning {
                self.planning += t0.elapsed();
            }
            // One message of a turn's frames wants an answer; a refused `Setup`'s `Fault` comes
            // first and then nothing: the first answer is the turn's.
            match handled {
                Err(_) => {
                    self.failed = true;
                    return Outcome::Failed("the agent panicked".into());
                }
                Ok(None) => {}
                Ok(Some(reply)) if matches!(outcome, Outcome::Silent) => {
                    outcome = Outcome::Reply(with_driver_counts(reply, self.planning, 0))
                }
                Ok(Some(_)) => {}
            }
        }
        outcome
    }
}

impl Slot {
    /// The built-in agent's action for the held `Act` (`None`: none held), or why it failed.
    fn advice(&mut self) -> Option<Result<Action, String>> {
        let act = self.pending.take()?;
        if self.failed {
            return Some(Ok(Action::STAY));
        }
        let t0 = Instant::now();
        let agent = &mut self.agent;
        let handled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| agent.handle(act)));
        self.planning += t0.elapsed();
        Some(match handled {
            Ok(Some(ToWorld::Action { action, .. })) => Ok(action),
            Ok(_) => Ok(Action::STAY),
            Err(_) => {
                self.failed = true;
                Err("the agent panicked".into())
            }
        })
    }
}

/// The neighbours of the robot's node in its map, by id.
fn neighbours(knowledge: &Knowledge<'_>) -> Vec<NodeId> {
    let map = knowledge.map;
    let Some(local) = map.local(knowledge.node) else { return Vec::new() };
    let mut options: Vec<NodeId> = map.edges_at(local).map(|(_, other)| map.id(other)).collect();
    options.sort_unstable();
    options.dedup();
    options
}

/// What an observation is made from: the robot's knowledge, its turn to act, the caller's cursor.
type ObservationInput<'a> = (Knowledge<'a>, Option<&'a Asked>, Option<MapCursor>);

/// How much of a robot's map a caller holds: its version and the numbers of nodes, edges and
/// sensed nodes it had then (the map only grows, at the end of each list).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MapCursor {
    pub version: u64,
    pub nodes: usize,
    pub edges: usize,
    pub sensed: usize,
}

/// What one robot knows, as flat arrays (the Python environment's observation; docs/python.md
/// lists every field). Costs are fixed point (10^-6 cost units), as the robot's map holds them.
/// The map is in the map's own order, the order in which nodes and edges became known: it only
/// grows, at the end.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observation {
    pub robot: u32,
    pub robot_type: u32,
    pub n_types: u32,
    pub step: u32,
    pub node: u32,
    pub goal: u32,
    pub position: [f64; 2],
    pub goal_position: [f64; 2],
    /// At its goal.
    pub finished: bool,
    /// Where it may move (action `i + 1` moves to `options[i]`; action 0 stays), by id.
    pub options: Vec<u32>,
    /// The action its built-in agent would take (an index as above), once [`Env::advise`]
    /// asked for it.
    pub advice: Option<u32>,
    /// The map's size now ([`MapCursor`]: what a caller holds after reading this; its
    /// `version` changes exactly when the map grows).
    pub map_size: MapCursor,
    /// Where the map's lists below begin: the caller's cursor when it gave one that fits this
    /// map (they hold what came since), else all zero (they hold the whole map). `None`: the
    /// map did not grow since the caller's cursor and the lists are empty.
    pub map_from: Option<MapCursor>,
    /// Map positions of the nodes sensed since `map_from` (old nodes among them), in the order
    /// they were sensed.
    pub sensed_new: Vec<u32>,
    /// Known nodes: id, coordinates (x, y interleaved), sensed (1) or only seen (0).
    pub node_ids: Vec<u32>,
    pub node_xy: Vec<f64>,
    pub node_sensed: Vec<u8>,
    /// Known edges: both ends as positions in `node_ids` (interleaved), the cost for this
    /// robot's type crossing alone, whether it is risky, and (risky edges) the supported cost
    /// for this robot's type per supporter type (`n_types` per edge, interleaved; the cost
    /// alone for an edge that is not risky).
    pub edge_ends: Vec<u32>,
    pub edge_cost: Vec<i64>,
    pub edge_risky: Vec<u8>,
    pub edge_c_hat: Vec<i64>,
    /// Support nodes of the risky edges: (edge position, node id) pairs, interleaved.
    pub support: Vec<u32>,
    /// This step's communication: robots heard from, robots linked with (the handshake done).
    pub heard: Vec<u32>,
    pub links: Vec<u32>,
    /// The group's merged roster as it reached this robot (itself included), by id: robot,
    /// type, node, goal, at its goal.
    pub group: Vec<u32>,
    pub group_type: Vec<u32>,
    pub group_node: Vec<u32>,
    pub group_goal: Vec<u32>,
    pub group_finished: Vec<u8>,
}

impl Observation {
    fn of(knowledge: &Knowledge<'_>, asked: Option<&Asked>, since: Option<MapCursor>) -> Observation {
        let setup = knowledge.setup;
        let map = knowledge.map;
        let robot_type = setup.robot_type as usize;
        let n_types = setup.n_types as usize;
        let position = map.point(knowledge.node).unwrap_or((setup.start.x, setup.start.y));
        // An asked robot's options were listed when it was asked.
        let options = asked.map_or_else(|| neighbours(knowledge), |a| a.options.clone());
        let size = MapCursor {
            version: map.version(),
            nodes: map.n_nodes(),
            edges: map.n_edges(),
            sensed: map.sensed_log().len(),
        };
        let from = match since {
            Some(since) if since.version == size.version => None,
            Some(since) if since.nodes <= size.nodes && since.edges <= size.edges && since.sensed <= size.sensed => {
                Some(since)
            }
            _ => Some(MapCursor::default()),
        };
        let n_nodes = from.map_or(0, |f| size.nodes - f.nodes);
        let mut obs = Observation {
            robot: setup.robot.0,
            robot_type: setup.robot_type,
            n_types: setup.n_types,
            step: knowledge.step,
            node: knowledge.node.0,
            goal: setup.goal.id.0,
            position: [position.0, position.1],
            goal_position: [setup.goal.x, setup.goal.y],
            finished: knowledge.finished,
            options: options.iter().map(|n| n.0).collect(),
            advice: asked.and_then(Asked::advice_index),
            map_size: size,
            map_from: from,
            node_ids: Vec::with_capacity(n_nodes),
            node_xy: Vec::with_capacity(2 * n_nodes),
            node_sensed: Vec::with_capacity(n_nodes),
            ..Observation::default()
        };
        let Some(from) = from else {
            return obs.with_exchange(knowledge);
        };
        obs.sensed_new = map.sensed_log()[from.sensed..].to_vec();
        for local in from.nodes as u32..size.nodes as u32 {
            obs.node_ids.push(map.id(local).0);
            let (x, y) = map.point_of(local);
            obs.node_xy.extend([x, y]);
            obs.node_sensed.push(u8::from(map.sensed_local(local)));
        }
        let n_edges = size.edges - from.edges;
        obs.edge_ends.reserve(2 * n_edges);
        obs.edge_cost.reserve(n_edges);
        obs.edge_risky.reserve(n_edges);
        obs.edge_c_hat.reserve(n_types * n_edges);
        let reader = map.reader();
        let mut support = Vec::new();
        for edge in from.edges as u32..size.edges as u32 {
            obs.edge_ends.extend(map.ends(edge));
            support.clear();
            let (cost, n_support) = reader.edge_for_type(edge, robot_type, &mut support, &mut obs.edge_c_hat);
            obs.edge_cost.push(cost);
            obs.edge_risky.push(u8::from(n_support > 0));
            if n_support == 0 {
                obs.edge_c_hat.extend(std::iter::repeat_n(cost, n_types));
            }
            for &node in &support {
                obs.support.extend([edge, node]);
            }
        }
        drop(reader);
        obs.with_exchange(knowledge)
    }

    /// Adds this step's communication.
    fn with_exchange(mut self, knowledge: &Knowledge<'_>) -> Observation {
        let obs = &mut self;
        let exchange = knowledge.exchange;
        obs.heard = exchange.heard().map(|r| r.0).collect();
        obs.links = exchange.links().map(|r| r.0).collect();
        for robot in exchange.group() {
            let Some(member) = exchange.member(robot) else { continue };
            obs.group.push(member.robot.0);
            obs.group_type.push(member.robot_type);
            obs.group_node.push(member.node.0);
            obs.group_goal.push(member.goal.id.0);
            obs.group_finished.push(u8::from(member.finished));
        }
        self
    }
}
