//! `hpr-plus`, this project's own algorithm (not the paper's): same knowledge and messages as
//! `hpr`, five changes to its decisions. The world keeps a robot that reached its goal in the
//! team (it senses, relays and supports, as with `finished_robots_support`); the rest is here.
//!
//! 1. **Frontier nodes scored by what is expected behind them** ([`expected_to_goal`]). The
//!    paper scores a frontier node `f` by `C1(f) + |f goal|` (the straight line), and once the
//!    goal is known and reachable takes `[goal]` alone, however long the known route. An
//!    `hpr-plus` robot scores `f` by `C1(f) + E(f)`, `E` the expected cost from `f` to the goal:
//!    standing on an unsensed node it will see that node's edges and take the best of what is
//!    there, so with the options `v_1 <= v_2 <= ...` (each known edge on, an unseen edge to the
//!    goal or to one of the [`OPTIONS`] unsensed nodes of lowest `E`, each there with the map's
//!    edge density `p` of change 2 and costing `w` per unit of length; and last, a way through
//!    the unknown, `w (b |f goal| + `[`THROUGH_THE_UNKNOWN`]` mean edges)`, `b` how much
//!    longer than the straight line the map's known routes are on a spatial map, else 1),
//!    `E(f) = sum_i p_i prod_{j < i} (1 - p_j) v_i`; a sensed node is worth its best known edge
//!    on. Once the goal is known and reachable a frontier node stays a candidate beside it when
//!    `C1(f) + E(f) < C1(goal)`.
//! 2. **The density is estimated without the walk's bias.** Sensed nodes are mostly the nodes
//!    robots walked through, which are joined by the walk, so the share of sensed pairs that are
//!    joined overstates `p`. Instead the neighbour sets of sensed nodes are compared: two sets of
//!    sizes `a` and `b` drawn from `N` nodes share about `ab / N` nodes (capture-recapture), which
//!    gives `N`, and `p` is the mean degree of sensed nodes over `N`. `w`, the cost per unit of
//!    length of an edge not seen, is the robot type's cost over the length of the known edges.
//!    Where the sensed nodes' edges are much shorter than node pairs are apart (a spatial graph:
//!    geometric, k-nearest, Delaunay, a grid), `p` depends on the pair's distance
//!    ([`LengthProfile`], [`Unknowns::density_at`]): a pair within the edges' [`NEAR_QUANTILE`]
//!    length is that many times likelier to be joined, a farther pair that much less.
//! 3. **Explorers take turns.** Staying costs nothing and a group shares its map, so in Alg. 2 a
//!    member whose goal is not known may also wait, scored at [`WAIT_SHARE`] of its best move,
//!    as long as at least one member explores: the others learn from its sensing for free.
//! 4. **No C3** ([`C3_WEIGHT`] 0): the paper's term keeps teammates' sub-goals together, and
//!    with frontier nodes scored by their expected cost (change 1) it costs more than it saves
//!    (at full weight, at half weight, as before, and at a quarter: docs/experiments.md).
//!
//! 5. **A long known way is worth a look beside it.** Where the map has no length profile (an
//!    Erdős-Rényi map) and the known way to the goal costs more than [`LONG_WAY`] times the
//!    straight line, frontier nodes are scored at [`LOOK_DISCOUNT`] of their expected cost, both
//!    against the goal and in Alg. 2: a long way says the map is missing routes, and what a
//!    look finds every member of the group learns, which the expectation (one robot's cost)
//!    does not count. Measured, not derived: on spatial maps, or at a share of 0.8 or less, it
//!    costs more than it saves (docs/experiments.md).
//!
//! Everything is computed from the robot's (or the group's merged) map. ARCHITECTURE.md has the
//! measurements behind each choice.

use super::{Group, Policy, Solo};
use crate::map::PartialMap;
use crate::planner::{
    coordinate, dist, shrink_to_cap, Alg2, Candidate, CandidateGenerator, GroupDecision, Member, ShortestPaths,
    WaitRule,
};
use protocol::NodeId;
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use tcgre::Cost;

/// The `hpr-plus` policy (the registry entry keeps finished robots in the team).
pub struct HprPlus;

impl Policy for HprPlus {
    fn subgoal(&mut self, solo: Solo<'_>) -> Option<NodeId> {
        let goal = solo.goal;
        let unknowns = Unknowns::of(solo.map);
        let list = candidates(solo.map, solo.paths, solo.robot_type, goal.id, (goal.x, goal.y), &unknowns, 0);
        list.first().map(|c| c.node)
    }

    fn plan_group(&mut self, group: Group<'_>) -> Option<GroupDecision> {
        let unknowns = Unknowns::of(group.map);
        let config = Alg2 {
            alpha: group.setup.alpha * C3_WEIGHT,
            candidates: &ExpectedCostCandidates { unknowns: &unknowns },
            waits: &ExplorersTakeTurns,
            ..Alg2::paper(group.setup, group.solver)
        };
        coordinate(group.map, group.cache, group.members, &config, group.rng)
    }
}

/// Alg. 2's candidates of `hpr-plus`: [`candidates`] with the map's estimates of what it does
/// not hold (changes 1 and 2 of the module docs).
pub struct ExpectedCostCandidates<'a> {
    pub unknowns: &'a Unknowns,
}

impl CandidateGenerator for ExpectedCostCandidates<'_> {
    fn candidates(&self, map: &PartialMap, paths: &ShortestPaths, member: &Member, cap: usize) -> Vec<Candidate> {
        candidates(map, paths, member.robot_type, member.goal, member.goal_point, self.unknowns, cap)
    }
}

/// Change 3 of the module docs: [`add_waits`].
pub struct ExplorersTakeTurns;

impl WaitRule for ExplorersTakeTurns {
    fn add_waits(&self, members: &[Member], lists: &mut [Vec<Candidate>], budget: usize) -> Vec<bool> {
        add_waits(members, lists, budget)
    }
}

/// How many unsensed nodes (besides the goal) an unknown edge from a frontier node may lead to.
pub const OPTIONS: usize = 8;

/// What waiting is worth to an exploring member, as a share of its best move's score.
pub const WAIT_SHARE: f64 = 0.05;

/// The weight of C3 in Alg. 2, as a share of the scenario's `alpha` (none: change 4).
pub const C3_WEIGHT: f64 = 0.0;

/// What a map tells about the edges it does not hold.
#[derive(Clone, Debug, PartialEq)]
pub struct Unknowns {
    /// Estimated probability that a pair of nodes is joined by an edge.
    pub density: f64,
    /// Per robot type: expected cost of an edge per unit of its length.
    pub cost_per_length: Vec<f64>,
    /// How that probability depends on the pair's distance, where the map tells.
    pub by_length: Option<LengthProfile>,
    /// The mean length of the known edges.
    pub mean_length: f64,
}

/// Edges by length: pairs at most `split` apart are joined with `near` times [`Unknowns`]'s
/// density, farther ones with `far` times it. From the map: `split` is the [`NEAR_QUANTILE`]
/// of the lengths of the sensed nodes' edges, and the multipliers are the share of those edges
/// on each side over the share of node pairs on that side (among a sample of the known nodes).
/// On an Erdős-Rényi graph both multipliers are about 1; on a geometric one pairs beyond the
/// radius are almost never joined and pairs within it far more often than the mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LengthProfile {
    pub split: f64,
    pub near: f64,
    pub far: f64,
    /// How much longer than the straight line the map's routes are ([`route_bend`]).
    pub bend: f64,
}

/// The quantile of the sensed nodes' edge lengths that splits near pairs from far ones.
pub const NEAR_QUANTILE: f64 = 0.9;

/// At least this many edges at sensed nodes and known nodes in the sample before the map's
/// lengths are believed; known nodes sampled for the share of pairs within `split`.
const PROFILE_MIN_EDGES: usize = 12;
const PROFILE_MIN_NODES: usize = 8;
const PROFILE_SAMPLE: usize = 64;
/// Below this `near` the lengths say nothing the uniform density does not (Erdős-Rényi maps).
const PROFILE_MIN_NEAR: f64 = 2.0;

impl LengthProfile {
    /// Costs O(edges + PROFILE_SAMPLE^2).
    fn of(map: &PartialMap, mut lengths: Vec<f64>) -> Option<LengthProfile> {
        if lengths.len() < PROFILE_MIN_EDGES || map.n_nodes() < PROFILE_MIN_NODES {
            return None;
        }
        let k = ((lengths.len() - 1) as f64 * NEAR_QUANTILE).round() as usize;
        let (_, &mut split, _) = lengths.select_nth_unstable_by(k, f64::total_cmp);
        let near_edges = lengths.iter().filter(|&&l| l <= split).count() as f64 / lengths.len() as f64;
        // Every n-th known node, by local index: deterministic and cheap.
        let stride = map.n_nodes().div_ceil(PROFILE_SAMPLE);
        let sample: Vec<(f64, f64)> = (0..map.n_nodes() as u32).step_by(stride).map(|l| map.point_of(l)).collect();
        let (mut near_pairs, mut pairs) = (0usize, 0usize);
        for (i, a) in sample.iter().enumerate() {
            for b in &sample[i + 1..] {
                pairs += 1;
                if dist(*a, *b) <= split {
                    near_pairs += 1;
                }
            }
        }
        let near_share = near_pairs as f64 / pairs.max(1) as f64;
        if !(near_share > 0.0 && near_share < 1.0) {
            return None;
        }
        let near = near_edges / near_share;
        if near < PROFILE_MIN_NEAR {
            // Edges about as long as node pairs are far apart: the uniform estimate holds.
            return None;
        }
        let bend = route_bend(map, split);
        Some(LengthProfile { split, near, far: (1.0 - near_edges) / (1.0 - near_share), bend })
    }
}

/// The mean, over the sensed nodes more than `split` from one of [`BEND_SOURCES`] sensed nodes
/// (the first sensed, the last, and evenly between in the order they were sensed), of the
/// length of the shortest known route there over the straight line: at least 1, and 1 with
/// fewer than [`BEND_MIN_SAMPLES`] such pairs. Costs [`BEND_SOURCES`] shortest-path passes over
/// edge lengths.
fn route_bend(map: &PartialMap, split: f64) -> f64 {
    let log = map.sensed_log();
    if log.is_empty() {
        return 1.0;
    }
    let n = map.n_nodes();
    let n_sources = BEND_SOURCES.min(log.len());
    let mut ratios: Vec<f64> = Vec::new();
    let mut length = vec![f64::INFINITY; n];
    let mut heap = BinaryHeap::new();
    for i in 0..n_sources {
        // The first node sensed, the last, and those evenly between.
        let source = log[i * (log.len() - 1) / (n_sources - 1).max(1)];
        length.fill(f64::INFINITY);
        length[source as usize] = 0.0;
        heap.push(Reverse((0 as Cost, map.id(source), source)));
        settle(map, &mut length, &mut heap, |_, x, y| dist(map.point_of(x), map.point_of(y)));
        let from = map.point_of(source);
        ratios.extend(log.iter().filter_map(|&y| {
            let d = dist(from, map.point_of(y));
            (d > split && length[y as usize].is_finite()).then(|| length[y as usize] / d)
        }));
    }
    if ratios.len() < BEND_MIN_SAMPLES {
        return 1.0;
    }
    (ratios.iter().sum::<f64>() / ratios.len() as f64).max(1.0)
}

/// Pairs beyond `split` needed before [`route_bend`] believes the map's routes.
const BEND_MIN_SAMPLES: usize = 4;

/// Sensed nodes [`route_bend`] measures routes from.
const BEND_SOURCES: usize = 3;

impl Unknowns {
    /// The estimates from `map`. Costs O(nodes + edges).
    pub fn of(map: &PartialMap) -> Unknowns {
        let n_types = map.n_types();
        let reader = map.reader();
        let mut cost = vec![0f64; n_types];
        let mut length = 0f64;
        let mut n_edges = 0usize;
        // Neighbour sets of the sensed nodes: their sizes, and how many nodes each pair shares.
        let (mut degrees, mut degree_squares, mut shared) = (0f64, 0f64, 0f64);
        let mut sensed = 0usize;
        let mut sensed_lengths = Vec::new();
        for local in 0..map.n_nodes() as u32 {
            let here = map.point_of(local);
            let mut sensed_neighbours = 0f64;
            let mut degree = 0f64;
            for (edge, next) in map.edges_at(local) {
                degree += 1.0;
                if map.sensed_local(next) {
                    sensed_neighbours += 1.0;
                }
                if next <= local {
                    continue;
                }
                let there = map.point_of(next);
                let len = dist(here, there);
                if map.sensed_local(local) || map.sensed_local(next) {
                    sensed_lengths.push(len);
                }
                if len > 0.0 {
                    length += len;
                    n_edges += 1;
                    for (t, c) in cost.iter_mut().enumerate() {
                        *c += tcgre::cost_to_f64(reader.edge_cost(edge, t));
                    }
                }
            }
            shared += sensed_neighbours * (sensed_neighbours - 1.0) / 2.0;
            if map.sensed_local(local) {
                sensed += 1;
                degrees += degree;
                degree_squares += degree * degree;
            }
        }
        let size_products = (degrees * degrees - degree_squares) / 2.0;
        let density = if sensed > 0 && size_products > 0.0 {
            // N = size_products / shared (half a shared node as a prior, so that no overlap yet
            // means a big graph, not an infinite one), p = mean degree / N.
            (degrees / sensed as f64 * (shared + 0.5) / size_products).min(1.0)
        } else {
            0.0
        };
        let cost_per_length = cost.iter().map(|&c| if length > 0.0 { (c / length).max(1.0) } else { 1.0 }).collect();
        let mean_length = if n_edges > 0 { length / n_edges as f64 } else { 0.0 };
        Unknowns { density, cost_per_length, by_length: LengthProfile::of(map, sensed_lengths), mean_length }
    }

    /// The estimated probability that two nodes `distance` apart are joined.
    pub fn density_at(&self, distance: f64) -> f64 {
        let factor = match self.by_length {
            Some(l) if distance <= l.split => l.near,
            Some(l) => l.far,
            None => 1.0,
        };
        (self.density * factor).clamp(0.0, 1.0)
    }
}

/// The candidate list of an `hpr-plus` robot (module docs): `[goal]` and the frontier nodes
/// worth a look when the goal is known and reachable, else the frontier nodes, each scored by
/// `c1 +` its [`expected_to_goal`]. Sorted by `c1 + c2`, then node id; at most `cap` (0: all).
#[allow(clippy::too_many_arguments)]
pub fn candidates(
    map: &PartialMap,
    paths: &ShortestPaths,
    robot_type: usize,
    goal: NodeId,
    goal_point: (f64, f64),
    unknowns: &Unknowns,
    cap: usize,
) -> Vec<Candidate> {
    let c1_goal = paths.cost_to(goal).filter(|_| map.knows(goal));
    let values = expected_to_goal(map, robot_type, goal, goal_point, unknowns);
    let mut list = Vec::new();
    // Change 5 of the module docs: a long known way on a map without a length profile.
    let mut look = 1.0;
    if let Some(c1) = c1_goal {
        list.push(Candidate { node: goal, c1, c2: 0 });
        let straight = paths.source().map_or(0.0, |here| dist(map.point_of(here), goal_point));
        if unknowns.by_length.is_none() && tcgre::cost_to_f64(c1) > LONG_WAY * straight {
            look = LOOK_DISCOUNT;
        }
    }
    for local in 0..map.n_nodes() as u32 {
        if map.sensed_local(local) {
            continue;
        }
        let f = map.id(local);
        if f == goal {
            continue;
        }
        let Some(c1) = paths.cost_to(f) else { continue };
        let c2 = tcgre::cost_from_f64(values[local as usize] * look);
        if c1_goal.is_none_or(|c1_goal| c1 + c2 < c1_goal) {
            list.push(Candidate { node: f, c1, c2 });
        }
    }
    list.sort_by_key(|c| (c.c1 + c.c2, c.node));
    if cap > 0 {
        list.truncate(cap);
    }
    list
}

/// A known way to the goal is long when it costs more than this many times the straight line
/// (change 5 of the module docs).
pub const LONG_WAY: f64 = 1.5;

/// The share of their expected cost at which frontier nodes beside a long known way are scored
/// (change 5 of the module docs).
pub const LOOK_DISCOUNT: f64 = 0.9;

/// Rounds of [`expected_to_goal`]'s estimate.
pub const VALUE_ROUNDS: usize = 4;

/// What a way through the unknown costs beyond the straight line, in mean edge lengths (where
/// no option an unsensed node offers is there). Measured: the gap closed is flat from 5 to 10
/// and falls off below 3 and above 12 (docs/experiments.md).
pub const THROUGH_THE_UNKNOWN: f64 = 7.0;

/// The expected cost from every known node (by local index) to `goal` for `robot_type`: a
/// sensed node's edges are all known, so it takes its best known edge on; an unsensed node's
/// edges are seen once a robot stands there, and it takes the best of what is there then: each
/// known edge, an unseen edge to the goal or one of the [`OPTIONS`] unsensed nodes nearest the
/// goal by this estimate (each there with [`Unknowns::density_at`] its length, costing `w` per
/// unit of length), and, if none is, a way through the unknown: `w` times the straight line to
/// the goal (times the map's [`LengthProfile::bend`] on a spatial map) plus
/// [`THROUGH_THE_UNKNOWN`] mean edges. Computed in at most [`VALUE_ROUNDS`]
/// rounds, each the unsensed nodes' expectations from the last round's values and then a
/// shortest-path pass over the known edges from the values that fell (values only fall). The
/// rounds do not tell a node's value from one that runs back through it: a frontier node whose
/// one known edge leads back to where its value came from counts a second look at itself, so
/// its value is somewhat optimistic (measured: ruling those out closed 2 points less).
/// Costs O(rounds * (edges log nodes + unsensed nodes * (degree + OPTIONS))).
pub fn expected_to_goal(
    map: &PartialMap,
    robot_type: usize,
    goal: NodeId,
    goal_point: (f64, f64),
    unknowns: &Unknowns,
) -> Vec<f64> {
    let n = map.n_nodes();
    let w = unknowns.cost_per_length.get(robot_type).copied().unwrap_or(1.0);
    let reader = map.reader();
    let goal_local = map.local(goal);
    let goal_open = goal_local.is_none_or(|g| !map.sensed_local(g));
    let unsensed: Vec<u32> = (0..n as u32).filter(|&l| !map.sensed_local(l) && Some(l) != goal_local).collect();
    let mut value = vec![f64::INFINITY; n];
    if let Some(g) = goal_local {
        value[g as usize] = 0.0;
    }
    let mut options: Vec<(f64, f64)> = Vec::new();
    let mut near: Vec<(f64, u32)> = Vec::new();
    let mut changed: Vec<(u32, f64)> = Vec::new();
    let mut heap: BinaryHeap<Reverse<(Cost, NodeId, u32)>> = BinaryHeap::new();
    if let Some(g) = goal_local {
        heap.push(Reverse((0, goal, g)));
    }
    // The known edges of each unsensed node, once: (other end, cost); `mark[y] == x` while
    // x's options are weighed says y is a known neighbour of x.
    let mut starts = Vec::with_capacity(unsensed.len() + 1);
    let mut known: Vec<(u32, f64)> = Vec::new();
    for &x in &unsensed {
        starts.push(known.len());
        known.extend(map.edges_at(x).map(|(edge, y)| (y, tcgre::cost_to_f64(reader.edge_cost(edge, robot_type)))));
    }
    starts.push(known.len());
    let mut mark = vec![u32::MAX; n];
    let bend = unknowns.by_length.map_or(1.0, |l| l.bend);
    for _ in 0..VALUE_ROUNDS {
        // The unsensed nodes an unseen edge may lead to: the goal and the nearest by value.
        near.clear();
        near.extend(unsensed.iter().filter(|&&l| value[l as usize].is_finite()).map(|&l| (value[l as usize], l)));
        let keep = OPTIONS.min(near.len());
        if keep > 0 && keep < near.len() {
            near.select_nth_unstable_by(keep - 1, |a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            near.truncate(keep);
        }
        changed.clear();
        for (i, &x) in unsensed.iter().enumerate() {
            let here = map.point_of(x);
            options.clear();
            let edges = &known[starts[i]..starts[i + 1]];
            for &(y, cost) in edges {
                mark[y as usize] = x;
                let v = value[y as usize];
                if v.is_finite() {
                    options.push((cost + v, 1.0));
                }
            }
            if goal_open && goal_local.is_none_or(|g| mark[g as usize] != x) {
                let d = dist(here, goal_point);
                options.push((w * d, unknowns.density_at(d)));
            }
            for &(v, y) in &near {
                if y == x || mark[y as usize] == x {
                    continue;
                }
                let d = dist(here, map.point_of(y));
                options.push((w * d + v, unknowns.density_at(d)));
            }
            options.push((w * (dist(here, goal_point) * bend + THROUGH_THE_UNKNOWN * unknowns.mean_length), 1.0));
            options.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (mut expected, mut none_yet) = (0.0, 1.0);
            for &(v, p) in &options {
                expected += none_yet * p * v;
                none_yet *= 1.0 - p;
                if none_yet <= 0.0 {
                    break;
                }
            }
            if expected < value[x as usize] {
                changed.push((x, expected));
            }
        }
        // Known edges carry the lowered values on (to sensed nodes, and to unsensed ones where
        // a known edge beats the expectation). Values only fall, so only what fell is searched;
        // in the first round the goal is searched from too.
        for &(x, v) in &changed {
            value[x as usize] = v;
            heap.push(Reverse((tcgre::cost_from_f64(v), map.id(x), x)));
        }
        if heap.is_empty() {
            break;
        }
        settle(map, &mut value, &mut heap, |edge, _, _| tcgre::cost_to_f64(reader.edge_cost(edge, robot_type)));
    }
    value
}

/// A shortest-path search over the map's known edges from what `heap` holds (`(value as a
/// cost, id, local)` of each node whose `value` was set), lowering `value` along edges weighted
/// by `weight(edge, from, to)`; ties go to the lower node id. Leaves `heap` empty.
fn settle(
    map: &PartialMap,
    value: &mut [f64],
    heap: &mut BinaryHeap<Reverse<(Cost, NodeId, u32)>>,
    weight: impl Fn(u32, u32, u32) -> f64,
) {
    while let Some(Reverse((key, _, x))) = heap.pop() {
        let vx = value[x as usize];
        if key != tcgre::cost_from_f64(vx) {
            continue;
        }
        for (edge, y) in map.edges_at(x) {
            let v = vx + weight(edge, x, y);
            if v < value[y as usize] {
                value[y as usize] = v;
                heap.push(Reverse((tcgre::cost_from_f64(v), map.id(y), y)));
            }
        }
    }
}

/// Adds a wait (the member's own node) to the list of each member that explores (its best
/// candidate is a frontier node, not its goal), scored at [`WAIT_SHARE`] of that candidate, when
/// two or more members explore; lists are first shrunk so the waits at most double the
/// combinations per explorer within the cap. Returns which members may wait: a combination in
/// which all of them wait is not scored.
pub fn add_waits(members: &[Member], lists: &mut [Vec<Candidate>], budget: usize) -> Vec<bool> {
    let mut waits = vec![false; members.len()];
    let explorers: Vec<usize> = (0..members.len())
        .filter(|&i| {
            let m = &members[i];
            !m.finished && lists[i].first().is_some_and(|c| c.node != m.goal && c.node != m.node)
        })
        .collect();
    if explorers.len() < 2 {
        return waits;
    }
    let doubling = 1usize << explorers.len().min(11);
    shrink_to_cap(lists, (budget / doubling).max(1));
    for &i in &explorers {
        let best = lists[i][0];
        let c2 = tcgre::cost_from_f64(tcgre::cost_to_f64(best.c1 + best.c2) * WAIT_SHARE);
        lists[i].push(Candidate { node: members[i].node, c1: 0, c2 });
        waits[i] = true;
    }
    waits
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{EdgeInfo, MapDelta, NodeInfo};

    fn edge(u: u32, v: u32, cost: f64) -> EdgeInfo {
        EdgeInfo { u: NodeId(u), v: NodeId(v), cost: vec![tcgre::cost_from_f64(cost)], support: vec![], c_hat: vec![] }
    }

    fn map_of(points: &[(f64, f64)], edges: Vec<EdgeInfo>, sensed: &[u32]) -> PartialMap {
        let mut map = PartialMap::new(1);
        let nodes = points.iter().enumerate().map(|(i, p)| NodeInfo { id: NodeId(i as u32), x: p.0, y: p.1 }).collect();
        let outcome =
            map.merge(&MapDelta { nodes, sensed: sensed.iter().map(|&s| NodeId(s)).collect(), edges: edges.into() });
        assert_eq!(outcome.rejected, 0);
        map
    }

    #[test]
    fn the_density_comes_from_overlapping_neighbour_sets_not_from_the_walk() {
        // Sensed 0 and 1 (joined: the walk), neighbours {1, 2, 3, 4} and {0, 2, 5, 6}: sizes 4
        // and 4, one node (2) shared. N = (0.5 + 1)... with half a shared node as the prior:
        // p = mean degree 4 * (1 + 0.5) / (4 * 4) = 0.375. The share of sensed pairs that are
        // joined would say 1.
        let points: Vec<(f64, f64)> = (0..7).map(|i| (i as f64, 0.0)).collect();
        let edges = vec![
            edge(0, 1, 1.0),
            edge(0, 2, 2.0),
            edge(0, 3, 3.0),
            edge(0, 4, 4.0),
            edge(1, 2, 1.0),
            edge(1, 5, 4.0),
            edge(1, 6, 5.0),
        ];
        let map = map_of(&points, edges, &[0, 1]);
        let unknowns = Unknowns::of(&map);
        assert!((unknowns.density - 0.375).abs() < 1e-12, "{}", unknowns.density);
        // Every edge costs its length here.
        assert!((unknowns.cost_per_length[0] - 1.0).abs() < 1e-9);
        // No sensed node, no estimate: no optimism.
        let blind = map_of(&points, vec![], &[]);
        assert_eq!(Unknowns::of(&blind).density, 0.0);
    }

    /// A 10 x 10 lattice, 0.1 apart, every node sensed, each joined to its right and upper
    /// neighbour: every edge is 0.1 long, while few pairs are that close.
    fn lattice() -> PartialMap {
        let points: Vec<(f64, f64)> = (0..100).map(|i| ((i % 10) as f64 * 0.1, (i / 10) as f64 * 0.1)).collect();
        let mut edges = Vec::new();
        for i in 0..100u32 {
            if i % 10 < 9 {
                edges.push(edge(i, i + 1, 0.1));
            }
            if i / 10 < 9 {
                edges.push(edge(i, i + 10, 0.1));
            }
        }
        let all: Vec<u32> = (0..100).collect();
        map_of(&points, edges, &all)
    }

    #[test]
    fn short_edges_make_near_pairs_likely_and_far_ones_unlikely_where_the_map_says_so() {
        let unknowns = Unknowns::of(&lattice());
        let profile = unknowns.by_length.expect("a profile");
        assert!((profile.split - 0.1).abs() < 1e-9, "{profile:?}");
        assert!(profile.near > 10.0 && profile.far == 0.0, "{profile:?}");
        assert_eq!(unknowns.density_at(0.5), 0.0);
        assert!(unknowns.density_at(0.1) > 10.0 * unknowns.density.min(0.09), "{unknowns:?}");
        // Every pair joined (edges as long as pairs are apart): no profile, the uniform density.
        let points: Vec<(f64, f64)> =
            (0..12).map(|i| ((i * 7 % 12) as f64 / 12.0, (i * 5 % 12) as f64 / 12.0)).collect();
        let mut edges = Vec::new();
        for u in 0..12u32 {
            for v in u + 1..12 {
                edges.push(edge(u, v, 1.0));
            }
        }
        let all: Vec<u32> = (0..12).collect();
        let unknowns = Unknowns::of(&map_of(&points, edges, &all));
        assert_eq!(unknowns.by_length, None);
        assert_eq!(unknowns.density_at(0.01), unknowns.density_at(2.0));
    }

    #[test]
    fn routes_on_a_lattice_bend_and_on_a_line_do_not() {
        let lattice = lattice();
        // Routes along the lattice are between 1 and sqrt 2 times the straight line.
        let bend = route_bend(&lattice, 0.1);
        assert!(bend > 1.1 && bend < 2f64.sqrt(), "{bend}");
        assert_eq!(Unknowns::of(&lattice).by_length.map(|l| l.bend), Some(bend));
        let points: Vec<(f64, f64)> = (0..10).map(|i| (i as f64 * 0.1, 0.0)).collect();
        let edges = (0..9u32).map(|i| edge(i, i + 1, 0.1)).collect();
        let all: Vec<u32> = (0..10).collect();
        let line = map_of(&points, edges, &all);
        assert!((route_bend(&line, 0.1) - 1.0).abs() < 1e-9);
        // Too few pairs beyond the split: no bend.
        assert_eq!(route_bend(&line, 10.0), 1.0);
    }

    /// Robot at 0, goal 3 at (2, 0). Known route 0 - 1 - 2 - 3 around a detour (cost 10); node
    /// 4 at (1.5, 0) is a frontier reached for 1.5, whose edge to the goal (0.5 long) nobody has
    /// seen.
    fn detour_map() -> PartialMap {
        let points = [(0.0, 0.0), (0.0, 3.0), (2.0, 3.0), (2.0, 0.0), (1.5, 0.0)];
        let edges = vec![edge(0, 1, 3.0), edge(1, 2, 2.0), edge(2, 3, 5.0), edge(0, 4, 1.5)];
        map_of(&points, edges, &[0, 1, 2])
    }

    #[test]
    fn a_frontier_node_is_kept_when_a_look_there_is_expected_to_pay() {
        let map = detour_map();
        let paths = ShortestPaths::new(&map, NodeId(0), 0);
        let goal = NodeId(3);
        let hopeful = Unknowns { density: 0.5, cost_per_length: vec![1.0], by_length: None, mean_length: 2.375 };
        let list = candidates(&map, &paths, 0, goal, (2.0, 0.0), &hopeful, 0);
        // From 4: the goal at 0.5 with p = 0.5, else back through 0: worth less than the known
        // route's 10 - 1.5, more than the half chance of the short edge.
        assert_eq!(list[0].node, NodeId(4), "{list:?}");
        assert_eq!(list[0].c1, tcgre::cost_from_f64(1.5));
        assert!(list[0].c2 > tcgre::cost_from_f64(0.25) && list[0].c2 < tcgre::cost_from_f64(8.5), "{list:?}");
        assert_eq!(list[1], Candidate { node: goal, c1: tcgre::cost_from_f64(10.0), c2: 0 });
        // On a graph believed sparse the known route wins, as in the paper.
        let sparse = Unknowns { density: 0.05, ..hopeful.clone() };
        let list = candidates(&map, &paths, 0, goal, (2.0, 0.0), &sparse, 0);
        assert_eq!(list.iter().map(|c| c.node).collect::<Vec<_>>(), vec![goal]);
        // Where the map's edges are all short, a gap of 0.5 is hopeless beyond them and certain
        // within them (density 0.5 twice over).
        let short = |split| Unknowns {
            by_length: Some(LengthProfile { split, near: 2.0, far: 0.0, bend: 1.0 }),
            ..hopeful.clone()
        };
        let list = candidates(&map, &paths, 0, goal, (2.0, 0.0), &short(0.4), 0);
        assert_eq!(list.iter().map(|c| c.node).collect::<Vec<_>>(), vec![goal]);
        let list = candidates(&map, &paths, 0, goal, (2.0, 0.0), &short(0.6), 0);
        assert_eq!((list[0].node, list[0].c2), (NodeId(4), tcgre::cost_from_f64(0.5)));
    }

    #[test]
    fn frontier_nodes_beside_a_long_known_way_are_scored_at_a_discount_where_the_map_has_no_length_profile() {
        let map = detour_map();
        let paths = ShortestPaths::new(&map, NodeId(0), 0);
        let (goal, at) = (NodeId(3), (2.0, 0.0));
        // The known way costs 10, the straight line 2: a long way.
        let uniform = Unknowns { density: 0.5, cost_per_length: vec![1.0], by_length: None, mean_length: 2.375 };
        let four = map.local(NodeId(4)).unwrap() as usize;
        let value = expected_to_goal(&map, 0, goal, at, &uniform)[four];
        let list = candidates(&map, &paths, 0, goal, at, &uniform, 0);
        let c2 = tcgre::cost_from_f64(value * LOOK_DISCOUNT);
        assert_eq!(list[0], Candidate { node: NodeId(4), c1: tcgre::cost_from_f64(1.5), c2 }, "{list:?}");
        // A length profile that changes no density (both sides at the mean): the same values,
        // and no discount.
        let profiled = Unknowns {
            by_length: Some(LengthProfile { split: 1.0, near: 1.0, far: 1.0, bend: 1.0 }),
            ..uniform.clone()
        };
        assert_eq!(expected_to_goal(&map, 0, goal, at, &profiled)[four], value);
        let list = candidates(&map, &paths, 0, goal, at, &profiled, 0);
        assert_eq!(
            list[0],
            Candidate { node: NodeId(4), c1: tcgre::cost_from_f64(1.5), c2: tcgre::cost_from_f64(value) }
        );
        // A short known way (the straight line times at most LONG_WAY): no discount either.
        let mut short = detour_map();
        let outcome = short.merge(&MapDelta { nodes: vec![], sensed: vec![], edges: vec![edge(0, 3, 2.9)].into() });
        assert_eq!(outcome.rejected, 0);
        let paths = ShortestPaths::new(&short, NodeId(0), 0);
        assert_eq!(paths.cost_to(goal), Some(tcgre::cost_from_f64(2.9)));
        // (A denser graph believed, so that node 4 is still worth a look beside 2.9.)
        let dense = Unknowns { density: 0.9, ..uniform.clone() };
        let local = short.local(NodeId(4)).unwrap() as usize;
        let value = expected_to_goal(&short, 0, goal, at, &dense)[local];
        let c2 = candidates(&short, &paths, 0, goal, at, &dense, 0).iter().find(|c| c.node == NodeId(4)).map(|c| c.c2);
        assert_eq!(c2, Some(tcgre::cost_from_f64(value)), "the frontier node beside the short way, undiscounted");
    }

    #[test]
    fn an_unknown_goal_scores_frontier_nodes_between_the_straight_line_and_the_way_through_the_unknown() {
        let map = detour_map();
        let paths = ShortestPaths::new(&map, NodeId(0), 0);
        let far = (5.0, 0.0);
        let unknowns = Unknowns { density: 0.2, cost_per_length: vec![1.5], by_length: None, mean_length: 2.375 };
        let values = expected_to_goal(&map, 0, NodeId(9), far, &unknowns);
        let list = candidates(&map, &paths, 0, NodeId(9), far, &unknowns, 0);
        // Every frontier node the robot can reach (3 and 4), none of the sensed ones.
        let mut nodes: Vec<NodeId> = list.iter().map(|c| c.node).collect();
        nodes.sort();
        assert_eq!(nodes, vec![NodeId(3), NodeId(4)]);
        for c in &list {
            let local = map.local(c.node).unwrap();
            let line = 1.5 * dist(map.point_of(local), far);
            let through = 1.5 * (dist(map.point_of(local), far) + THROUGH_THE_UNKNOWN * 2.375);
            assert_eq!(c.c2, tcgre::cost_from_f64(values[local as usize]));
            assert!(values[local as usize] >= line - 1e-9 && values[local as usize] <= through + 1e-9, "{c:?}");
        }
        // A sensed node is worth its best known edge on.
        let v1 = values[map.local(NodeId(1)).unwrap() as usize];
        let best = (3.0 + values[0]).min(2.0 + values[2]);
        assert!((v1 - best).abs() < 1e-5, "{v1} {best}");
        // Certain edges: the straight line.
        let certain = Unknowns { density: 1.0, ..unknowns.clone() };
        let values = expected_to_goal(&map, 0, NodeId(9), far, &certain);
        assert!((values[4] - 1.5 * 3.5).abs() < 1e-9, "{values:?}");
    }

    #[test]
    fn explorers_may_wait_but_not_all_of_them() {
        let member = |robot: u32, node: u32, goal: u32| Member {
            robot,
            robot_type: 0,
            node: NodeId(node),
            goal: NodeId(goal),
            goal_point: (0.0, 0.0),
            finished: false,
        };
        let c = |node: u32, c1: i64| Candidate { node: NodeId(node), c1, c2: 100 };
        // Robot 0 explores, robot 1 heads for its goal: nobody may wait.
        let members = [member(0, 0, 9), member(1, 1, 5)];
        let mut lists = vec![vec![c(3, 10), c(4, 20)], vec![c(5, 10)]];
        assert_eq!(add_waits(&members, &mut lists, 2187), vec![false, false]);
        assert_eq!(lists[0].len(), 2);
        // Two explorers: each gets its own node, scored at a twentieth of its best move.
        let members = [member(0, 0, 9), member(1, 1, 8)];
        let mut lists = vec![vec![c(3, 10), c(4, 20)], vec![c(5, 40)]];
        assert_eq!(add_waits(&members, &mut lists, 2187), vec![true, true]);
        assert_eq!(
            lists[0].last(),
            Some(&Candidate { node: NodeId(0), c1: 0, c2: tcgre::cost_from_f64(tcgre::cost_to_f64(110) * WAIT_SHARE) })
        );
        assert_eq!(lists[1].last().unwrap().node, NodeId(1));
    }
}
