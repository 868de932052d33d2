//! The messages of a run and their one codec.
//!
//! Two conversations share one envelope type per direction:
//!
//! ```text
//!  world ──ToAgent::Setup────────────▶ agent      (once; the agent answers ToWorld::Ready)
//!  per step t:
//!  world ──ToAgent::Observe{t}───────▶ agent      (its node and what it senses now)
//!  world ──ToAgent::Round{t, phase, r, inbox}──▶ agent ──ToWorld::Outbox{t, r, radio}──▶ world
//!        (repeated until a round in which nobody sends; Exchange phase, then Plan phase)
//!  world ──ToAgent::Act{t}───────────▶ agent ──ToWorld::Action{t, move, support}──▶ world
//!  world ──ToAgent::Finish───────────▶ agent      (the run is over; the agent answers Done)
//! ```
//!
//! Radio messages ([`Radio`]) travel inside `Outbox` and `Round`: the world delivers each one
//! only to robots in range of the sender at that step. Inside the Exchange phase robots run
//! the three-way handshake (`Hello`, `Reply`, `Confirm`) and then exchange what each peer lacks
//! of their partial maps (`MapDelta`) and of the group roster (`Roster`); in the Plan phase the
//! group leader floods the joint step (`JointStep`).
//!
//! **Invariant:** variants are only ever appended (bincode tags enums by position), and every
//! change to a message bumps [`PROTOCOL_VERSION`], carried in `Setup`, `Ready` and `Hello`.
//! Decoding never panics: bad bytes give a [`CodecError`].

pub mod codec;
pub mod rng;

pub use codec::{decode, encode, CodecError};
use serde::{Deserialize, Serialize};

/// Version of every message in this crate.
pub const PROTOCOL_VERSION: u32 = 1;

/// A robot, as it is named on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RobotId(pub u32);

/// A node of the true graph, as it is named on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct NodeId(pub u32);

impl std::fmt::Display for RobotId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A node with its coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NodeInfo {
    pub id: NodeId,
    pub x: f64,
    pub y: f64,
}

/// An edge as a robot observes it: endpoints (`u < v`), crossing cost per type, support set
/// and supported costs (`n_types * n_types`, receiver-major), all in fixed point.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct EdgeInfo {
    pub u: NodeId,
    pub v: NodeId,
    pub cost: Vec<i64>,
    pub support: Vec<NodeId>,
    pub c_hat: Vec<i64>,
}

impl EdgeInfo {
    pub fn key(&self) -> (NodeId, NodeId) {
        (self.u, self.v)
    }
}

/// A piece of a partial map: nodes now known (with coordinates), nodes sensed, edges.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapDelta {
    pub nodes: Vec<NodeInfo>,
    pub sensed: Vec<NodeId>,
    pub edges: Vec<EdgeInfo>,
}

impl MapDelta {
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty() && self.sensed.is_empty() && self.edges.is_empty()
    }
}

/// What a robot has of its map, by ids only, so a peer can send just what is missing.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MapSummary {
    pub nodes: Vec<NodeId>,
    pub sensed: Vec<NodeId>,
    pub edges: Vec<(NodeId, NodeId)>,
}

/// A group member as the group roster carries it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MemberInfo {
    pub robot: RobotId,
    pub robot_type: u32,
    pub node: NodeId,
    pub goal: NodeInfo,
    /// At its goal and kept only as a supporter (`finished_robots_support`).
    pub finished: bool,
}

/// One member's part of a joint step: where it goes (`None`: stays) and whom it supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct MemberStep {
    pub robot: RobotId,
    pub move_to: Option<NodeId>,
    pub supports: Option<RobotId>,
    /// The sub-goal the leader chose for this member.
    pub subgoal: NodeId,
}

/// The body of a radio message between robots.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Radio {
    /// Broadcast at the start of every step.
    Hello { version: u32, robot_type: u32 },
    /// Answer to a `Hello` from a lower id, with what the replier has.
    Reply { summary: MapSummary },
    /// Completes the handshake (sent by the lower id); the link is up.
    Confirm { summary: MapSummary },
    /// Map items the addressee lacks.
    MapDelta(MapDelta),
    /// Roster entries the addressee lacks.
    Roster(Vec<MemberInfo>),
    /// The group leader's decision for this step; `members` is the group it planned for.
    JointStep { leader: RobotId, members: Vec<RobotId>, steps: Vec<MemberStep> },
}

/// A radio message: sender, addressee (`None`: broadcast), per-sender sequence number.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RadioMessage {
    pub from: RobotId,
    pub to: Option<RobotId>,
    pub seq: u32,
    pub body: Radio,
}

/// The phase of a step's communication rounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Handshake, map and roster exchange.
    Exchange,
    /// Group leaders decide and flood the joint step.
    Plan,
}

/// Which decision procedure an agent runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Algo {
    /// Alg. 1-3 in full.
    Hpr,
    /// Alg. 2 without C3 (alpha = 0).
    NoC3,
    /// Epsilon-greedy sub-goal choice.
    Eps,
    /// No communication: everyone runs Alg. 1.
    Naive,
    /// Full knowledge, one central solve.
    Oracle,
}

impl Algo {
    pub const ALL: [Algo; 5] = [Algo::Naive, Algo::NoC3, Algo::Eps, Algo::Hpr, Algo::Oracle];

    pub fn name(self) -> &'static str {
        match self {
            Algo::Hpr => "hpr",
            Algo::NoC3 => "no-c3",
            Algo::Eps => "eps",
            Algo::Naive => "naive",
            Algo::Oracle => "oracle",
        }
    }

    pub fn from_name(name: &str) -> Option<Algo> {
        Algo::ALL.into_iter().find(|a| a.name() == name)
    }

    /// Whether robots talk at all.
    pub fn communicates(self) -> bool {
        !matches!(self, Algo::Naive)
    }
}

/// TCGRE solver used inside Alg. 2 (mirrors `tcgre::SolverKind` without depending on it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolverChoice {
    Jsg,
    Ces,
    Rhoca,
}

/// The parameters an agent is given: its own robot only, never the ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentSetup {
    pub version: u32,
    pub robot: RobotId,
    pub robot_type: u32,
    pub n_types: u32,
    pub start: NodeInfo,
    pub goal: NodeInfo,
    pub algo: Algo,
    pub solver: SolverChoice,
    pub alpha: f64,
    pub candidate_cap: u32,
    pub epsilon: f64,
    pub horizon: u32,
    /// Seed of this robot's own random stream (epsilon choices).
    pub seed: u64,
    pub finished_robots_support: bool,
    /// `oracle` only: the robot's actions computed centrally with full knowledge, one per step.
    pub script: Vec<Action>,
}

/// A robot's action for one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Action {
    /// Node to move to along an edge; `None` stays.
    pub move_to: Option<NodeId>,
    /// The robot this one supports (it must stay on a support node of the receiver's edge).
    pub supports: Option<RobotId>,
}

impl Action {
    pub const STAY: Action = Action { move_to: None, supports: None };
}

/// Counters an agent reports at the end, for the summary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct AgentStats {
    /// Alg. 1 / Alg. 2 decisions made (re-plans).
    pub replans_individual: u32,
    pub replans_group: u32,
    /// Radio messages that could not be decoded or made no sense.
    pub bad_messages: u32,
    /// Joint steps missed (fell back to Alg. 1 while in a group).
    pub fallbacks: u32,
    /// Planning time in microseconds (wall clock, report only; never steers behaviour).
    pub planning_us: u64,
}

/// World to agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ToAgent {
    Setup(AgentSetup),
    /// The robot's node at step `step` and what it senses there.
    Observe {
        step: u32,
        node: NodeId,
        sensed: MapDelta,
    },
    /// A communication round; `inbox` holds what was delivered to this robot.
    Round {
        step: u32,
        phase: Phase,
        round: u32,
        inbox: Vec<RadioMessage>,
    },
    /// Decide this step's action.
    Act {
        step: u32,
    },
    /// The run is over (or this robot is done).
    Finish,
}

/// Agent to world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ToWorld {
    Ready {
        version: u32,
        robot: RobotId,
    },
    Outbox {
        step: u32,
        round: u32,
        radio: Vec<RadioMessage>,
    },
    Action {
        step: u32,
        action: Action,
    },
    /// Answer to `Finish`: the agent's counters and its final partial map.
    Done {
        stats: AgentStats,
        map: MapDelta,
    },
    /// Not an answer: the agent is alive and still computing its answer (a heartbeat sent while
    /// planning takes long, so the world's step timeout only catches hung agents).
    Working {
        step: u32,
    },
}
