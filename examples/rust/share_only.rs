//! An algorithm of your own, in Rust, in one file: `share-only` shares maps like `hpr` but
//! never plans jointly: every robot runs Alg. 1 on the merged map. (An ablation the paper does
//! not have: how much of hpr's gain is the shared map, how much Alg. 2.)
//!
//! The program is all of `hpr` with one more algorithm; its own processes (the world and one
//! per robot) are this binary too, so the algorithm runs in them as well:
//!
//! ```sh
//! cargo run --release -p hpr --example share_only -- run --algo share-only
//! cargo run --release -p hpr --example share_only -- run --help   # lists it
//! ```
//!
//! To make it a built-in algorithm instead, put the `impl Policy` in `agent/src/algorithms/`
//! and the entry in `agent::algorithms::BUILTIN`.

use agent::algorithms::{AlgorithmEntry, Policy, Solo};
use agent::planner;
use protocol::NodeId;

/// Alg. 1's choice (the goal once a path to it is known, else the frontier node with the least
/// path cost plus straight-line distance to the goal), and no joint plans.
struct ShareOnly;

impl Policy for ShareOnly {
    fn subgoal(&mut self, solo: Solo<'_>) -> Option<NodeId> {
        let goal = solo.goal;
        planner::candidates(solo.map, solo.paths, goal.id, (goal.x, goal.y), 0).first().map(|c| c.node)
    }
    // `plan_group` is left at its default, which decides nothing: the members fall back to
    // Alg. 1 on the map they just merged.
}

fn main() -> std::process::ExitCode {
    hpr::cli::main_with(vec![AlgorithmEntry {
        name: "share-only",
        summary: "example: maps shared as in hpr, no joint plans (every robot runs Alg. 1 on the merged map)",
        teamwork: protocol::Teamwork::Groups { finished_robots_stay: false },
        reference_rank: None,
        make: |_| Box::new(ShareOnly),
    }])
}
