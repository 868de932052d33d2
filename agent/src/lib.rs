//! One robot: its partial map ([`map::PartialMap`]), the handshake and map exchange with the
//! robots in range, the group agreement, and the planners of SPEC section 5 ([`planner`]).
//!
//! [`Agent`] is a state machine: [`Agent::handle`] takes one `ToAgent` from the world and
//! returns the answer, if the message wants one. The same `Agent` runs on a thread of the
//! in-process harness and alone in an agent process.
//!
//! Group agreement: after the exchange phase every member holds the group's merged map and
//! roster; the member with the lowest id is the leader, runs Alg. 2 (or reuses its plan when
//! neither the group, the map nor the positions changed) and floods the joint step in the plan
//! phase. A member that does not receive it (loss) or that sees another group falls back to
//! Alg. 1.
//!
//! **Invariant:** an agent knows only its own setup, what the world showed it and what peers
//! told it; it does no I/O, reads no clock and draws randomness only from its own seeded
//! stream.

pub mod map;
pub mod planner;

use map::{PartialMap, PeerKnowledge};
use planner::{Candidate, Member, ShortestPaths};
pub use protocol::rng::Stream;
use protocol::{
    Action, AgentSetup, AgentStats, Algo, MapDelta, MemberInfo, MemberStep, NodeId, Phase, Radio, RadioMessage,
    RobotId, ToAgent, ToWorld, PROTOCOL_VERSION,
};
use std::collections::{BTreeMap, BTreeSet};

/// The sub-goal a robot is heading to and the map version it was chosen on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Commitment {
    subgoal: NodeId,
    map_version: u64,
}

/// The leader's cached joint plan.
#[derive(Clone, Debug)]
struct GroupPlan {
    members: Vec<RobotId>,
    map_version: u64,
    subgoals: Vec<NodeId>,
    solution: tcgre::Solution,
    /// Index of the next step of `solution.plan` to execute.
    next: usize,
}

/// What happened on the radio this step.
#[derive(Clone, Debug, Default)]
struct StepComms {
    links: BTreeSet<RobotId>,
    peers: BTreeMap<RobotId, PeerKnowledge>,
    roster: BTreeMap<RobotId, MemberInfo>,
    roster_sent: BTreeMap<RobotId, BTreeSet<RobotId>>,
    joint: Option<(RobotId, Vec<RobotId>, Vec<MemberStep>)>,
    joint_sent_to: BTreeSet<RobotId>,
}

/// One robot's agent.
pub struct Agent {
    setup: Option<AgentSetup>,
    map: PartialMap,
    node: NodeId,
    step: u32,
    seq: u32,
    finished: bool,
    rng: Stream,
    commitment: Option<Commitment>,
    group_plan: Option<GroupPlan>,
    comms: StepComms,
    stats: AgentStats,
}

impl Default for Agent {
    fn default() -> Self {
        Agent::new()
    }
}

impl Agent {
    pub fn new() -> Agent {
        Agent {
            setup: None,
            map: PartialMap::default(),
            node: NodeId(0),
            step: 0,
            seq: 0,
            finished: false,
            rng: Stream::new(0),
            commitment: None,
            group_plan: None,
            comms: StepComms::default(),
            stats: AgentStats::default(),
        }
    }

    pub fn robot(&self) -> Option<RobotId> {
        self.setup.as_ref().map(|s| s.robot)
    }

    /// The partial map (for tests and reports).
    pub fn map(&self) -> &PartialMap {
        &self.map
    }

    pub fn stats(&self) -> AgentStats {
        self.stats
    }

    /// Handles one message from the world; returns the answer if it wants one.
    pub fn handle(&mut self, message: ToAgent) -> Option<ToWorld> {
        match message {
            ToAgent::Setup(setup) => {
                let robot = setup.robot;
                self.node = setup.start.id;
                self.rng = Stream::new(setup.seed);
                self.setup = Some(setup);
                Some(ToWorld::Ready { version: PROTOCOL_VERSION, robot })
            }
            ToAgent::Observe { step, node, sensed } => {
                self.observe(step, node, &sensed);
                None
            }
            ToAgent::Round { step, phase, round, inbox } => {
                let radio = if self.setup.is_some() { self.round(phase, round, inbox) } else { Vec::new() };
                Some(ToWorld::Outbox { step, round, radio })
            }
            ToAgent::Act { step } => {
                let action = if self.setup.is_some() { self.act() } else { Action::STAY };
                Some(ToWorld::Action { step, action })
            }
            ToAgent::Finish => Some(ToWorld::Done { stats: self.stats, map: self.map.as_delta() }),
        }
    }

    fn setup(&self) -> &AgentSetup {
        self.setup.as_ref().expect("handled after Setup")
    }

    fn n_types(&self) -> usize {
        self.setup().n_types as usize
    }

    fn observe(&mut self, step: u32, node: NodeId, sensed: &MapDelta) {
        let n_types = self.n_types();
        self.step = step;
        self.node = node;
        let outcome = self.map.merge(sensed, n_types);
        self.stats.bad_messages += outcome.rejected;
        self.finished = node == self.setup().goal.id;
        let me = self.me();
        self.comms = StepComms::default();
        self.comms.roster.insert(me.robot, me);
    }

    fn me(&self) -> MemberInfo {
        let setup = self.setup();
        MemberInfo {
            robot: setup.robot,
            robot_type: setup.robot_type,
            node: self.node,
            goal: setup.goal,
            finished: self.finished,
        }
    }

    fn send(&mut self, to: Option<RobotId>, body: Radio, out: &mut Vec<RadioMessage>) {
        self.seq += 1;
        out.push(RadioMessage { from: self.setup().robot, to, seq: self.seq, body });
    }

    /// One communication round: read the inbox, answer, forward what peers lack.
    fn round(&mut self, phase: Phase, round: u32, inbox: Vec<RadioMessage>) -> Vec<RadioMessage> {
        let me = self.setup().robot;
        let n_types = self.n_types();
        let mut out = Vec::new();
        if phase == Phase::Exchange && round == 0 {
            let robot_type = self.setup().robot_type;
            self.send(None, Radio::Hello { version: PROTOCOL_VERSION, robot_type }, &mut out);
        }
        for message in inbox {
            let from = message.from;
            if from == me || message.to.is_some_and(|to| to != me) {
                self.stats.bad_messages += 1;
                continue;
            }
            match message.body {
                Radio::Hello { version, .. } => {
                    if version != PROTOCOL_VERSION {
                        self.stats.bad_messages += 1;
                    } else if from < me {
                        let summary = self.map.summary();
                        self.send(Some(from), Radio::Reply { summary }, &mut out);
                    }
                }
                Radio::Reply { summary } if from > me => {
                    self.comms.peers.insert(from, PeerKnowledge::from_summary(&summary));
                    self.comms.links.insert(from);
                    let summary = self.map.summary();
                    self.send(Some(from), Radio::Confirm { summary }, &mut out);
                }
                Radio::Confirm { summary } if from < me => {
                    self.comms.peers.insert(from, PeerKnowledge::from_summary(&summary));
                    self.comms.links.insert(from);
                }
                Radio::MapDelta(delta) if self.comms.links.contains(&from) => {
                    let outcome = self.map.merge(&delta, n_types);
                    self.stats.bad_messages += outcome.rejected;
                    if let Some(peer) = self.comms.peers.get_mut(&from) {
                        peer.absorb(&delta);
                    }
                }
                Radio::Roster(entries) if self.comms.links.contains(&from) => {
                    let sent = self.comms.roster_sent.entry(from).or_default();
                    for entry in entries {
                        sent.insert(entry.robot);
                        self.comms.roster.entry(entry.robot).or_insert(entry);
                    }
                }
                Radio::JointStep { leader, members, steps } if self.comms.links.contains(&from) => {
                    if self.comms.joint.is_none() {
                        self.comms.joint = Some((leader, members, steps));
                        self.comms.joint_sent_to.insert(from);
                    }
                }
                _ => self.stats.bad_messages += 1,
            }
        }
        match phase {
            Phase::Exchange => self.forward_knowledge(&mut out),
            Phase::Plan => {
                if round == 0 {
                    self.lead();
                }
                self.forward_joint(&mut out);
            }
        }
        out
    }

    /// Sends every linked peer what it lacks of the map and of the roster.
    fn forward_knowledge(&mut self, out: &mut Vec<RadioMessage>) {
        let links: Vec<RobotId> = self.comms.links.iter().copied().collect();
        for peer in links {
            let delta = match self.comms.peers.get(&peer) {
                Some(known) => self.map.delta_for(known),
                None => continue,
            };
            if !delta.is_empty() {
                if let Some(known) = self.comms.peers.get_mut(&peer) {
                    known.absorb(&delta);
                }
                self.send(Some(peer), Radio::MapDelta(delta), out);
            }
            let sent = self.comms.roster_sent.entry(peer).or_default();
            let missing: Vec<MemberInfo> =
                self.comms.roster.values().filter(|m| !sent.contains(&m.robot)).copied().collect();
            if !missing.is_empty() {
                sent.extend(missing.iter().map(|m| m.robot));
                self.send(Some(peer), Radio::Roster(missing), out);
            }
        }
    }

    fn forward_joint(&mut self, out: &mut Vec<RadioMessage>) {
        let Some((leader, members, steps)) = self.comms.joint.clone() else { return };
        let links: Vec<RobotId> = self.comms.links.iter().copied().collect();
        for peer in links {
            if self.comms.joint_sent_to.insert(peer) {
                let body = Radio::JointStep { leader, members: members.clone(), steps: steps.clone() };
                self.send(Some(peer), body, out);
            }
        }
    }

    /// The group as this robot sees it: itself and every roster entry that reached it.
    fn group(&self) -> Vec<RobotId> {
        self.comms.roster.keys().copied().collect()
    }

    /// If this robot leads a group, decides the joint step (Alg. 2) and stores it for flooding.
    fn lead(&mut self) {
        let me = self.setup().robot;
        let group = self.group();
        let algo = self.setup().algo;
        if group.len() < 2 || group[0] != me || !algo.communicates() {
            return;
        }
        let moving = self.comms.roster.values().filter(|m| !m.finished).count();
        if moving == 0 {
            return;
        }
        let positions: Vec<NodeId> = group.iter().map(|r| self.comms.roster[r].node).collect();
        let reuse = self.group_plan.as_ref().is_some_and(|plan| {
            plan.members == group
                && plan.map_version == self.map.version()
                && plan.next < plan.solution.plan.n_steps()
                && positions.iter().enumerate().all(|(i, p)| plan.solution.plan.paths[i][plan.next] == p.0)
        });
        if !reuse {
            self.plan_group(&group);
        }
        let Some(plan) = self.group_plan.as_mut() else { return };
        let t = plan.next;
        let steps = group
            .iter()
            .enumerate()
            .map(|(i, &robot)| {
                let from = plan.solution.plan.paths[i][t];
                let to = plan.solution.plan.paths[i][t + 1];
                let supports = plan
                    .solution
                    .plan
                    .supports
                    .iter()
                    .find(|s| s.step == t && s.supporter == i)
                    .map(|s| group[s.receiver]);
                MemberStep { robot, move_to: (from != to).then_some(NodeId(to)), supports, subgoal: plan.subgoals[i] }
            })
            .collect();
        plan.next += 1;
        self.comms.joint = Some((me, group, steps));
    }

    fn plan_group(&mut self, group: &[RobotId]) {
        self.group_plan = None;
        let setup = self.setup().clone();
        let members: Vec<Member> = group
            .iter()
            .map(|r| {
                let info = self.comms.roster[r];
                Member {
                    robot: info.robot.0,
                    robot_type: info.robot_type as usize,
                    node: info.node,
                    goal: info.goal.id,
                    goal_point: (info.goal.x, info.goal.y),
                    finished: info.finished,
                }
            })
            .collect();
        if members.iter().any(|m| m.robot_type >= setup.n_types as usize) {
            self.stats.bad_messages += 1;
            return;
        }
        let epsilon = (setup.algo == Algo::Eps).then_some(setup.epsilon);
        let decision = planner::coordinate(
            &mut self.map,
            setup.n_types as usize,
            &members,
            setup.candidate_cap as usize,
            setup.alpha,
            setup.solver,
            setup.horizon as usize,
            epsilon,
            &mut self.rng,
        );
        self.stats.replans_group += 1;
        if let Some(decision) = decision {
            if decision.solution.plan.n_steps() == 0 {
                return;
            }
            self.group_plan = Some(GroupPlan {
                members: group.to_vec(),
                map_version: self.map.version(),
                subgoals: decision.subgoals,
                solution: decision.solution,
                next: 0,
            });
        }
    }

    /// This step's action: the oracle's script, the group's joint step, or Alg. 1.
    fn act(&mut self) -> Action {
        let setup = self.setup().clone();
        if setup.algo == Algo::Oracle {
            return setup.script.get(self.step as usize).copied().unwrap_or(Action::STAY);
        }
        let group = self.group();
        if group.len() > 1 {
            if let Some((leader, members, steps)) = &self.comms.joint {
                if *leader == group[0] && *members == group {
                    if let Some(step) = steps.iter().find(|s| s.robot == setup.robot) {
                        if self.finished {
                            return Action { move_to: None, supports: step.supports };
                        }
                        self.commitment = Some(Commitment { subgoal: step.subgoal, map_version: self.map.version() });
                        return Action { move_to: step.move_to, supports: step.supports };
                    }
                }
            }
            if self.comms.roster.values().any(|m| !m.finished && m.robot != setup.robot) && !self.finished {
                self.stats.fallbacks += 1;
            }
        }
        if self.finished {
            return Action::STAY;
        }
        Action { move_to: self.individual(), supports: None }
    }

    /// Alg. 1: keep heading to the committed sub-goal while the map is unchanged; otherwise
    /// choose a new one (epsilon-greedy for `eps`). Returns the next node.
    fn individual(&mut self) -> Option<NodeId> {
        let setup = self.setup().clone();
        let n_types = setup.n_types as usize;
        let robot_type = setup.robot_type as usize;
        let graph = self.map.graph(n_types);
        let paths = ShortestPaths::new(graph, self.node.0, robot_type);
        let keep = self.commitment.is_some_and(|c| {
            c.map_version == self.map.version() && c.subgoal != self.node && paths.cost_to(c.subgoal).is_some()
        });
        if !keep {
            let list: Vec<Candidate> =
                planner::candidates(&self.map, &paths, setup.goal.id, (setup.goal.x, setup.goal.y), 0);
            if list.is_empty() {
                self.commitment = None;
                return None;
            }
            let epsilon = (setup.algo == Algo::Eps).then_some(setup.epsilon);
            let pick = planner::epsilon_pick(list.len(), epsilon, &mut self.rng);
            self.commitment = Some(Commitment { subgoal: list[pick].node, map_version: self.map.version() });
            self.stats.replans_individual += 1;
        }
        let subgoal = self.commitment.expect("set above").subgoal;
        let path = paths.path_to(subgoal)?;
        path.get(1).copied()
    }
}
