//! Tests of the crossings, the reaches and the pairing against tables and brute force.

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
        prop_assert_eq!(crossings.table_count(&problem), crossings.tables(&problem).len());
        let cache = &cache;
        let goal: Vec<&DistanceTable> = goal_ids.iter().map(|&id| cache.get(id)).collect();
        let candidates = PairCandidates::new(&problem, cache, crossings, goal.clone());
        // The same from reaches (no tables toward the crossings), through one memo.
        let mut memo = CoordMemo::default();
        let pairing = Pairing::new(&problem, goal, Crossings::find_shared(&problem, cache, &goal_ids, &mut memo));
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
                        prop_assert_eq!(pairing.pair_value(&mut memo, a, b, pa, pb), expected.0);
                        let paying = pairing.paying_pairs(&mut memo, &positions);
                        let found = paying.iter().find(|p| (p.0, p.1) == (a, b)).map(|&(_, _, value, receiver, index)| {
                            let supporter_type = robots[if receiver == a { b } else { a }].robot_type;
                            let c = pairing.crossing(receiver, index, supporter_type);
                            (value, Some((receiver, c.edge, c.from, c.to, c.support_node)))
                        });
                        prop_assert_eq!(found.unwrap_or((expected.0, None)), expected);
                        // Every pair listed is one whose best coordination pays.
                        for &(x, y, value, _, _) in &paying {
                            prop_assert_eq!(value, brute_force(&problem, x, y, (positions[x], positions[y])).0);
                        }
                    }
                }
            }
        }
    }
}
