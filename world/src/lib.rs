//! The world: the only owner of the true graph. It hands each robot its own observation, is
//! the radio between robots (delivering only in range), drives the lockstep phases of every
//! step and referees the executed actions with the cost rules of `tcgre::charge_step`.
//!
//! [`World`] is a state machine fed with values: [`World::start`] and [`World::on_replies`]
//! return the next [`Turn`] (messages for some robots, each of which must answer once), until
//! the run is over. The same `World` runs inside the in-process harness and inside the world
//! process; the driver only moves messages.
//!
//! **Invariant:** this crate never does I/O, never reads a clock and draws randomness only
//! from its seeded radio stream; nothing of the ground truth reaches an agent except through
//! `ToAgent::Observe`.

pub mod oracle;
pub mod radio;
pub mod report;
pub mod sensing;

pub use protocol::rng;
use protocol::{
    Action, AgentSetup, Algo, NodeId, NodeInfo, Phase, RadioMessage, RobotId, SolverChoice, ToAgent, ToWorld,
};
use radio::Radio;
use report::{
    ActionEvent, EndReason, Learned, MessageCounts, RobotReport, StepEvent, Summary, SupportEvent, Timing, Violation,
};
use scenarios::Scenario;
use sensing::Sensing;
use std::collections::BTreeSet;
use tcgre::{charge_step, cost_to_f64, Cost, Problem, SupportClaim};

/// How a run is driven.
#[derive(Clone, Debug)]
pub struct WorldConfig {
    pub algo: Algo,
    pub solver: SolverChoice,
    /// Seed of the run (overrides nothing by itself: the driver chooses it).
    pub seed: u64,
    /// Communication rounds per phase before the world moves on anyway.
    pub round_cap: u32,
    /// Steps without any movement after which the run ends as stalled.
    pub stall_steps: u32,
}

impl WorldConfig {
    pub fn new(algo: Algo, seed: u64) -> WorldConfig {
        WorldConfig { algo, solver: SolverChoice::Rhoca, seed, round_cap: 64, stall_steps: 3 }
    }
}

/// Messages for some robots; every robot listed must answer with exactly one `ToWorld`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Turn {
    pub messages: Vec<(usize, Vec<ToAgent>)>,
}

impl Turn {
    pub fn robots(&self) -> impl Iterator<Item = usize> + '_ {
        self.messages.iter().map(|(r, _)| *r)
    }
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
    Setup,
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
    stats: protocol::AgentStats,
    map: (u32, u32, u32),
    known: Known,
}

/// The world's copy of what a robot's partial map holds, built from what reached the robot
/// (its observations and the map items delivered to it) with the agent's merge rules, so the
/// replay can show any robot's map at any step.
#[derive(Clone, Debug, Default)]
struct Known {
    nodes: Vec<bool>,
    sensed: Vec<bool>,
    edges: BTreeSet<(u32, u32)>,
    /// Peers whose handshake with this robot completed this step: an agent merges map items
    /// only from those.
    links: BTreeSet<u32>,
    /// Gained since the last step event.
    fresh: Learned,
}

impl Known {
    fn new(n_nodes: usize) -> Known {
        Known { nodes: vec![false; n_nodes], sensed: vec![false; n_nodes], ..Known::default() }
    }

    fn absorb(&mut self, delta: &protocol::MapDelta, n_types: usize) {
        for node in &delta.nodes {
            let id = node.id.0 as usize;
            if id < self.nodes.len() && node.x.is_finite() && node.y.is_finite() && !self.nodes[id] {
                self.nodes[id] = true;
                self.fresh.nodes.push(node.id.0);
            }
        }
        let known = |n: NodeId| self.nodes.get(n.0 as usize).copied().unwrap_or(false);
        for edge in &delta.edges {
            if edge.u < edge.v && edge.cost.len() == n_types && known(edge.u) && known(edge.v) {
                let key = (edge.u.0, edge.v.0);
                if self.edges.insert(key) {
                    self.fresh.edges.push(key);
                }
            }
        }
        for &node in &delta.sensed {
            let id = node.0 as usize;
            if id < self.nodes.len() && self.nodes[id] && !self.sensed[id] {
                self.sensed[id] = true;
                self.fresh.sensed.push(node.0);
            }
        }
    }

    fn take_fresh(&mut self) -> Learned {
        let mut fresh = std::mem::take(&mut self.fresh);
        fresh.nodes.sort_unstable();
        fresh.sensed.sort_unstable();
        fresh.edges.sort_unstable();
        fresh
    }
}

/// The world of one run.
pub struct World {
    scenario: Scenario,
    problem: Problem,
    config: WorldConfig,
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
    /// Communication group of every robot this step (index into `groups`), if any.
    group_of: Vec<Option<usize>>,
    groups: Vec<Vec<usize>>,
    links: Vec<(usize, usize)>,
    /// `hears[a * n + b]`: b takes part this step and is in range of a.
    hears: Vec<bool>,
    step_messages: MessageCounts,
    total_messages: MessageCounts,
    violations: Vec<Violation>,
    rounds_capped: u32,
    bad_messages: u32,
    /// Agents that answered `Setup` with another protocol version, and that version.
    refused: Vec<(usize, u32)>,
    events: Vec<StepEvent>,
    cost_so_far: Cost,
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
    /// Builds the world. `scripts` is required for `Algo::Oracle` (one action list per robot,
    /// see [`oracle::plan`]) and ignored otherwise.
    pub fn new(
        scenario: &Scenario,
        config: WorldConfig,
        scripts: Option<Vec<Vec<Action>>>,
    ) -> Result<World, WorldError> {
        scenario.check_simulatable().map_err(|e| WorldError::NotSimulatable(e.to_string()))?;
        let problem = scenario.to_problem();
        let sensing = Sensing::new(scenario, &problem);
        let n_robots = scenario.robots.len();
        let scripts = if config.algo == Algo::Oracle {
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
                known: Known::new(scenario.n_nodes),
                ..RobotState::default()
            })
            .collect();
        let radio = Radio::new(rng::stream_seed(config.seed, rng::STREAM_RADIO, 0), scenario.params.loss_probability);
        Ok(World {
            step_limit: scenario.step_limit(),
            scenario: scenario.clone(),
            problem,
            sensing,
            radio,
            robots,
            scripts,
            stage: Stage::Setup,
            step: 0,
            stall_count: 0,
            end_reason: None,
            participants: Vec::new(),
            group_of: vec![None; n_robots],
            groups: Vec::new(),
            links: Vec::new(),
            hears: vec![false; n_robots * n_robots],
            step_messages: MessageCounts::default(),
            total_messages: MessageCounts::default(),
            violations: Vec::new(),
            rounds_capped: 0,
            bad_messages: 0,
            refused: Vec::new(),
            events: Vec::new(),
            cost_so_far: 0,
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
            algo: self.config.algo,
            solver: self.config.solver,
            alpha: if self.config.algo == Algo::NoC3 { 0.0 } else { params.alpha },
            candidate_cap: params.candidate_cap as u32,
            epsilon: params.epsilon,
            horizon: params.horizon as u32,
            seed: rng::stream_seed(self.config.seed, rng::STREAM_ROBOT, robot_idx as u64),
            finished_robots_support: params.finished_robots_support,
            script: self.scripts.as_ref().map(|s| s[robot_idx].clone()).unwrap_or_default(),
        }
    }

    /// The first turn: every robot gets its setup and answers `Ready`.
    pub fn start(&mut self) -> Turn {
        self.stage = Stage::Setup;
        Turn { messages: (0..self.robots.len()).map(|r| (r, vec![ToAgent::Setup(self.setup_for(r))])).collect() }
    }

    /// Marks a robot whose agent died or stopped answering: it stays where it is, takes no
    /// further part, and its missing answers are not waited for.
    pub fn mark_failed(&mut self, robot_idx: usize) {
        if let Some(robot) = self.robots.get_mut(robot_idx) {
            if !robot.failed {
                robot.failed = true;
                self.violations.push(Violation {
                    step: self.step,
                    robot: robot_idx as u32,
                    what: "agent failed (died or timed out); robot stays where it is".into(),
                });
            }
        }
    }

    /// Records a message from an agent that could not be decoded (it is dropped).
    pub fn record_bad_message(&mut self, robot_idx: usize, detail: &str) {
        self.bad_messages += 1;
        self.violation(robot_idx, format!("undecodable message dropped: {detail}"));
    }

    /// Agents that speak another protocol version (robot, its version). A driver must not run
    /// a world that has any.
    pub fn refused_agents(&self) -> &[(usize, u32)] {
        &self.refused
    }

    pub fn is_failed(&self, robot_idx: usize) -> bool {
        self.robots[robot_idx].failed
    }

    /// Ends the run early (a signal): the next turn is the `Finish` round.
    pub fn interrupt(&mut self) -> Next {
        if matches!(self.stage, Stage::Finishing | Stage::Done) {
            return Next::Done;
        }
        self.end(EndReason::Interrupted)
    }

    /// Step events completed since the last call, in order.
    pub fn take_events(&mut self) -> Vec<StepEvent> {
        std::mem::take(&mut self.events)
    }

    /// Feeds the answers to the last turn and returns the next one. Answers from robots that
    /// were not asked, or of the wrong kind, are recorded as violations and ignored.
    pub fn on_replies(&mut self, mut replies: Vec<(usize, ToWorld)>) -> Next {
        replies.sort_by_key(|(r, _)| *r);
        match self.stage {
            Stage::Setup => {
                for (robot_idx, reply) in replies {
                    match reply {
                        ToWorld::Ready { version, .. } if version == protocol::PROTOCOL_VERSION => {}
                        ToWorld::Ready { version, .. } => {
                            self.refused.push((robot_idx, version));
                            self.violation(
                                robot_idx,
                                format!(
                                    "speaks protocol version {version}, this world speaks {}",
                                    protocol::PROTOCOL_VERSION
                                ),
                            );
                        }
                        other => self.violation(robot_idx, format!("expected Ready, got {}", kind(&other))),
                    }
                }
                self.begin_step()
            }
            Stage::Rounds { phase, round } => self.on_outboxes(phase, round, replies),
            Stage::Act => self.on_actions(replies),
            Stage::Finishing => {
                for (robot_idx, reply) in replies {
                    if let ToWorld::Done { stats, map } = reply {
                        let robot = &mut self.robots[robot_idx];
                        robot.stats = stats;
                        robot.map = (map.nodes.len() as u32, map.sensed.len() as u32, map.edges.len() as u32);
                    }
                }
                self.stage = Stage::Done;
                Next::Done
            }
            Stage::Done => Next::Done,
        }
    }

    fn violation(&mut self, robot_idx: usize, what: String) {
        self.violations.push(Violation { step: self.step, robot: robot_idx as u32, what });
    }

    fn keeps_finished(&self) -> bool {
        self.scenario.params.finished_robots_support
            && self.config.algo.communicates()
            && self.config.algo != Algo::Oracle
    }

    fn begin_step(&mut self) -> Next {
        let out: Vec<usize> =
            (0..self.robots.len()).filter(|&r| !self.robots[r].finished && !self.robots[r].failed).collect();
        if out.is_empty() {
            let reason = if self.robots.iter().all(|r| r.finished) { EndReason::AllHome } else { EndReason::AllFailed };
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
        let first = if self.config.algo.communicates() && self.config.algo != Algo::Oracle {
            self.stage = Stage::Rounds { phase: Phase::Exchange, round: 0 };
            ToAgent::Round { step: self.step, phase: Phase::Exchange, round: 0, inbox: Vec::new() }
        } else {
            self.stage = Stage::Act;
            ToAgent::Act { step: self.step }
        };
        let n_types = self.scenario.n_types();
        let mut messages = Vec::with_capacity(self.participants.len());
        for &r in &self.participants {
            let robot = &mut self.robots[r];
            let robot_type = self.scenario.robots[r].robot_type;
            let sensed = self.sensing.observation(robot_type, robot.node as usize).clone();
            robot.known.links.clear();
            robot.known.absorb(&sensed, n_types);
            let observe = ToAgent::Observe { step: self.step, node: NodeId(robot.node), sensed };
            messages.push((r, vec![observe, first.clone()]));
        }
        Next::Turn(Turn { messages })
    }

    /// Links are the pairs of participants within `min(D_n, D_m)`; groups are the connected
    /// components of the link graph. `naive` has no links; `oracle` is one group.
    fn compute_groups(&mut self) {
        self.links.clear();
        self.groups.clear();
        let n_robots = self.robots.len();
        self.group_of = vec![None; n_robots];
        self.hears = vec![false; n_robots * n_robots];
        let points = self.scenario.coordinates.as_ref().expect("checked simulatable");
        if self.config.algo == Algo::Oracle {
            self.groups.push(self.participants.clone());
        } else {
            if self.config.algo.communicates() {
                for (i, &a) in self.participants.iter().enumerate() {
                    for &b in &self.participants[i + 1..] {
                        if self.in_range_at(points, a, b) {
                            self.links.push((a, b));
                            self.hears[a * n_robots + b] = true;
                            self.hears[b * n_robots + a] = true;
                        }
                    }
                }
            }
            self.groups = radio::components(&self.participants, &self.links);
        }
        for (g, members) in self.groups.iter().enumerate() {
            for &m in members {
                self.group_of[m] = Some(g);
            }
        }
    }

    fn in_range_at(&self, points: &[scenarios::Point], a: usize, b: usize) -> bool {
        let range = self
            .scenario
            .comm_distance(self.scenario.robots[a].robot_type)
            .min(self.scenario.comm_distance(self.scenario.robots[b].robot_type));
        points[self.robots[a].node as usize].distance(points[self.robots[b].node as usize]) <= range
    }

    fn on_outboxes(&mut self, phase: Phase, round: u32, replies: Vec<(usize, ToWorld)>) -> Next {
        let mut sent: Vec<(usize, RadioMessage)> = Vec::new();
        for (robot_idx, reply) in replies {
            match reply {
                ToWorld::Outbox { step, round: r, radio } if step == self.step && r == round => {
                    for message in radio {
                        if message.from != RobotId(robot_idx as u32) {
                            self.violation(robot_idx, format!("radio message claims sender {}", message.from));
                            continue;
                        }
                        sent.push((robot_idx, message));
                    }
                }
                other => self.violation(
                    robot_idx,
                    format!("expected Outbox for step {} round {round}, got {}", self.step, kind(&other)),
                ),
            }
        }
        self.step_messages.rounds += 1;
        let quiet = sent.is_empty();
        let mut inboxes: Vec<Vec<RadioMessage>> = vec![Vec::new(); self.robots.len()];
        let hears = &self.hears;
        let n_robots = self.robots.len();
        let counts = self.radio.deliver(sent, &mut inboxes, &|a, b| hears[a * n_robots + b]);
        self.step_messages.add(&counts);
        let next_round = round + 1;
        let capped = !quiet && next_round >= self.config.round_cap;
        if capped {
            self.rounds_capped += 1;
            let lost: u64 = inboxes.iter().map(|i| i.len() as u64).sum();
            self.step_messages.dropped += lost;
            self.step_messages.delivered -= lost;
        }
        if quiet || capped {
            return match phase {
                Phase::Exchange => {
                    self.stage = Stage::Rounds { phase: Phase::Plan, round: 0 };
                    self.round_turn(Phase::Plan, 0, vec![Vec::new(); self.robots.len()])
                }
                Phase::Plan => {
                    self.stage = Stage::Act;
                    Next::Turn(Turn {
                        messages: self
                            .participants
                            .iter()
                            .map(|&r| (r, vec![ToAgent::Act { step: self.step }]))
                            .collect(),
                    })
                }
            };
        }
        self.stage = Stage::Rounds { phase, round: next_round };
        self.round_turn(phase, next_round, inboxes)
    }

    fn round_turn(&mut self, phase: Phase, round: u32, mut inboxes: Vec<Vec<RadioMessage>>) -> Next {
        let participants: Vec<usize> = self.participants.iter().copied().filter(|&r| !self.robots[r].failed).collect();
        self.participants = participants;
        let n_types = self.scenario.n_types();
        let mut messages = Vec::with_capacity(self.participants.len());
        for &r in &self.participants {
            let inbox = std::mem::take(&mut inboxes[r]);
            let known = &mut self.robots[r].known;
            for message in &inbox {
                let from = message.from.0;
                match &message.body {
                    protocol::Radio::Reply { .. } if from > r as u32 => {
                        known.links.insert(from);
                    }
                    protocol::Radio::Confirm { .. } if from < r as u32 => {
                        known.links.insert(from);
                    }
                    protocol::Radio::MapDelta(delta) if known.links.contains(&from) => known.absorb(delta, n_types),
                    _ => {}
                }
            }
            messages.push((r, vec![ToAgent::Round { step: self.step, phase, round, inbox }]));
        }
        Next::Turn(Turn { messages })
    }

    fn on_actions(&mut self, replies: Vec<(usize, ToWorld)>) -> Next {
        let n_robots = self.robots.len();
        let mut actions: Vec<Action> = vec![Action::STAY; n_robots];
        for (robot_idx, reply) in replies {
            match reply {
                ToWorld::Action { step, action } if step == self.step => actions[robot_idx] = action,
                other => {
                    self.violation(robot_idx, format!("expected Action for step {}, got {}", self.step, kind(&other)))
                }
            }
        }
        let positions: Vec<u32> = self.robots.iter().map(|r| r.node).collect();
        let robot_types: Vec<usize> = self.scenario.robots.iter().map(|r| r.robot_type).collect();
        let mut moves: Vec<Option<u32>> = vec![None; n_robots];
        let mut claims = Vec::new();
        for robot_idx in 0..n_robots {
            let action = actions[robot_idx];
            let robot = &self.robots[robot_idx];
            if robot.failed || !self.participants.contains(&robot_idx) {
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
        let group_of = self.group_of.clone();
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
        for robot_idx in 0..n_robots {
            let edge = moves[robot_idx];
            let robot = &mut self.robots[robot_idx];
            if let Some(e) = edge {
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
            learned: self.robots.iter_mut().map(|r| r.known.take_fresh()).collect(),
        });
        self.begin_step()
    }

    fn end(&mut self, reason: EndReason) -> Next {
        self.end_reason = Some(reason);
        self.stage = Stage::Finishing;
        let messages: Vec<(usize, Vec<ToAgent>)> =
            (0..self.robots.len()).filter(|&r| !self.robots[r].failed).map(|r| (r, vec![ToAgent::Finish])).collect();
        if messages.is_empty() {
            self.stage = Stage::Done;
            return Next::Done;
        }
        Next::Turn(Turn { messages })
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
                    replans_individual: robot.stats.replans_individual,
                    replans_group: robot.stats.replans_group,
                    fallbacks: robot.stats.fallbacks,
                    bad_messages: robot.stats.bad_messages,
                    map_nodes: robot.map.0,
                    map_sensed: robot.map.1,
                    map_edges: robot.map.2,
                }
            })
            .collect();
        let total: Cost = self.robots.iter().map(|r| r.cost).sum();
        let at_goal = self.robots.iter().filter(|r| r.finished).count() as u32;
        Summary {
            scenario: self.scenario.name.clone(),
            scenario_hash: self.scenario.fingerprint(),
            algo: self.config.algo.name().to_string(),
            solver: solver_name(self.config.solver).to_string(),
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
            timing,
        }
    }

    /// Total planning time the agents reported, in microseconds.
    pub fn agents_planning_us(&self) -> u64 {
        self.robots.iter().map(|r| r.stats.planning_us).sum()
    }
}

pub fn solver_name(solver: SolverChoice) -> &'static str {
    match solver {
        SolverChoice::Jsg => "jsg",
        SolverChoice::Ces => "ces",
        SolverChoice::Rhoca => "rhoca",
    }
}

fn kind(message: &ToWorld) -> &'static str {
    match message {
        ToWorld::Ready { .. } => "Ready",
        ToWorld::Outbox { .. } => "Outbox",
        ToWorld::Action { .. } => "Action",
        ToWorld::Done { .. } => "Done",
        ToWorld::Working { .. } => "Working",
    }
}
