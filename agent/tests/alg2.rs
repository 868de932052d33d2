//! Alg. 2's pruning is exact: solving the combinations by increasing lower bound and stopping
//! once the bound passes the best score chooses what solving every combination chooses, for the
//! paper's parts and for hpr-plus's (its candidates and its waits), with either solver.

use agent::algorithms::plus::{ExpectedCostCandidates, ExplorersTakeTurns, Unknowns, C3_WEIGHT};
use agent::map::PartialMap;
use agent::planner::{coordinate, Alg2, FrontierCandidates, Member, NoWaits, PlanCache, MAX_COMBINATIONS};
use protocol::{EdgeInfo, MapDelta, NodeId, NodeInfo};

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
}

/// A random map: `n` nodes in the unit square, edges with probability 0.35 (a chain keeps it
/// connected), a third of them risky with one support node, two robot types; the first
/// `sensed` nodes are sensed, the rest known through them or not at all.
fn random_map(seed: u64, n: u32, sensed: u32) -> PartialMap {
    let mut rng = agent::Stream::new(seed);
    let points: Vec<(f64, f64)> = (0..n).map(|_| (rng.unit(), rng.unit())).collect();
    let mut edges = Vec::new();
    for u in 0..n {
        for v in u + 1..n {
            if v == u + 1 || rng.unit() < 0.35 {
                let len = dist(points[u as usize], points[v as usize]).max(0.01);
                let base = tcgre::cost_from_f64(len);
                let risky = rng.unit() < 0.33;
                let cost = if risky { vec![3 * base, 2 * base] } else { vec![base, base + base / 5] };
                let (support, c_hat) = if risky {
                    let s = NodeId(rng.below(u64::from(n)) as u32);
                    (vec![s], cost.iter().flat_map(|&c| [c / 2, c / 2]).collect())
                } else {
                    (vec![], vec![])
                };
                edges.push(EdgeInfo { u: NodeId(u), v: NodeId(v), cost, support, c_hat });
            }
        }
    }
    let sensed_ids: Vec<NodeId> = (0..sensed).map(NodeId).collect();
    let edges: Vec<EdgeInfo> = edges.into_iter().filter(|e| e.u.0 < sensed || e.v.0 < sensed).collect();
    let mut known: Vec<u32> = edges.iter().flat_map(|e| [e.u.0, e.v.0]).collect();
    known.sort_unstable();
    known.dedup();
    let nodes =
        known.iter().map(|&i| NodeInfo { id: NodeId(i), x: points[i as usize].0, y: points[i as usize].1 }).collect();
    let mut map = PartialMap::new(2);
    let outcome = map.merge(&MapDelta { nodes, sensed: sensed_ids, edges: edges.into() });
    assert_eq!(outcome.rejected, 0);
    map
}

#[test]
fn pruned_alg2_chooses_what_solving_every_combination_chooses() {
    let mut compared = 0;
    for seed in 0..300u64 {
        let map = random_map(seed, 14, 6 + (seed % 5) as u32);
        let mut rng = agent::Stream::new(seed ^ 0xabc);
        let n_members = 2 + (seed % 4) as usize;
        let members: Vec<Member> = (0..n_members)
            .map(|r| {
                let node = NodeId(rng.below(6) as u32);
                let goal = NodeId(rng.below(14) as u32);
                let point = map.point(goal).unwrap_or((rng.unit(), rng.unit()));
                Member {
                    robot: r as u32,
                    robot_type: r % 2,
                    node,
                    goal,
                    goal_point: point,
                    finished: r == 1 && seed % 3 == 0,
                }
            })
            .collect();
        let unknowns = Unknowns::of(&map);
        let plus_candidates = ExpectedCostCandidates { unknowns: &unknowns };
        for plus in [false, true] {
            for solver in ["rhoca", "ces"].map(|n| tcgre::solvers::find(n).unwrap()) {
                let mut stream = agent::Stream::new(1);
                let mut decide = |epsilon| {
                    let mut cache = PlanCache::default();
                    let paper = Alg2 {
                        alpha: 1.0,
                        epsilon,
                        candidate_cap: 3,
                        max_combinations: MAX_COMBINATIONS,
                        solver,
                        horizon: 3,
                        candidates: &FrontierCandidates,
                        waits: &NoWaits,
                    };
                    let config = if plus {
                        Alg2 {
                            alpha: 1.0 * C3_WEIGHT,
                            candidates: &plus_candidates,
                            waits: &ExplorersTakeTurns,
                            ..paper
                        }
                    } else {
                        paper
                    };
                    coordinate(&map, &mut cache, &members, &config, &mut stream)
                };
                let pruned = decide(None);
                // Epsilon 1 always takes the best, but scores every combination to do so.
                let every = decide(Some(1.0));
                assert_eq!(pruned, every, "seed {seed}, plus {plus}, {}", solver.name);
                compared += usize::from(every.as_ref().is_some_and(|d| d.combinations > 1));
            }
        }
    }
    assert!(compared > 100, "only {compared} decisions had a choice to make");
}
