//! The decision engine of docs/model.md section 5, on a partial map: Alg. 1's candidate list
//! for a robot alone ([`candidates`], [`ShortestPaths`]) and Alg. 2 for a group
//! ([`coordinate`]), deterministic given its random stream.
//!
//! Alg. 2 is open: [`coordinate`] takes one [`Alg2`] value, the paper's parameters (alpha,
//! epsilon, the caps, the solver and its horizon) and the parts an algorithm may replace, a
//! [`CandidateGenerator`] and a [`WaitRule`]. [`Alg2::paper`] is the paper's; an algorithm's
//! own parts live in its own file (`algorithms/plus.rs`). This module names no algorithm.

use crate::map::{MapGraph, PartialMap};
use protocol::NodeId;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use tcgre::solvers::{SolverEntry, SolverParams};
use tcgre::{Cost, Problem, Robot, Solution};

/// Single-source shortest paths for one robot type on a partial map. Ties: lowest predecessor
/// node id (nodes are compared by id, as on a graph over global ids).
pub struct ShortestPaths<'m> {
    map: &'m PartialMap,
    /// Per local node.
    dist: Vec<Option<Cost>>,
    pred: Vec<Option<u32>>,
    source: Option<u32>,
}

impl<'m> ShortestPaths<'m> {
    /// The source's local index (`None` when the source is not on the map).
    pub fn source(&self) -> Option<u32> {
        self.source
    }

    pub fn new(map: &'m PartialMap, source: NodeId, robot_type: usize) -> ShortestPaths<'m> {
        let n = map.n_nodes();
        let mut dist: Vec<Option<Cost>> = vec![None; n];
        let mut pred: Vec<Option<u32>> = vec![None; n];
        let mut done = vec![false; n];
        let mut heap = BinaryHeap::new();
        let source = map.local(source);
        let edges = map.reader();
        if let Some(local) = source {
            dist[local as usize] = Some(0);
            heap.push(Reverse((0, map.id(local), local)));
        }
        while let Some(Reverse((d, node_id, node))) = heap.pop() {
            if done[node as usize] {
                continue;
            }
            done[node as usize] = true;
            for (edge, next) in map.edges_at(node) {
                let nd = d + edges.edge_cost(edge, robot_type);
                let slot = next as usize;
                let better = match dist[slot] {
                    None => true,
                    Some(old) => nd < old || (nd == old && pred[slot].is_some_and(|p| node_id < map.id(p))),
                };
                if better && !done[slot] {
                    dist[slot] = Some(nd);
                    pred[slot] = Some(node);
                    heap.push(Reverse((nd, map.id(next), next)));
                }
            }
        }
        drop(edges);
        ShortestPaths { map, dist, pred, source }
    }

    pub fn cost_to(&self, node: NodeId) -> Option<Cost> {
        self.dist[self.map.local(node)? as usize]
    }

    /// The path from the source to `target`, both included.
    pub fn path_to(&self, target: NodeId) -> Option<Vec<NodeId>> {
        self.cost_to(target)?;
        let source = self.source?;
        let mut node = self.map.local(target)?;
        let mut path = vec![target];
        while node != source {
            node = self.pred[node as usize]?;
            path.push(self.map.id(node));
        }
        path.reverse();
        Some(path)
    }
}

/// What a group leader keeps between decisions while its map does not grow: the solver graph
/// and the distance tables computed on it.
#[derive(Default)]
pub struct PlanCache {
    version: Option<u64>,
    graph: Option<MapGraph>,
    tables: tcgre::dist::DistanceCache,
}

impl PlanCache {
    fn refresh(&mut self, map: &PartialMap) {
        if self.version != Some(map.version()) || self.graph.is_none() {
            self.version = Some(map.version());
            self.graph = Some(map.graph());
            self.tables.clear();
        }
    }

    /// Frees everything (the robot will not lead again soon).
    pub fn clear(&mut self) {
        *self = PlanCache::default();
    }
}

/// One sub-goal candidate: `score = c1 + c2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Candidate {
    pub node: NodeId,
    pub c1: Cost,
    pub c2: Cost,
}

/// The candidate list of a robot on a map: `[goal]` if the goal is reachable in the map, else
/// every reachable frontier node; sorted by `c1 + c2`, then node id; at most `cap` (0: all).
pub fn candidates(
    map: &PartialMap,
    paths: &ShortestPaths,
    goal: NodeId,
    goal_point: (f64, f64),
    cap: usize,
) -> Vec<Candidate> {
    if let Some(c1) = paths.cost_to(goal) {
        if map.knows(goal) {
            return vec![Candidate { node: goal, c1, c2: 0 }];
        }
    }
    let mut list: Vec<Candidate> = map
        .frontier()
        .filter_map(|node| {
            let c1 = paths.cost_to(node)?;
            let p = map.point(node)?;
            let c2 = tcgre::cost_from_f64(((p.0 - goal_point.0).powi(2) + (p.1 - goal_point.1).powi(2)).sqrt());
            Some(Candidate { node, c1, c2 })
        })
        .collect();
    list.sort_by_key(|c| (c.c1 + c.c2, c.node));
    if cap > 0 {
        list.truncate(cap);
    }
    list
}

/// Picks an index: the best (0) with probability `epsilon`, else a uniform other one. With
/// `epsilon >= 1` (or one option) always the best; draws nothing then.
pub fn epsilon_pick(n_options: usize, epsilon: Option<f64>, rng: &mut crate::Stream) -> usize {
    match epsilon {
        Some(eps) if n_options > 1 && eps < 1.0 => {
            if rng.unit() < eps {
                0
            } else {
                1 + rng.below((n_options - 1) as u64) as usize
            }
        }
        _ => 0,
    }
}

/// The most sub-goal combinations Alg. 2 scores in one decision: 3^7, so that the paper's
/// setting (7 robots, k = 3) always gets the full Cartesian product. Bigger groups drop their
/// worst candidates (see [`shrink_to_cap`]) instead of growing exponentially.
pub const MAX_COMBINATIONS: usize = 2187;

/// Drops candidates until the product of the list lengths is at most `cap`: each time from
/// the longest list (the last such list on ties), its worst candidate. Lists keep at least one.
pub fn shrink_to_cap(lists: &mut [Vec<Candidate>], cap: usize) {
    let product = |lists: &[Vec<Candidate>]| lists.iter().fold(1usize, |p, l| p.saturating_mul(l.len().max(1)));
    while product(lists) > cap {
        let Some(longest) = (0..lists.len()).filter(|&i| lists[i].len() > 1).max_by_key(|&i| (lists[i].len(), i))
        else {
            break;
        };
        lists[longest].pop();
    }
}

/// A group member as Alg. 2 sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Member {
    pub robot: u32,
    pub robot_type: usize,
    pub node: NodeId,
    pub goal: NodeId,
    pub goal_point: (f64, f64),
    /// At its goal, kept as a supporter only: never moves.
    pub finished: bool,
}

/// The outcome of Alg. 2.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupDecision {
    /// Sub-goal of every member, in member order.
    pub subgoals: Vec<NodeId>,
    pub solution: Solution,
    pub score: Cost,
    pub combinations: usize,
}

/// Alg. 2's line 1: a moving member's sub-goal candidates on the group's merged map. An
/// algorithm that varies Alg. 2 brings its own; [`FrontierCandidates`] is the paper's.
pub trait CandidateGenerator {
    /// The member's candidates, best first (sorted by `c1 + c2`, then node id), at most `cap`
    /// (0: all). `paths` are the member's shortest paths on `map`. An empty list holds the
    /// member where it is.
    fn candidates(&self, map: &PartialMap, paths: &ShortestPaths, member: &Member, cap: usize) -> Vec<Candidate>;
}

/// The paper's candidates: [`candidates`], the goal once it is known and reachable, else the
/// frontier.
pub struct FrontierCandidates;

impl CandidateGenerator for FrontierCandidates {
    fn candidates(&self, map: &PartialMap, paths: &ShortestPaths, member: &Member, cap: usize) -> Vec<Candidate> {
        candidates(map, paths, member.goal, member.goal_point, cap)
    }
}

/// Which members may wait instead of taking a candidate. The paper's members always move
/// ([`NoWaits`]).
pub trait WaitRule {
    /// Adds a wait to the lists of the members who may wait (a candidate at the member's own
    /// node), shrinking the lists as it needs within `budget` combinations, and returns which
    /// members may wait; a combination in which all of those wait is not scored.
    fn add_waits(&self, members: &[Member], lists: &mut [Vec<Candidate>], budget: usize) -> Vec<bool>;
}

/// Nobody waits.
pub struct NoWaits;

impl WaitRule for NoWaits {
    fn add_waits(&self, members: &[Member], _: &mut [Vec<Candidate>], _: usize) -> Vec<bool> {
        vec![false; members.len()]
    }
}

/// Everything an Alg. 2 decision depends on besides the map, the members and the random
/// stream: the paper's parameters and an algorithm's own parts.
#[derive(Clone, Copy)]
pub struct Alg2<'a> {
    /// The weight of C3, the distance between a member's sub-goal and its best teammate's.
    pub alpha: f64,
    /// `Some` for epsilon-greedy choices (the best combination with probability epsilon).
    pub epsilon: Option<f64>,
    /// At most this many candidates per member (k; 0: all).
    pub candidate_cap: usize,
    /// At most this many combinations are scored ([`MAX_COMBINATIONS`]).
    pub max_combinations: usize,
    /// The TCGRE solver of each combination, and its horizon.
    pub solver: &'a SolverEntry,
    pub horizon: usize,
    pub candidates: &'a dyn CandidateGenerator,
    pub waits: &'a dyn WaitRule,
}

impl<'a> Alg2<'a> {
    /// The paper's Alg. 2 with a run's parameters: frontier candidates, nobody waits, no
    /// epsilon.
    pub fn paper(setup: &protocol::AgentSetup, solver: &'a SolverEntry) -> Alg2<'a> {
        Alg2 {
            alpha: setup.alpha,
            epsilon: None,
            candidate_cap: setup.candidate_cap as usize,
            max_combinations: MAX_COMBINATIONS,
            solver,
            horizon: setup.horizon as usize,
            candidates: &FrontierCandidates,
            waits: &NoWaits,
        }
    }
}

/// The members' candidate lists (finished members and members with nowhere to go hold their
/// positions), the waits added, within the combination cap.
fn candidate_lists(map: &PartialMap, members: &[Member], config: &Alg2) -> (Vec<Vec<Candidate>>, Vec<bool>) {
    let mut lists: Vec<Vec<Candidate>> = members
        .iter()
        .map(|m| {
            let stay = vec![Candidate { node: m.node, c1: 0, c2: 0 }];
            if m.finished {
                return stay;
            }
            let paths = ShortestPaths::new(map, m.node, m.robot_type);
            let list = config.candidates.candidates(map, &paths, m, config.candidate_cap);
            // Nowhere to go in the map: the member holds its position.
            if list.is_empty() {
                stay
            } else {
                list
            }
        })
        .collect();
    let waits = config.waits.add_waits(members, &mut lists, config.max_combinations);
    shrink_to_cap(&mut lists, config.max_combinations);
    (lists, waits)
}

/// Best teammate of each moving member: the other moving member with the closest goal (ties:
/// the lowest index).
fn best_teammates(members: &[Member]) -> Vec<Option<usize>> {
    members
        .iter()
        .enumerate()
        .map(|(i, m)| {
            if m.finished {
                return None;
            }
            members
                .iter()
                .enumerate()
                .filter(|(j, o)| *j != i && !o.finished)
                .min_by_key(|(j, o)| (tcgre::cost_from_f64(dist(m.goal_point, o.goal_point)), *j))
                .map(|(j, _)| j)
        })
        .collect()
}

/// The combinations of one decision: the members' lists, numbered in mixed radix (the last
/// member's choice varies fastest), with what each combination's score adds to the plan's
/// costs.
struct Combinations<'a> {
    map: &'a PartialMap,
    members: &'a [Member],
    lists: &'a [Vec<Candidate>],
    waits: &'a [bool],
    teammate: &'a [Option<usize>],
    alpha: f64,
}

impl Combinations<'_> {
    fn count(&self) -> usize {
        self.lists.iter().map(Vec::len).product()
    }

    fn decode(&self, combination: usize, choice: &mut [usize]) {
        let mut rest = combination;
        for i in (0..self.members.len()).rev() {
            choice[i] = rest % self.lists[i].len();
            rest /= self.lists[i].len();
        }
    }

    /// C2 and alpha * C3 of a combination.
    fn extra(&self, choice: &[usize]) -> Cost {
        let mut extra = 0;
        for (i, m) in self.members.iter().enumerate() {
            if m.finished {
                continue;
            }
            let sub = self.lists[i][choice[i]];
            extra += sub.c2;
            if let Some(j) = self.teammate[i] {
                let a = self.map.point(sub.node).unwrap_or(m.goal_point);
                let b = self.map.point(self.lists[j][choice[j]].node).unwrap_or(self.members[j].goal_point);
                extra += tcgre::cost_from_f64(self.alpha * dist(a, b));
            }
        }
        extra
    }

    /// Whether every member that may wait waits: somebody must explore.
    fn all_wait(&self, choice: &[usize]) -> bool {
        self.waits.iter().any(|&w| w)
            && (0..self.members.len()).all(|i| !self.waits[i] || self.lists[i][choice[i]].node == self.members[i].node)
    }
}

/// The combinations in the order they are solved, each with a lower bound on its score: by
/// increasing bound (every member's cost is at least its optimistic shortest path, supported
/// wherever a teammate's type could support). Solving stops once the bound exceeds the best
/// score, and the best combination (ties: the lowest index) is the same as when every one is
/// solved.
fn solve_order(
    combinations: &Combinations,
    problem: &Problem,
    starts: &[u32],
    index_lists: &[Vec<u32>],
    tables: &mut tcgre::dist::DistanceCache,
) -> Vec<(Cost, usize)> {
    let members = combinations.members;
    tables.bind(&problem.graph);
    let weights = tcgre::dist::Weights::optimistic_for(members.iter().map(|m| m.robot_type));
    let bounds: Vec<Vec<Option<Cost>>> = members
        .iter()
        .enumerate()
        .map(|(i, m)| {
            index_lists[i]
                .iter()
                .map(|&target| {
                    if m.finished {
                        return Some(0);
                    }
                    let key = tcgre::dist::TableKey { robot_type: m.robot_type, target, weights };
                    let id = tables.ensure(&problem.graph, key);
                    tables.get(id).cost(starts[i])
                })
                .collect()
        })
        .collect();
    let mut choice = vec![0usize; members.len()];
    let mut order: Vec<(Cost, usize)> = (0..combinations.count())
        .filter_map(|combination| {
            combinations.decode(combination, &mut choice);
            if combinations.all_wait(&choice) {
                return None;
            }
            let mut bound = combinations.extra(&choice);
            for (i, b) in bounds.iter().enumerate() {
                bound += b[choice[i]]?;
            }
            Some((bound, combination))
        })
        .collect();
    order.sort_unstable();
    order
}

/// Alg. 2: the best sub-goal combination for a group on the merged map, and its joint plan.
/// Members are given in robot-id order; `config` is the algorithm's. The plan's paths and
/// support nodes are node ids. A decision simulates at most [`ALG2_WORK_BUDGET`] robot-steps
/// (never reached on the paper's settings).
pub fn coordinate(
    map: &PartialMap,
    cache: &mut PlanCache,
    members: &[Member],
    config: &Alg2,
    rng: &mut crate::Stream,
) -> Option<GroupDecision> {
    cache.refresh(map);
    let PlanCache { graph, tables, .. } = cache;
    let map_graph = graph.as_ref().expect("refreshed");
    let (lists, waits) = candidate_lists(map, members, config);
    let teammate = best_teammates(members);
    let combinations =
        Combinations { map, members, lists: &lists, waits: &waits, teammate: &teammate, alpha: config.alpha };
    let n_combinations = combinations.count();
    // A member off the graph (its node unknown to this map) makes every combination unsolvable.
    let starts: Vec<u32> = members.iter().map(|m| map_graph.index(m.node)).collect::<Option<_>>()?;
    let index_lists: Vec<Vec<u32>> =
        lists.iter().map(|list| list.iter().map(|c| map_graph.index(c.node)).collect()).collect::<Option<_>>()?;
    let mut problem = Problem {
        graph: map_graph.graph.clone(),
        robots: members
            .iter()
            .zip(&starts)
            .map(|(m, &start)| Robot { robot_type: m.robot_type, start, goal: start, frozen: m.finished })
            .collect(),
    };
    // Epsilon-greedy needs every combination scored: it may pick any.
    let prune = config.epsilon.is_none();
    let order: Vec<(Cost, usize)> = if prune {
        solve_order(&combinations, &problem, &starts, &index_lists, tables)
    } else {
        (0..n_combinations).map(|combination| (0, combination)).collect()
    };
    let mut scored: Vec<(Cost, usize, Vec<usize>, Solution)> = Vec::new();
    let mut choice = vec![0usize; members.len()];
    let mut best: Option<Cost> = None;
    // Robot-steps the solves have simulated so far (see ALG2_WORK_BUDGET).
    let mut spent = 0usize;
    for (bound, combination) in order {
        if prune && best.is_some_and(|best| bound > best) {
            break;
        }
        if spent >= ALG2_WORK_BUDGET && !scored.is_empty() {
            break;
        }
        combinations.decode(combination, &mut choice);
        for i in 0..members.len() {
            problem.robots[i].goal = index_lists[i][choice[i]];
        }
        if combinations.all_wait(&choice) {
            continue;
        }
        let Ok(solution) = solve(&problem, config.solver, config.horizon, tables) else { continue };
        let mut score: Cost = combinations.extra(&choice);
        for (i, m) in members.iter().enumerate() {
            if !m.finished {
                score += solution.robot_costs[i];
            }
        }
        best = Some(best.map_or(score, |b| b.min(score)));
        spent = spent.saturating_add(members.len().saturating_mul(solution.plan.n_steps()));
        scored.push((score, combination, choice.clone(), solution));
    }
    if scored.is_empty() {
        return None;
    }
    scored.sort_by_key(|(score, combination, _, _)| (*score, *combination));
    let pick = epsilon_pick(scored.len(), config.epsilon, rng);
    let (score, _, choice, mut solution) = scored.swap_remove(pick);
    for path in &mut solution.plan.paths {
        for node in path.iter_mut() {
            *node = map_graph.id(*node).0;
        }
    }
    for support in &mut solution.plan.supports {
        support.support_node = map_graph.id(support.support_node).0;
    }
    Some(GroupDecision {
        subgoals: choice.iter().enumerate().map(|(i, &c)| lists[i][c].node).collect(),
        solution,
        score,
        combinations: n_combinations,
    })
}

/// One solve of Alg. 2 with the run's solver; a solver that runs past its budget of joint
/// states (JSG, at 200,000 inside Alg. 2) gives way to RHOC-A*.
fn solve(
    problem: &Problem,
    solver: &SolverEntry,
    horizon: usize,
    cache: &mut tcgre::dist::DistanceCache,
) -> Result<Solution, tcgre::SolveError> {
    let params = SolverParams { horizon, max_states: ALG2_MAX_STATES };
    (solver.solve)(problem, &params, cache).or_else(|e| match e {
        tcgre::SolveError::TooLarge { .. } => tcgre::rhoca::solve_with(problem, horizon, cache),
        other => Err(other),
    })
}

/// The budget of joint states a solver may use inside one decision of Alg. 2.
pub const ALG2_MAX_STATES: usize = 200_000;

/// The most robot-steps one decision of Alg. 2 may simulate: the sum, over the combinations
/// solved, of the members times the steps of the combination's plan. Once it is reached the
/// best combination solved so far is taken (at least one is always solved). Combinations are
/// solved by increasing lower bound (`hpr`, `no-c3`, `hpr-plus`; `eps` in their order), so the
/// ones left out are the least promising. 2^16 is about five times what any decision of the
/// paper and sparse presets simulates (13,608 at most, by `eps` on the sparse preset; 91 on the
/// paper preset), so it never binds there; it binds on big groups on big maps, where one
/// combination of a 30-robot group on a 64x64 grid simulates about 1,500 robot-steps and one
/// of 256 robots about 20,000.
pub const ALG2_WORK_BUDGET: usize = 1 << 16;

/// The straight-line distance between two points.
pub(crate) fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{EdgeInfo, MapDelta, NodeInfo};

    /// A path 0 - 1 - 2 - 3 with 0 and 1 sensed: 2 is the frontier.
    fn line_map() -> PartialMap {
        let mut map = PartialMap::new(1);
        let nodes = (0..3).map(|i| NodeInfo { id: NodeId(i), x: i as f64, y: 0.0 }).collect();
        let edges = [(0, 1), (1, 2)]
            .iter()
            .map(|&(u, v)| EdgeInfo {
                u: NodeId(u),
                v: NodeId(v),
                cost: vec![tcgre::COST_SCALE],
                support: vec![],
                c_hat: vec![],
            })
            .collect();
        map.merge(&MapDelta { nodes, sensed: vec![NodeId(0), NodeId(1)], edges });
        map
    }

    #[test]
    fn candidates_are_frontier_nodes_scored_by_path_cost_plus_distance() {
        let map = line_map();
        let paths = ShortestPaths::new(&map, NodeId(0), 0);
        let list = candidates(&map, &paths, NodeId(3), (3.0, 0.0), 0);
        assert_eq!(list, vec![Candidate { node: NodeId(2), c1: 2 * tcgre::COST_SCALE, c2: tcgre::COST_SCALE }]);
        assert_eq!(paths.path_to(NodeId(2)), Some(vec![NodeId(0), NodeId(1), NodeId(2)]));
    }

    #[test]
    fn a_known_reachable_goal_is_the_only_candidate() {
        let map = line_map();
        let paths = ShortestPaths::new(&map, NodeId(0), 0);
        let list = candidates(&map, &paths, NodeId(2), (2.0, 0.0), 3);
        assert_eq!(list.len(), 1);
        assert_eq!(list[0].node, NodeId(2));
        assert_eq!(list[0].c2, 0);
    }

    #[test]
    fn shrinking_keeps_the_best_candidates_and_one_per_robot() {
        let c = |n| Candidate { node: NodeId(n), c1: n as i64, c2: 0 };
        let mut lists = vec![vec![c(1), c(2), c(3)], vec![c(4), c(5), c(6)], vec![c(7)]];
        shrink_to_cap(&mut lists, 4);
        assert_eq!(lists.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 2, 1]);
        assert_eq!(lists[0], vec![c(1), c(2)]);
        shrink_to_cap(&mut lists, 1);
        assert_eq!(lists.iter().map(Vec::len).collect::<Vec<_>>(), vec![1, 1, 1]);
    }

    #[test]
    fn epsilon_greedy_is_seeded_and_never_picks_the_best_as_other() {
        let mut a = crate::Stream::new(7);
        let mut b = crate::Stream::new(7);
        let picks_a: Vec<usize> = (0..200).map(|_| epsilon_pick(4, Some(0.5), &mut a)).collect();
        let picks_b: Vec<usize> = (0..200).map(|_| epsilon_pick(4, Some(0.5), &mut b)).collect();
        assert_eq!(picks_a, picks_b);
        assert!(picks_a.iter().all(|&p| p < 4));
        assert!(picks_a.contains(&0) && picks_a.iter().any(|&p| p > 0));
        let mut c = crate::Stream::new(1);
        assert!((0..50).all(|_| epsilon_pick(4, None, &mut c) == 0), "hpr always takes the best");
    }
}
