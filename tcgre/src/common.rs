//! Pieces the solvers share: problem validation, per-robot tracks assembled into a
//! [`JointPlan`], per-type move lists, and an exact maximum-weight matching over robots.

use crate::dist::{DistanceCache, Path, TableId};
use crate::model::{Cost, Graph, JointPlan, Node, Problem, Support};
use crate::SolveError;
use std::hash::Hasher;

/// Checks what every solver needs: nodes in range and frozen robots at their goals.
pub(crate) fn validate(problem: &Problem) -> Result<(), SolveError> {
    let n_nodes = problem.graph.n_nodes;
    for (robot_idx, robot) in problem.robots.iter().enumerate() {
        if robot.start as usize >= n_nodes || robot.goal as usize >= n_nodes {
            return Err(SolveError::Unreachable { robot: robot_idx, start: robot.start, goal: robot.goal });
        }
        if robot.frozen && robot.start != robot.goal {
            return Err(SolveError::FrozenOffGoal { robot: robot_idx });
        }
    }
    Ok(())
}

/// Binds `cache` to the problem's graph and returns, per robot, its table toward its goal
/// crossing alone; fails if a robot cannot reach its goal.
pub(crate) fn goal_tables(problem: &Problem, cache: &mut DistanceCache) -> Result<Vec<TableId>, SolveError> {
    validate(problem)?;
    cache.bind(&problem.graph);
    let mut ids = Vec::with_capacity(problem.robots.len());
    for (robot_idx, robot) in problem.robots.iter().enumerate() {
        let id = cache.ensure_alone(&problem.graph, robot.robot_type, robot.goal);
        if cache.get(id).cost(robot.start).is_none() {
            return Err(SolveError::Unreachable { robot: robot_idx, start: robot.start, goal: robot.goal });
        }
        ids.push(id);
    }
    Ok(ids)
}

/// One robot's timeline while a plan is being built.
#[derive(Clone, Debug)]
pub(crate) struct Track {
    pub nodes: Vec<Node>,
    pub edges: Vec<Option<u32>>,
}

impl Track {
    pub fn new(start: Node) -> Track {
        Track { nodes: vec![start], edges: Vec::new() }
    }

    pub fn position(&self) -> Node {
        *self.nodes.last().expect("a track has a start")
    }

    /// Steps so far.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    pub fn wait(&mut self, n_steps: usize) {
        let here = self.position();
        for _ in 0..n_steps {
            self.nodes.push(here);
            self.edges.push(None);
        }
    }

    pub fn cross(&mut self, edge_idx: u32, to: Node) {
        self.nodes.push(to);
        self.edges.push(Some(edge_idx));
    }

    /// Appends `path`, which must start where the track is.
    pub fn follow(&mut self, path: &Path) {
        debug_assert_eq!(path.nodes.first().copied(), Some(self.position()));
        for (&edge_idx, &node) in path.edges.iter().zip(&path.nodes[1..]) {
            self.cross(edge_idx, node);
        }
    }
}

/// What `path` costs `robot_type` crossing alone.
pub(crate) fn path_cost(graph: &Graph, robot_type: usize, path: &Path) -> Cost {
    path.edges.iter().map(|&e| graph.edges[e as usize].cost[robot_type]).sum()
}

/// Pads every track with waits to the longest one and builds the plan.
pub(crate) fn assemble(mut tracks: Vec<Track>, mut supports: Vec<Support>) -> JointPlan {
    let length = tracks.iter().map(Track::len).max().unwrap_or(0);
    for track in &mut tracks {
        let missing = length - track.len();
        track.wait(missing);
    }
    supports.sort();
    let (paths, edges) = tracks.into_iter().map(|t| (t.nodes, t.edges)).unzip();
    JointPlan { paths, edges, supports }
}

/// Adds the supports a finished plan allows without changing any move: in every step, a robot
/// crossing a risky edge unsupported and a robot staying on one of its support nodes, neither
/// already in a support, with `c_hat < c`; largest saving first, then lowest receiver, then
/// lowest supporter. Lowers `robot_costs` accordingly.
pub(crate) fn add_incidental_supports(problem: &Problem, plan: &mut JointPlan, robot_costs: &mut [Cost]) {
    let graph = &problem.graph;
    let n_robots = problem.robots.len();
    let mut added = Vec::new();
    let mut in_support = vec![false; n_robots];
    let mut candidates = Vec::new();
    for step in 0..plan.n_steps() {
        in_support.iter_mut().for_each(|busy| *busy = false);
        for support in plan.supports.iter().filter(|s| s.step == step) {
            in_support[support.receiver] = true;
            in_support[support.supporter] = true;
        }
        candidates.clear();
        for receiver in (0..n_robots).filter(|&r| !in_support[r]) {
            let Some(edge) = plan.edges[receiver][step] else { continue };
            if !graph.edges[edge as usize].is_risky() {
                continue;
            }
            let free_stayers =
                (0..n_robots).filter(|&s| s != receiver && !in_support[s] && plan.edges[s][step].is_none());
            for supporter in free_stayers {
                let node = plan.paths[supporter][step];
                let receiver_type = problem.robots[receiver].robot_type;
                let saving = support_saving(graph, edge, receiver_type, problem.robots[supporter].robot_type, node);
                if saving > 0 {
                    candidates.push((std::cmp::Reverse(saving), receiver, supporter, edge, node));
                }
            }
        }
        candidates.sort_unstable();
        for &(std::cmp::Reverse(saving), receiver, supporter, edge, support_node) in &candidates {
            if in_support[receiver] || in_support[supporter] {
                continue;
            }
            in_support[receiver] = true;
            in_support[supporter] = true;
            robot_costs[receiver] -= saving;
            added.push(Support { step, receiver, supporter, edge, support_node });
        }
    }
    plan.supports.extend(added);
    plan.supports.sort();
}

/// One way to leave a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct MoveOption {
    pub edge: u32,
    pub to: Node,
    pub cost: Cost,
    pub risky: bool,
}

/// For every robot type and node, the moves out of the node in adjacency order (lowest
/// neighbour, then lowest edge index). Self-loops are left out: a plan cannot use them.
#[derive(Clone, Debug)]
pub(crate) struct MoveLists {
    n_nodes: usize,
    lists: Vec<Vec<MoveOption>>,
}

impl MoveLists {
    /// Builds lists for the types in `types_used` (bit set); other types get empty lists.
    pub fn new(graph: &Graph, types_used: u64) -> MoveLists {
        let mut lists = Vec::with_capacity(graph.n_types * graph.n_nodes);
        for robot_type in 0..graph.n_types {
            for node in 0..graph.n_nodes as Node {
                if types_used & (1u64 << robot_type) == 0 {
                    lists.push(Vec::new());
                    continue;
                }
                lists.push(
                    graph
                        .neighbours(node)
                        .iter()
                        .filter(|&&(to, _)| to != node)
                        .map(|&(to, edge_idx)| {
                            let edge = &graph.edges[edge_idx as usize];
                            MoveOption { edge: edge_idx, to, cost: edge.cost[robot_type], risky: edge.is_risky() }
                        })
                        .collect(),
                );
            }
        }
        MoveLists { n_nodes: graph.n_nodes, lists }
    }

    #[inline]
    pub fn at(&self, robot_type: usize, node: Node) -> &[MoveOption] {
        &self.lists[robot_type * self.n_nodes + node as usize]
    }
}

/// Bit set of the robot types of `problem`'s robots.
pub(crate) fn types_used(problem: &Problem) -> u64 {
    problem.robots.iter().fold(0u64, |mask, r| mask | (1u64 << r.robot_type))
}

/// The saving when a robot of `receiver_type` crossing `edge_idx` is supported by a robot of
/// `supporter_type` standing still on `supporter_node`; 0 if that is not a valid support.
#[inline]
pub(crate) fn support_saving(
    graph: &Graph,
    edge_idx: u32,
    receiver_type: usize,
    supporter_type: usize,
    supporter_node: Node,
) -> Cost {
    let edge = &graph.edges[edge_idx as usize];
    if !edge.support.contains(&supporter_node) {
        return 0;
    }
    let alone = edge.cost[receiver_type];
    match edge.supported_cost(graph.n_types, receiver_type, supporter_type) {
        Some(supported) if supported < alone => alone - supported,
        _ => 0,
    }
}

/// Robots above which [`max_weight_matching`] switches from the exact search to a greedy one.
pub(crate) const EXACT_MATCHING_LIMIT: usize = 14;

/// A maximum-weight matching of robots `0..n_robots` given positive-weight pairs
/// `(a, b, weight)` with `a < b`. Exact (memoised search over subsets of the robots that occur in
/// some pair) up to [`EXACT_MATCHING_LIMIT`] such robots, greedy by weight above. Ties go to the
/// matching found first when robots are considered in increasing id, leaving a robot unmatched
/// before matching it, and partners in increasing id; the result is sorted.
pub(crate) fn max_weight_matching(n_robots: usize, pairs: &[(usize, usize, Cost)]) -> Vec<(usize, usize)> {
    let mut involved: Vec<usize> = pairs.iter().flat_map(|&(a, b, _)| [a, b]).collect();
    involved.sort_unstable();
    involved.dedup();
    if involved.is_empty() {
        return Vec::new();
    }
    if involved.len() > EXACT_MATCHING_LIMIT {
        return greedy_matching(n_robots, pairs);
    }
    let k = involved.len();
    let local = |robot: usize| involved.binary_search(&robot).expect("robot occurs in a pair");
    let mut weight = vec![vec![0 as Cost; k]; k];
    for &(a, b, w) in pairs {
        let (la, lb) = (local(a), local(b));
        if w > weight[la][lb] {
            weight[la][lb] = w;
            weight[lb][la] = w;
        }
    }
    let full = (1usize << k) - 1;
    let mut memo: Vec<Option<Cost>> = vec![None; 1 << k];
    fn best(mask: usize, weight: &[Vec<Cost>], memo: &mut [Option<Cost>]) -> Cost {
        if mask == 0 {
            return 0;
        }
        if let Some(value) = memo[mask] {
            return value;
        }
        let first = mask.trailing_zeros() as usize;
        let rest = mask & !(1 << first);
        let mut value = best(rest, weight, memo);
        let mut others = rest;
        while others != 0 {
            let other = others.trailing_zeros() as usize;
            others &= others - 1;
            if weight[first][other] > 0 {
                let candidate = weight[first][other] + best(rest & !(1 << other), weight, memo);
                if candidate > value {
                    value = candidate;
                }
            }
        }
        memo[mask] = Some(value);
        value
    }
    let mut matching = Vec::new();
    let mut mask = full;
    while mask != 0 {
        let target = best(mask, &weight, &mut memo);
        let first = mask.trailing_zeros() as usize;
        let rest = mask & !(1 << first);
        if best(rest, &weight, &mut memo) == target {
            mask = rest;
            continue;
        }
        let mut others = rest;
        let mut chosen = None;
        while others != 0 {
            let other = others.trailing_zeros() as usize;
            others &= others - 1;
            if weight[first][other] > 0
                && weight[first][other] + best(rest & !(1 << other), &weight, &mut memo) == target
            {
                chosen = Some(other);
                break;
            }
        }
        let other = chosen.expect("the optimum is reached by some choice");
        matching.push((involved[first], involved[other]));
        mask = rest & !(1 << other);
    }
    matching.sort_unstable();
    matching
}

fn greedy_matching(n_robots: usize, pairs: &[(usize, usize, Cost)]) -> Vec<(usize, usize)> {
    let mut order: Vec<(usize, usize, Cost)> = pairs.to_vec();
    order.sort_by_key(|&(a, b, w)| (std::cmp::Reverse(w), a, b));
    let mut taken = vec![false; n_robots];
    let mut matching = Vec::new();
    for (a, b, _) in order {
        if !taken[a] && !taken[b] {
            taken[a] = true;
            taken[b] = true;
            matching.push((a, b));
        }
    }
    matching.sort_unstable();
    matching
}

/// A multiplicative hasher for u64 state keys. Maps using it are only probed, never
/// iterated, so their order cannot reach a result.
#[derive(Default)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &byte in bytes {
            self.0 = (self.0.rotate_left(8) ^ u64::from(byte)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        }
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (value ^ (value >> 29)).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 ^= self.0 >> 32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_prefers_total_weight() {
        // Greedy would take (1, 2) with 5 and stop; the optimum takes (0, 1) and (2, 3).
        let pairs = [(0, 1, 4), (1, 2, 5), (2, 3, 4)];
        assert_eq!(max_weight_matching(4, &pairs), vec![(0, 1), (2, 3)]);
        assert_eq!(greedy_matching(4, &pairs), vec![(1, 2)]);
        assert_eq!(max_weight_matching(4, &[]), vec![]);
        assert_eq!(max_weight_matching(3, &[(0, 2, 1)]), vec![(0, 2)]);
    }
}
