//! JSG, the exact solver: A* over the joint state graph, one node per (non-frozen) robot.
//!
//! A joint step moves any non-empty subset of the non-frozen robots along incident edges. It
//! costs the movers' crossing costs minus the largest total saving of a matching of stayers
//! (frozen robots included) to movers on risky edges: a stayer on a support node of a mover's
//! edge turns the mover's cost into `c_hat` for their type pair when that is cheaper, each
//! robot in at most one pair, the supporter paying 0. Robots may share nodes and may pass
//! through, wait at or leave their goals; the terminal state has every robot at its goal.
//!
//! The heuristic is the sum of the robots' optimistic cost-to-goal ([`crate::dist`], with the
//! other robots' types as possible supporters). It is consistent, so the first time the goal
//! state leaves the queue its cost is optimal.
//!
//! Tie-break: the queue orders by (f, h, state key), the state key being the positions in
//! mixed radix with robot 0 least significant; successors are generated in a fixed order
//! (per robot: stay, then moves in adjacency order), and a state's parent changes only on a
//! strict improvement.

use crate::common::{assemble, goal_tables, types_used, KeyHasher, MoveLists, MoveOption, Track};
use crate::dist::{DistanceCache, DistanceTable, TableKey, Weights, UNREACHABLE};
use crate::model::{Cost, Graph, Node, Problem, Solution, Support};
use crate::SolveError;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::BuildHasherDefault;

/// Limits of a JSG search.
#[derive(Clone, Debug)]
pub struct JsgOptions {
    /// Joint states the search may generate (and so expand) before giving up with
    /// [`SolveError::TooLarge`].
    pub max_expansions: usize,
}

impl Default for JsgOptions {
    fn default() -> Self {
        JsgOptions { max_expansions: 20_000_000 }
    }
}

/// Joint state spaces up to this size use flat arrays instead of a hash map.
const DENSE_STATE_LIMIT: u64 = 1 << 18;

/// Solves `problem` exactly.
pub fn solve(problem: &Problem, options: &JsgOptions) -> Result<Solution, SolveError> {
    solve_with(problem, options, &mut DistanceCache::new())
}

/// [`solve`] reusing `cache`'s distance tables.
pub fn solve_with(problem: &Problem, options: &JsgOptions, cache: &mut DistanceCache) -> Result<Solution, SolveError> {
    goal_tables(problem, cache)?;
    let graph = &problem.graph;
    let n_robots = problem.robots.len();
    if n_robots > 64 {
        return Err(SolveError::TooLarge { limit: options.max_expansions });
    }
    let active: Vec<usize> = (0..n_robots).filter(|&r| !problem.robots[r].frozen).collect();
    let heuristic_ids: Vec<_> = active
        .iter()
        .map(|&r| {
            let robot = &problem.robots[r];
            let others = (0..n_robots).filter(|&o| o != r).map(|o| problem.robots[o].robot_type);
            let key =
                TableKey { robot_type: robot.robot_type, target: robot.goal, weights: Weights::optimistic_for(others) };
            cache.ensure(graph, key)
        })
        .collect();
    let n_states = (graph.n_nodes as u64).checked_pow(active.len() as u32);
    let Some(n_states) = n_states else {
        return Err(SolveError::TooLarge { limit: options.max_expansions });
    };
    let search = JointSearch {
        graph,
        problem,
        n_nodes: graph.n_nodes as u64,
        powers: (0..active.len()).map(|a| (graph.n_nodes as u64).pow(a as u32)).collect(),
        heuristic: heuristic_ids.iter().map(|&id| cache.get(id)).collect(),
        moves: MoveLists::new(graph, types_used(problem)),
        active,
    };
    let store =
        if n_states <= DENSE_STATE_LIMIT { Store::dense(n_states as usize) } else { Store::Sparse(HashMap::default()) };
    search.run(store, options.max_expansions)
}

struct JointSearch<'a> {
    graph: &'a Graph,
    problem: &'a Problem,
    n_nodes: u64,
    /// Indices of the robots that can move; the state holds only their positions.
    active: Vec<usize>,
    powers: Vec<u64>,
    heuristic: Vec<&'a DistanceTable>,
    moves: MoveLists,
}

/// What one expansion precomputes about a joint state.
struct Expansion {
    /// Every robot's node (frozen robots included).
    positions: Vec<Node>,
    /// Per active robot, the index of its first option in the flat arrays.
    option_start: Vec<usize>,
    /// Per flat option, the bit set of robots that would support it by staying where they are.
    support_mask: Vec<u64>,
    /// Per flat option and robot, the saving that robot gives by staying (`n_robots` stride).
    savings: Vec<Cost>,
    /// Robots that never move (frozen), as a bit set.
    frozen_mask: u64,
}

/// One successor, as reported to the visitor.
struct Successor<'c> {
    /// Per active robot: 0 = stay, k = option k-1 of its move list.
    choice: &'c [usize],
    key: u64,
    cost: Cost,
    heuristic: Cost,
}

impl<'a> JointSearch<'a> {
    fn n_robots(&self) -> usize {
        self.problem.robots.len()
    }

    fn encode(&self, positions: &[Node]) -> u64 {
        self.active.iter().zip(&self.powers).map(|(&r, &p)| u64::from(positions[r]) * p).sum()
    }

    fn decode(&self, key: u64, positions: &mut [Node]) {
        let mut rest = key;
        for &r in &self.active {
            positions[r] = (rest % self.n_nodes) as Node;
            rest /= self.n_nodes;
        }
    }

    fn heuristic_of(&self, positions: &[Node]) -> Cost {
        self.active.iter().zip(&self.heuristic).map(|(&r, table)| table.cost_or_unreachable(positions[r])).sum()
    }

    fn options(&self, robot: usize, node: Node) -> &[MoveOption] {
        self.moves.at(self.problem.robots[robot].robot_type, node)
    }

    fn prepare(&self, key: u64, expansion: &mut Expansion) {
        self.decode(key, &mut expansion.positions);
        let n_robots = self.n_robots();
        expansion.option_start.clear();
        expansion.support_mask.clear();
        expansion.savings.clear();
        for &robot in &self.active {
            expansion.option_start.push(expansion.support_mask.len());
            let robot_type = self.problem.robots[robot].robot_type;
            for option in self.options(robot, expansion.positions[robot]) {
                let mut mask = 0u64;
                for other in 0..n_robots {
                    let saving = if other != robot && option.risky {
                        crate::common::support_saving(
                            self.graph,
                            option.edge,
                            robot_type,
                            self.problem.robots[other].robot_type,
                            expansion.positions[other],
                        )
                    } else {
                        0
                    };
                    if saving > 0 {
                        mask |= 1 << other;
                    }
                    expansion.savings.push(saving);
                }
                expansion.support_mask.push(mask);
            }
        }
    }

    /// Calls `visit` for every successor of the prepared state, in the fixed order.
    fn for_each_successor(
        &self,
        expansion: &Expansion,
        scratch: &mut Scratch,
        visit: &mut dyn FnMut(&Successor) -> bool,
    ) {
        scratch.choice.clear();
        scratch.choice.resize(self.active.len(), 0);
        let base_key = self.encode(&expansion.positions);
        // An odometer over the robots' choices, robot 0 least significant; choice 0 is staying.
        loop {
            if let Some((key, cost, heuristic)) = self.evaluate(expansion, scratch, base_key) {
                if !visit(&Successor { choice: &scratch.choice, key, cost, heuristic }) {
                    return;
                }
            }
            let mut level = 0usize;
            loop {
                if level == self.active.len() {
                    return;
                }
                let robot = self.active[level];
                let n_options = self.options(robot, expansion.positions[robot]).len();
                if scratch.choice[level] < n_options {
                    scratch.choice[level] += 1;
                    break;
                }
                scratch.choice[level] = 0;
                level += 1;
            }
        }
    }

    /// Key, cost and heuristic of the successor `scratch.choice`, `None` if nobody moves.
    fn evaluate(&self, expansion: &Expansion, scratch: &mut Scratch, base_key: u64) -> Option<(u64, Cost, Cost)> {
        let mut key = base_key;
        let mut cost: Cost = 0;
        let mut heuristic: Cost = 0;
        let mut stayers = expansion.frozen_mask;
        let mut anyone_moves = false;
        scratch.supportable.clear();
        for (slot, &robot) in self.active.iter().enumerate() {
            let here = expansion.positions[robot];
            let choice = scratch.choice[slot];
            if choice == 0 {
                stayers |= 1 << robot;
                heuristic = heuristic.saturating_add(self.heuristic[slot].cost_or_unreachable(here));
                continue;
            }
            let option_idx = expansion.option_start[slot] + choice - 1;
            let option = self.options(robot, here)[choice - 1];
            anyone_moves = true;
            key = key - u64::from(here) * self.powers[slot] + u64::from(option.to) * self.powers[slot];
            cost += option.cost;
            heuristic = heuristic.saturating_add(self.heuristic[slot].cost_or_unreachable(option.to));
            if expansion.support_mask[option_idx] != 0 {
                scratch.supportable.push(option_idx);
            }
        }
        if !anyone_moves {
            return None;
        }
        if !scratch.supportable.is_empty() {
            cost -= best_saving(&scratch.supportable, expansion, self.n_robots(), stayers);
        }
        Some((key, cost, heuristic))
    }

    fn run(&self, mut store: Store, max_expansions: usize) -> Result<Solution, SolveError> {
        let robots = &self.problem.robots;
        let start: Vec<Node> = robots.iter().map(|r| r.start).collect();
        let goal: Vec<Node> = robots.iter().map(|r| r.goal).collect();
        let start_key = self.encode(&start);
        let goal_key = self.encode(&goal);
        let frozen_mask = (0..robots.len()).filter(|&r| robots[r].frozen).fold(0u64, |m, r| m | 1 << r);
        let mut expansion = Expansion {
            positions: start.clone(),
            option_start: Vec::new(),
            support_mask: Vec::new(),
            savings: Vec::new(),
            frozen_mask,
        };
        let mut scratch = Scratch::default();
        let mut heap = BinaryHeap::new();
        store.improve(start_key, 0, start_key);
        let start_h = self.heuristic_of(&start);
        heap.push(Reverse((start_h, start_h, start_key)));
        let mut expansions = 0usize;
        let mut generated = 0usize;
        while let Some(Reverse((_, _, key))) = heap.pop() {
            if store.is_closed(key) {
                continue;
            }
            store.close(key);
            if key == goal_key {
                return Ok(self.reconstruct(&store, start_key, goal_key, &mut expansion, &mut scratch));
            }
            expansions += 1;
            if expansions > max_expansions {
                return Err(SolveError::TooLarge { limit: max_expansions });
            }
            let g = store.g(key);
            self.prepare(key, &mut expansion);
            // The budget also bounds the states generated: with many robots one expansion
            // alone can generate (degree + 1)^N successors.
            let mut over_budget = false;
            let mut visit = |successor: &Successor| {
                generated += 1;
                if generated > max_expansions {
                    over_budget = true;
                    return false;
                }
                if successor.heuristic >= UNREACHABLE / 2 || store.is_closed(successor.key) {
                    return true;
                }
                let child_g = g + successor.cost;
                if store.improve(successor.key, child_g, key) {
                    heap.push(Reverse((child_g + successor.heuristic, successor.heuristic, successor.key)));
                }
                true
            };
            self.for_each_successor(&expansion, &mut scratch, &mut visit);
            if over_budget {
                return Err(SolveError::TooLarge { limit: max_expansions });
            }
        }
        // Every robot can reach its goal alone (checked up front), so the goal state is
        // reachable and the loop above always returns.
        unreachable!("the joint goal is reachable")
    }

    fn reconstruct(
        &self,
        store: &Store,
        start_key: u64,
        goal_key: u64,
        expansion: &mut Expansion,
        scratch: &mut Scratch,
    ) -> Solution {
        let mut keys = vec![goal_key];
        while *keys.last().expect("non-empty") != start_key {
            let key = *keys.last().expect("non-empty");
            keys.push(store.parent(key));
        }
        keys.reverse();
        let robots = &self.problem.robots;
        let n_robots = robots.len();
        let mut tracks: Vec<Track> = robots.iter().map(|r| Track::new(r.start)).collect();
        let mut robot_costs = vec![0 as Cost; n_robots];
        let mut supports = Vec::new();
        for (step, window) in keys.windows(2).enumerate() {
            let (parent, child) = (window[0], window[1]);
            let step_cost = store.g(child) - store.g(parent);
            self.prepare(parent, expansion);
            let mut found: Option<Vec<usize>> = None;
            self.for_each_successor(expansion, scratch, &mut |successor: &Successor| {
                if successor.key == child && successor.cost == step_cost {
                    found = Some(successor.choice.to_vec());
                    false
                } else {
                    true
                }
            });
            let choice = found.expect("the parent of a state has a step to it at its cost");
            // Which robots move, on which option, and who supports whom.
            let mut stayers = expansion.frozen_mask;
            let mut movers: Vec<usize> = Vec::new();
            let mut mover_robot: Vec<usize> = Vec::new();
            for (slot, &robot) in self.active.iter().enumerate() {
                let here = expansion.positions[robot];
                if choice[slot] == 0 {
                    stayers |= 1 << robot;
                    tracks[robot].wait(1);
                    continue;
                }
                let option = self.options(robot, here)[choice[slot] - 1];
                tracks[robot].cross(option.edge, option.to);
                robot_costs[robot] += option.cost;
                let option_idx = expansion.option_start[slot] + choice[slot] - 1;
                if expansion.support_mask[option_idx] != 0 {
                    movers.push(option_idx);
                    mover_robot.push(robot);
                }
            }
            for (robot, track) in robots.iter().zip(tracks.iter_mut()) {
                if robot.frozen {
                    track.wait(1);
                }
            }
            for (mover_slot, supporter) in best_pairs(&movers, expansion, n_robots, stayers) {
                let receiver = mover_robot[mover_slot];
                let option_idx = movers[mover_slot];
                let saving = expansion.savings[option_idx * n_robots + supporter];
                robot_costs[receiver] -= saving;
                let edge = tracks[receiver].edges[step].expect("a receiver moves");
                supports.push(Support {
                    step,
                    receiver,
                    supporter,
                    edge,
                    support_node: expansion.positions[supporter],
                });
            }
        }
        let plan = assemble(tracks, supports);
        let total_cost = robot_costs.iter().sum();
        debug_assert_eq!(total_cost, store.g(goal_key));
        Solution { plan, total_cost, robot_costs }
    }
}

#[derive(Default)]
struct Scratch {
    choice: Vec<usize>,
    supportable: Vec<usize>,
}

/// The largest total saving of a matching of `available` stayers to the movers whose flat
/// option indices are `movers` (each stayer supports at most one mover).
fn best_saving(movers: &[usize], expansion: &Expansion, n_robots: usize, available: u64) -> Cost {
    let Some((&option_idx, rest)) = movers.split_first() else {
        return 0;
    };
    let mut best = best_saving(rest, expansion, n_robots, available);
    let mut candidates = expansion.support_mask[option_idx] & available;
    while candidates != 0 {
        let supporter = candidates.trailing_zeros() as usize;
        candidates &= candidates - 1;
        let value = expansion.savings[option_idx * n_robots + supporter]
            + best_saving(rest, expansion, n_robots, available & !(1 << supporter));
        if value > best {
            best = value;
        }
    }
    best
}

/// The pairs `(index into movers, supporter)` of the matching [`best_saving`] values, first
/// optimum in its search order.
fn best_pairs(movers: &[usize], expansion: &Expansion, n_robots: usize, mut available: u64) -> Vec<(usize, usize)> {
    let mut pairs = Vec::new();
    for slot in 0..movers.len() {
        let target = best_saving(&movers[slot..], expansion, n_robots, available);
        let rest = &movers[slot + 1..];
        if best_saving(rest, expansion, n_robots, available) == target {
            continue;
        }
        let option_idx = movers[slot];
        let mut candidates = expansion.support_mask[option_idx] & available;
        while candidates != 0 {
            let supporter = candidates.trailing_zeros() as usize;
            candidates &= candidates - 1;
            let value = expansion.savings[option_idx * n_robots + supporter]
                + best_saving(rest, expansion, n_robots, available & !(1 << supporter));
            if value == target {
                pairs.push((slot, supporter));
                available &= !(1 << supporter);
                break;
            }
        }
    }
    pairs
}

/// g-values, parents and the closed set, in flat arrays or a hash map.
enum Store {
    Dense { g: Vec<Cost>, parent: Vec<u64>, closed: Vec<bool> },
    Sparse(HashMap<u64, StateRecord, BuildHasherDefault<KeyHasher>>),
}

struct StateRecord {
    g: Cost,
    parent: u64,
    closed: bool,
}

impl Store {
    fn dense(n_states: usize) -> Store {
        Store::Dense { g: vec![UNREACHABLE; n_states], parent: vec![0; n_states], closed: vec![false; n_states] }
    }

    fn g(&self, key: u64) -> Cost {
        match self {
            Store::Dense { g, .. } => g[key as usize],
            Store::Sparse(map) => map.get(&key).map_or(UNREACHABLE, |r| r.g),
        }
    }

    fn parent(&self, key: u64) -> u64 {
        match self {
            Store::Dense { parent, .. } => parent[key as usize],
            Store::Sparse(map) => map.get(&key).map_or(key, |r| r.parent),
        }
    }

    fn is_closed(&self, key: u64) -> bool {
        match self {
            Store::Dense { closed, .. } => closed[key as usize],
            Store::Sparse(map) => map.get(&key).is_some_and(|r| r.closed),
        }
    }

    fn close(&mut self, key: u64) {
        match self {
            Store::Dense { closed, .. } => closed[key as usize] = true,
            Store::Sparse(map) => {
                if let Some(record) = map.get_mut(&key) {
                    record.closed = true;
                }
            }
        }
    }

    /// Records `g` via `parent` if it is strictly better than what is known.
    fn improve(&mut self, key: u64, new_g: Cost, new_parent: u64) -> bool {
        match self {
            Store::Dense { g, parent, .. } => {
                let slot = key as usize;
                if new_g < g[slot] {
                    g[slot] = new_g;
                    parent[slot] = new_parent;
                    true
                } else {
                    false
                }
            }
            Store::Sparse(map) => {
                let record = map.entry(key).or_insert(StateRecord { g: UNREACHABLE, parent: key, closed: false });
                if new_g < record.g {
                    record.g = new_g;
                    record.parent = new_parent;
                    true
                } else {
                    false
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check_plan;
    use crate::model::{Edge, Robot};

    fn edge(u: Node, v: Node, cost: Cost, support: Vec<Node>) -> Edge {
        let c_hat = if support.is_empty() { vec![] } else { vec![cost / 2] };
        Edge { u, v, cost: vec![cost], support, c_hat }
    }

    fn robot(start: Node, goal: Node) -> Robot {
        Robot { robot_type: 0, start, goal, frozen: false }
    }

    #[test]
    fn one_support_halves_a_crossing() {
        // demoA3: 0 -risky(support 0)- 1 - 2; both robots go 0 -> 2.
        let graph = Graph::new(3, 1, vec![edge(0, 1, 10, vec![0]), edge(1, 2, 10, vec![])]);
        let problem = Problem { graph, robots: vec![robot(0, 2), robot(0, 2)] };
        let solution = solve(&problem, &JsgOptions::default()).unwrap();
        assert_eq!(solution.total_cost, 35);
        let checked = check_plan(&problem, &solution.plan).unwrap();
        assert_eq!(checked.total, solution.total_cost);
        assert_eq!(checked.per_robot, solution.robot_costs);
    }

    #[test]
    fn trivial_problems() {
        let graph = Graph::new(2, 1, vec![edge(0, 1, 4, vec![])]);
        let empty = Problem { graph: graph.clone(), robots: vec![] };
        assert_eq!(solve(&empty, &JsgOptions::default()).unwrap().total_cost, 0);
        let home = Problem { graph: graph.clone(), robots: vec![robot(1, 1)] };
        let solution = solve(&home, &JsgOptions::default()).unwrap();
        assert_eq!(solution.plan.n_steps(), 0);
        let unreachable = Problem { graph: Graph::new(3, 1, graph.edges.clone()), robots: vec![robot(0, 2)] };
        assert!(matches!(solve(&unreachable, &JsgOptions::default()), Err(SolveError::Unreachable { robot: 0, .. })));
        let frozen = Problem { graph, robots: vec![Robot { robot_type: 0, start: 0, goal: 1, frozen: true }] };
        assert_eq!(solve(&frozen, &JsgOptions::default()), Err(SolveError::FrozenOffGoal { robot: 0 }));
    }

    #[test]
    fn expansion_limit() {
        let graph = Graph::new(3, 1, vec![edge(0, 1, 10, vec![0]), edge(1, 2, 10, vec![])]);
        let problem = Problem { graph, robots: vec![robot(0, 2), robot(0, 2)] };
        assert_eq!(solve(&problem, &JsgOptions { max_expansions: 1 }), Err(SolveError::TooLarge { limit: 1 }));
    }
}
