//! `exact`: the optimum of a TCGRE problem for teams JSG cannot take, by A* over *serial* plans.
//!
//! Staying costs nothing and robots never collide, so any joint step can be played as a
//! sequence of steps in which one robot moves, supported or not by one robot standing still:
//! each mover in turn, its supporter staying where it stood. The cost is the same, so the
//! optimum over serial plans is the optimum over joint plans, and a serial state has as many
//! successors as the robots have moves (the sum of their degrees), not the product. Two
//! further reductions keep the search small, both exact:
//!
//! - **Order.** Two moves that do not involve each other's robots (the mover of one is not the
//!   mover or supporter of the other) give the same costs, or lower ones, in the other order.
//!   So only *canonical* plans are searched: after robot `j` moved (supported by `s`), robot
//!   `i < j` may move next only if it is supported by `j`, or it supported `j`. Every plan can
//!   be reordered into a canonical one at no extra cost, and the independent robots' moves,
//!   which JSG interleaves in every order, are searched in one.
//! - **Bounds.** The heuristic is JSG's (each robot's cost to its goal with every risky edge at
//!   its best supported cost: consistent), and a known plan's cost prunes every state that
//!   cannot beat it. When the queue runs dry below that bound, the known plan is optimal.
//!
//! When the budget of states runs out, the search still says something: every plan costs at
//! least the largest `f` it expanded (the heuristic is consistent), a lower bound at least as
//! tight as the relaxation ([`relaxation_bound`]).
//!
//! The serial plan found is played back as a joint plan with every step as early as its robots
//! allow (a robot moves or supports once per step; a supporter stays where it stood), which
//! keeps its cost and is checked by [`crate::check_plan`] in the tests.

use crate::common::{goal_tables, support_saving, types_used, KeyHasher, MoveLists, MoveOption};
use crate::dist::{DistanceCache, DistanceTable, TableKey, Weights, UNREACHABLE};
use crate::model::{Cost, JointPlan, Node, Problem, Solution, Support};
use crate::SolveError;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::BuildHasherDefault;

/// Limits and knowledge of an exact search.
#[derive(Clone, Debug)]
pub struct ExactOptions {
    /// States the search may store before it stops ([`Outcome::Unfinished`]).
    pub max_states: usize,
    /// The cost of a plan known to exist: only cheaper plans are searched for.
    pub upper_bound: Option<Cost>,
}

impl Default for ExactOptions {
    fn default() -> Self {
        ExactOptions { max_states: 2_000_000, upper_bound: None }
    }
}

/// What an exact search found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// An optimal plan (cheaper than the upper bound, when one was given).
    Optimal(Solution),
    /// No plan costs less than the upper bound: the plan it came from is optimal.
    BoundIsOptimal,
    /// The budget ran out; every plan costs at least `lower_bound`.
    Unfinished { lower_bound: Cost },
}

/// An optimal solution, or [`SolveError::TooLarge`] past `max_states` stored states.
pub fn solve_with(problem: &Problem, max_states: usize, cache: &mut DistanceCache) -> Result<Solution, SolveError> {
    match search(problem, &ExactOptions { max_states, upper_bound: None }, cache)? {
        Outcome::Optimal(solution) => Ok(solution),
        Outcome::BoundIsOptimal | Outcome::Unfinished { .. } => Err(SolveError::TooLarge { limit: max_states }),
    }
}

/// The relaxation lower bound: the sum over robots of their cost to their goals with every
/// risky edge at its best supported cost (by any other robot's type), as if a supporter were
/// always there for free.
pub fn relaxation_bound(problem: &Problem, cache: &mut DistanceCache) -> Result<Cost, SolveError> {
    goal_tables(problem, cache)?;
    let ids: Vec<_> = (0..problem.robots.len()).map(|r| optimistic_table(problem, r, cache)).collect();
    Ok(ids.iter().zip(&problem.robots).map(|(&id, robot)| cache.get(id).cost_or_unreachable(robot.start)).sum())
}

fn optimistic_table(problem: &Problem, robot: usize, cache: &mut DistanceCache) -> crate::dist::TableId {
    let n_robots = problem.robots.len();
    let others = (0..n_robots).filter(|&o| o != robot).map(|o| problem.robots[o].robot_type);
    let this = &problem.robots[robot];
    let key = TableKey { robot_type: this.robot_type, target: this.goal, weights: Weights::optimistic_for(others) };
    cache.ensure(&problem.graph, key)
}

/// Searches `problem` within `options`.
pub fn search(problem: &Problem, options: &ExactOptions, cache: &mut DistanceCache) -> Result<Outcome, SolveError> {
    goal_tables(problem, cache)?;
    let n_robots = problem.robots.len();
    let active: Vec<usize> = (0..n_robots).filter(|&r| !problem.robots[r].frozen).collect();
    let ids: Vec<_> = active.iter().map(|&r| optimistic_table(problem, r, cache)).collect();
    // The key: positions in mixed radix (robot `active[0]` least significant), times the
    // last move's tag (mover slot and supporter, see `Tag`).
    let n_nodes = problem.graph.n_nodes as u64;
    let tags = (active.len() as u64 + 1) * (n_robots as u64 + 1);
    let too_large = SolveError::TooLarge { limit: options.max_states };
    let positions_space = n_nodes.checked_pow(active.len() as u32).ok_or(too_large.clone())?;
    positions_space.checked_mul(tags).ok_or(too_large)?;
    let search = Serial {
        problem,
        powers: (0..active.len()).map(|a| n_nodes.pow(a as u32)).collect(),
        tags_stride: positions_space,
        heuristic: ids.iter().map(|&id| cache.get(id)).collect(),
        moves: MoveLists::new(&problem.graph, types_used(problem)),
        active,
    };
    Ok(search.run(options))
}

/// The last move of a serial plan, as the order rule needs it: 0 for none (the start), else
/// `1 + mover_slot + (active robots) * supporter_code`, `supporter_code` 0 for none or
/// `1 + robot`.
type Tag = u64;

struct Serial<'a> {
    problem: &'a Problem,
    /// Indices of the robots that can move.
    active: Vec<usize>,
    powers: Vec<u64>,
    tags_stride: u64,
    heuristic: Vec<&'a DistanceTable>,
    moves: MoveLists,
}

/// One stored state.
struct Entry {
    g: Cost,
    /// Index of the entry it was reached from (itself for the start).
    parent: u32,
    /// The move from the parent: mover slot and option index.
    mover: u16,
    option: u16,
    closed: bool,
}

/// One serial step: `mover` (a robot index) takes `option`, supported by `supporter`.
#[derive(Clone, Copy, Debug)]
struct SerialStep {
    mover: usize,
    option: MoveOption,
    supporter: Option<(usize, Cost)>,
}

impl<'a> Serial<'a> {
    fn options(&self, robot: usize, node: Node) -> &[MoveOption] {
        self.moves.at(self.problem.robots[robot].robot_type, node)
    }

    fn positions_key(&self, positions: &[Node]) -> u64 {
        self.active.iter().zip(&self.powers).map(|(&r, &p)| u64::from(positions[r]) * p).sum()
    }

    fn decode(&self, key: u64, positions: &mut [Node]) -> Tag {
        let n_nodes = self.problem.graph.n_nodes as u64;
        let mut rest = key % self.tags_stride;
        for &r in &self.active {
            positions[r] = (rest % n_nodes) as Node;
            rest /= n_nodes;
        }
        key / self.tags_stride
    }

    fn tag(&self, mover_slot: usize, supporter: Option<usize>) -> Tag {
        let code = supporter.map_or(0, |s| s as u64 + 1);
        1 + mover_slot as u64 + self.active.len() as u64 * code
    }

    /// Whether robot `active[slot]` may move after the move `last`, supported by `supporter`.
    fn canonical(&self, last: Tag, slot: usize, supporter: Option<usize>) -> bool {
        if last == 0 {
            return true;
        }
        let n_active = self.active.len() as u64;
        let last_slot = ((last - 1) % n_active) as usize;
        if slot >= last_slot {
            return true;
        }
        let last_supporter = ((last - 1) / n_active).checked_sub(1).map(|s| s as usize);
        supporter == Some(self.active[last_slot]) || last_supporter == Some(self.active[slot])
    }

    /// The best supporter of `robot` crossing `option` among the others where they stand
    /// (largest saving, then lowest index), with its saving.
    fn best_supporter(&self, robot: usize, option: &MoveOption, positions: &[Node]) -> Option<(usize, Cost)> {
        if !option.risky {
            return None;
        }
        let robots = &self.problem.robots;
        let receiver_type = robots[robot].robot_type;
        let mut best: Option<(usize, Cost)> = None;
        for (other, r) in robots.iter().enumerate() {
            if other == robot {
                continue;
            }
            let saving =
                support_saving(&self.problem.graph, option.edge, receiver_type, r.robot_type, positions[other]);
            if saving > best.map_or(0, |(_, s)| s) {
                best = Some((other, saving));
            }
        }
        best
    }

    fn run(&self, options: &ExactOptions) -> Outcome {
        let robots = &self.problem.robots;
        let mut positions: Vec<Node> = robots.iter().map(|r| r.start).collect();
        let goal_positions = self.positions_key(&robots.iter().map(|r| r.goal).collect::<Vec<_>>());
        let start_h: Cost =
            self.active.iter().zip(&self.heuristic).map(|(&r, t)| t.cost_or_unreachable(positions[r])).sum();
        let start_key = self.positions_key(&positions);
        let mut entries = vec![Entry { g: 0, parent: 0, mover: 0, option: 0, closed: false }];
        let mut index: HashMap<u64, u32, BuildHasherDefault<KeyHasher>> = HashMap::default();
        index.insert(start_key, 0);
        let bound = options.upper_bound.unwrap_or(Cost::MAX);
        if start_h >= bound {
            return Outcome::BoundIsOptimal;
        }
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((start_h, start_h, start_key, 0u32)));
        let mut expanded_f: Cost = 0;
        while let Some(Reverse((f, h, key, at))) = heap.pop() {
            let entry = &mut entries[at as usize];
            if entry.closed || f > entry.g.saturating_add(h) {
                continue;
            }
            entry.closed = true;
            expanded_f = expanded_f.max(f);
            let g = entry.g;
            let last = self.decode(key, &mut positions);
            if key % self.tags_stride == goal_positions {
                return Outcome::Optimal(self.solution(&entries, at));
            }
            if entries.len() >= options.max_states {
                return Outcome::Unfinished { lower_bound: expanded_f.min(bound) };
            }
            let base = key % self.tags_stride;
            for (slot, &robot) in self.active.iter().enumerate() {
                let here = positions[robot];
                let h_here = self.heuristic[slot].cost_or_unreachable(here);
                for (option_idx, option) in self.options(robot, here).iter().enumerate() {
                    let h_there = self.heuristic[slot].cost_or_unreachable(option.to);
                    if h_there >= UNREACHABLE / 2 {
                        continue;
                    }
                    let supporter = self.best_supporter(robot, option, &positions);
                    if !self.canonical(last, slot, supporter.map(|(s, _)| s)) {
                        continue;
                    }
                    let child_g = g + option.cost - supporter.map_or(0, |(_, saving)| saving);
                    let child_h = h - h_here + h_there;
                    if child_g.saturating_add(child_h) >= bound {
                        continue;
                    }
                    let child_positions =
                        base - u64::from(here) * self.powers[slot] + u64::from(option.to) * self.powers[slot];
                    let child_key = child_positions + self.tags_stride * self.tag(slot, supporter.map(|(s, _)| s));
                    let child_at = match index.get(&child_key) {
                        Some(&i) => {
                            let child = &mut entries[i as usize];
                            if child.closed || child.g <= child_g {
                                continue;
                            }
                            child.g = child_g;
                            child.parent = at;
                            child.mover = slot as u16;
                            child.option = option_idx as u16;
                            i
                        }
                        None => {
                            let i = entries.len() as u32;
                            entries.push(Entry {
                                g: child_g,
                                parent: at,
                                mover: slot as u16,
                                option: option_idx as u16,
                                closed: false,
                            });
                            index.insert(child_key, i);
                            i
                        }
                    };
                    heap.push(Reverse((child_g + child_h, child_h, child_key, child_at)));
                }
            }
        }
        Outcome::BoundIsOptimal
    }

    /// The serial steps from the start to entry `at`, played back as a joint plan.
    fn solution(&self, entries: &[Entry], at: u32) -> Solution {
        let mut chain = vec![at];
        while entries[*chain.last().expect("non-empty") as usize].parent != *chain.last().expect("non-empty") {
            chain.push(entries[*chain.last().expect("non-empty") as usize].parent);
        }
        chain.reverse();
        let robots = &self.problem.robots;
        let mut positions: Vec<Node> = robots.iter().map(|r| r.start).collect();
        let mut steps = Vec::with_capacity(chain.len());
        for &i in &chain[1..] {
            let entry = &entries[i as usize];
            let mover = self.active[entry.mover as usize];
            let option = self.options(mover, positions[mover])[entry.option as usize];
            let supporter = self.best_supporter(mover, &option, &positions);
            positions[mover] = option.to;
            steps.push(SerialStep { mover, option, supporter });
        }
        let solution = play_back(self.problem, &steps);
        debug_assert_eq!(solution.total_cost, entries[at as usize].g);
        solution
    }
}

/// Schedules serial steps as a joint plan: each at the first step after its robots' previous
/// moves and supports.
fn play_back(problem: &Problem, steps: &[SerialStep]) -> Solution {
    let n_robots = problem.robots.len();
    // The joint step of each serial step, and per robot the last step it moved or supported in.
    let mut busy: Vec<Option<usize>> = vec![None; n_robots];
    let mut at_step = Vec::with_capacity(steps.len());
    for step in steps {
        let mut t = busy[step.mover].map_or(0, |b| b + 1);
        if let Some((s, _)) = step.supporter {
            t = t.max(busy[s].map_or(0, |b| b + 1));
            busy[s] = Some(t);
        }
        busy[step.mover] = Some(t);
        at_step.push(t);
    }
    let n_steps = at_step.iter().map(|t| t + 1).max().unwrap_or(0);
    let mut edges: Vec<Vec<Option<u32>>> = vec![vec![None; n_steps]; n_robots];
    let mut robot_costs = vec![0 as Cost; n_robots];
    let mut supports = Vec::new();
    for (step, &t) in steps.iter().zip(&at_step) {
        edges[step.mover][t] = Some(step.option.edge);
        robot_costs[step.mover] += step.option.cost - step.supporter.map_or(0, |(_, saving)| saving);
    }
    let paths: Vec<Vec<Node>> = (0..n_robots)
        .map(|r| {
            let mut path = Vec::with_capacity(n_steps + 1);
            path.push(problem.robots[r].start);
            for t in 0..n_steps {
                let here = path[t];
                path.push(edges[r][t].map_or(here, |e| problem.graph.edges[e as usize].other(here)));
            }
            path
        })
        .collect();
    for (step, &t) in steps.iter().zip(&at_step) {
        if let Some((supporter, _)) = step.supporter {
            let support_node = paths[supporter][t];
            supports.push(Support { step: t, receiver: step.mover, supporter, edge: step.option.edge, support_node });
        }
    }
    supports.sort();
    let total_cost = robot_costs.iter().sum();
    Solution { plan: JointPlan { paths, edges, supports }, total_cost, robot_costs }
}
