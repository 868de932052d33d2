//! Single coordinations, shared by CES and RHOC-A*.
//!
//! (About 1050 lines on purpose: the crossings, the reaches, the pairing and the pair values
//! are one exactness argument over shared private types, and each bound below is used by the
//! next; the tests are in `coord/tests.rs`.)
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
//! the nodes the kept crossings use (CES, [`PairCandidates`]).
//!
//! **Reaches, for RHOC-A*.** A coordination costs `alone + d_r + d_s - gain`, with the
//! receiver's and the supporter's detours `d_r, d_s >= 0` and the crossing's gain at most the
//! graph's largest support saving ([`slack`]), so it beats walking alone only if the crossing's
//! `from` and its support node lie within that slack of the two robots' shortest paths home.
//! [`Pairing`] reads the distances from each robot's [`Reach`] (an [`Ellipse`]: an A* from
//! where it stands, guided by its goal table, that stops at the slack; a few percent of a
//! road-like map) instead of tables toward every crossing's ends, and indexes supporters by
//! the nodes they can stand on, so a receding step's pairing costs what can pay, not robot
//! pairs times crossings ([`Pairing::paying_pairs`]). Values and ties are those of the
//! tables (property tests compare them with [`PairCandidates`] and with a brute force).
//!
//! **Shared across solves.** A robot's crossings depend on its type and goal only, its reach
//! on its type, goal and node, a pair's value and search on both robots' and their nodes:
//! [`CoordMemo`], kept in the [`DistanceCache`], holds them for every later solve on the graph
//! (Alg. 2's combinations of sub-goals, most of whose robots keep their goals).

use crate::common::MoveLists;
use crate::dist::{DistanceCache, DistanceTable, Ellipse, TableId, UNREACHABLE};
use crate::model::{Cost, Node, Problem, Robot};
use std::collections::{BTreeMap, HashMap};
use std::hash::{BuildHasherDefault, Hash, Hasher};
use std::sync::Arc;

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
    per_robot: Vec<Arc<RobotCrossings>>,
}

/// A crossing's edge, direction and support node.
#[derive(Clone, Copy, Debug)]
struct Head {
    edge: u32,
    from: Node,
    to: Node,
    support_node: Node,
}

/// One robot's crossings: a function of its type and goal (and the graph) only.
#[derive(Debug, Default)]
pub(crate) struct RobotCrossings {
    list: Vec<Head>,
    /// Per crossing, `receiver_part` then `c_hat` of [`Crossing`], `n_types` each.
    parts: Vec<Cost>,
    n_types: usize,
    /// `(from, index in list)`, sorted.
    by_from: Vec<(Node, u32)>,
    /// Bit sets over the nodes: the crossings' `from` nodes, and per supporter type the support
    /// nodes of the crossings that can pay with that type ([`Crossings::table_count`]).
    from_nodes: Vec<u64>,
    support_nodes: Vec<Vec<u64>>,
}

impl RobotCrossings {
    /// The crossings of a robot of `robot_type` whose table toward its goal is `to_goal`.
    fn find(problem: &Problem, robot_type: usize, to_goal: &DistanceTable) -> RobotCrossings {
        let graph = &problem.graph;
        let n_types = graph.n_types;
        let mut list = Vec::new();
        let mut parts = Vec::new();
        for (edge_idx, edge) in graph.edges.iter().enumerate() {
            if !edge.is_risky() || edge.u == edge.v {
                continue;
            }
            let alone = edge.cost[robot_type];
            for (from, to) in [(edge.u, edge.v), (edge.v, edge.u)] {
                let (before, after) = (to_goal.cost_or_unreachable(from), to_goal.cost_or_unreachable(to));
                let mut receiver_part = vec![UNREACHABLE; n_types];
                let mut c_hats = vec![UNREACHABLE; n_types];
                for supporter_type in 0..n_types {
                    let Some(c_hat) = edge.supported_cost(n_types, robot_type, supporter_type) else {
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
                    list.push(Head { edge: edge_idx as u32, from, to, support_node });
                    parts.extend_from_slice(&receiver_part);
                    parts.extend_from_slice(&c_hats);
                }
            }
        }
        let mut by_from: Vec<(Node, u32)> = list.iter().enumerate().map(|(i, c)| (c.from, i as u32)).collect();
        by_from.sort_unstable();
        let words = graph.n_nodes.div_ceil(64);
        let mut from_nodes = vec![0u64; words];
        let mut support_nodes = vec![vec![0u64; words]; n_types];
        for (i, crossing) in list.iter().enumerate() {
            from_nodes[crossing.from as usize / 64] |= 1 << (crossing.from % 64);
            if (crossing.support_node as usize) < graph.n_nodes {
                for (t, nodes) in support_nodes.iter_mut().enumerate() {
                    if parts[i * 2 * n_types + t] != UNREACHABLE {
                        nodes[crossing.support_node as usize / 64] |= 1 << (crossing.support_node % 64);
                    }
                }
            }
        }
        RobotCrossings { list, parts, n_types, by_from, from_nodes, support_nodes }
    }

    /// Crossing `i`'s `c_hat + G_r(to)` per supporter type ([`UNREACHABLE`]: cannot pay).
    #[inline]
    fn receiver_parts(&self, i: usize) -> &[Cost] {
        &self.parts[i * 2 * self.n_types..(i * 2 + 1) * self.n_types]
    }

    /// Crossing `i`'s `c_hat` per supporter type.
    #[inline]
    fn c_hats(&self, i: usize) -> &[Cost] {
        &self.parts[(i * 2 + 1) * self.n_types..(i * 2 + 2) * self.n_types]
    }

    /// Crossing `i` with its parts.
    fn crossing(&self, i: usize) -> Crossing {
        let head = self.list[i];
        Crossing {
            edge: head.edge,
            from: head.from,
            to: head.to,
            support_node: head.support_node,
            receiver_part: self.receiver_parts(i).to_vec(),
            c_hat: self.c_hats(i).to_vec(),
        }
    }
}

impl Crossings {
    /// Finds every robot's crossings from its table toward its goal (`goal`).
    pub fn find(problem: &Problem, cache: &DistanceCache, goal: &[TableId]) -> Crossings {
        Crossings::find_shared(problem, cache, goal, &mut CoordMemo::default())
    }

    /// [`Crossings::find`], each robot's list taken from `memo` when a solve on this graph
    /// already found it for the same type and goal.
    pub fn find_shared(problem: &Problem, cache: &DistanceCache, goal: &[TableId], memo: &mut CoordMemo) -> Crossings {
        let per_robot = problem
            .robots
            .iter()
            .enumerate()
            .map(|(robot_idx, robot)| {
                if robot.frozen {
                    return Arc::default();
                }
                let key = MemoKey([robot_key(&Robot { frozen: false, ..robot.clone() }), 0]);
                memo.crossings
                    .entry(key)
                    .or_insert_with(|| {
                        Arc::new(RobotCrossings::find(problem, robot.robot_type, cache.get(goal[robot_idx])))
                    })
                    .clone()
            })
            .collect();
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
        for (robot_idx, crossings) in self.per_robot.iter().enumerate() {
            let robot_type = problem.robots[robot_idx].robot_type;
            for (i, crossing) in crossings.list.iter().enumerate() {
                tables.insert((robot_type, crossing.from));
                for (supporter_type, _) in supporter_types.iter().enumerate().filter(|(_, &present)| present) {
                    if crossings.receiver_parts(i)[supporter_type] != UNREACHABLE
                        && (crossing.support_node as usize) < graph.n_nodes
                    {
                        tables.insert((supporter_type, crossing.support_node));
                    }
                }
            }
        }
        tables.into_iter().collect()
    }

    /// How many tables [`Crossings::tables`] lists.
    pub fn table_count(&self, problem: &Problem) -> usize {
        let graph = &problem.graph;
        let words = graph.n_nodes.div_ceil(64);
        let mut supporter_types = vec![false; graph.n_types];
        for robot in problem.robots.iter().filter(|r| !r.frozen) {
            supporter_types[robot.robot_type] = true;
        }
        let mut listed = vec![vec![0u64; words]; graph.n_types];
        for (robot_idx, crossings) in self.per_robot.iter().enumerate() {
            if crossings.list.is_empty() {
                continue;
            }
            let own = &mut listed[problem.robots[robot_idx].robot_type];
            for (word, bits) in own.iter_mut().zip(&crossings.from_nodes) {
                *word |= bits;
            }
            for (t, nodes) in crossings.support_nodes.iter().enumerate() {
                if supporter_types[t] {
                    for (word, bits) in listed[t].iter_mut().zip(nodes) {
                        *word |= bits;
                    }
                }
            }
        }
        listed.iter().flatten().map(|word| word.count_ones() as usize).sum()
    }
}

/// One crossing for a given supporter type ([`Pairing::crossing`]).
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

/// The words of a memo key, hashed one by one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct MemoKey<const N: usize>(pub [u64; N]);

impl<const N: usize> Hash for MemoKey<N> {
    fn hash<H: Hasher>(&self, state: &mut H) {
        for word in self.0 {
            state.write_u64(word);
        }
    }
}

/// Two robots' keys ([`robot_key`]) and their nodes.
pub(crate) type PairKey = MemoKey<3>;

impl MemoKey<3> {
    pub fn new(key_a: u64, key_b: u64, at_a: Node, at_b: Node) -> PairKey {
        MemoKey([key_a, key_b, (u64::from(at_a) << 32) | u64::from(at_b)])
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

/// A multiply-rotate hasher for [`MemoKey`]s (maps using it are only probed, never iterated).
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

    fn write_u32(&mut self, value: u32) {
        self.write_u64(u64::from(value));
    }
}

type MemoMap<K, V> = HashMap<K, V, BuildHasherDefault<MixHasher>>;

/// Entries a map of [`CoordMemo`] holds before it starts over (values and searches: about 40
/// bytes each).
const MEMO_CAPACITY: usize = 1 << 18;

/// Nodes and crossings the reaches of a [`CoordMemo`] hold before they start over (about 16
/// bytes each).
const REACH_CAPACITY: usize = 1 << 21;

/// What solves on one graph share ([`DistanceCache`] keeps it with its tables): RHOC-A*'s pair
/// values and pair-search outcomes, every robot's crossings by type and goal, and every robot's
/// [`Reach`] by type, goal and node. Alg. 2 solves every sub-goal combination of a group on one
/// graph, and most robots keep their goals from one combination to the next. Every entry is a
/// pure function of the graph and its key, so a hit returns exactly what computing again would;
/// the cache drops the memo with its tables when it is bound to another graph, and a map that
/// reaches `MEMO_CAPACITY` starts over (which changes only the time taken).
#[derive(Clone, Debug, Default)]
pub(crate) struct CoordMemo {
    /// The value of a pair (`Pairing::pair_value`), keyed [`PairKey::unordered`].
    values: MemoMap<PairKey, Cost>,
    /// A pair search's first joint step (choices as the search numbers them), keyed in the
    /// search's robot order, for the options in `search_options`.
    searches: MemoMap<PairKey, Option<(u32, u32)>>,
    search_options: (usize, usize),
    /// By `[robot_key of an unfrozen robot, 0]`.
    crossings: MemoMap<MemoKey<2>, Arc<RobotCrossings>>,
    /// Index into `reach_list` by `[robot_key of an unfrozen robot, node]`.
    reaches: MemoMap<MemoKey<2>, u32>,
    reach_list: Vec<Reach>,
    reach_nodes: usize,
    /// [`Pairing::first_hop`] by `[reach index, toward]`.
    hops: MemoMap<MemoKey<2>, Option<(Node, u32)>>,
    /// Every type's moves on the graph.
    moves: Option<Arc<MoveLists>>,
    /// The graph's support nodes, as a bit set.
    support_nodes: Option<Arc<Vec<u64>>>,
    /// Buffers of [`Pairing::paying_pairs`], kept to save their allocation.
    scratch: PairingScratch,
}

#[derive(Clone, Debug, Default)]
struct PairingScratch {
    /// Per node, `(generation, bucket)`: the node's bucket in the call of that generation.
    bucket_of: Vec<(u32, u32)>,
    generation: u32,
    /// Per bucket, where its supporters start in `standing` (one more at the end).
    start: Vec<u32>,
    fill: Vec<u32>,
    standing: Vec<(u32, Cost)>,
    best: Vec<Option<(Cost, u32)>>,
    directed: Vec<(usize, usize, Cost, u32)>,
}

impl CoordMemo {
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

    /// Called before a solve starts (reaches are referred to by index during one): starts the
    /// crossings and reaches over if they have grown past their capacity.
    pub fn begin_solve(&mut self) {
        if self.reach_nodes + self.hops.len() >= REACH_CAPACITY {
            self.reaches.clear();
            self.reach_list.clear();
            self.reach_nodes = 0;
            self.hops.clear();
        }
        if self.crossings.len() >= MEMO_CAPACITY / 64 {
            self.crossings.clear();
        }
    }

    /// Every type's moves on `graph` (the graph this memo is kept for).
    pub fn moves(&mut self, graph: &crate::model::Graph) -> Arc<MoveLists> {
        self.moves.get_or_insert_with(|| Arc::new(MoveLists::new(graph, u64::MAX))).clone()
    }

    /// The support nodes of `graph`'s risky edges (the graph this memo is kept for), a bit set.
    fn support_nodes(&mut self, graph: &crate::model::Graph) -> Arc<Vec<u64>> {
        self.support_nodes
            .get_or_insert_with(|| {
                let mut bits = vec![0u64; graph.n_nodes.div_ceil(64)];
                for &node in graph.edges.iter().flat_map(|e| &e.support) {
                    if (node as usize) < graph.n_nodes {
                        bits[node as usize / 64] |= 1 << (node % 64);
                    }
                }
                Arc::new(bits)
            })
            .clone()
    }

    pub fn clear(&mut self) {
        *self = CoordMemo::default();
    }
}

/// What a robot standing on a node can use of coordination: the nodes it can pass on its way
/// home at a detour below the graph's [`slack`] ([`Ellipse`]), and its crossings whose `from` is
/// among them, with `D(node, from)`, in list order. A crossing outside cannot beat walking
/// alone from this node, with any supporter; a support node outside the supporter's ellipse
/// cannot either (see [`Pairing`]).
#[derive(Clone, Debug)]
pub(crate) struct Reach {
    ellipse: Ellipse,
    /// `(index in the robot's crossing list, D(node, from))`.
    crossings: Vec<(u32, Cost)>,
    /// `(n, D(node, n) + G(n))` for every support node `n` inside: the robot's part of a
    /// coordination it supports from `n`.
    standing: Vec<(Node, Cost)>,
}

/// The largest saving any support can bring on `graph`: `max(c - c_hat)` over risky edges and
/// (receiver, supporter) type pairs, 0 without risky edges. A crossing's gain
/// `G_r(from) - c_hat - G_r(to)` is never larger (`G_r(from) <= c + G_r(to)`).
pub(crate) fn slack(graph: &crate::model::Graph) -> Cost {
    let n_types = graph.n_types;
    let mut slack = 0;
    for edge in graph.edges.iter().filter(|e| e.is_risky()) {
        for receiver in 0..n_types {
            for supporter in 0..n_types {
                if let Some(c_hat) = edge.supported_cost(n_types, receiver, supporter) {
                    slack = slack.max(edge.cost[receiver].saturating_sub(c_hat));
                }
            }
        }
    }
    slack
}

/// Pair values for RHOC-A* from [`Reach`]es, which visit only the nodes within [`slack`] of the
/// robots' shortest paths home instead of distance tables toward every crossing's ends.
///
/// **Exact.** A coordination of receiver `r` at `x` and supporter `s` at `y` over a crossing
/// with gain `gain = G_r(from) - c_hat - G_r(to)` costs `alone + d_r + d_s - gain`, with
/// `d_r = D_r(x, from) + G_r(from) - G_r(x)` and `d_s = D_s(y, node) + G_s(node) - G_s(y)` the
/// two detours, both non-negative: it beats both walking alone only if `d_r < gain` and
/// `d_s < gain`, so only if `from` is in `r`'s ellipse and the support node in `s`'s, as
/// `gain <= slack`. Everything else costs at least `alone`, which a pair's value already
/// holds, and ties fall as among all crossings (first in list order).
pub(crate) struct Pairing<'a> {
    problem: &'a Problem,
    goal: Vec<&'a DistanceTable>,
    crossings: Crossings,
    /// Per robot: `[robot_key of it unfrozen]`, the key of its crossings and reaches.
    keys: Vec<u64>,
    slack: Cost,
}

impl<'a> Pairing<'a> {
    /// `goal` holds each robot's table toward its goal, `crossings` their crossings.
    pub fn new(problem: &'a Problem, goal: Vec<&'a DistanceTable>, crossings: Crossings) -> Pairing<'a> {
        let keys = problem.robots.iter().map(|r| robot_key(&Robot { frozen: false, ..r.clone() })).collect();
        Pairing { problem, goal, crossings, keys, slack: slack(&problem.graph) }
    }

    /// The index in `memo` of the reach of `robot` (not frozen) at `at`, found if missing.
    pub fn reach(&self, memo: &mut CoordMemo, robot: usize, at: Node) -> u32 {
        let key = MemoKey([self.keys[robot], u64::from(at)]);
        if let Some(&id) = memo.reaches.get(&key) {
            return id;
        }
        let robot_type = self.problem.robots[robot].robot_type;
        let ellipse = Ellipse::compute(&self.problem.graph, robot_type, self.goal[robot], at, self.slack);
        let own = &self.crossings.per_robot[robot];
        // Only crossings whose receiver's part can be below walking alone from here, with some
        // supporter type: the others never beat it.
        let alone = self.goal[robot].cost_or_unreachable(at);
        let mut crossings = Vec::new();
        for (node, cost) in ellipse.nodes() {
            let first = own.by_from.partition_point(|&(from, _)| from < node);
            for &(_, index) in own.by_from[first..].iter().take_while(|&&(from, _)| from == node) {
                let cheapest = own.receiver_parts(index as usize).iter().copied().min().unwrap_or(UNREACHABLE);
                if cost.saturating_add(cheapest) < alone {
                    crossings.push((index, cost));
                }
            }
        }
        crossings.sort_unstable();
        let goal = self.goal[robot];
        let support_nodes = memo.support_nodes(&self.problem.graph);
        let standing = ellipse
            .nodes()
            .filter(|&(n, _)| support_nodes[n as usize / 64] & (1 << (n % 64)) != 0)
            .map(|(n, cost)| (n, cost.saturating_add(goal.cost_or_unreachable(n))))
            .collect();
        let id = memo.reach_list.len() as u32;
        memo.reach_nodes += 2 * ellipse.len() + crossings.len();
        memo.reach_list.push(Reach { ellipse, crossings, standing });
        memo.reaches.insert(key, id);
        id
    }

    /// The first step `(node, edge)` of `robot` (not frozen) from `at` toward `toward`, on the
    /// shortest path a table toward `at` gives ([`Ellipse::first_hop_toward`]); `None` at
    /// `toward` or where `toward` is outside the robot's reach (no coordination that pays goes
    /// there).
    pub fn first_hop(&self, memo: &mut CoordMemo, robot: usize, at: Node, toward: Node) -> Option<(Node, u32)> {
        let id = self.reach(memo, robot, at);
        let key = MemoKey([u64::from(id), u64::from(toward)]);
        if let Some(&hop) = memo.hops.get(&key) {
            return hop;
        }
        let hop = memo.reach_list[id as usize].ellipse.first_hop_toward(
            &self.problem.graph,
            self.problem.robots[robot].robot_type,
            toward,
        );
        memo.hops.insert(key, hop);
        hop
    }

    /// The cheapest coordination with `receiver` (not frozen, reach `receiver_reach` at
    /// `receiver_at`) helped by `supporter` at `supporter_at` (its reach `supporter_reach`
    /// unless it is frozen), among those whose receiver's part is below its cost alone: value
    /// and index in the receiver's crossing list, the first in list order on ties. Every
    /// coordination that beats both walking alone is among them.
    #[allow(clippy::too_many_arguments)]
    pub fn best_directed(
        &self,
        memo: &CoordMemo,
        receiver: usize,
        receiver_reach: u32,
        receiver_at: Node,
        supporter: usize,
        supporter_reach: Option<u32>,
    ) -> Option<(Cost, u32)> {
        let helper = &self.problem.robots[supporter];
        let supporter_type = helper.robot_type;
        let alone = self.goal[receiver].cost_or_unreachable(receiver_at);
        let own = &self.crossings.per_robot[receiver];
        let supporter_ellipse = supporter_reach.map(|id| &memo.reach_list[id as usize].ellipse);
        let mut best: Option<(Cost, u32)> = None;
        for &(index, to_from) in &memo.reach_list[receiver_reach as usize].crossings {
            let crossing = &own.list[index as usize];
            let part = own.receiver_parts(index as usize)[supporter_type];
            if part == UNREACHABLE {
                continue;
            }
            let receiver_part = to_from.saturating_add(part);
            if receiver_part >= alone {
                continue;
            }
            let supporter_part = if helper.frozen {
                if crossing.support_node != helper.goal {
                    continue;
                }
                0
            } else {
                let Some(to_node) = supporter_ellipse.and_then(|e| e.cost(crossing.support_node)) else { continue };
                to_node.saturating_add(self.goal[supporter].cost_or_unreachable(crossing.support_node))
            };
            let value = receiver_part.saturating_add(supporter_part);
            if value < UNREACHABLE && best.is_none_or(|(b, _)| value < b) {
                best = Some((value, index));
            }
        }
        best
    }

    /// The pair's cheapest remaining cost with at most one coordination between them (the
    /// value of `PairCandidates::best_pair`), from `a` at `at_a` and `b` at `at_b`.
    pub fn pair_value(&self, memo: &mut CoordMemo, a: usize, b: usize, at_a: Node, at_b: Node) -> Cost {
        let robots = &self.problem.robots;
        let alone = self.goal[a].cost_or_unreachable(at_a).saturating_add(self.goal[b].cost_or_unreachable(at_b));
        let reach_a = (!robots[a].frozen).then(|| self.reach(memo, a, at_a));
        let reach_b = (!robots[b].frozen).then(|| self.reach(memo, b, at_b));
        let mut best = alone;
        for (receiver, receiver_reach, receiver_at, supporter, supporter_reach) in
            [(a, reach_a, at_a, b, reach_b), (b, reach_b, at_b, a, reach_a)]
        {
            let Some(receiver_reach) = receiver_reach else { continue };
            if let Some((value, _)) =
                self.best_directed(memo, receiver, receiver_reach, receiver_at, supporter, supporter_reach)
            {
                best = best.min(value);
            }
        }
        best
    }

    /// Every pair whose best single coordination from `positions` beats both walking alone,
    /// sorted by pair `(a, b)`, `a < b`: `(a, b, value, receiver, index in the receiver's
    /// crossing list)`, exactly what [`Pairing::best_directed`] in both directions gives (ties:
    /// `a` receiving, then the first crossing in list order). Supporters are indexed by the
    /// nodes of their ellipses, so the work follows the crossings that can pay, not the pairs.
    pub fn paying_pairs(&self, memo: &mut CoordMemo, positions: &[Node]) -> Vec<(usize, usize, Cost, usize, u32)> {
        let robots = &self.problem.robots;
        let n_robots = robots.len();
        let reach: Vec<Option<u32>> =
            (0..n_robots).map(|r| (!robots[r].frozen).then(|| self.reach(memo, r, positions[r]))).collect();
        let alone: Vec<Cost> = (0..n_robots).map(|r| self.goal[r].cost_or_unreachable(positions[r])).collect();
        // Per node, the supporters that can stand there at a detour below the slack, with
        // `D_s(y, node) + G_s(node)` (a frozen robot only where it stands, at 0): counted, then
        // laid out by node.
        let n_nodes = self.problem.graph.n_nodes;
        let mut scratch = std::mem::take(&mut memo.scratch);
        let PairingScratch { bucket_of, generation, start, fill, standing, best, directed } = &mut scratch;
        let standing_of = |supporter: usize| -> &[(Node, Cost)] {
            match reach[supporter] {
                Some(id) => &memo.reach_list[id as usize].standing,
                None => &[],
            }
        };
        // Buckets only for the nodes some supporter can stand on (no work per node of the graph).
        if bucket_of.len() != n_nodes || *generation == u32::MAX {
            bucket_of.clear();
            bucket_of.resize(n_nodes, (0, 0));
            *generation = 0;
        }
        *generation += 1;
        let generation = *generation;
        start.clear();
        let mut count = |node: Node, start: &mut Vec<u32>| {
            let mark = &mut bucket_of[node as usize];
            if mark.0 != generation {
                *mark = (generation, start.len() as u32);
                start.push(0);
            }
            start[mark.1 as usize] += 1;
        };
        for (supporter, robot) in robots.iter().enumerate() {
            if robot.frozen {
                count(robot.goal, start);
            }
            for &(node, _) in standing_of(supporter) {
                count(node, start);
            }
        }
        let mut total = 0;
        for slot in start.iter_mut() {
            let n = *slot;
            *slot = total;
            total += n;
        }
        start.push(total);
        fill.clear();
        fill.extend_from_slice(start);
        standing.clear();
        standing.resize(total as usize, (0, 0));
        for (supporter, robot) in robots.iter().enumerate() {
            if robot.frozen {
                let slot = &mut fill[bucket_of[robot.goal as usize].1 as usize];
                standing[*slot as usize] = (supporter as u32, 0);
                *slot += 1;
            }
            for &(node, part) in standing_of(supporter) {
                let slot = &mut fill[bucket_of[node as usize].1 as usize];
                standing[*slot as usize] = (supporter as u32, part);
                *slot += 1;
            }
        }
        let bucket_of = &*bucket_of;
        // Per ordered pair (receiver, supporter): the best value and crossing.
        directed.clear();
        best.clear();
        best.resize(n_robots, None);
        let mut touched: Vec<usize> = Vec::new();
        let types: Vec<usize> = robots.iter().map(|r| r.robot_type).collect();
        let mut receiver_parts: Vec<Cost> = Vec::with_capacity(self.problem.graph.n_types);
        for receiver in 0..n_robots {
            let Some(id) = reach[receiver] else { continue };
            let own = &self.crossings.per_robot[receiver];
            for &(index, to_from) in &memo.reach_list[id as usize].crossings {
                let crossing = &own.list[index as usize];
                let node = crossing.support_node as usize;
                let Some(&(mark, bucket)) = bucket_of.get(node) else { continue };
                if mark != generation {
                    continue;
                }
                // The receiver's part per supporter type, where it is below walking alone.
                receiver_parts.clear();
                receiver_parts.extend(own.receiver_parts(index as usize).iter().map(|&part| {
                    let receiver_part = to_from.saturating_add(part);
                    if part == UNREACHABLE || receiver_part >= alone[receiver] {
                        UNREACHABLE
                    } else {
                        receiver_part
                    }
                }));
                let bucket = bucket as usize;
                for &(supporter, supporter_part) in &standing[start[bucket] as usize..start[bucket + 1] as usize] {
                    let supporter = supporter as usize;
                    let receiver_part = receiver_parts[types[supporter]];
                    if receiver_part == UNREACHABLE || supporter == receiver {
                        continue;
                    }
                    let value = receiver_part.saturating_add(supporter_part);
                    if value >= alone[receiver].saturating_add(alone[supporter]) {
                        continue;
                    }
                    match best[supporter] {
                        Some((b, _)) if value >= b => {}
                        previous => {
                            if previous.is_none() {
                                touched.push(supporter);
                            }
                            best[supporter] = Some((value, index));
                        }
                    }
                }
            }
            for supporter in touched.drain(..) {
                let (value, index) = best[supporter].take().expect("touched");
                directed.push((receiver, supporter, value, index));
            }
        }
        // Both directions of a pair next to each other, `a` receiving first.
        directed.sort_unstable_by_key(|&(r, s, _, _)| (r.min(s), r.max(s), r > s));
        let mut pairs: Vec<(usize, usize, Cost, usize, u32)> = Vec::new();
        for &(receiver, supporter, value, index) in directed.iter() {
            let (a, b) = (receiver.min(supporter), receiver.max(supporter));
            match pairs.last_mut() {
                Some(last) if (last.0, last.1) == (a, b) => {
                    if value < last.2 {
                        *last = (a, b, value, receiver, index);
                    }
                }
                _ => pairs.push((a, b, value, receiver, index)),
            }
        }
        memo.scratch = scratch;
        pairs
    }

    /// Crossing `index` of `robot` for a supporter of `supporter_type`.
    pub fn crossing(&self, robot: usize, index: u32, supporter_type: usize) -> LocalCrossing {
        let own = &self.crossings.per_robot[robot];
        let c = own.list[index as usize];
        LocalCrossing {
            edge: c.edge,
            from: c.from,
            to: c.to,
            support_node: c.support_node,
            receiver_part: own.receiver_parts(index as usize)[supporter_type],
            c_hat: own.c_hats(index as usize)[supporter_type],
        }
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
            .iter()
            .enumerate()
            .map(|(robot_idx, crossings)| {
                let robot_type = problem.robots[robot_idx].robot_type;
                (0..crossings.list.len())
                    .map(|i| crossings.crossing(i))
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
    /// positions, with its value (first in candidate order on ties): the reference the tests
    /// compare [`Pairing`] with. Only coordinations that can
    /// beat both walking alone are considered (see the module docs).
    #[cfg(test)]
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
    #[cfg(test)]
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
}

#[cfg(test)]
pub(crate) mod tests;
