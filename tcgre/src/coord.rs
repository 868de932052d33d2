//! Single coordinations, shared by CES and RHOC-A*.
//!
//! A coordination is (receiver, supporter, risky edge crossed from `from` to `to`, support node):
//! the receiver walks its shortest path to `from`, crosses while the supporter stands on the
//! support node, then walks its shortest path from `to` to its goal; the supporter walks its
//! shortest path to the support node, waits there for the crossing, then walks to its goal.
//! Waiting is free, so the pair's cost does not depend on who arrives first:
//!
//! `D_r(x_r, from) + c_hat + D_r(to, g_r) + D_s(x_s, node) + D_s(node, g_s)`.
//!
//! **Pruning, exact.** With `G` a robot's cost to its goal, `D_r(x_r, from) >= G_r(x_r) -
//! G_r(from)` and `D_s(x_s, node) + G_s(node) >= G_s(x_s)`, so a coordination costs at least
//! `G_r(x_r) + G_s(x_s) + (c_hat + G_r(to) - G_r(from))`: it can beat both walking alone, from
//! any positions and with any supporter, only if `c_hat + G_r(to) < G_r(from)`. Only those
//! crossings are kept, per receiver, in the order edge index, direction (`u` to `v` first),
//! support node in the edge's order; whatever is left out never wins, and ties among the kept
//! fall as among all of them. So the lists grow with the robots and the crossings that could
//! pay, not with robot pairs times risky edges, and distance tables are computed only toward
//! the nodes the kept crossings use.

use crate::dist::{DistanceCache, DistanceTable, TableId, UNREACHABLE};
use crate::model::{Cost, Node, Problem, Robot};
use std::collections::{BTreeMap, HashMap};
use std::hash::{BuildHasherDefault, Hash, Hasher};

/// One usable coordination for a fixed ordered (receiver, supporter) pair.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Candidate<'a> {
    pub edge: u32,
    pub from: Node,
    pub to: Node,
    pub support_node: Node,
    pub c_hat: Cost,
    /// Receiver's table toward `from`.
    pub receiver_to_from: &'a DistanceTable,
    /// Supporter's table toward the support node; `None` for a frozen supporter, which can only
    /// support from where it stands.
    pub supporter_to_node: Option<&'a DistanceTable>,
}

/// A crossing a receiver may be helped over, before the supporter is known.
#[derive(Clone, Debug)]
struct Crossing {
    edge: u32,
    from: Node,
    to: Node,
    support_node: Node,
    /// Per supporter type: `c_hat + G_r(to)`, or [`UNREACHABLE`] when that type cannot make the
    /// crossing pay.
    receiver_part: Vec<Cost>,
    /// Per supporter type: `c_hat`.
    c_hat: Vec<Cost>,
}

/// The crossings worth considering for every receiver, with the tables they need.
pub(crate) struct Crossings {
    per_robot: Vec<Vec<Crossing>>,
}

impl Crossings {
    /// Finds every robot's crossings from its table toward its goal (`goal`).
    pub fn find(problem: &Problem, cache: &DistanceCache, goal: &[TableId]) -> Crossings {
        let graph = &problem.graph;
        let n_types = graph.n_types;
        let mut supporter_types = vec![false; n_types];
        for robot in problem.robots.iter().filter(|r| !r.frozen) {
            supporter_types[robot.robot_type] = true;
        }
        let mut per_robot = Vec::with_capacity(problem.robots.len());
        for (robot_idx, robot) in problem.robots.iter().enumerate() {
            let mut list = Vec::new();
            if !robot.frozen {
                let to_goal = cache.get(goal[robot_idx]);
                for (edge_idx, edge) in graph.edges.iter().enumerate() {
                    if !edge.is_risky() || edge.u == edge.v {
                        continue;
                    }
                    let alone = edge.cost[robot.robot_type];
                    for (from, to) in [(edge.u, edge.v), (edge.v, edge.u)] {
                        let (before, after) = (to_goal.cost_or_unreachable(from), to_goal.cost_or_unreachable(to));
                        let mut receiver_part = vec![UNREACHABLE; n_types];
                        let mut c_hats = vec![UNREACHABLE; n_types];
                        for supporter_type in 0..n_types {
                            let Some(c_hat) = edge.supported_cost(n_types, robot.robot_type, supporter_type) else {
                                continue;
                            };
                            c_hats[supporter_type] = c_hat;
                            let part = c_hat.saturating_add(after);
                            if c_hat < alone && part < before {
                                receiver_part[supporter_type] = part;
                            }
                        }
                        if receiver_part.iter().all(|&p| p == UNREACHABLE) {
                            continue;
                        }
                        for &support_node in &edge.support {
                            list.push(Crossing {
                                edge: edge_idx as u32,
                                from,
                                to,
                                support_node,
                                receiver_part: receiver_part.clone(),
                                c_hat: c_hats.clone(),
                            });
                        }
                    }
                }
            }
            per_robot.push(list);
        }
        Crossings { per_robot }
    }

    /// The tables [`PairCandidates`] needs for these crossings: per receiver toward `from` with
    /// its own type, and toward the support node with each supporter type present (frozen robots
    /// support only from where they stand and need none). Sorted, without repeats.
    pub fn tables(&self, problem: &Problem) -> Vec<(usize, Node)> {
        let graph = &problem.graph;
        let mut supporter_types = vec![false; graph.n_types];
        for robot in problem.robots.iter().filter(|r| !r.frozen) {
            supporter_types[robot.robot_type] = true;
        }
        let mut tables = std::collections::BTreeSet::new();
        for (robot_idx, list) in self.per_robot.iter().enumerate() {
            let robot_type = problem.robots[robot_idx].robot_type;
            for crossing in list {
                tables.insert((robot_type, crossing.from));
                for (supporter_type, _) in supporter_types.iter().enumerate().filter(|(_, &present)| present) {
                    if crossing.receiver_part[supporter_type] != UNREACHABLE
                        && (crossing.support_node as usize) < graph.n_nodes
                    {
                        tables.insert((supporter_type, crossing.support_node));
                    }
                }
            }
        }
        tables.into_iter().collect()
    }

    /// The crossings of `robot` that can pay with a supporter of `supporter_type`, in order, with
    /// `c_hat + G_r(to)` and `c_hat`.
    pub fn of(&self, robot: usize, supporter_type: usize) -> impl Iterator<Item = LocalCrossing> + '_ {
        self.per_robot[robot].iter().filter_map(move |c| {
            let part = c.receiver_part[supporter_type];
            (part != UNREACHABLE).then_some(LocalCrossing {
                edge: c.edge,
                from: c.from,
                to: c.to,
                support_node: c.support_node,
                receiver_part: part,
                c_hat: c.c_hat[supporter_type],
            })
        })
    }
}

/// One crossing for a given supporter type ([`Crossings::of`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct LocalCrossing {
    pub edge: u32,
    pub from: Node,
    pub to: Node,
    pub support_node: Node,
    /// `c_hat + G_r(to)`.
    pub receiver_part: Cost,
    pub c_hat: Cost,
}

/// A kept crossing with its tables resolved.
#[derive(Clone, Debug)]
struct Entry<'a> {
    crossing: Crossing,
    receiver_to_from: &'a DistanceTable,
    /// Per supporter type, toward the support node (present where the type may help).
    supporter_to_node: Vec<Option<&'a DistanceTable>>,
}

/// Per robot and supporter type, the crossings that can pay from given positions, with the
/// receiver's part of their value ([`PairCandidates::views`]).
pub(crate) struct Views<'c, 'a> {
    lists: Vec<Vec<Vec<(Cost, &'c Entry<'a>)>>>,
}

/// What a pair's value and a pair search depend on besides the graph (and, for a search, its
/// options): the robot's type, goal and whether it is frozen. Robots are told apart by nothing
/// else: two robots with equal keys at the same nodes are interchangeable.
pub(crate) fn robot_key(robot: &Robot) -> u64 {
    (u64::from(robot.goal) << 32) | ((robot.robot_type as u64) << 1) | u64::from(robot.frozen)
}

/// Two robots' keys ([`robot_key`]) and their nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PairKey([u64; 3]);

impl PairKey {
    pub fn new(key_a: u64, key_b: u64, at_a: Node, at_b: Node) -> PairKey {
        PairKey([key_a, key_b, (u64::from(at_a) << 32) | u64::from(at_b)])
    }

    /// The same key for `(a, b)` and `(b, a)`, for what is symmetric in the pair.
    pub fn unordered(key_a: u64, key_b: u64, at_a: Node, at_b: Node) -> PairKey {
        if (key_a, at_a) <= (key_b, at_b) {
            PairKey::new(key_a, key_b, at_a, at_b)
        } else {
            PairKey::new(key_b, key_a, at_b, at_a)
        }
    }
}

impl Hash for PairKey {
    fn hash<H: Hasher>(&self, state: &mut H) {
        for word in self.0 {
            state.write_u64(word);
        }
    }
}

/// A multiply-rotate hasher for [`PairKey`]s (maps using it are only probed, never iterated).
#[derive(Default)]
pub(crate) struct MixHasher(u64);

impl Hasher for MixHasher {
    fn finish(&self) -> u64 {
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.write_u64(u64::from(byte));
        }
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (self.0.rotate_left(23) ^ value).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// Entries a [`PairMemo`] map holds before it starts over (about 40 bytes each).
const MEMO_CAPACITY: usize = 1 << 20;

/// Pair values and pair-search outcomes kept across the solves that share a
/// [`DistanceCache`] (Alg. 2 solves every sub-goal combination of a group on one graph, and most
/// pairs keep their goals from one combination to the next). Every entry is a pure function of
/// the graph and its key, so a hit returns exactly what computing again would; the cache drops
/// the memo with its tables when it is bound to another graph, and a map that reaches
/// `MEMO_CAPACITY` entries starts over (which changes only the time taken).
#[derive(Clone, Debug, Default)]
pub(crate) struct PairMemo {
    /// [`PairCandidates::pair_value`], keyed [`PairKey::unordered`].
    values: HashMap<PairKey, Cost, BuildHasherDefault<MixHasher>>,
    /// A pair search's first joint step (choices as the search numbers them), keyed in the
    /// search's robot order, for the options in `search_options`.
    searches: HashMap<PairKey, Option<(u32, u32)>, BuildHasherDefault<MixHasher>>,
    search_options: (usize, usize),
}

impl PairMemo {
    pub fn value(&self, key: &PairKey) -> Option<Cost> {
        self.values.get(key).copied()
    }

    pub fn set_value(&mut self, key: PairKey, value: Cost) {
        if self.values.len() >= MEMO_CAPACITY {
            self.values.clear();
        }
        self.values.insert(key, value);
    }

    /// The outcome of a search with these options (horizon, expansion budget).
    pub fn search(&self, key: &PairKey, options: (usize, usize)) -> Option<Option<(u32, u32)>> {
        if self.search_options != options {
            return None;
        }
        self.searches.get(key).copied()
    }

    /// Keeps a search's outcome; outcomes of searches with other options are dropped.
    pub fn set_search(&mut self, key: PairKey, options: (usize, usize), first: Option<(u32, u32)>) {
        if self.search_options != options || self.searches.len() >= MEMO_CAPACITY {
            self.searches.clear();
            self.search_options = options;
        }
        self.searches.insert(key, first);
    }

    pub fn clear(&mut self) {
        *self = PairMemo::default();
    }

    /// Entries held.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.values.len() + self.searches.len()
    }
}

/// Usable coordinations for every ordered robot pair, evaluated from the receivers' crossings.
pub(crate) struct PairCandidates<'a> {
    problem: &'a Problem,
    entries: Vec<Vec<Entry<'a>>>,
    goal: Vec<&'a DistanceTable>,
}

impl<'a> PairCandidates<'a> {
    /// `crossings` comes from [`Crossings::find`] on this problem and cache, `goal` holds each
    /// robot's table toward its goal.
    pub fn new(
        problem: &'a Problem,
        cache: &'a DistanceCache,
        crossings: Crossings,
        goal: Vec<&'a DistanceTable>,
    ) -> PairCandidates<'a> {
        let graph = &problem.graph;
        let mut lookups: BTreeMap<(usize, Node), Option<&'a DistanceTable>> = BTreeMap::new();
        let mut table = |robot_type: usize, node: Node| -> Option<&'a DistanceTable> {
            *lookups.entry((robot_type, node)).or_insert_with(|| cache.find_alone(robot_type, node))
        };
        let entries = crossings
            .per_robot
            .into_iter()
            .enumerate()
            .map(|(robot_idx, list)| {
                let robot_type = problem.robots[robot_idx].robot_type;
                list.into_iter()
                    .filter_map(|crossing| {
                        let receiver_to_from = table(robot_type, crossing.from)?;
                        let supporter_to_node = (0..graph.n_types)
                            .map(|t| {
                                if crossing.receiver_part[t] == UNREACHABLE {
                                    None
                                } else {
                                    table(t, crossing.support_node)
                                }
                            })
                            .collect();
                        Some(Entry { crossing, receiver_to_from, supporter_to_node })
                    })
                    .collect()
            })
            .collect();
        PairCandidates { problem, entries, goal }
    }

    /// The robot's table toward its goal.
    pub fn goal(&self, robot: usize) -> &'a DistanceTable {
        self.goal[robot]
    }

    /// The cheapest coordination with `receiver` helped by `supporter` from the given
    /// positions, with its value (first in candidate order on ties). Only coordinations that can
    /// beat both walking alone are considered (see the module docs).
    pub fn best_directed(
        &self,
        receiver: usize,
        supporter: usize,
        receiver_at: Node,
        supporter_at: Node,
    ) -> Option<(Cost, Candidate<'a>)> {
        if receiver == supporter {
            return None;
        }
        let supporter_type = self.problem.robots[supporter].robot_type;
        let entries = self.entries[receiver].iter().filter_map(|entry| {
            let part = entry.crossing.receiver_part[supporter_type];
            (part != UNREACHABLE)
                .then(|| (entry.receiver_to_from.cost_or_unreachable(receiver_at).saturating_add(part), entry))
        });
        self.best_of(entries, supporter, supporter_at)
    }

    /// The best of a receiver's crossings (receiver's part of the value first) for `supporter`.
    fn best_of<'e>(
        &self,
        entries: impl Iterator<Item = (Cost, &'e Entry<'a>)>,
        supporter: usize,
        supporter_at: Node,
    ) -> Option<(Cost, Candidate<'a>)>
    where
        'a: 'e,
    {
        let helper = &self.problem.robots[supporter];
        let supporter_type = helper.robot_type;
        let mut best: Option<(Cost, &Entry<'a>)> = None;
        for (receiver_part, entry) in entries {
            let crossing = &entry.crossing;
            let supporter_part = if helper.frozen {
                if crossing.support_node != helper.goal {
                    continue;
                }
                0
            } else {
                let Some(table) = entry.supporter_to_node[supporter_type] else { continue };
                table
                    .cost_or_unreachable(supporter_at)
                    .saturating_add(self.goal[supporter].cost_or_unreachable(crossing.support_node))
            };
            let value = receiver_part.saturating_add(supporter_part);
            if value < UNREACHABLE && best.is_none_or(|(b, _)| value < b) {
                best = Some((value, entry));
            }
        }
        best.map(|(value, entry)| {
            let crossing = &entry.crossing;
            let supporter_to_node = if helper.frozen { None } else { entry.supporter_to_node[supporter_type] };
            (
                value,
                Candidate {
                    edge: crossing.edge,
                    from: crossing.from,
                    to: crossing.to,
                    support_node: crossing.support_node,
                    c_hat: crossing.c_hat[supporter_type],
                    receiver_to_from: entry.receiver_to_from,
                    supporter_to_node,
                },
            )
        })
    }

    /// Every robot's crossings that can still pay from `positions`, per supporter type: a
    /// crossing whose receiver's part alone (`D_r(x_r, from) + c_hat + G_r(to)`) is not below the
    /// receiver's cost walking alone cannot beat walking alone with any supporter, since the
    /// supporter's detour is never negative. [`PairCandidates::best_pair_in`] over these views
    /// equals [`PairCandidates::best_pair`] and costs only what can pay.
    pub fn views(&self, positions: &[Node]) -> Views<'_, 'a> {
        self.views_for(positions, |_| true)
    }

    /// [`PairCandidates::views`] for the robots `wanted` says; the others' views are empty (and
    /// must not be used).
    pub fn views_for(&self, positions: &[Node], wanted: impl Fn(usize) -> bool) -> Views<'_, 'a> {
        let n_types = self.problem.graph.n_types;
        let lists = self
            .entries
            .iter()
            .enumerate()
            .map(|(robot, entries)| {
                if !wanted(robot) {
                    return Vec::new();
                }
                let at = positions[robot];
                let alone = self.goal[robot].cost_or_unreachable(at);
                (0..n_types)
                    .map(|supporter_type| {
                        entries
                            .iter()
                            .filter_map(|entry| {
                                let part = entry.crossing.receiver_part[supporter_type];
                                if part == UNREACHABLE {
                                    return None;
                                }
                                let receiver_part = entry.receiver_to_from.cost_or_unreachable(at).saturating_add(part);
                                (receiver_part < alone).then_some((receiver_part, entry))
                            })
                            .collect()
                    })
                    .collect()
            })
            .collect();
        Views { lists }
    }

    /// [`PairCandidates::best_pair`] with the receivers' parts taken from `views` (made for the
    /// same positions).
    pub fn best_pair_in(
        &self,
        views: &Views<'_, 'a>,
        a: usize,
        b: usize,
        a_at: Node,
        b_at: Node,
    ) -> (Cost, Option<(usize, Candidate<'a>)>) {
        let alone = self.goal[a].cost_or_unreachable(a_at).saturating_add(self.goal[b].cost_or_unreachable(b_at));
        let mut best = (alone, None);
        for (receiver, supporter, supporter_at) in [(a, b, b_at), (b, a, a_at)] {
            let view = &views.lists[receiver][self.problem.robots[supporter].robot_type];
            if view.is_empty() {
                continue;
            }
            if let Some((value, candidate)) = self.best_of(view.iter().copied(), supporter, supporter_at) {
                if value < best.0 {
                    best = (value, Some((receiver, candidate)));
                }
            }
        }
        best
    }

    /// The pair's cheapest remaining cost with at most one coordination between them:
    /// `(value, Some((receiver, candidate)))`, or `(alone, None)` when no coordination beats both
    /// walking alone. Ties: alone, then `a` receiving, then `b` receiving.
    pub fn best_pair(&self, a: usize, b: usize, a_at: Node, b_at: Node) -> (Cost, Option<(usize, Candidate<'a>)>) {
        let alone = self.goal[a].cost_or_unreachable(a_at).saturating_add(self.goal[b].cost_or_unreachable(b_at));
        let mut best = (alone, None);
        if let Some((value, candidate)) = self.best_directed(a, b, a_at, b_at) {
            if value < best.0 {
                best = (value, Some((a, candidate)));
            }
        }
        if let Some((value, candidate)) = self.best_directed(b, a, b_at, a_at) {
            if value < best.0 {
                best = (value, Some((b, candidate)));
            }
        }
        best
    }

    /// Just the value of [`PairCandidates::best_pair`].
    #[inline]
    pub fn pair_value(&self, a: usize, b: usize, a_at: Node, b_at: Node) -> Cost {
        self.best_pair(a, b, a_at, b_at).0
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::common::goal_tables;
    use crate::dist::{TableKey, Weights};
    use crate::model::{Edge, Graph, Robot};
    use proptest::prelude::*;

    /// A random connected graph with risky edges (support nodes anywhere, some unusable
    /// `c_hat`), several types, and robots of which some may be frozen at their goals.
    pub(crate) fn instance(seed: u64) -> Problem {
        let mut state = seed;
        let mut next = move |bound: u64| {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) % bound
        };
        let n_nodes = 4 + next(9) as usize;
        let n_types = 1 + next(3) as usize;
        let mut pairs: Vec<(Node, Node)> = (1..n_nodes as u64).map(|v| (next(v) as Node, v as Node)).collect();
        for u in 0..n_nodes as Node {
            for v in u + 1..n_nodes as Node {
                if next(100) < 30 {
                    pairs.push((u, v));
                }
            }
        }
        let edges = pairs
            .into_iter()
            .map(|(u, v)| {
                let cost: Vec<Cost> = (0..n_types).map(|_| 1 + next(20) as Cost).collect();
                let risky = next(100) < 45;
                let support: Vec<Node> =
                    if risky { (0..1 + next(2)).map(|_| next(n_nodes as u64) as Node).collect() } else { vec![] };
                let c_hat = if risky {
                    (0..n_types * n_types).map(|slot| next(cost[slot / n_types] as u64 + 3) as Cost).collect()
                } else {
                    vec![]
                };
                Edge { u, v, cost, support, c_hat }
            })
            .collect();
        let robots = (0..2 + next(3) as usize)
            .map(|_| {
                let goal = next(n_nodes as u64) as Node;
                let frozen = next(100) < 20;
                let start = if frozen { goal } else { next(n_nodes as u64) as Node };
                Robot { robot_type: next(n_types as u64) as usize, start, goal, frozen }
            })
            .collect();
        Problem { graph: Graph::new(n_nodes, n_types, edges), robots }
    }

    /// A crossing: (receiver, edge, from, to, support node).
    type Crossing = (usize, u32, Node, Node, Node);

    /// Every coordination, none left out: the value and the crossing of the best one.
    fn brute_force(problem: &Problem, a: usize, b: usize, at: (Node, Node)) -> (Cost, Option<Crossing>) {
        let graph = &problem.graph;
        let table = |t: usize, target: Node| {
            DistanceTable::compute(graph, TableKey { robot_type: t, target, weights: Weights::Alone })
        };
        let robots = &problem.robots;
        let goal = |r: usize| table(robots[r].robot_type, robots[r].goal);
        let alone = goal(a).cost_or_unreachable(at.0).saturating_add(goal(b).cost_or_unreachable(at.1));
        let mut best = (alone, None);
        for (receiver, supporter, r_at, s_at) in [(a, b, at.0, at.1), (b, a, at.1, at.0)] {
            let (rr, ss) = (&robots[receiver], &robots[supporter]);
            if rr.frozen {
                continue;
            }
            let mut directed: Option<(Cost, Crossing)> = None;
            for (edge_idx, edge) in graph.edges.iter().enumerate() {
                if !edge.is_risky() || edge.u == edge.v {
                    continue;
                }
                let c_hat = edge.supported_cost(graph.n_types, rr.robot_type, ss.robot_type).unwrap();
                if c_hat >= edge.cost[rr.robot_type] {
                    continue;
                }
                for (from, to) in [(edge.u, edge.v), (edge.v, edge.u)] {
                    for &node in &edge.support {
                        let supporter_part = if ss.frozen {
                            if node != ss.goal {
                                continue;
                            }
                            0
                        } else {
                            table(ss.robot_type, node)
                                .cost_or_unreachable(s_at)
                                .saturating_add(goal(supporter).cost_or_unreachable(node))
                        };
                        let value = table(rr.robot_type, from)
                            .cost_or_unreachable(r_at)
                            .saturating_add(c_hat)
                            .saturating_add(goal(receiver).cost_or_unreachable(to))
                            .saturating_add(supporter_part);
                        if value < UNREACHABLE && directed.is_none_or(|(v, _)| value < v) {
                            directed = Some((value, (receiver, edge_idx as u32, from, to, node)));
                        }
                    }
                }
            }
            if let Some((value, how)) = directed {
                if value < best.0 {
                    best = (value, Some(how));
                }
            }
        }
        best
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 100, .. ProptestConfig::default() })]

        #[test]
        fn pruned_candidates_choose_exactly_what_all_candidates_choose(seed in any::<u64>()) {
            let problem = instance(seed);
            let mut cache = DistanceCache::new();
            let Ok(goal_ids) = goal_tables(&problem, &mut cache) else { return Ok(()) };
            let crossings = Crossings::find(&problem, &cache, &goal_ids);
            for (t, node) in crossings.tables(&problem) {
                cache.ensure_alone(&problem.graph, t, node);
            }
            let cache = &cache;
            let goal = goal_ids.iter().map(|&id| cache.get(id)).collect();
            let candidates = PairCandidates::new(&problem, cache, crossings, goal);
            let n_nodes = problem.graph.n_nodes as Node;
            let robots = &problem.robots;
            for a in 0..robots.len() {
                for b in a + 1..robots.len() {
                    for pa in 0..n_nodes {
                        for pb in 0..n_nodes {
                            if (robots[a].frozen && pa != robots[a].goal) || (robots[b].frozen && pb != robots[b].goal) {
                                continue;
                            }
                            // Positions a robot cannot reach its goal from are never visited.
                            let reach = |r: usize, p: Node| candidates.goal(r).cost(p).is_some();
                            if !reach(a, pa) || !reach(b, pb) {
                                continue;
                            }
                            let (value, how) = candidates.best_pair(a, b, pa, pb);
                            let how = how.map(|(r, c)| (r, c.edge, c.from, c.to, c.support_node));
                            let expected = brute_force(&problem, a, b, (pa, pb));
                            prop_assert_eq!((value, how), expected);
                            let mut positions: Vec<Node> = robots.iter().map(|r| r.start).collect();
                            positions[a] = pa;
                            positions[b] = pb;
                            let views = candidates.views(&positions);
                            let (value, how) = candidates.best_pair_in(&views, a, b, pa, pb);
                            let how = how.map(|(r, c)| (r, c.edge, c.from, c.to, c.support_node));
                            prop_assert_eq!((value, how), expected);
                        }
                    }
                }
            }
        }
    }
}
