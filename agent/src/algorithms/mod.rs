//! The algorithms a robot can run: the [`Policy`] trait (a robot's decisions) and the one
//! registry of algorithms (name, one line, what the world must know, constructor) that the
//! command line, the experiment config, the help text, the world's reports and the agents all
//! read.
//!
//! An agent does the rest for every algorithm alike: it keeps its map, takes part in the
//! exchange when the algorithm talks, keeps a committed sub-goal while its map is unchanged,
//! follows its group's joint step, and walks shortest paths on its map. A policy decides only
//! what the paper's algorithms decide:
//!
//! - [`Policy::subgoal`]: Alg. 1, the sub-goal of a robot alone (on a new map, or with none);
//! - [`Policy::plan_group`]: Alg. 2, the sub-goals and joint plan of a group the robot leads;
//! - [`Policy::scripted`]: an action fixed beforehand for the step (the oracle's script).
//!
//! Adding an algorithm is one file with a `Policy` and one line in [`BUILTIN`], or, for a
//! program of your own that embeds `hpr`, an entry handed to [`install`] (see
//! `examples/rust/share_only.rs`). An algorithm that varies Alg. 2 hands the engine
//! ([`crate::planner::coordinate`]) its own [`crate::planner::Alg2`]: its parameters, its
//! candidate generator, its waiting rule (`plus.rs` does). The engine never names an algorithm.

mod oracle;
mod paper;
pub mod plus;

use std::sync::OnceLock;

use protocol::rng::Stream;
use protocol::{Action, AgentSetup, AlgoSpec, NodeId, NodeInfo, Teamwork};
use tcgre::solvers::SolverEntry;

use crate::map::PartialMap;
use crate::planner::{GroupDecision, Member, PlanCache, ShortestPaths};

/// A robot alone choosing a sub-goal (Alg. 1).
pub struct Solo<'a> {
    pub map: &'a PartialMap,
    /// Shortest paths on the map from the robot's node for its type.
    pub paths: &'a ShortestPaths<'a>,
    pub robot_type: usize,
    pub goal: NodeInfo,
    pub setup: &'a AgentSetup,
    /// The robot's own seeded stream (the only randomness a policy may use).
    pub rng: &'a mut Stream,
}

/// A group leader deciding for its group (Alg. 2).
pub struct Group<'a> {
    /// The group's merged map.
    pub map: &'a PartialMap,
    /// Solver graph and distance tables kept while the map does not grow.
    pub cache: &'a mut PlanCache,
    /// The members in robot-id order, the leader first.
    pub members: &'a [Member],
    pub setup: &'a AgentSetup,
    /// The TCGRE solver the run asked for.
    pub solver: &'static SolverEntry,
    pub rng: &'a mut Stream,
}

/// A robot's decisions. One is made per robot at `Setup`; it may keep state across steps, in
/// `plan_group`. `subgoal` and `scripted` may be asked more than once in a step on the same
/// state: the agent chooses its action early, in a plan round's outbox, and chooses again if a
/// later round brings something (it undoes what it changed, and restores the random stream).
/// They must give the same answer to the same question, so keep no state in them that a second
/// call would see.
pub trait Policy: Send {
    /// Alg. 1: the node this robot heads to alone (its goal once its map holds a path there,
    /// otherwise a frontier node), or `None` to stay. Asked when the robot has no sub-goal or
    /// its map changed.
    fn subgoal(&mut self, solo: Solo<'_>) -> Option<NodeId>;

    /// Alg. 2 for a group this robot leads: the members' sub-goals and their joint plan.
    /// `None` decides nothing: the members fall back to Alg. 1 this step.
    fn plan_group(&mut self, group: Group<'_>) -> Option<GroupDecision> {
        let _ = group;
        None
    }

    /// An action fixed beforehand for `step`, which replaces the joint step and Alg. 1.
    fn scripted(&mut self, step: u32) -> Option<Action> {
        let _ = step;
        None
    }
}

/// One algorithm of the registry.
pub struct AlgorithmEntry {
    /// The name on the command line, in configs, `Setup` and reports.
    pub name: &'static str,
    /// One line for the help text.
    pub summary: &'static str,
    /// How its robots work together: what the world must arrange for it.
    pub teamwork: Teamwork,
    /// Sweeps compare every other algorithm against this one, in the order of the ranks
    /// (`summary.md`'s paired comparisons): the paper's algorithm and its baseline. `None`: not
    /// a reference.
    pub reference_rank: Option<u8>,
    /// The policy of one robot.
    pub make: fn(&AgentSetup) -> Box<dyn Policy>,
}

impl AlgorithmEntry {
    /// What the world must know to run it.
    pub fn spec(&self) -> AlgoSpec {
        AlgoSpec { name: self.name.to_string(), teamwork: self.teamwork }
    }
}

impl std::fmt::Debug for AlgorithmEntry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AlgorithmEntry").field("name", &self.name).finish_non_exhaustive()
    }
}

/// The built-in algorithms, in the order help text and default sweeps list them.
pub static BUILTIN: &[AlgorithmEntry] = &[
    AlgorithmEntry {
        name: "naive",
        summary: "no communication: every robot runs Alg. 1 alone (the paper's baseline)",
        teamwork: Teamwork::Alone,
        reference_rank: Some(2),
        make: |_| Box::new(paper::Paper::naive()),
    },
    AlgorithmEntry {
        name: "no-c3",
        summary: "the paper's Alg. 1-3 without the coordination term C3 (alpha = 0)",
        teamwork: Teamwork::Groups { finished_robots_stay: false },
        reference_rank: None,
        make: |_| Box::new(paper::Paper::no_c3()),
    },
    AlgorithmEntry {
        name: "eps",
        summary: "the paper's Alg. 1-3 with epsilon-greedy sub-goals (the best with probability epsilon)",
        teamwork: Teamwork::Groups { finished_robots_stay: false },
        reference_rank: None,
        make: |setup| Box::new(paper::Paper::eps(setup.epsilon)),
    },
    AlgorithmEntry {
        name: "hpr",
        summary: "the paper's Alg. 1-3: handshake, map exchange, group plans by Alg. 2 with C1 + C2 + alpha C3",
        teamwork: Teamwork::Groups { finished_robots_stay: false },
        reference_rank: Some(0),
        make: |_| Box::new(paper::Paper::hpr()),
    },
    AlgorithmEntry {
        name: "hpr-stay",
        summary:
            "hpr with finished robots staying in the team (they sense, relay and support): hpr-plus's fair baseline",
        teamwork: Teamwork::Groups { finished_robots_stay: true },
        reference_rank: Some(1),
        make: |_| Box::new(paper::Paper::hpr()),
    },
    AlgorithmEntry {
        name: "hpr-plus",
        summary:
            "this project's algorithm: hpr plus expected-cost frontiers, staying finished robots, waiting explorers",
        teamwork: Teamwork::Groups { finished_robots_stay: true },
        reference_rank: None,
        make: |_| Box::new(plus::HprPlus),
    },
    AlgorithmEntry {
        name: "oracle",
        summary:
            "full knowledge: one central TCGRE solve, optimal where the exact searches finish within their budgets",
        teamwork: Teamwork::Central,
        reference_rank: None,
        make: |setup| Box::new(oracle::Oracle::new(setup.script.clone())),
    },
];

static INSTALLED: OnceLock<Vec<AlgorithmEntry>> = OnceLock::new();

/// Adds algorithms of a program that embeds `hpr` (before its first run; their names must be
/// new). Returns false, adding nothing, when algorithms were installed already or a name is
/// taken.
pub fn install(extra: Vec<AlgorithmEntry>) -> bool {
    for (i, entry) in extra.iter().enumerate() {
        if BUILTIN.iter().chain(&extra[..i]).any(|e| e.name == entry.name) {
            return false;
        }
    }
    INSTALLED.set(extra).is_ok()
}

/// Every algorithm: the built-in ones, then the installed ones.
pub fn all() -> impl Iterator<Item = &'static AlgorithmEntry> {
    BUILTIN.iter().chain(INSTALLED.get().map(|v| v.as_slice()).unwrap_or(&[]))
}

/// The algorithm of this name.
pub fn find(name: &str) -> Option<&'static AlgorithmEntry> {
    all().find(|e| e.name == name)
}

/// The names, comma separated (for error messages).
pub fn names() -> String {
    all().map(|e| e.name).collect::<Vec<_>>().join(", ")
}

/// The names sweeps compare against, in rank order ([`AlgorithmEntry::reference_rank`]).
pub fn references() -> Vec<&'static str> {
    let mut ranked: Vec<(u8, &'static str)> = all().filter_map(|e| Some((e.reference_rank?, e.name))).collect();
    ranked.sort_unstable();
    ranked.into_iter().map(|(_, name)| name).collect()
}

/// Whether `name` is a registered algorithm with full knowledge (a central plan: the oracle),
/// the reference of `ratio_to_oracle`.
pub fn is_full_knowledge(name: &str) -> bool {
    find(name).is_some_and(|e| e.teamwork == Teamwork::Central)
}

/// The spec of a registered algorithm (panics on an unknown name: for tests and built-ins).
pub fn spec(name: &str) -> AlgoSpec {
    find(name).unwrap_or_else(|| panic!("unknown algorithm {name}")).spec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        for (i, e) in BUILTIN.iter().enumerate() {
            assert!(BUILTIN[..i].iter().all(|f| f.name != e.name), "{} twice", e.name);
            assert_eq!(find(e.name).unwrap().name, e.name);
            assert!(!e.summary.is_empty());
        }
        assert!(find("nope").is_none());
    }
}
