//! The world: the only owner of the true graph. It hands each robot its own observation, is
//! the radio between robots (delivering only in range), drives the lockstep phases of every
//! step and referees the executed actions with the cost rules of `tcgre::charge_step`.
//!
//! [`World`] is a state machine fed with values: [`World::start`] and [`World::on_replies`]
//! return the next [`Turn`] (encoded messages for some robots, each of which must answer once),
//! until the run is over. The same `World` runs inside the in-process harness and inside the
//! world process; the driver only moves bytes.
//!
//! (About 840 lines on purpose: the phases of a step are one state machine over one private
//! state; the parts that stand alone live beside it: `sensing`, `radio`, `known`, `oracle`,
//! `report`.)
//!
//! Costs of a step, with N participants, L pairs in range, |V| and |E| the graph's size: the
//! neighbourhoods cost O(N + L) (a grid of cells as wide as the longest range); each
//! transmission is encoded once and its bytes are shared by its recipients, so a round costs the
//! bytes sent plus the bytes delivered; an observation costs what the robot senses, and carries
//! only what its map lacks; the record of every robot's map is a few bits per node and edge.
//!
//! **Invariant:** this crate never does I/O, never reads a clock and draws randomness only
//! from its seeded radio stream; nothing of the ground truth reaches an agent except through
//! `ToAgent::Observe`.

pub mod known;
pub mod oracle;
pub mod radio;
pub mod report;
pub mod sensing;

use known::Known;
use protocol::codec::ROUND_BUDGET;
pub use protocol::limits::Bounds;
pub use protocol::rng;
use protocol::rules;
use protocol::{
    encode_frame, round_frame, Action, AgentSetup, AlgoSpec, Frame, MapDelta, NodeId, NodeInfo, Phase, RadioMessage,
    RobotId, ToAgent, ToWorld,
};
use radio::{Delivery, Neighbourhood, Radio};
use report::{ActionEvent, EndReason, MessageCounts, RobotReport, StepEvent, Summary, SupportEvent, Timing, Violation};
use scenarios::Scenario;
use sensing::Sensing;
use tcgre::{charge_step, cost_to_f64, Cost, Problem, SupportClaim};

/// How a run is driven.
#[derive(Clone, Debug)]
pub struct WorldConfig {
    /// The algorithm, as far as the world must know it (`agent::algorithms` has the registry).
    pub algo: AlgoSpec,
    /// The TCGRE solver's name, passed to the agents (`tcgre::solvers`).
    pub solver: String,
    /// Seed of the run (overrides nothing by itself: the driver chooses it).
    pub seed: u64,
    /// Communication rounds per phase before the world moves on anyway, at least; the world
    /// allows `64 + 8 N` for N robots (a group's tree may be N deep).
    pub round_cap: u32,
    /// Steps without any movement after which the run ends as stalled.
    pub stall_steps: u32,
    /// Record what every robot's map gains each step (events' `learned`, for the replay).
    pub record_maps: bool,
    /// The oracle's plan as a reference, reported in the summary (oracle runs).
    pub oracle: Option<report::OracleReport>,
}

impl WorldConfig {
    pub fn new(algo: AlgoSpec, seed: u64) -> WorldConfig {
        WorldConfig {
            algo,
            solver: "rhoca".into(),
            seed,
            round_cap: 64,
            stall_steps: 3,
            record_maps: true,
            oracle: None,
        }
    }
}

/// Messages for some robots, encoded; every robot listed in `messages` must answer with
/// exactly one `ToWorld`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Turn {
    pub messages: Vec<(usize, Vec<Frame>)>,
    /// The `Finish` round.
    pub finishing: bool,
    /// Messages for robots whose answers are not awaited (a `Finish` to a robot whose last
    /// action carried its tally): a driver sends them and drops what comes back.
    pub told: Vec<(usize, Vec<Frame>)>,
    /// The first turn of a step of a world that builds frames as they are sent
    /// ([`World::build_frames_when_sent`]): each robot's step frames (its observation, the first
    /// round) are still to be appended to its `messages` entry by [`World::build_step_frames`],
    /// once per entry, in order, whether or not they are sent.
    pub unbuilt: bool,
}

impl Turn {
    pub fn robots(&self) -> impl Iterator<Item = usize> + '_ {
        self.messages.iter().map(|(r, _)| *r)
    }
}

/// An agent's answer as the driver got it: a message, or bytes that did not decode.
#[derive(Clone, Debug, PartialEq)]
pub enum Answer {
    Message(ToWorld),
    Garbled(String),
}

/// What the driver does next.
#[derive(Clone, Debug, PartialEq)]
pub enum Next {
    Turn(Turn),
    /// The run is over and every live agent has answered `Finish`.
    Done,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Rounds { phase: Phase, round: u32 },
    Act,
    Finishing,
    Done,
}

#[derive(Clone, Debug, Default)]
struct RobotState {
    node: u32,
    finished: bool,
    failed: bool,
    cost: Cost,
    path: Vec<u32>,
    supports_given: u32,
    supports_received: u32,
    arrival_step: Option<u32>,
    /// The agent's counters and map size for the summary: its `Done`, or its last tally.
    report: protocol::Tally,
    /// The counters and map its latest answer carried (`ToWorld::Action`'s tally).
    tally: Option<protocol::Tally>,
    known: Known,
}

/// Encodes a message of the world's own making (it cannot fail: no limit applies to encoding).
fn frame(message: &ToAgent) -> Frame {
    encode_frame(message).expect("encoding a message never fails")
}

/// The world of one run.
pub struct World {
    scenario: Scenario,
    problem: Problem,
    config: WorldConfig,
    round_cap: u32,
    sensing: Sensing,
    radio: Radio,
    robots: Vec<RobotState>,
    scripts: Option<Vec<Vec<Action>>>,
    stage: Stage,
    step: u32,
    step_limit: u32,
    stall_count: u32,
    end_reason: Option<EndReason>,
    /// Robots taking part in the current step.
    participants: Vec<usize>,
    is_participant: Vec<bool>,
    /// Communication group of every robot this step (index into `groups`), if any.
    group_of: Vec<Option<usize>>,
    groups: Vec<Vec<usize>>,
    links: Vec<(usize, usize)>,
    /// Who is in range of whom this step.
    hood: Neighbourhood,
    step_messages: MessageCounts,
    total_messages: MessageCounts,
    violations: Vec<Violation>,
    rounds_capped: u32,
    bad_messages: u32,
    /// What an agent's answer can mean in this run (`protocol::limits`).
    bounds: Bounds,
    /// Agents that answered `Setup` with another protocol version, and that version.
    refused: Vec<(usize, u32)>,
    /// The turn in progress is the first: `Setup` with step 0's messages.
    first_turn: bool,
    /// Robots' step frames are built as they are sent ([`World::build_frames_when_sent`]).
    build_when_sent: bool,
    /// The step's first round (or `Act`), as robots without an inbox are sent it.
    step_first: Frame,
    events: Vec<StepEvent>,
    cost_so_far: Cost,
    /// Actions given in the latest plan round's outboxes, by robot: the step's actions of those
    /// robots if that round ends the plan phase (they are not sent `Act`).
    early_actions: Vec<(usize, Action, Option<protocol::Tally>)>,
}

/// Why a world could not be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("{0}")]
    NotSimulatable(String),
    #[error("the oracle plan has {found} scripts for {expected} robots")]
    BadScripts { expected: usize, found: usize },
}

impl World {
    /// Builds the world. `scripts` is required for a central algorithm (one action list per robot,
    /// see [`oracle::plan`]) and ignored otherwise.
    pub fn new(
        scenario: &Scenario,
        config: WorldConfig,
        scripts: Option<Vec<Vec<Action>>>,
    ) -> Result<World, WorldError> {
        scenario.check_simulatable().map_err(|e| WorldError::NotSimulatable(e.to_string()))?;
        let problem = scenario.to_problem();
        let sensing = Sensing::new(scenario);
        let n_robots = scenario.robots.len();
        let n_edges = problem.graph.edges.len();
        let scripts = if config.algo.central() {
            let scripts = scripts.unwrap_or_default();
            if scripts.len() != n_robots {
                return Err(WorldError::BadScripts { expected: n_robots, found: scripts.len() });
            }
            Some(scripts)
        } else {
            None
        };
        let robots = scenario
            .robots
            .iter()
            .map(|r| RobotState {
                node: r.start as u32,
                path: vec![r.start as u32],
                known: Known::new(scenario.n_nodes, n_edges, config.record_maps),
                ..RobotState::default()
            })
            .collect();
        let radio = Radio::new(
            rng::stream_seed(config.seed, rng::STREAM_RADIO, 0),
            radio::RadioConfig::of(&scenario.params),
            n_robots,
        );
        let round_cap = config.round_cap.max(64 + 8 * n_robots.min(1 << 24) as u32);
        let bounds = Bounds {
            n_nodes: scenario.n_nodes,
            n_edges,
            n_robots,
            n_types: scenario.n_types(),
            support_entries: problem.graph.edges.iter().map(|e| e.support.len()).sum(),
        };
        Ok(World {
            round_cap,
            step_limit: scenario.step_limit(),
            scenario: scenario.clone(),
            problem,
            sensing,
            radio,
            robots,
            scripts,
            stage: Stage::Done,
            first_turn: false,
            build_when_sent: false,
            step_first: Frame::default(),
            step: 0,
            stall_count: 0,
            end_reason: None,
            participants: Vec::new(),
            is_participant: vec![false; n_robots],
            group_of: vec![None; n_robots],
            groups: Vec::new(),
            links: Vec::new(),
            hood: Neighbourhood::default(),
            step_messages: MessageCounts::default(),
            total_messages: MessageCounts::default(),
            violations: Vec::new(),
            rounds_capped: 0,
            bad_messages: 0,
            bounds,
            refused: Vec::new(),
            events: Vec::new(),
            cost_so_far: 0,
            early_actions: Vec::new(),
            config,
        })
    }

    pub fn n_robots(&self) -> usize {
        self.robots.len()
    }

    /// The step the world is in (the number of completed steps).
    pub fn step(&self) -> u32 {
        self.step
    }

    /// The setup message of one robot: its own parameters only.
    pub fn setup_for(&self, robot_idx: usize) -> AgentSetup {
        let spec = self.scenario.robots[robot_idx];
        let points = self.scenario.coordinates.as_ref().expect("checked simulatable");
        let node_info = |n: usize| NodeInfo { id: NodeId(n as u32), x: points[n].x, y: points[n].y };
        let params = &self.scenario.params;
        AgentSetup {
            version: protocol::PROTOCOL_VERSION,
            robot: RobotId(robot_idx as u32),
            robot_type: spec.robot_type as u32,
            n_types: self.scenario.n_types() as u32,
            start: node_info(spec.start),
            goal: node_info(spec.goal),
            algo: self.config.algo.name.clone(),
            solver: self.config.solver.clone(),
            alpha: params.alpha,
            candidate_cap: params.candidate_cap as u32,
            epsilon: params.epsilon,
            horizon: params.horizon as u32,
            n_robots: self.robots.len() as u32,
            seed: rng::stream_seed(self.config.seed, rng::STREAM_ROBOT, robot_idx as u64),
            finished_robots_support: self.finished_robots_support(),
            radio_holds_back: params.radio_budget_bytes > 0 || params.radio_delay_steps > 0,
            script: self.scripts.as_ref().map(|s| s[robot_idx].clone()).unwrap_or_default(),
        }
    }

    /// The first turn: every robot gets its setup followed by step 0's messages, in one turn,
    /// and answers those (an agent answers `Setup` only when it refuses it: with a `Fault`, or
    /// with `Ready` naming another protocol version).
    pub fn start(&mut self) -> Turn {
        self.first_turn = true;
        let mut turn = match self.begin_step() {
            Next::Turn(turn) => turn,
            Next::Done => Turn { messages: Vec::new(), finishing: true, ..Turn::default() },
        };
        for (r, frames) in &mut turn.messages {
            frames.insert(0, frame(&ToAgent::Setup(self.setup_for(*r))));
        }
        turn
    }

    /// Marks a robot whose agent died or stopped answering: it stays where it is, takes no
    /// further part, and its missing answers are not waited for.
    pub fn mark_failed(&mut self, robot_idx: usize) {
        self.mark_failed_because(robot_idx, "agent failed (died or timed out); robot stays where it is".into());
    }

    /// As [`World::mark_failed`], with the reason recorded in `violations`.
    pub fn mark_failed_because(&mut self, robot_idx: usize, what: String) {
        if let Some(robot) = self.robots.get_mut(robot_idx) {
            if !robot.failed {
                robot.failed = true;
                self.radio.forget(robot_idx);
                self.violations.push(Violation { step: self.step, robot: robot_idx as u32, what });
            }
        }
    }

    /// Agents that speak another protocol version (robot, its version). A driver must not run
    /// a world that has any.
    pub fn refused_agents(&self) -> &[(usize, u32)] {
        &self.refused
    }

    pub fn is_failed(&self, robot_idx: usize) -> bool {
        self.robots.get(robot_idx).is_some_and(|r| r.failed)
    }

    /// Ends the run early (a signal): the next turn is the `Finish` round.
    pub fn interrupt(&mut self) -> Next {
        if matches!(self.stage, Stage::Finishing | Stage::Done) {
            return Next::Done;
        }
        self.end(EndReason::Interrupted)
    }

    /// Step events completed since the last call, in order.
    /// Fills in, for every robot `eligible` that stays and supports nobody in `actions` (this
    /// step's action of every robot, by id), the support the referee would accept: a robot of
    /// its group that crosses a risky edge with one of its support nodes where this robot
    /// stands, for less than alone, and that nobody supports yet; the lowest such id, supporters
    /// taken in id order. Moves that the referee would refuse count as stays. Costs O(robots +
    /// the support nodes of the edges being crossed).
    pub fn auto_supports(&self, actions: &mut [Action], eligible: &[bool]) {
        let n_robots = self.robots.len().min(actions.len());
        let graph = &self.problem.graph;
        let robot_types: Vec<usize> = self.scenario.robots.iter().map(|r| r.robot_type).collect();
        let mut busy = vec![false; n_robots];
        for (r, action) in actions.iter().enumerate().take(n_robots) {
            if let Some(RobotId(receiver)) = action.supports {
                busy[r] = true;
                if (receiver as usize) < n_robots {
                    busy[receiver as usize] = true;
                }
            }
        }
        // Risky crossings by the support nodes they can be supported from.
        let mut wanted: std::collections::BTreeMap<u32, Vec<(usize, u32)>> = std::collections::BTreeMap::new();
        for (r, action) in actions.iter().enumerate().take(n_robots) {
            let robot = &self.robots[r];
            if busy[r] || robot.failed || robot.finished || !self.is_participant[r] {
                continue;
            }
            let Some(NodeId(target)) = action.move_to else { continue };
            if target as usize >= self.scenario.n_nodes {
                continue;
            }
            let Some(edge) = graph.edge_between(robot.node, target, robot_types[r]) else { continue };
            for &node in &graph.edges[edge as usize].support {
                wanted.entry(node).or_default().push((r, edge));
            }
        }
        for supporter in 0..n_robots {
            let robot = &self.robots[supporter];
            let action = actions[supporter];
            if !eligible.get(supporter).copied().unwrap_or(false)
                || busy[supporter]
                || action.move_to.is_some()
                || robot.failed
                || !self.is_participant[supporter]
            {
                continue;
            }
            let Some(crossings) = wanted.get(&robot.node) else { continue };
            let found = crossings.iter().find(|&&(receiver, edge)| {
                let e = &graph.edges[edge as usize];
                let pays = e
                    .supported_cost(graph.n_types, robot_types[receiver], robot_types[supporter])
                    .is_some_and(|supported| supported < e.cost[robot_types[receiver]]);
                receiver != supporter
                    && !busy[receiver]
                    && self.group_of[receiver].is_some()
                    && self.group_of[receiver] == self.group_of[supporter]
                    && pays
            });
            if let Some(&(receiver, _)) = found {
                actions[supporter].supports = Some(RobotId(receiver as u32));
                busy[supporter] = true;
                busy[receiver] = true;
            }
        }
    }

    /// The node robot `robot_idx` stands on now (the end of the last step charged).
    pub fn position(&self, robot_idx: usize) -> Option<u32> {
        self.robots.get(robot_idx).map(|r| r.node)
    }

    /// What an agent's answer can mean in this run: a driver refuses an answer longer than
    /// [`Bounds::message_bytes`] before decoding it (as [`Answer::Garbled`]), and the world drops
    /// each transmission beyond its bounds.
    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    /// The actions given in the outboxes of the plan round that ended this step's plan phase,
    /// by robot: the robots that the `Act` turn in progress does not ask (until the step is
    /// charged).
    pub fn early_actions(&self) -> impl Iterator<Item = (usize, Action)> + '_ {
        self.early_actions.iter().map(|&(robot, action, _)| (robot, action))
    }

    /// The violations recorded so far, in the order they happened.
    pub fn violations(&self) -> &[Violation] {
        &self.violations
    }

    pub fn take_events(&mut self) -> Vec<StepEvent> {
        std::mem::take(&mut self.events)
    }

    /// Feeds the answers to the last turn and returns the next one. Answers from robots that
    /// were not asked, of the wrong kind, or that did not decode are recorded as violations; a
    /// robot whose answer is missing or refused stays silent this round (sends nothing, stays).
    pub fn on_replies(&mut self, replies: Vec<(usize, Answer)>) -> Next {
        let mut messages = Vec::with_capacity(replies.len());
        for (robot_idx, answer) in replies {
            // A tally stands only while it is the robot's latest answer.
            if let Some(robot) = self.robots.get_mut(robot_idx) {
                robot.tally = None;
            }
            match answer {
                Answer::Message(message) => messages.push((robot_idx, message)),
                Answer::Garbled(detail) => {
                    self.bad_messages += 1;
                    self.violation(robot_idx, format!("undecodable message dropped: {detail}"));
                }
            }
        }
        self.on_messages(messages)
    }

    fn on_messages(&mut self, mut replies: Vec<(usize, ToWorld)>) -> Next {
        replies.sort_by_key(|(r, _)| *r);
        // An agent that says it cannot go on (an external agent's program failed) is failed with
        // its reason; its robot stays where it is.
        replies.retain_mut(|(robot_idx, reply)| match reply {
            ToWorld::Fault { reason } => {
                let reason = short(reason, MAX_FAULT_CHARS);
                self.mark_failed_because(*robot_idx, format!("agent fault: {reason}"));
                false
            }
            _ => true,
        });
        if std::mem::take(&mut self.first_turn) {
            self.after_setup(&mut replies);
            // Nobody left to play step 0 (every robot refused or was gone): the run ends before
            // it, as it did when the setup was a turn of its own.
            if self.participants.is_empty() && !matches!(self.stage, Stage::Finishing | Stage::Done) {
                return self.begin_step();
            }
        }
        match self.stage {
            Stage::Rounds { phase, round } => self.on_outboxes(phase, round, replies),
            Stage::Act => self.on_actions(replies),
            Stage::Finishing => {
                for (robot_idx, reply) in replies {
                    if let ToWorld::Done { stats, map } = reply {
                        let robot = &mut self.robots[robot_idx];
                        robot.report = protocol::Tally { stats, map };
                    }
                }
                self.stage = Stage::Done;
                Next::Done
            }
            Stage::Done => Next::Done,
        }
    }

    /// The first turn's answers, before they count as step 0's: a `Ready` is an agent of
    /// another protocol version refusing its `Setup` (the driver must stop), and robots failed
    /// in this turn (a `Setup` refused with a `Fault`, an agent gone) take no part in step 0, as
    /// if they had failed before it: its groups and links are made again without them, and
    /// nothing of what they were shown is recorded as learned.
    fn after_setup(&mut self, replies: &mut Vec<(usize, ToWorld)>) {
        let mut refused = Vec::new();
        replies.retain(|(robot_idx, reply)| match reply {
            ToWorld::Ready { version, .. } => {
                refused.push((*robot_idx, *version));
                false
            }
            _ => true,
        });
        for (robot_idx, version) in refused {
            let what = if version == protocol::PROTOCOL_VERSION {
                "answered Setup with Ready: in this protocol version Setup wants no answer of its own, only step 0's"
                    .to_string()
            } else {
                self.refused.push((robot_idx, version));
                format!("speaks protocol version {version}, this world speaks {}", protocol::PROTOCOL_VERSION)
            };
            self.mark_failed_because(robot_idx, what);
        }
        if self.participants.iter().any(|&r| self.robots[r].failed) {
            let robots = &self.robots;
            self.participants.retain(|&r| !robots[r].failed);
            self.compute_groups();
            for robot in self.robots.iter_mut().filter(|r| r.failed) {
                robot.known.take_fresh();
            }
        }
    }

    fn violation(&mut self, robot_idx: usize, what: String) {
        self.violations.push(Violation { step: self.step, robot: robot_idx as u32, what });
    }

    /// Whether robots at their goal stay as supporters: the scenario says so, or the algorithm
    /// always keeps them (`hpr-plus`).
    fn finished_robots_support(&self) -> bool {
        self.scenario.params.finished_robots_support || self.config.algo.keeps_finished_robots()
    }

    fn keeps_finished(&self) -> bool {
        self.finished_robots_support() && self.config.algo.exchanges()
    }

    fn begin_step(&mut self) -> Next {
        let out: Vec<usize> =
            (0..self.robots.len()).filter(|&r| !self.robots[r].finished && !self.robots[r].failed).collect();
        if out.is_empty() {
            let home = self.robots.iter().filter(|r| r.finished).count();
            let reason = match home {
                0 => EndReason::AllFailed,
                home if home == self.robots.len() => EndReason::AllHome,
                _ => EndReason::SomeFailed,
            };
            return self.end(reason);
        }
        if self.step >= self.step_limit {
            return self.end(EndReason::StepLimit);
        }
        if self.stall_count >= self.config.stall_steps {
            return self.end(EndReason::Stalled);
        }
        let keeps_finished = self.keeps_finished();
        self.participants = (0..self.robots.len())
            .filter(|&r| !self.robots[r].failed && (!self.robots[r].finished || keeps_finished))
            .collect();
        self.compute_groups();
        self.step_messages = MessageCounts::default();
        let exchanges = self.config.algo.exchanges();
        let first = if exchanges {
            // Deliveries delayed until this step arrive in its first round.
            let arrived = self.radio.begin_step(self.step, &self.is_participant);
            self.step_messages.add(&arrived);
            self.stage = Stage::Rounds { phase: Phase::Exchange, round: 0 };
            frame(&ToAgent::Round { step: self.step, phase: Phase::Exchange, round: 0, inbox: Vec::new() })
        } else {
            self.stage = Stage::Act;
            frame(&ToAgent::Act { step: self.step })
        };
        self.step_first = first;
        let mut messages = Vec::with_capacity(self.participants.len());
        for i in 0..self.participants.len() {
            let r = self.participants[i];
            let mut frames = Vec::new();
            if !self.build_when_sent {
                self.build_step_frames(r, &mut frames);
            }
            messages.push((r, frames));
        }
        Next::Turn(Turn { messages, finishing: false, told: Vec::new(), unbuilt: self.build_when_sent })
    }

    /// Builds the step's first turn's frames of robot `r` (its observation, then the step's
    /// first round) and appends them to `frames`; it takes the observation into the world's
    /// record of `r`'s map. For a turn whose `unbuilt` is set, a driver calls it for every
    /// `messages` entry in order, as it comes to send it (a world building every robot's
    /// observation before sending the first held all of them at once: at 512 robots, most of its
    /// memory).
    pub fn build_step_frames(&mut self, r: usize, frames: &mut Vec<Frame>) {
        let points = self.scenario.coordinates.as_ref().expect("checked simulatable");
        let robot = &mut self.robots[r];
        let robot_type = self.scenario.robots[r].robot_type;
        let observation = self.sensing.observe(points, &self.problem.graph, robot_type, robot.node);
        robot.known.links.clear();
        let sensed = robot.known.take_observation(&observation, &self.problem.graph, points);
        frames.extend(observe_frames(self.step, NodeId(robot.node), sensed).iter().map(frame));
        if self.config.algo.exchanges() && self.radio.has_inbox(r) {
            frames.push(self.inbox_frame(r, Phase::Exchange, 0));
        } else {
            frames.push(self.step_first.clone());
        }
    }

    /// From now on the first turn of a step leaves each robot's frames to
    /// [`World::build_step_frames`] (`Turn::unbuilt`), for a driver that sends as it builds.
    pub fn build_frames_when_sent(&mut self) {
        self.build_when_sent = true;
    }

    /// Links are the pairs of participants within `min(D_n, D_m)`; groups are the connected
    /// components of the link graph. `naive` has no links; `oracle` is one group.
    fn compute_groups(&mut self) {
        let n_robots = self.robots.len();
        self.groups.clear();
        self.group_of = vec![None; n_robots];
        self.is_participant = vec![false; n_robots];
        for &r in &self.participants {
            self.is_participant[r] = true;
        }
        if self.config.algo.exchanges() {
            let points = self.scenario.coordinates.as_ref().expect("checked simulatable");
            let robots = &self.robots;
            self.hood = Neighbourhood::of_scenario(&self.scenario, points, &self.participants, |r| robots[r].node);
        } else {
            self.hood = Neighbourhood::empty(n_robots);
        }
        self.links = self.hood.links();
        if self.config.algo.central() {
            self.groups.push(self.participants.clone());
        } else {
            self.groups = radio::components(&self.participants, &self.links);
        }
        for (g, members) in self.groups.iter().enumerate() {
            for &m in members {
                self.group_of[m] = Some(g);
            }
        }
    }

    fn on_outboxes(&mut self, phase: Phase, round: u32, replies: Vec<(usize, ToWorld)>) -> Next {
        let mut sent: Vec<(usize, Vec<RadioMessage>)> = Vec::new();
        self.early_actions.clear();
        for (robot_idx, reply) in replies {
            match reply {
                ToWorld::Outbox { step, round: r, radio, action, tally } if step == self.step && r == round => {
                    match (action, phase) {
                        (Some(action), Phase::Plan) => self.early_actions.push((robot_idx, action, tally)),
                        (Some(_), Phase::Exchange) => self.violation(
                            robot_idx,
                            format!("an action in the Outbox of exchange round {round} (only plan rounds take one): ignored"),
                        ),
                        (None, _) => {}
                    }
                    let radio = self.within_bounds(robot_idx, radio);
                    if !radio.is_empty() {
                        sent.push((robot_idx, radio));
                    }
                }
                other => self.violation(
                    robot_idx,
                    format!("expected Outbox for step {} round {round}, got {}", self.step, what_came(&other)),
                ),
            }
        }
        self.step_messages.rounds += 1;
        let quiet = sent.is_empty() && !self.radio.busy();
        match self.radio.transmit(sent, &self.hood) {
            Ok(counts) => self.step_messages.add(&counts),
            Err(e) => self.violation(0, format!("the radio could not encode a message: {e}")),
        }
        let next_round = round + 1;
        let capped = !quiet && next_round >= self.round_cap;
        if capped {
            self.rounds_capped += 1;
        }
        if quiet || capped {
            let lost = self.radio.discard();
            self.step_messages.dropped += lost;
            self.step_messages.delivered -= lost.min(self.step_messages.delivered);
            return match phase {
                Phase::Exchange => {
                    self.stage = Stage::Rounds { phase: Phase::Plan, round: 0 };
                    self.round_turn(Phase::Plan, 0)
                }
                Phase::Plan => {
                    // Robots that gave their action in this, the last round, are not asked again.
                    self.stage = Stage::Act;
                    let given = &self.early_actions;
                    let asked: Vec<usize> = self
                        .participants
                        .iter()
                        .copied()
                        .filter(|r| !self.robots[*r].failed && given.binary_search_by_key(r, |(g, _, _)| *g).is_err())
                        .collect();
                    if asked.is_empty() {
                        return self.on_actions(Vec::new());
                    }
                    let act = frame(&ToAgent::Act { step: self.step });
                    Next::Turn(Turn {
                        messages: asked.into_iter().map(|r| (r, vec![act.clone()])).collect(),
                        ..Turn::default()
                    })
                }
            };
        }
        self.stage = Stage::Rounds { phase, round: next_round };
        self.round_turn(phase, next_round)
    }

    /// The transmissions of an `Outbox` that are within what they can mean: each one beyond its
    /// bounds, and those beyond the most an `Outbox` can hold, are dropped, each a bad message
    /// of the sender, with one violation naming the first (the run goes on).
    fn within_bounds(&mut self, robot_idx: usize, mut radio: Vec<RadioMessage>) -> Vec<RadioMessage> {
        let most = self.bounds.max_radio_messages();
        if radio.len() > most {
            let extra = radio.len() - most;
            radio.truncate(most);
            self.bad_messages += extra.min(u32::MAX as usize) as u32;
            self.violation(
                robot_idx,
                format!(
                    "an Outbox of {} transmissions, more than the {most} this map can mean: {extra} dropped",
                    most + extra
                ),
            );
        }
        let bounds = self.bounds;
        let (mut first, mut refused) = (None, 0usize);
        radio.retain(|message| match bounds.check(message) {
            Ok(()) => true,
            Err(what) => {
                first.get_or_insert(what);
                refused += 1;
                false
            }
        });
        // One violation per answer, so that a robot refused every round records a line a round.
        if let Some(first) = first {
            self.bad_messages += refused.min(u32::MAX as usize) as u32;
            let more = match refused - 1 {
                0 => String::new(),
                1 => " (and 1 more transmission beyond its bounds)".to_string(),
                n => format!(" (and {n} more transmissions beyond their bounds)"),
            };
            self.violation(robot_idx, format!("radio message dropped: {first}{more}"));
        }
        radio
    }

    /// A round's messages: each participant's inbox from the radio, assembled from the shared
    /// encodings, and recorded in the world's copy of its map.
    fn round_turn(&mut self, phase: Phase, round: u32) -> Next {
        let participants: Vec<usize> = self.participants.iter().copied().filter(|&r| !self.robots[r].failed).collect();
        self.participants = participants;
        let mut messages = Vec::with_capacity(self.participants.len());
        for i in 0..self.participants.len() {
            let r = self.participants[i];
            messages.push((r, vec![self.inbox_frame(r, phase, round)]));
        }
        Next::Turn(Turn { messages, ..Turn::default() })
    }

    /// Robot `r`'s round: its inbox from the radio, recorded in the world's copy of its map
    /// with the agents' rules (links from this step's handshake; stars over a link, or sent in
    /// an earlier step, which an agent merges whoever sent them).
    fn inbox_frame(&mut self, r: usize, phase: Phase, round: u32) -> Frame {
        let n_types = self.scenario.n_types();
        let inbox: Vec<std::sync::Arc<Delivery>> = self.radio.take_inbox(r);
        let known = &mut self.robots[r].known;
        for delivery in &inbox {
            let from = delivery.from;
            let current = delivery.sent_step == self.step;
            // The agents' own rules (protocol::rules), so that this record is their map.
            match &delivery.body {
                body if current && rules::completes_link(RobotId(r as u32), RobotId(from), body) => {
                    known.links.insert(from);
                }
                protocol::Radio::MapDelta(delta)
                    if rules::merges_map_items(self.step, phase, delivery.sent_step, known.links.contains(&from)) =>
                {
                    known.absorb(delta, &self.problem.graph, n_types)
                }
                _ => {}
            }
        }
        let pieces: Vec<std::sync::Arc<[u8]>> = inbox.iter().map(|d| d.encoded.clone()).collect();
        round_frame(self.step, phase, round, &pieces).expect("encoding a round never fails")
    }

    fn on_actions(&mut self, replies: Vec<(usize, ToWorld)>) -> Next {
        let n_robots = self.robots.len();
        let mut actions: Vec<Action> = vec![Action::STAY; n_robots];
        for (robot_idx, action, tally) in std::mem::take(&mut self.early_actions) {
            actions[robot_idx] = action;
            self.robots[robot_idx].tally = tally;
        }
        for (robot_idx, reply) in replies {
            match reply {
                ToWorld::Action { step, action, tally } if step == self.step => {
                    actions[robot_idx] = action;
                    self.robots[robot_idx].tally = tally;
                }
                other => self
                    .violation(robot_idx, format!("expected Action for step {}, got {}", self.step, what_came(&other))),
            }
        }
        let positions: Vec<u32> = self.robots.iter().map(|r| r.node).collect();
        let robot_types: Vec<usize> = self.scenario.robots.iter().map(|r| r.robot_type).collect();
        let mut moves: Vec<Option<u32>> = vec![None; n_robots];
        let mut claims = Vec::new();
        for robot_idx in 0..n_robots {
            let action = actions[robot_idx];
            let robot = &self.robots[robot_idx];
            if robot.failed || !self.is_participant[robot_idx] {
                actions[robot_idx] = Action::STAY;
                continue;
            }
            if let Some(NodeId(target)) = action.move_to {
                if robot.finished {
                    self.violation(robot_idx, "a robot at its goal tried to move".into());
                } else if (target as usize) >= self.scenario.n_nodes {
                    self.violation(robot_idx, format!("move to node {target}, which does not exist"));
                } else {
                    match self.problem.graph.edge_between(robot.node, target, robot_types[robot_idx]) {
                        Some(edge) => moves[robot_idx] = Some(edge),
                        None => self.violation(robot_idx, format!("no edge from {} to {target}: stayed", robot.node)),
                    }
                }
            }
            if let Some(RobotId(receiver)) = action.supports {
                if (receiver as usize) < n_robots {
                    claims.push(SupportClaim { receiver: receiver as usize, supporter: robot_idx });
                } else {
                    self.violation(robot_idx, format!("supports robot {receiver}, which does not exist"));
                }
            }
        }
        let group_of = &self.group_of;
        let same_group = move |a: usize, b: usize| group_of[a].is_some() && group_of[a] == group_of[b];
        let charge = charge_step(&self.problem.graph, &robot_types, &positions, &moves, &claims, &same_group);
        for (claim, reason) in &charge.rejected {
            self.violation(claim.supporter, format!("support of robot {} rejected: {reason}", claim.receiver));
        }
        let mut supports = Vec::new();
        for accepted in &charge.accepted {
            self.robots[accepted.supporter].supports_given += 1;
            self.robots[accepted.receiver].supports_received += 1;
            let edge = &self.problem.graph.edges[accepted.edge as usize];
            supports.push(SupportEvent {
                step: self.step,
                receiver: accepted.receiver as u32,
                supporter: accepted.supporter as u32,
                edge: (edge.u.min(edge.v), edge.u.max(edge.v)),
                support_node: accepted.support_node,
            });
        }
        let mut moved = false;
        for (robot_idx, (robot, edge)) in self.robots.iter_mut().zip(&moves).enumerate().take(n_robots) {
            if let Some(e) = *edge {
                robot.node = self.problem.graph.edges[e as usize].other(robot.node);
                moved = true;
            }
            robot.cost += charge.costs[robot_idx];
            robot.path.push(robot.node);
        }
        self.stall_count = if moved { 0 } else { self.stall_count + 1 };
        let step_cost = charge.total();
        self.cost_so_far += step_cost;
        self.step += 1;
        for robot_idx in 0..n_robots {
            let goal = self.scenario.robots[robot_idx].goal as u32;
            let script_done = self.scripts.as_ref().is_none_or(|s| s[robot_idx].len() as u32 <= self.step);
            let robot = &mut self.robots[robot_idx];
            if !robot.finished && !robot.failed && robot.node == goal && script_done {
                robot.finished = true;
                robot.arrival_step = Some(self.step);
            }
        }
        self.total_messages.add(&self.step_messages);
        self.events.push(StepEvent {
            step: self.step - 1,
            positions,
            next_positions: self.robots.iter().map(|r| r.node).collect(),
            actions: actions
                .iter()
                .map(|a| ActionEvent { move_to: a.move_to.map(|n| n.0), supports: a.supports.map(|r| r.0) })
                .collect(),
            costs: charge.costs.iter().map(|&c| cost_to_f64(c)).collect(),
            step_cost: cost_to_f64(step_cost),
            step_cost_micro: step_cost,
            cost_so_far: cost_to_f64(self.cost_so_far),
            supports,
            groups: self.groups.iter().map(|g| g.iter().map(|&r| r as u32).collect()).collect(),
            links: self.links.iter().map(|&(a, b)| (a as u32, b as u32)).collect(),
            messages: self.step_messages,
            active: self.participants.iter().map(|&r| r as u32).collect(),
            learned: if self.config.record_maps {
                self.robots.iter_mut().map(|r| r.known.take_fresh()).collect()
            } else {
                Vec::new()
            },
        });
        self.begin_step()
    }

    /// The `Finish` round: every live robot is told; only those whose last answer carried no
    /// tally (a program that leaves it out, a robot that never acted) must answer `Done`, and
    /// the others' counters are those of their last action. At the end of a run they are the
    /// counters `Done` would give (an agent does nothing between its last action and `Finish`);
    /// in a run interrupted in the middle of a turn they are those of the last completed step,
    /// whatever the agents did in the turn that was cut short.
    fn end(&mut self, reason: EndReason) -> Next {
        self.end_reason = Some(reason);
        self.stage = Stage::Finishing;
        let finish = frame(&ToAgent::Finish);
        let (mut messages, mut told) = (Vec::new(), Vec::new());
        for (r, robot) in self.robots.iter_mut().enumerate().filter(|(_, robot)| !robot.failed) {
            match robot.tally {
                Some(tally) => {
                    robot.report = tally;
                    told.push((r, vec![finish.clone()]));
                }
                None => messages.push((r, vec![finish.clone()])),
            }
        }
        if messages.is_empty() && told.is_empty() {
            self.stage = Stage::Done;
            return Next::Done;
        }
        Next::Turn(Turn { messages, finishing: true, told, unbuilt: false })
    }

    /// The summary of the run so far (complete once `Next::Done` was returned).
    pub fn summary(&self, timing: Timing) -> Summary {
        let robots: Vec<RobotReport> = self
            .robots
            .iter()
            .enumerate()
            .map(|(idx, robot)| {
                let spec = self.scenario.robots[idx];
                RobotReport {
                    id: idx as u32,
                    robot_type: spec.robot_type as u32,
                    start: spec.start as u32,
                    goal: spec.goal as u32,
                    reached: robot.finished,
                    failed: robot.failed,
                    cost: cost_to_f64(robot.cost),
                    path: robot.path.clone(),
                    supports_given: robot.supports_given,
                    supports_received: robot.supports_received,
                    arrival_step: robot.arrival_step,
                    replans_individual: robot.report.stats.replans_individual,
                    replans_group: robot.report.stats.replans_group,
                    fallbacks: robot.report.stats.fallbacks,
                    bad_messages: robot.report.stats.bad_messages,
                    stale_messages: robot.report.stats.stale_messages,
                    map_nodes: robot.report.map.nodes,
                    map_sensed: robot.report.map.sensed,
                    map_edges: robot.report.map.edges,
                }
            })
            .collect();
        let total: Cost = self.robots.iter().map(|r| r.cost).sum();
        let at_goal = self.robots.iter().filter(|r| r.finished).count() as u32;
        Summary {
            scenario: self.scenario.name.clone(),
            scenario_hash: self.scenario.fingerprint(),
            algo: self.config.algo.name.clone(),
            solver: self.config.solver.clone(),
            seed: self.config.seed,
            total_cost: cost_to_f64(total),
            total_cost_micro: total,
            robots_at_goal: at_goal,
            n_robots: self.robots.len() as u32,
            success_rate: at_goal as f64 / self.robots.len().max(1) as f64,
            steps: self.step,
            step_limit: self.step_limit,
            end_reason: self.end_reason.unwrap_or(EndReason::Interrupted),
            supports: self.robots.iter().map(|r| r.supports_given).sum(),
            robots,
            messages: self.total_messages,
            violations: self.violations.clone(),
            rounds_capped: self.rounds_capped,
            bad_messages: self.bad_messages,
            maps_recorded: self.config.record_maps,
            oracle: self.config.oracle.clone(),
            timing,
        }
    }

    /// Total planning time the agents reported, in microseconds.
    pub fn agents_planning_us(&self) -> u64 {
        self.robots.iter().map(|r| r.report.stats.planning_us).sum()
    }
}

/// An observation as `Observe` messages: one, or several of at most about [`ROUND_BUDGET`]
/// bytes (nodes, then edges, then sensed nodes, so that each piece merges on its own).
fn observe_frames(step: u32, node: NodeId, sensed: MapDelta) -> Vec<ToAgent> {
    let edge_bytes: usize = sensed.edges.iter().map(|e| 8 + 5 * (e.cost.len() + e.support.len() + e.c_hat.len())).sum();
    let total = sensed.nodes.len() * 22 + sensed.sensed.len() * 5 + edge_bytes;
    if total <= ROUND_BUDGET {
        return vec![ToAgent::Observe { step, node, view: sensed }];
    }
    let mut pieces = Vec::new();
    let mut piece = MapDelta::default();
    let mut bytes = 0;
    let flush = |piece: &mut MapDelta, bytes: &mut usize, pieces: &mut Vec<ToAgent>| {
        if !piece.is_empty() {
            pieces.push(ToAgent::Observe { step, node, view: std::mem::take(piece) });
        }
        *bytes = 0;
    };
    for n in sensed.nodes {
        if bytes >= ROUND_BUDGET {
            flush(&mut piece, &mut bytes, &mut pieces);
        }
        piece.nodes.push(n);
        bytes += 22;
    }
    for e in &sensed.edges {
        if bytes >= ROUND_BUDGET {
            flush(&mut piece, &mut bytes, &mut pieces);
        }
        bytes += 8 + 5 * (e.cost.len() + e.support.len() + e.c_hat.len());
        piece.edges.push(e);
    }
    for n in sensed.sensed {
        if bytes >= ROUND_BUDGET {
            flush(&mut piece, &mut bytes, &mut pieces);
        }
        piece.sensed.push(n);
        bytes += 5;
    }
    flush(&mut piece, &mut bytes, &mut pieces);
    if pieces.is_empty() {
        pieces.push(ToAgent::Observe { step, node, view: MapDelta::default() });
    }
    pieces
}

/// The most characters of an agent's fault reason kept in `violations`.
pub const MAX_FAULT_CHARS: usize = 1000;

/// `text` cut to at most `max` characters (marked when cut).
fn short(text: &str, max: usize) -> String {
    match text.char_indices().nth(max) {
        Some((at, _)) => format!("{}... ({} bytes in all)", &text[..at], text.len()),
        None => text.to_string(),
    }
}

/// What an agent's reply was, with the step and round it claims, for a violation's text
/// ("Outbox for step 3 round 2"), so that a reply to the wrong turn reads as one.
fn what_came(message: &ToWorld) -> String {
    match message {
        ToWorld::Ready { version, robot } => format!("Ready (robot {}, protocol version {version})", robot.0),
        ToWorld::Outbox { step, round, .. } => format!("Outbox for step {step} round {round}"),
        ToWorld::Action { step, .. } => format!("Action for step {step}"),
        ToWorld::Done { .. } => "Done".into(),
        ToWorld::Working { step } => format!("Working for step {step}"),
        ToWorld::Fault { .. } => "Fault".into(),
    }
}

#[cfg(test)]
mod tests;
