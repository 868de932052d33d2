//! The messages of a run and their one codec.
//!
//! Two conversations share one envelope type per direction:
//!
//! ```text
//!  world ──ToAgent::Setup────────────▶ agent      (once, in one turn with step 0's messages;
//!                                                   answered only to refuse it: Fault, or
//!                                                   Ready naming another version)
//!  per step t:
//!  world ──ToAgent::Observe{t}───────▶ agent      (its node and what it senses that it lacks)
//!  world ──ToAgent::Round{t, phase, r, inbox}──▶ agent ──ToWorld::Outbox{t, r, radio, action}──▶ world
//!        (repeated until a round in which nobody sends; Exchange phase, then Plan phase; in a
//!        plan round a robot that sends nothing and expects nothing more gives its action)
//!  world ──ToAgent::Act{t}───────────▶ agent ──ToWorld::Action{t, move, support}──▶ world
//!        (only to robots that gave no action in the plan phase's last round)
//!  world ──ToAgent::Finish───────────▶ agent      (the run is over; the agent answers Done)
//! ```
//!
//! Radio messages travel inside `Outbox` ([`RadioMessage`]: addressees and body) and `Round`
//! ([`Heard`]: sender, the step it was sent in, and body). The radio is a broadcast medium: one
//! transmission reaches every robot in range of the sender, or, when it names addressees, those
//! of them in range; it is counted once in the bytes, each reception once in the deliveries.
//!
//! One step's exchange, for a robot and its neighbours (robots in range):
//!
//! ```text
//!  round 0   Hello{version, type, base}      broadcast; `base` digests the sensed set the
//!                                            robot had when the step began
//!  round 1+  Reply  to the lower ids heard    (the paper's three-way handshake: a link is up
//!            Confirm to the higher ids heard   once Reply and Confirm have crossed)
//!            Tree{root, hops, parent}         broadcast whenever it changes: a spanning tree of
//!                                            the group rooted at its lowest id (breadth first)
//!            Sensed{relative, ids}            to each tree neighbour: its sensed set, only what
//!                                            is new since the common base when bases match
//!            Want(ids)                        a parent asks each child for the stars it lacks
//!            MapDelta                         stars (a sensed node, its edges, their far ends)
//!                                            that a tree neighbour lacks, once per hop
//!            Roster                           group members a tree neighbour lacks
//!  plan      JointStep                        the root (the group's lowest id, its leader)
//!                                            decides; it flows down the tree
//!            Supporting{supporter, receiver}  only where the radio holds messages back: a
//!                                            supporter confirms its part, to the receiver or
//!                                            along the tree; a crossing counts on a support
//!                                            only once it is confirmed
//! ```
//!
//! A partial map is exactly the closure of its sensed set (a sensed node brings every edge at
//! it and their far ends), so sensed sets are what robots compare. When the exchange goes quiet
//! every tree edge joins two robots with the same map, so every member holds the group's merged
//! map and roster. The cost of a step's exchange grows with what is new to the group and with
//! the group's size, not with the number of links.
//!
//! **Invariant:** every change to a message bumps [`PROTOCOL_VERSION`], carried in `Setup`,
//! `Ready` and `Hello`; within a version, variants are only ever appended (bincode tags enums by
//! position). Decoding never panics: bad bytes give a [`CodecError`].

pub mod bits;
pub mod codec;
pub mod edges;
pub mod limits;
pub mod rng;
pub mod rules;
pub mod schema;

pub use codec::{decode, decode_frame, encode, encode_frame, encoded_len, round_frame, CodecError, Frame};
pub use edges::{EdgeList, EdgeRef, EdgeWriter};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Version of every message in this crate.
pub const PROTOCOL_VERSION: u32 = 7;

/// A robot, as it is named on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
pub struct RobotId(pub u32);

/// A node of the true graph, as it is named on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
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
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct NodeInfo {
    pub id: NodeId,
    pub x: f64,
    pub y: f64,
}

/// An edge as a robot observes it: endpoints (`u < v`), crossing cost per type, support set
/// and supported costs (`n_types * n_types`, receiver-major), all in fixed point.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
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

    /// Whether a map accepts this edge (its endpoints must be known too): endpoints ordered,
    /// one cost per type, costs non-negative, a support set exactly when there are supported
    /// costs, one supported cost per pair of types. The one rule for agents' maps and for the
    /// world's record of them.
    pub fn is_well_formed(&self, n_types: usize) -> bool {
        self.view().is_well_formed(n_types)
    }
}

impl NodeInfo {
    /// Whether a map accepts this node: finite coordinates.
    pub fn is_well_formed(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// A piece of a partial map: nodes now known (with coordinates), nodes sensed, edges.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MapDelta {
    pub nodes: Vec<NodeInfo>,
    pub sensed: Vec<NodeId>,
    // On the wire a list of `EdgeInfo`s, in memory in columns (`EdgeList`); no doc comment, so
    // that the JSON schema stays what it was.
    pub edges: EdgeList,
}

impl MapDelta {
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty() && self.sensed.is_empty() && self.edges.is_empty()
    }
}

/// A compact description of a sensed set: its size and an order-independent hash of its ids
/// ([`Digest::of`]). Two robots whose base digests are equal hold the same sensed set, hence the
/// same map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
pub struct Digest {
    pub sensed: u32,
    pub hash: u64,
}

impl Digest {
    /// The digest of a set of node ids (each id counted once).
    pub fn of(ids: impl IntoIterator<Item = NodeId>) -> Digest {
        let mut digest = Digest::default();
        for id in ids {
            digest.add(id);
        }
        digest
    }

    /// Adds one id that is not in the set yet.
    pub fn add(&mut self, id: NodeId) {
        self.sensed += 1;
        self.hash = self.hash.wrapping_add(rng::stream_seed(u64::from(id.0), 0x005e_75ed, 0));
    }
}

/// The sizes of a partial map. (In JSON a missing size is 0.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct MapCounts {
    pub nodes: u32,
    pub sensed: u32,
    pub edges: u32,
}

/// A group member as the group roster carries it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MemberInfo {
    pub robot: RobotId,
    pub robot_type: u32,
    pub node: NodeId,
    pub goal: NodeInfo,
    /// At its goal and kept only as a supporter (`finished_robots_support`).
    pub finished: bool,
}

/// One member's part of a joint step: where it goes (`None`: stays) and whom it supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct MemberStep {
    pub robot: RobotId,
    pub move_to: Option<NodeId>,
    pub supports: Option<RobotId>,
    /// The sub-goal the leader chose for this member.
    pub subgoal: NodeId,
}

/// The body of a radio message between robots (the exchange is described in the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum Radio {
    /// Broadcast at the start of every step. `base` digests the sensed set the robot had when
    /// the step began (before this step's observation).
    Hello { version: u32, robot_type: u32, base: Digest },
    /// Answer to the `Hello`s of lower ids (addressed to them).
    Reply,
    /// Completes the handshake (sent by the lower id to the higher ids that replied); the link
    /// is up.
    Confirm,
    /// Map items the addressees lack: whole stars of sensed nodes.
    MapDelta(MapDelta),
    /// Roster entries the addressees lack.
    Roster(Vec<MemberInfo>),
    /// The group leader's decision for this step; `members` is the group it planned for.
    JointStep { leader: RobotId, members: Vec<RobotId>, steps: Vec<MemberStep> },
    /// The sender's place in the group's spanning tree: the lowest id it knows in its group,
    /// its distance in links from it, and its parent (`None` at the root).
    Tree { root: RobotId, hops: u32, parent: Option<RobotId> },
    /// The sender's sensed set, sorted: all of it, or (`relative`) only the ids it has beyond
    /// the base both robots' `Hello`s showed.
    Sensed { relative: bool, ids: Vec<NodeId> },
    /// A parent asks a child for the stars of these sensed nodes.
    Want(Vec<NodeId>),
    /// `supporter` holds this step's joint step and will support `receiver` in it: the second
    /// phase of a risky crossing, sent only where the radio holds messages back
    /// (`AgentSetup::radio_holds_back`). To the receiver when linked with it, otherwise along
    /// the group's tree.
    Supporting { supporter: RobotId, receiver: RobotId },
}

/// A radio transmission as a robot hands it to the world: whom it is for (`to` empty: every
/// robot in range) and the body.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RadioMessage {
    pub to: Vec<RobotId>,
    pub body: Radio,
}

/// A radio transmission as the world delivers it: who sent it, the step in which the sender
/// handed it to the world, and the body. `sent_step` is earlier than the round's step when the
/// scenario's radio holds transmissions back (a byte budget per step, a delay of whole steps):
/// such a *late* message carries map content an agent still merges (stars are facts) and
/// control messages of a step that is over, which it ignores.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Heard {
    pub from: RobotId,
    pub sent_step: u32,
    pub body: Radio,
}

/// The phase of a step's communication rounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub enum Phase {
    /// Handshake, map and roster exchange.
    Exchange,
    /// Group leaders decide and flood the joint step.
    Plan,
}

/// How an algorithm's robots work together, which is all the world must arrange for it: three
/// cases, each meaningful (three independent flags allowed eight, half of them nonsense).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Teamwork {
    /// Robots never talk: no exchange and no plan rounds; every robot decides alone.
    Alone,
    /// Robots in range talk: the world forms groups by range and runs the exchange and plan
    /// rounds. With `finished_robots_stay`, robots at their goals stay in the team (they sense,
    /// relay and support) whatever the scenario's `finished_robots_support` says.
    Groups { finished_robots_stay: bool },
    /// One central plan from full knowledge: the world solves the scenario and sends each robot
    /// its actions in `Setup` (`AgentSetup::script`); the team is one group.
    Central,
}

/// What the world must know of an algorithm to run it; everything else about it lives in the
/// agents (the registry in `agent::algorithms` names each algorithm with its teamwork, its
/// description and its constructor). Not a wire type: the world is built with one, and a world
/// process is handed one as it is (serialised), never a name to look up again.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
pub struct AlgoSpec {
    /// The name in reports, on the command line and in the agents' `Setup`.
    pub name: String,
    pub teamwork: Teamwork,
}

impl AlgoSpec {
    /// An algorithm whose robots talk in groups (finished robots leave).
    pub fn talking(name: &str) -> AlgoSpec {
        AlgoSpec { name: name.to_string(), teamwork: Teamwork::Groups { finished_robots_stay: false } }
    }

    /// An algorithm whose robots never talk.
    pub fn silent(name: &str) -> AlgoSpec {
        AlgoSpec { name: name.to_string(), teamwork: Teamwork::Alone }
    }

    /// Robots talk: the world runs the exchange and plan rounds.
    pub fn exchanges(&self) -> bool {
        matches!(self.teamwork, Teamwork::Groups { .. })
    }

    /// The world solves centrally and scripts every robot.
    pub fn central(&self) -> bool {
        self.teamwork == Teamwork::Central
    }

    /// Robots at their goals stay in the team whatever the scenario says.
    pub fn keeps_finished_robots(&self) -> bool {
        self.teamwork == Teamwork::Groups { finished_robots_stay: true }
    }
}

/// The parameters an agent is given: its own robot only, never the ground truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AgentSetup {
    pub version: u32,
    pub robot: RobotId,
    pub robot_type: u32,
    pub n_types: u32,
    /// The team's size: robot ids are `0..n_robots`.
    pub n_robots: u32,
    pub start: NodeInfo,
    pub goal: NodeInfo,
    /// The algorithm's registry name (`hpr`, `naive`, ..., or a user's).
    pub algo: String,
    /// The TCGRE solver's registry name used inside Alg. 2 (`rhoca`, `ces`, `jsg`).
    pub solver: String,
    pub alpha: f64,
    pub candidate_cap: u32,
    pub epsilon: f64,
    pub horizon: u32,
    /// Seed of this robot's own random stream (epsilon choices).
    pub seed: u64,
    pub finished_robots_support: bool,
    /// The radio may deliver a message in a later step than it was sent (a byte budget per step
    /// or a delay, docs/model.md section 4). It is the robot's own radio; its risky crossings
    /// then take two phases (`Radio::Supporting`). Absent in JSON: false.
    #[serde(default)]
    pub radio_holds_back: bool,
    /// `oracle` only: the robot's actions computed centrally with full knowledge, one per step.
    pub script: Vec<Action>,
}

/// A robot's action for one step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Action {
    /// Node to move to along an edge; `None` stays.
    pub move_to: Option<NodeId>,
    /// The robot this one supports (it must stay on a support node of the receiver's edge).
    pub supports: Option<RobotId>,
}

impl Action {
    pub const STAY: Action = Action { move_to: None, supports: None };
}

/// Counters an agent reports at the end, for the summary. (In JSON a missing counter is 0.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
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
    /// Control messages sent in an earlier step (held back by the radio's budget or delay),
    /// ignored.
    pub stale_messages: u32,
}

/// An agent's counters and the size of its map, as `Done` reports them at the end; also
/// carried by every answer that gives an action (`Action`, an `Outbox` with one), so that the
/// world need not wait for `Done` from a robot whose last action told it everything.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Tally {
    #[serde(default)]
    pub stats: AgentStats,
    #[serde(default)]
    pub map: MapCounts,
}

/// World to agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum ToAgent {
    Setup(AgentSetup),
    /// The robot's node at step `step` and, in `view`, the part of what it senses there that
    /// its map lacks (the world keeps a record of every robot's map; merging the whole
    /// observation would give the same map): `view.sensed` are the nodes sensed now, whose every
    /// edge is in `view.edges`. A large observation comes as several `Observe`s of one step;
    /// the first one begins the step.
    Observe {
        step: u32,
        node: NodeId,
        view: MapDelta,
    },
    /// A communication round; `inbox` holds what was delivered to this robot.
    Round {
        step: u32,
        phase: Phase,
        round: u32,
        inbox: Vec<Heard>,
    },
    /// Decide this step's action.
    Act {
        step: u32,
    },
    /// The run is over. The world waits for the `Done` only of robots
    /// whose last answer carried no [`Tally`]; it may be gone before the others answer.
    Finish,
}

/// Agent to world.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub enum ToWorld {
    Ready {
        version: u32,
        robot: RobotId,
    },
    Outbox {
        step: u32,
        round: u32,
        radio: Vec<RadioMessage>,
        /// In a plan round: the action the robot takes if this round ends the plan phase, given
        /// by a robot that sends nothing and expects nothing more this step. A step whose plan
        /// phase ends with every robot's action given this way needs no `Act`; a robot that
        /// gave none is sent `Act`. (In JSON it may be left out: `null`.)
        #[serde(default)]
        action: Option<Action>,
        /// With `action`: the agent's counters and map as they stand ([`Tally`]).
        #[serde(default)]
        tally: Option<Tally>,
    },
    Action {
        step: u32,
        action: Action,
        /// The agent's counters and map as they stand: a world that has them from a robot's
        /// last action does not wait for its `Done`. (In JSON it may be left out: then the
        /// world waits for `Done`.)
        #[serde(default)]
        tally: Option<Tally>,
    },
    /// Answer to `Finish`: the agent's counters and the size of its final partial map.
    Done {
        #[serde(default)]
        stats: AgentStats,
        #[serde(default)]
        map: MapCounts,
    },
    /// Not an answer: the agent is alive and still computing its answer (a heartbeat sent while
    /// planning takes long, so the world's step timeout only catches hung agents).
    Working {
        step: u32,
    },
    /// The agent cannot go on, and why (an external agent's program exited, hung, wrote what
    /// is not a message, or broke the protocol): the world fails the robot with this reason in
    /// `violations`. Said by the bridge of an external agent, never by a built-in one.
    Fault {
        reason: String,
    },
}
