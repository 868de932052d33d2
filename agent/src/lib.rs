//! One robot: its partial map ([`map::PartialMap`]), the handshake and map exchange with the
//! robots in range, the group agreement, and the planners of docs/model.md section 5 ([`planner`]).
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
//! Two-phase risky crossings: where the radio holds messages back (a byte budget, a delay:
//! `AgentSetup::radio_holds_back`), a member may get the joint step a step late, after its part
//! in it was due. A supporter then confirms its part to its receiver (`Supporting`, relayed
//! along the tree), and a receiver counts on a support only once it is confirmed; otherwise it
//! decides as if alone, once per crossing ([`Robot::act`]). Elsewhere nothing of this runs.
//!
//! **Invariant:** an agent knows only its own setup, what the world showed it and what peers
//! told it; it does no I/O, reads no clock and draws randomness only from its own seeded
//! stream.

pub mod algorithms;
pub mod exchange;
pub mod map;
pub mod planner;
pub mod pool;

use algorithms::Policy;
use exchange::Exchange;
use map::PartialMap;
use planner::{Member, PlanCache, ShortestPaths};
pub use protocol::rng::Stream;
use protocol::{
    Action, AgentSetup, AgentStats, MapCounts, MapDelta, MemberInfo, MemberStep, NodeId, Phase, RadioMessage, RobotId,
    Tally, ToAgent, ToWorld,
};
use tcgre::solvers::SolverEntry;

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
    /// The step it was made in.
    made: u32,
}

/// One robot's agent. Before `Setup` it knows nothing and answers every message with the
/// neutral reply (an empty outbox, staying, empty counters).
pub struct Agent {
    robot: Option<Box<Robot>>,
    /// The robot never runs Alg. 2 for a group it leads ([`Agent::set_leads`]).
    never_leads: bool,
    /// The robot never gives its action in a plan round's outbox ([`Agent::set_acts_early`]).
    never_acts_early: bool,
    /// Its `Setup` was refused (with a `Fault`): nothing else is answered.
    refused: bool,
    /// Where its map keeps edge descriptions (its own, or shared with the other agents of the
    /// process).
    pool: std::sync::Arc<pool::EdgePool>,
}

impl Default for Agent {
    fn default() -> Agent {
        Agent::new()
    }
}

/// An agent after `Setup`.
struct Robot {
    setup: AgentSetup,
    /// The algorithm's decisions.
    policy: Box<dyn Policy>,
    /// Whether the algorithm talks (it leads groups).
    exchanges: bool,
    /// Set by [`Agent::set_leads`]: no Alg. 2 for its groups.
    never_leads: bool,
    /// Set by [`Agent::set_acts_early`]: no action in a plan round's outbox.
    never_acts_early: bool,
    /// The action given in this step's latest plan-round outbox, and the state to go back to
    /// if another round follows with something new ([`Robot::act_early`]).
    early: Option<(Action, Before)>,
    solver: &'static SolverEntry,
    map: PartialMap,
    node: NodeId,
    step: u32,
    /// The step whose first `Observe` came (later ones of the same step continue it).
    observed: Option<u32>,
    finished: bool,
    rng: Stream,
    commitment: Option<Commitment>,
    group_plan: Option<GroupPlan>,
    plan_cache: PlanCache,
    exchange: Exchange,
    /// The crossings (from, to) it declined for want of a confirmed support: each only once,
    /// so that declining never keeps it from its goal (two-phase crossings, [`Robot::act`]).
    declined: std::collections::BTreeSet<(NodeId, NodeId)>,
    stats: AgentStats,
}

/// What [`Robot::act`] changes, kept to undo an action given early that a later round of the
/// step makes stale: so that a step ends exactly as if the action were chosen at `Act`.
struct Before {
    commitment: Option<Commitment>,
    declined: std::collections::BTreeSet<(NodeId, NodeId)>,
    replans_individual: u32,
    fallbacks: u32,
    rng: Stream,
}

/// What a robot knows at this moment, read only: its setup, where it is, its map and this
/// step's exchange (who was heard, the links, the group's roster and joint step). For a program
/// that chooses a robot's moves while the agent keeps its map and speaks for it (`sim::env`).
pub struct Knowledge<'a> {
    pub setup: &'a AgentSetup,
    /// The robot's node as the world last told it.
    pub node: NodeId,
    /// The step of the latest `Observe`.
    pub step: u32,
    /// Whether the robot is at its goal.
    pub finished: bool,
    pub map: &'a PartialMap,
    pub exchange: &'a Exchange,
}

impl Agent {
    /// An agent whose map has a pool of its own ([`pool::EdgePool::private`]).
    pub fn new() -> Agent {
        Agent::with_pool(pool::EdgePool::private())
    }

    /// An agent whose map shares `pool` with other agents' maps in this process (memory only:
    /// what each agent knows is its own).
    pub fn with_pool(pool: std::sync::Arc<pool::EdgePool>) -> Agent {
        Agent { robot: None, never_leads: false, never_acts_early: false, refused: false, pool }
    }

    /// Whether the robot, in a plan round where it sends nothing and expects nothing more,
    /// gives in its outbox the action it would take at `Act` (by default it does; the world then
    /// needs no `Act` turn). A program that holds a robot's `Act` to choose its move itself
    /// (`sim::env`) turns it off for that robot, so that the decision is only made when asked.
    pub fn set_acts_early(&mut self, early: bool) {
        self.never_acts_early = !early;
        if let Some(robot) = &mut self.robot {
            robot.never_acts_early = !early;
            if !early {
                robot.undo_early();
            }
        }
    }

    /// Whether this robot, when it is its group's lowest id, runs Alg. 2 for the group (by
    /// default it does). A program that drives every robot itself and asks nobody's built-in
    /// decision (`sim::env`) turns it off: the plans would go unused. Set before `Setup`.
    pub fn set_leads(&mut self, leads: bool) {
        self.never_leads = !leads;
        if let Some(robot) = &mut self.robot {
            robot.never_leads = !leads;
        }
    }

    pub fn robot(&self) -> Option<RobotId> {
        self.robot.as_ref().map(|r| r.setup.robot)
    }

    /// The partial map (for tests and reports); empty before `Setup`.
    pub fn map(&self) -> Option<&PartialMap> {
        self.robot.as_ref().map(|r| &r.map)
    }

    /// What the robot knows (`None` before `Setup`).
    pub fn knowledge(&self) -> Option<Knowledge<'_>> {
        self.robot.as_ref().map(|r| Knowledge {
            setup: &r.setup,
            node: r.node,
            step: r.step,
            finished: r.finished,
            map: &r.map,
            exchange: &r.exchange,
        })
    }

    pub fn stats(&self) -> AgentStats {
        self.robot.as_ref().map(|r| r.stats).unwrap_or_default()
    }

    /// Its counters and the size of its map, as they stand.
    pub fn tally(&self) -> Tally {
        Tally { stats: self.stats(), map: self.robot.as_ref().map_or(MapCounts::default(), |r| r.map.counts()) }
    }

    /// Handles one message from the world; returns the answer if it wants one. `Setup` comes
    /// in the same turn as the first step's messages and wants no answer of its own: a robot
    /// that cannot be built answers it with a `Fault`, and then nothing more.
    pub fn handle(&mut self, message: ToAgent) -> Option<ToWorld> {
        if self.refused {
            return None;
        }
        match message {
            ToAgent::Setup(setup) => match Robot::new(setup, self.pool.clone()) {
                Ok(mut built) => {
                    built.never_leads = self.never_leads;
                    built.never_acts_early = self.never_acts_early;
                    self.robot = Some(Box::new(built));
                    None
                }
                Err(reason) => {
                    self.refused = true;
                    Some(ToWorld::Fault { reason })
                }
            },
            ToAgent::Observe { step, node, view: sensed } => {
                if let Some(robot) = &mut self.robot {
                    robot.observe(step, node, &sensed);
                }
                None
            }
            ToAgent::Round { step, phase, round, inbox } => self.handle_round(step, phase, round, inbox),
            ToAgent::Act { step } => {
                let action = self.robot.as_mut().map_or(Action::STAY, |robot| match robot.early.take() {
                    Some((action, _)) => action,
                    None => robot.act(),
                });
                Some(ToWorld::Action { step, action, tally: Some(self.tally()) })
            }
            ToAgent::Finish => {
                let Tally { stats, map } = self.tally();
                Some(ToWorld::Done { stats, map })
            }
        }
    }

    /// Handles `ToAgent::Round { step, phase, round, inbox }` with the inbox given a message at
    /// a time, in order: a driver that decodes a round as it goes (`protocol::codec::read_round`)
    /// so merges each message before the next is decoded. Answers as [`Agent::handle`] does.
    pub fn handle_round(
        &mut self,
        step: u32,
        phase: Phase,
        round: u32,
        inbox: impl IntoIterator<Item = protocol::Heard>,
    ) -> Option<ToWorld> {
        if self.refused {
            return None;
        }
        let (radio, action) = match &mut self.robot {
            Some(robot) => {
                let radio = robot.round(phase, round, inbox);
                let action = if phase == Phase::Plan && radio.is_empty() { robot.act_early() } else { None };
                (radio, action)
            }
            None => (Vec::new(), None),
        };
        let tally = action.map(|_| self.tally());
        Some(ToWorld::Outbox { step, round, radio, action, tally })
    }

    /// The final map as a delta sorted by ids (tests and reports).
    pub fn map_delta(&self) -> MapDelta {
        self.map().map(PartialMap::to_delta).unwrap_or_default()
    }
}

impl Robot {
    /// The robot of `setup`, or why it cannot be (an algorithm or solver this program does not
    /// have).
    fn new(setup: AgentSetup, pool: std::sync::Arc<pool::EdgePool>) -> Result<Robot, String> {
        let Some(entry) = algorithms::find(&setup.algo) else {
            return Err(format!("unknown algorithm {:?} (this agent has {})", setup.algo, algorithms::names()));
        };
        let Some(solver) = tcgre::solvers::find(&setup.solver) else {
            return Err(format!("unknown solver {:?} (this agent has {})", setup.solver, tcgre::solvers::names()));
        };
        let map = PartialMap::with_pool(setup.n_types as usize, pool);
        let me = MemberInfo {
            robot: setup.robot,
            robot_type: setup.robot_type,
            node: setup.start.id,
            goal: setup.goal,
            finished: false,
        };
        Ok(Robot {
            policy: (entry.make)(&setup),
            exchanges: entry.spec().exchanges(),
            never_leads: false,
            never_acts_early: false,
            early: None,
            solver,
            node: setup.start.id,
            rng: Stream::new(setup.seed),
            exchange: Exchange::begin(me, setup.n_robots, &map, 0),
            map,
            step: 0,
            observed: None,
            finished: false,
            commitment: None,
            group_plan: None,
            plan_cache: PlanCache::default(),
            declined: Default::default(),
            stats: AgentStats::default(),
            setup,
        })
    }

    fn observe(&mut self, step: u32, node: NodeId, sensed: &MapDelta) {
        if self.observed != Some(step) {
            // An action given early in the last step was taken: it stands.
            self.early = None;
            self.observed = Some(step);
            self.step = step;
            self.node = node;
            self.finished = node == self.setup.goal.id;
            // The exchange starts from the map as the step began: the base peers compare.
            self.exchange = Exchange::begin(self.me(), self.setup.n_robots, &self.map, step);
        }
        let outcome = self.map.merge(sensed);
        self.stats.bad_messages += outcome.rejected;
    }

    fn me(&self) -> MemberInfo {
        MemberInfo {
            robot: self.setup.robot,
            robot_type: self.setup.robot_type,
            node: self.node,
            goal: self.setup.goal,
            finished: self.finished,
        }
    }

    /// One communication round.
    fn round(
        &mut self,
        phase: Phase,
        round: u32,
        inbox: impl IntoIterator<Item = protocol::Heard>,
    ) -> Vec<RadioMessage> {
        let mut inbox = inbox.into_iter().peekable();
        // Anything heard may change the action: one given early is chosen again.
        if inbox.peek().is_some() {
            self.undo_early();
        }
        let out = match phase {
            Phase::Exchange => self.exchange.exchange_round(&mut self.map, round, inbox),
            Phase::Plan => {
                self.exchange.plan_receive(&mut self.map, inbox);
                if round == 0 {
                    self.lead();
                }
                self.exchange.plan_forward(self.setup.radio_holds_back)
            }
        };
        if !out.is_empty() {
            self.undo_early();
        }
        self.stats.bad_messages += self.exchange.take_bad();
        self.stats.stale_messages += self.exchange.take_stale();
        out
    }

    /// The action for an outbox of the plan phase that sends nothing: the one `Act` would give
    /// now, if this robot expects nothing more this step (it is alone, or holds its group's
    /// joint step), else `None` (it waits for `Act`). Chosen once while nothing new comes: the
    /// rounds after it that bring nothing give the same action. If a round brings something,
    /// the choice is undone ([`Robot::undo_early`]) and made again, so that the step ends
    /// exactly as if the robot had chosen at `Act`: the world takes the action of the round that
    /// ends the phase, where the robot's state is the one `Act` would find.
    fn act_early(&mut self) -> Option<Action> {
        if self.never_acts_early {
            return None;
        }
        if let Some((action, _)) = &self.early {
            return Some(*action);
        }
        let group = self.group();
        if group.len() > 1 && self.exchange.joint_for(&group).is_none() {
            return None;
        }
        let before = Before {
            commitment: self.commitment,
            declined: self.declined.clone(),
            replans_individual: self.stats.replans_individual,
            fallbacks: self.stats.fallbacks,
            rng: self.rng.clone(),
        };
        let action = self.act();
        self.early = Some((action, before));
        Some(action)
    }

    /// Forgets an action given early, and what choosing it changed.
    fn undo_early(&mut self) {
        if let Some((_, before)) = self.early.take() {
            self.commitment = before.commitment;
            self.declined = before.declined;
            self.stats.replans_individual = before.replans_individual;
            self.stats.fallbacks = before.fallbacks;
            self.rng = before.rng;
        }
    }

    /// The group as this robot sees it: itself and every roster entry that reached it.
    fn group(&self) -> Vec<RobotId> {
        self.exchange.group()
    }

    /// If this robot leads a group, decides the joint step (Alg. 2) and stores it for flooding.
    fn lead(&mut self) {
        let me = self.setup.robot;
        let group = self.group();
        if group.len() < 2 || group[0] != me || !self.exchanges || self.never_leads {
            return;
        }
        let moving = self.exchange.members().filter(|m| !m.finished).count();
        if moving == 0 {
            return;
        }
        let positions: Vec<NodeId> =
            group.iter().map(|r| self.exchange.member(*r).expect("a group member").node).collect();
        let reuse = self.group_plan.as_ref().is_some_and(|plan| {
            plan.members == group
                && plan.map_version == self.map.version()
                && plan.next < plan.solution.plan.n_steps()
                && positions.iter().enumerate().all(|(i, p)| plan.solution.plan.paths[i][plan.next] == p.0)
        });
        // Finished robots that stay can lead a group into a cycle: a plan counts on a support
        // that needs the two robots linked when it is given, the receiver goes out of range,
        // decides alone to come back, and the same plan is made again on the same map (the gap
        // family dense50, graph 15: 246 steps between two nodes). A group back where its plan
        // started, on the same map, a step or more after it last followed it, has seen that plan
        // not play out: this step its members decide alone, and the plan is forgotten.
        let cycled = !reuse
            && self.setup.finished_robots_support
            && self.group_plan.as_ref().is_some_and(|plan| {
                plan.members == group
                    && plan.map_version == self.map.version()
                    && self.step >= plan.made + 2
                    && positions.iter().enumerate().all(|(i, p)| plan.solution.plan.paths[i][0] == p.0)
            });
        if cycled {
            self.group_plan = None;
            return;
        }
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
        self.exchange.set_joint((me, group, steps));
    }

    fn plan_group(&mut self, group: &[RobotId]) {
        self.group_plan = None;
        let setup = &self.setup;
        let members: Vec<Member> = group
            .iter()
            .map(|r| {
                let info = self.exchange.member(*r).expect("a group member");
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
        let decision = self.policy.plan_group(algorithms::Group {
            map: &self.map,
            cache: &mut self.plan_cache,
            members: &members,
            setup,
            solver: self.solver,
            rng: &mut self.rng,
        });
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
                made: self.step,
            });
        }
    }

    /// This step's action: the oracle's script, the group's joint step, or Alg. 1.
    ///
    /// Where the radio holds messages back, a joint step that moves this robot over a risky edge
    /// with a member's support is followed only once that member confirmed it (`Supporting`):
    /// the supporter may not have the joint step at all. Unconfirmed, the robot decides as if
    /// alone, Alg. 1, and waits instead where Alg. 1 would make the same crossing unsupported
    /// (the support may be confirmed next step). It declines each crossing once: the next time
    /// it crosses as the joint step says, as everywhere else.
    fn act(&mut self) -> Action {
        if let Some(action) = self.policy.scripted(self.step) {
            return action;
        }
        let me = self.setup.robot;
        let group = self.group();
        // A move of the joint step that counts on a support nobody confirmed, declined.
        let mut unconfirmed = None;
        if group.len() > 1 {
            if let Some(steps) = self.exchange.joint_for(&group) {
                if let Some(step) = steps.iter().find(|s| s.robot == me) {
                    if self.finished {
                        return Action { move_to: None, supports: step.supports };
                    }
                    let unconfirmed_support = || {
                        steps
                            .iter()
                            .find(|s| s.supports == Some(me))
                            .is_some_and(|s| !self.exchange.confirmed_by(s.robot))
                    };
                    let crossing = step.move_to.map(|to| (self.node, to));
                    if self.setup.radio_holds_back
                        && crossing.is_some()
                        && unconfirmed_support()
                        && crossing.is_some_and(|c| self.declined.insert(c))
                    {
                        unconfirmed = step.move_to;
                    } else {
                        self.commitment = Some(Commitment { subgoal: step.subgoal, map_version: self.map.version() });
                        return Action { move_to: step.move_to, supports: step.supports };
                    }
                }
            }
            if unconfirmed.is_some()
                || (self.exchange.members().any(|m| !m.finished && m.robot != me) && !self.finished)
            {
                self.stats.fallbacks += 1;
            }
        }
        if self.finished {
            if !self.setup.finished_robots_support {
                // This robot's part is over: nothing of the leader's caches will be needed.
                self.plan_cache.clear();
                self.group_plan = None;
            }
            return Action::STAY;
        }
        let next = self.individual();
        // Alone it would make the same crossing unsupported: waiting for the confirmation is
        // cheaper.
        if unconfirmed.is_some() && next == unconfirmed {
            return Action::STAY;
        }
        Action { move_to: next, supports: None }
    }

    /// Alg. 1: keep heading to the committed sub-goal while the map is unchanged; otherwise
    /// choose a new one (epsilon-greedy for `eps`). Returns the next node.
    fn individual(&mut self) -> Option<NodeId> {
        let robot_type = self.setup.robot_type as usize;
        let goal = self.setup.goal;
        let paths = ShortestPaths::new(&self.map, self.node, robot_type);
        let keep = self.commitment.is_some_and(|c| {
            c.map_version == self.map.version() && c.subgoal != self.node && paths.cost_to(c.subgoal).is_some()
        });
        if !keep {
            let chosen = self.policy.subgoal(algorithms::Solo {
                map: &self.map,
                paths: &paths,
                robot_type,
                goal,
                setup: &self.setup,
                rng: &mut self.rng,
            });
            let Some(subgoal) = chosen else {
                self.commitment = None;
                return None;
            };
            self.commitment = Some(Commitment { subgoal, map_version: self.map.version() });
            self.stats.replans_individual += 1;
        }
        let subgoal = self.commitment.expect("set above").subgoal;
        let path = paths.path_to(subgoal)?;
        path.get(1).copied()
    }
}
