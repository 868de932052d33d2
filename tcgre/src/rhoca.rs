//! RHOC-A*, receding-horizon optimistic cooperative A*.
//!
//! The plan is built one joint step at a time from the robots' current nodes:
//!
//! 1. **Pairing.** For every robot pair the best single coordination between them from where
//!    they stand (module `coord`) gives a saving over both walking alone. Pairs with a positive
//!    saving are matched (exact maximum-weight matching; at equal weight the pairs of the
//!    previous step are kept, which stops pairs from flapping).
//! 2. **Pair search.** Each chosen pair runs an A* in its joint space (2-robot joint steps with
//!    supports, as in JSG) to depth H. The search is guided by the optimistic heuristic (each
//!    robot's cost to its goal as if every risky edge were supported by the partner's type,
//!    which is admissible), and any state within the horizon may end the plan at the value
//!    `g + V(state)`, where `V` is the cost of the pair's best continuation with at most one
//!    more coordination (or none). `V` is a cost the pair can actually achieve, so while the
//!    pair stays together the cost it has paid plus the value of its plan never increases, and
//!    the search never stalls in front of an unsupported risky edge (with an optimistic value
//!    at the horizon, waiting would always look at least as good as crossing). Among plans of
//!    equal value the deepest wins, so a pair never plans to do nothing while a plan that moves
//!    is as good.
//! 3. **Recede.** Every pair executes the first step of its plan (with its support, if any);
//!    robots without a pair take one step along their shortest path. Repeat. Finally the plan
//!    takes every support its moves allow anyway (`common::add_incidental_supports`).
//!
//! **Shared work.** A pair's value and its search's first step depend only on the two robots'
//! types, goals and frozen flags and their nodes (and the horizon and expansion budget), not on
//! the rest of the problem, so both are memoised in the [`DistanceCache`] (`coord::CoordMemo`)
//! and reused by every later solve on the same graph. Alg. 2 solves up to 2187 combinations of
//! sub-goals on one map, and most pairs keep their goals from one combination to the next (a
//! 10-robot decision on a 64x64 grid: 66 distinct pair searches among 5652, 1572 distinct pair
//! values among 672,798). A hit returns what computing again would, so results are unchanged.
//! Pair values come from the robots' reaches (`coord::Pairing`: the nodes within the largest
//! support saving of their shortest paths home), which give the numbers tables toward every
//! crossing's ends would, and the pairing of a step lists only the pairs that can pay.
//!
//! Where the pair values' distance tables (toward every kept crossing's `from` and support
//! node, as CES takes them) would exceed [`RhocaOptions::table_budget`], each
//! receding step follows every pair's best single coordination instead of searching (module
//! `rhoca_local`); the pairing, the stopping rules and the guarantees are the same.
//!
//! Completeness: the loop stops when every robot is home, when a joint state (positions and
//! pairs) repeats, or after a step cap; in the last two cases every robot finishes along its
//! shortest path. The result is compared with the no-coordination plan and the cheaper one is
//! returned (ties: RHOC-A*'s), so RHOC-A* always ends with every robot home and never costs
//! more than no coordination.

use crate::common::{goal_tables, support_saving, KeyHasher, MoveLists, MoveOption};
use crate::coord::{robot_key, CoordMemo, Crossings, PairKey, Pairing};
use crate::dist::{DistanceCache, DistanceTable, TableKey, Weights, UNREACHABLE};
use crate::model::{Cost, Node, Problem, Solution};
use crate::nocoord::no_coordination_solution_with;
use crate::SolveError;
use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::BuildHasherDefault;
use std::sync::Arc;

/// The horizon used when a caller has no preference.
pub const DEFAULT_HORIZON: usize = 4;

/// Knobs of RHOC-A*.
#[derive(Clone, Debug)]
pub struct RhocaOptions {
    /// Depth H of each pair's joint search (0 is treated as 1).
    pub horizon: usize,
    /// States one pair search may expand; past it the best plan found so far is used.
    pub max_pair_expansions: usize,
    /// The most distance-table entries (tables times nodes) the pair searches may take. Past
    /// it each receding step pairs exactly as usual but follows each pair's best single
    /// coordination instead of searching (module `rhoca_local`): one table per robot.
    pub table_budget: usize,
}

/// [`RhocaOptions::table_budget`] by default: 16 million entries, about 400 MB.
pub const DEFAULT_TABLE_BUDGET: usize = 1 << 24;

impl Default for RhocaOptions {
    fn default() -> Self {
        RhocaOptions { horizon: DEFAULT_HORIZON, max_pair_expansions: 20_000, table_budget: DEFAULT_TABLE_BUDGET }
    }
}

/// Solves `problem` with RHOC-A* and horizon `horizon`.
pub fn solve(problem: &Problem, horizon: usize) -> Result<Solution, SolveError> {
    solve_with(problem, horizon, &mut DistanceCache::new())
}

/// [`solve`] reusing `cache`'s distance tables.
pub fn solve_with(problem: &Problem, horizon: usize, cache: &mut DistanceCache) -> Result<Solution, SolveError> {
    solve_with_options(problem, &RhocaOptions { horizon, ..RhocaOptions::default() }, cache)
}

/// [`solve`] with every option.
pub fn solve_with_options(
    problem: &Problem,
    options: &RhocaOptions,
    cache: &mut DistanceCache,
) -> Result<Solution, SolveError> {
    let goal_ids = goal_tables(problem, cache)?;
    let robots = &problem.robots;
    let n_robots = robots.len();
    let graph = &problem.graph;
    if n_robots < 2 || !graph.edges.iter().any(|e| e.is_risky()) {
        return no_coordination_solution_with(problem, cache);
    }
    // The no-coordination plan costs every robot's table cost alone; it is built only if it wins.
    let fallback: Cost = robots.iter().zip(&goal_ids).map(|(r, &id)| cache.get(id).cost_or_unreachable(r.start)).sum();
    let mut memo = std::mem::take(&mut cache.memo);
    memo.begin_solve();
    let crossings = Crossings::find_shared(problem, cache, &goal_ids, &mut memo);
    // The tables the pair values would take from distance tables toward every crossing's ends
    // (they come from reaches now, which give the same numbers; the budget still decides).
    if crossings.table_count(problem).saturating_mul(graph.n_nodes) > options.table_budget {
        let solution = crate::rhoca_local::run(problem, cache, &goal_ids, crossings, &mut memo);
        cache.memo = memo;
        return if solution.total_cost <= fallback {
            Ok(solution)
        } else {
            no_coordination_solution_with(problem, cache)
        };
    }
    // Heuristic tables: robot r guided as if its partner (of type t) supported every risky edge.
    let mut optimistic_ids = vec![None; n_robots * graph.n_types];
    for (robot_idx, robot) in robots.iter().enumerate() {
        if robot.frozen {
            continue;
        }
        for (other_idx, other) in robots.iter().enumerate() {
            let slot = robot_idx * graph.n_types + other.robot_type;
            if other_idx == robot_idx || optimistic_ids[slot].is_some() {
                continue;
            }
            let key = TableKey {
                robot_type: robot.robot_type,
                target: robot.goal,
                weights: Weights::optimistic_for([other.robot_type]),
            };
            optimistic_ids[slot] = Some(cache.ensure(graph, key));
        }
    }
    let tables: &DistanceCache = cache;
    let goal: Vec<&DistanceTable> = goal_ids.iter().map(|&id| tables.get(id)).collect();
    let planner = Planner {
        problem,
        horizon: options.horizon.max(1),
        max_pair_expansions: options.max_pair_expansions.max(1),
        pairing: Pairing::new(problem, goal.clone(), crossings),
        optimistic: optimistic_ids.iter().map(|id| id.map(|id| tables.get(id))).collect(),
        goal,
        moves: memo.moves(graph),
        keys: robots.iter().map(robot_key).collect(),
        memo: RefCell::new(memo),
    };
    let solution = planner.run();
    let memo = planner.memo.into_inner();
    cache.memo = memo;
    if solution.total_cost <= fallback {
        Ok(solution)
    } else {
        no_coordination_solution_with(problem, cache)
    }
}

/// RHOC-A*'s pairs are planned by a joint search within the horizon.
impl crate::recede::PairPlanner for &Planner<'_> {
    fn paying_pairs(&mut self, positions: &[Node]) -> Vec<crate::recede::Paying> {
        self.pairing.paying_pairs(&mut self.memo.borrow_mut(), positions)
    }

    fn pair_moves(
        &mut self,
        _: &[crate::recede::Paying],
        a: usize,
        b: usize,
        positions: &[Node],
    ) -> Option<(Option<MoveOption>, Option<MoveOption>)> {
        self.plan_pair(a, b, positions[a], positions[b])
    }
}

struct Planner<'a> {
    problem: &'a Problem,
    horizon: usize,
    max_pair_expansions: usize,
    pairing: Pairing<'a>,
    /// `[robot * n_types + partner type]`: optimistic table toward the robot's goal.
    optimistic: Vec<Option<&'a DistanceTable>>,
    goal: Vec<&'a DistanceTable>,
    /// Every type's moves (lists of types no robot has are never read).
    moves: Arc<MoveLists>,
    /// Per robot, [`robot_key`]: what its pair values and searches depend on.
    keys: Vec<u64>,
    /// Pair values, search outcomes and reaches shared with the other solves on this cache.
    memo: RefCell<CoordMemo>,
}

/// One state record of a pair search.
#[derive(Clone, Copy)]
struct PairRecord {
    g: Cost,
    /// The first joint step of the best plan to this state: choice per robot (0 = stay,
    /// k = option k-1); `None` at the root.
    first: Option<(usize, usize)>,
    closed: bool,
}

const TERMINAL: u8 = 0;
const REGULAR: u8 = 1;

impl<'a> Planner<'a> {
    fn run(&self) -> Solution {
        let robots = &self.problem.robots;
        let max_hops = robots.iter().zip(&self.goal).map(|(r, t)| t.hops(r.start) as usize).max().unwrap_or(0);
        let step_cap = 2 * (self.problem.graph.n_nodes + max_hops) + 2 * self.horizon + 8;
        crate::recede::recede(self.problem, &self.goal, step_cap, &mut &*self)
    }

    fn value_key(&self, a: usize, b: usize, at_a: Node, at_b: Node) -> PairKey {
        PairKey::unordered(self.keys[a], self.keys[b], at_a, at_b)
    }

    /// The pair's cheapest remaining cost with at most one coordination ([`Pairing::pair_value`]),
    /// through the memo.
    fn pair_value(&self, a: usize, b: usize, at_a: Node, at_b: Node) -> Cost {
        let key = self.value_key(a, b, at_a, at_b);
        let mut memo = self.memo.borrow_mut();
        if let Some(value) = memo.value(&key) {
            return value;
        }
        let value = self.pairing.pair_value(&mut memo, a, b, at_a, at_b);
        memo.set_value(key, value);
        value
    }

    fn heuristic(&self, robot: usize, partner: usize, node: Node) -> Cost {
        let n_types = self.problem.graph.n_types;
        match self.optimistic[robot * n_types + self.problem.robots[partner].robot_type] {
            Some(table) => table.cost_or_unreachable(node),
            None => self.goal[robot].cost_or_unreachable(node),
        }
    }

    fn options(&self, robot: usize, node: Node) -> &[MoveOption] {
        let robot = &self.problem.robots[robot];
        if robot.frozen {
            &[]
        } else {
            self.moves.at(robot.robot_type, node)
        }
    }

    /// The first joint step of pair `(a, b)`'s best plan within the horizon, `None` if the
    /// best plan is to hand over to the continuation right away. Searches are memoised: their
    /// outcome depends only on the two robots' keys and nodes (and the options).
    fn plan_pair(
        &self,
        a: usize,
        b: usize,
        at_a: Node,
        at_b: Node,
    ) -> Option<(Option<MoveOption>, Option<MoveOption>)> {
        let key = PairKey::new(self.keys[a], self.keys[b], at_a, at_b);
        let options = (self.horizon, self.max_pair_expansions);
        let known = self.memo.borrow().search(&key, options);
        let first = match known {
            Some(first) => first,
            None => {
                let first = self.search_pair(a, b, at_a, at_b).map(|(x, y)| (x as u32, y as u32));
                self.memo.borrow_mut().set_search(key, options, first);
                first
            }
        };
        let (choice_a, choice_b) = first?;
        let (choice_a, choice_b) = (choice_a as usize, choice_b as usize);
        let move_a = (choice_a > 0).then(|| self.options(a, at_a)[choice_a - 1]);
        let move_b = (choice_b > 0).then(|| self.options(b, at_b)[choice_b - 1]);
        Some((move_a, move_b))
    }

    /// The pair search of [`Planner::plan_pair`]: the first joint step as choices per robot (0 =
    /// stay, k = option k-1).
    fn search_pair(&self, a: usize, b: usize, at_a: Node, at_b: Node) -> Option<(usize, usize)> {
        let graph = &self.problem.graph;
        let robots = &self.problem.robots;
        let (type_a, type_b) = (robots[a].robot_type, robots[b].robot_type);
        let n_nodes = graph.n_nodes as u64;
        let depths = self.horizon as u64 + 1;
        let encode =
            |pa: Node, pb: Node, depth: usize| (u64::from(pa) * n_nodes + u64::from(pb)) * depths + depth as u64;
        let decode = |key: u64| {
            let depth = (key % depths) as usize;
            let pair = key / depths;
            ((pair / n_nodes) as Node, (pair % n_nodes) as Node, depth)
        };
        let mut records: HashMap<u64, PairRecord, BuildHasherDefault<KeyHasher>> = HashMap::default();
        let mut heap = BinaryHeap::new();
        let root = encode(at_a, at_b, 0);
        records.insert(root, PairRecord { g: 0, first: None, closed: false });
        let root_h = self.heuristic(a, b, at_a).saturating_add(self.heuristic(b, a, at_b));
        heap.push(Reverse((root_h, Reverse(0usize), REGULAR, root)));
        let mut upper_bound = UNREACHABLE;
        let mut best_terminal: Option<(Cost, Reverse<usize>, u64)> = None;
        let mut chosen = None;
        let mut expansions = 0usize;
        while let Some(Reverse((value, Reverse(depth), kind, key))) = heap.pop() {
            if kind == TERMINAL {
                chosen = Some(key);
                break;
            }
            let record = records.get_mut(&key).expect("queued states are recorded");
            if record.closed {
                continue;
            }
            record.closed = true;
            let record = *record;
            expansions += 1;
            if expansions > self.max_pair_expansions {
                break;
            }
            debug_assert!(value >= record.g);
            let (pa, pb, _) = decode(key);
            let terminal = record.g.saturating_add(self.pair_value(a, b, pa, pb));
            heap.push(Reverse((terminal, Reverse(depth), TERMINAL, key)));
            upper_bound = upper_bound.min(terminal);
            let entry = (terminal, Reverse(depth), key);
            if best_terminal.is_none_or(|best| entry < best) {
                best_terminal = Some(entry);
            }
            if depth == self.horizon {
                continue;
            }
            let options_a = self.options(a, pa);
            let options_b = self.options(b, pb);
            for choice_a in 0..=options_a.len() {
                for choice_b in 0..=options_b.len() {
                    if choice_a == 0 && choice_b == 0 {
                        continue;
                    }
                    let move_a = (choice_a > 0).then(|| options_a[choice_a - 1]);
                    let move_b = (choice_b > 0).then(|| options_b[choice_b - 1]);
                    let mut cost = move_a.map_or(0, |m| m.cost) + move_b.map_or(0, |m| m.cost);
                    match (move_a, move_b) {
                        (Some(m), None) if m.risky => cost -= support_saving(graph, m.edge, type_a, type_b, pb),
                        (None, Some(m)) if m.risky => cost -= support_saving(graph, m.edge, type_b, type_a, pa),
                        _ => {}
                    }
                    let next_a = move_a.map_or(pa, |m| m.to);
                    let next_b = move_b.map_or(pb, |m| m.to);
                    let h = self.heuristic(a, b, next_a).saturating_add(self.heuristic(b, a, next_b));
                    let g = record.g + cost;
                    let f = g.saturating_add(h);
                    if f > upper_bound || h == UNREACHABLE {
                        continue;
                    }
                    let child = encode(next_a, next_b, depth + 1);
                    let child_record =
                        records.entry(child).or_insert(PairRecord { g: UNREACHABLE, first: None, closed: false });
                    if child_record.closed || g >= child_record.g {
                        continue;
                    }
                    child_record.g = g;
                    child_record.first = if depth == 0 { Some((choice_a, choice_b)) } else { record.first };
                    heap.push(Reverse((f, Reverse(depth + 1), REGULAR, child)));
                }
            }
        }
        let chosen = chosen.or(best_terminal.map(|(_, _, key)| key))?;
        records[&chosen].first
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::check::check_plan;
    use crate::model::{Edge, Graph, Robot};
    use proptest::prelude::*;

    fn edge(u: Node, v: Node, cost: Cost, support: Vec<Node>) -> Edge {
        let c_hat = if support.is_empty() { vec![] } else { vec![cost / 2] };
        Edge { u, v, cost: vec![cost], support, c_hat }
    }

    #[test]
    fn chains_two_supports() {
        // demo6: the optimum (60) needs two supports, one in each direction.
        let graph = Graph::new(
            6,
            1,
            vec![
                edge(0, 1, 10, vec![0, 2]),
                edge(1, 2, 10, vec![]),
                edge(1, 3, 10, vec![]),
                edge(2, 4, 10, vec![2, 5]),
                edge(3, 4, 10, vec![3, 5]),
                edge(4, 5, 10, vec![]),
            ],
        );
        let robots = vec![Robot { robot_type: 0, start: 0, goal: 5, frozen: false }; 2];
        let problem = Problem { graph, robots };
        let solution = solve(&problem, DEFAULT_HORIZON).unwrap();
        let checked = check_plan(&problem, &solution.plan).unwrap();
        assert_eq!(checked.total, solution.total_cost);
        assert_eq!(checked.per_robot, solution.robot_costs);
        assert!(solution.total_cost < 80, "cost {}", solution.total_cost);
    }

    /// The problem with every moving robot sent to another goal (drawn from `seed`).
    fn with_goals(problem: &Problem, seed: u64) -> Problem {
        let mut problem = problem.clone();
        let n_nodes = problem.graph.n_nodes as u64;
        for (i, robot) in problem.robots.iter_mut().enumerate() {
            if !robot.frozen && (seed >> i) & 1 == 1 {
                robot.goal = ((seed / 7 + 3 * i as u64) % n_nodes) as Node;
            }
        }
        problem
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 60, .. ProptestConfig::default() })]

        /// Alg. 2 solves many problems on one graph with one cache: the memoised pair values
        /// and searches must give exactly what a fresh cache gives, in any order of solves.
        #[test]
        fn a_shared_cache_solves_exactly_as_a_fresh_one(seed in any::<u64>()) {
            let base = crate::coord::tests::instance(seed);
            let variants: Vec<Problem> = (0..6u64).map(|k| with_goals(&base, seed.rotate_left(k as u32 * 11) ^ k)).collect();
            // Below and above the table budget (the local variant).
            for (horizon, table_budget) in [(1, DEFAULT_TABLE_BUDGET), (3, DEFAULT_TABLE_BUDGET), (3, 0)] {
                let options = RhocaOptions { horizon, table_budget, ..RhocaOptions::default() };
                let mut shared = DistanceCache::new();
                for problem in variants.iter().chain(variants.iter().rev()) {
                    let fresh = solve_with_options(problem, &options, &mut DistanceCache::new());
                    let reused = solve_with_options(problem, &options, &mut shared);
                    prop_assert_eq!(&fresh, &reused);
                    if let Ok(solution) = &reused {
                        let checked = check_plan(problem, &solution.plan).unwrap();
                        prop_assert_eq!(checked.total, solution.total_cost);
                    }
                }
            }
        }
    }
}
