//! Property tests on random small instances: every solver's plan re-checks to exactly the cost
//! it reports, JSG is optimal (against an independent brute force built on `charge_step`) and
//! never worse than the others, and CES and RHOC-A* never do worse than no coordination.

use proptest::prelude::*;
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};
use tcgre::dist::DistanceCache;
use tcgre::exact::{ExactOptions, Outcome};
use tcgre::jsg::JsgOptions;
use tcgre::{charge_step, check_plan, nocoord, Cost, Edge, Graph, Node, Problem, Robot, Solution, SupportClaim};

/// splitmix64: a tiny deterministic generator so an instance is a pure function of its seed.
struct SplitMix(tcgre::splitmix::SplitMix64);

impl SplitMix {
    fn new(seed: u64) -> SplitMix {
        SplitMix(tcgre::splitmix::SplitMix64(seed))
    }

    fn below(&mut self, bound: u64) -> u64 {
        self.0.next_u64() % bound
    }

    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
}

/// A random connected instance: a random spanning tree plus extra edges (a few parallel edges
/// and self-loops included), risky edges with one or two support nodes anywhere, per-type costs
/// with some zero, `c_hat` per type pair with some at or above the cost, and sometimes a frozen
/// robot at its goal.
fn instance(seed: u64, n_nodes: usize, n_types: usize, n_robots: usize) -> Problem {
    let mut rng = SplitMix::new(seed);
    let mut pairs: Vec<(Node, Node)> = Vec::new();
    for node in 1..n_nodes as u64 {
        pairs.push((rng.below(node) as Node, node as Node));
    }
    for u in 0..n_nodes as Node {
        for v in u + 1..n_nodes as Node {
            if rng.chance(30) {
                pairs.push((u, v));
            }
        }
    }
    if rng.chance(20) {
        let (u, v) = pairs[rng.below(pairs.len() as u64) as usize];
        pairs.push((v, u));
    }
    if rng.chance(10) {
        let node = rng.below(n_nodes as u64) as Node;
        pairs.push((node, node));
    }
    let scale = tcgre::COST_SCALE / 10;
    let edges = pairs
        .into_iter()
        .map(|(u, v)| {
            let cost: Vec<Cost> =
                (0..n_types).map(|_| if rng.chance(5) { 0 } else { (1 + rng.below(20) as Cost) * scale }).collect();
            let risky = rng.chance(40);
            let support: Vec<Node> = if risky {
                let mut s = vec![rng.below(n_nodes as u64) as Node];
                if rng.chance(40) {
                    s.push(rng.below(n_nodes as u64) as Node);
                }
                s
            } else {
                vec![]
            };
            let c_hat = if risky {
                (0..n_types * n_types)
                    .map(|slot| {
                        let alone = cost[slot / n_types];
                        if rng.chance(20) {
                            alone + rng.below(3) as Cost * scale
                        } else {
                            (rng.below(alone as u64 / scale as u64 + 1) as Cost) * scale
                        }
                    })
                    .collect()
            } else {
                vec![]
            };
            Edge { u, v, cost, support, c_hat }
        })
        .collect();
    let graph = Graph::new(n_nodes, n_types, edges);
    let mut robots: Vec<Robot> = (0..n_robots)
        .map(|_| Robot {
            robot_type: rng.below(n_types as u64) as usize,
            start: rng.below(n_nodes as u64) as Node,
            goal: rng.below(n_nodes as u64) as Node,
            frozen: false,
        })
        .collect();
    if n_robots >= 2 && rng.chance(20) {
        let robot = &mut robots[rng.below(n_robots as u64) as usize];
        robot.start = robot.goal;
        robot.frozen = true;
    }
    Problem { graph, robots }
}

fn assert_rechecks(problem: &Problem, solution: &Solution, solver: &str) {
    let checked = check_plan(problem, &solution.plan).unwrap_or_else(|e| panic!("{solver}: invalid plan: {e}"));
    assert_eq!(checked.total, solution.total_cost, "{solver}: total");
    assert_eq!(checked.per_robot, solution.robot_costs, "{solver}: per robot");
    assert_eq!(solution.robot_costs.iter().sum::<Cost>(), solution.total_cost, "{solver}: sum");
}

/// An exact optimum computed independently of the solvers: Dijkstra over joint states whose
/// step costs come from `charge_step`, minimised over every possible set of support claims.
fn brute_force_optimum(problem: &Problem) -> Cost {
    let graph = &problem.graph;
    let robots = &problem.robots;
    let n_robots = robots.len();
    let types: Vec<usize> = robots.iter().map(|r| r.robot_type).collect();
    let start: Vec<Node> = robots.iter().map(|r| r.start).collect();
    let goal: Vec<Node> = robots.iter().map(|r| r.goal).collect();
    let mut best: BTreeMap<Vec<Node>, Cost> = BTreeMap::new();
    let mut heap = BinaryHeap::new();
    best.insert(start.clone(), 0);
    heap.push(Reverse((0, start)));
    while let Some(Reverse((g, positions))) = heap.pop() {
        if best.get(&positions).is_some_and(|&b| b < g) {
            continue;
        }
        if positions == goal {
            return g;
        }
        // Per robot: stay, or any incident non-loop edge (frozen robots only stay).
        let options: Vec<Vec<Option<(u32, Node)>>> = (0..n_robots)
            .map(|r| {
                let mut list = vec![None];
                if !robots[r].frozen {
                    for &(to, e) in graph.neighbours(positions[r]) {
                        if to != positions[r] {
                            list.push(Some((e, to)));
                        }
                    }
                }
                list
            })
            .collect();
        let mut choice = vec![0usize; n_robots];
        loop {
            let moves: Vec<Option<u32>> = (0..n_robots).map(|r| options[r][choice[r]].map(|(e, _)| e)).collect();
            if moves.iter().any(Option::is_some) {
                // Every robot crossing a risky edge names one staying robot as supporter, or
                // none; charge_step rejects what is invalid and prices the rest.
                let receivers: Vec<usize> =
                    (0..n_robots).filter(|&r| moves[r].is_some_and(|e| graph.edges[e as usize].is_risky())).collect();
                let stayers: Vec<usize> = (0..n_robots).filter(|&r| moves[r].is_none()).collect();
                let mut step_best = Cost::MAX;
                let mut claim_choice = vec![0usize; receivers.len()];
                loop {
                    let claims: Vec<SupportClaim> = receivers
                        .iter()
                        .zip(&claim_choice)
                        .filter(|(_, &c)| c > 0)
                        .map(|(&r, &c)| SupportClaim { receiver: r, supporter: stayers[c - 1] })
                        .collect();
                    let charge = charge_step(graph, &types, &positions, &moves, &claims, &|_, _| true);
                    step_best = step_best.min(charge.total());
                    let mut level = 0;
                    while level < receivers.len() {
                        claim_choice[level] += 1;
                        if claim_choice[level] <= stayers.len() {
                            break;
                        }
                        claim_choice[level] = 0;
                        level += 1;
                    }
                    if level == receivers.len() {
                        break;
                    }
                }
                let next: Vec<Node> =
                    (0..n_robots).map(|r| options[r][choice[r]].map_or(positions[r], |(_, to)| to)).collect();
                let cost = g + step_best;
                if best.get(&next).is_none_or(|&b| cost < b) {
                    best.insert(next.clone(), cost);
                    heap.push(Reverse((cost, next)));
                }
            }
            let mut level = 0;
            while level < n_robots {
                choice[level] += 1;
                if choice[level] < options[level].len() {
                    break;
                }
                choice[level] = 0;
                level += 1;
            }
            if level == n_robots {
                break;
            }
        }
    }
    panic!("goal state unreachable in a connected instance");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn solvers_are_valid_and_ordered(
        seed in any::<u64>(),
        n_nodes in 3usize..=8,
        n_types in 1usize..=3,
        n_robots in 1usize..=3,
    ) {
        let problem = instance(seed, n_nodes, n_types, n_robots);
        let no_coordination = nocoord::no_coordination_solution(&problem).unwrap();
        assert_rechecks(&problem, &no_coordination, "nocoord");
        prop_assert_eq!(no_coordination.total_cost, nocoord::no_coordination_cost(&problem).unwrap());

        let jsg = tcgre::jsg::solve(&problem, &JsgOptions::default()).unwrap();
        assert_rechecks(&problem, &jsg, "jsg");
        let ces = tcgre::ces::solve(&problem).unwrap();
        assert_rechecks(&problem, &ces, "ces");
        prop_assert!(jsg.total_cost <= ces.total_cost);
        prop_assert!(ces.total_cost <= no_coordination.total_cost);
        for horizon in [1, 3] {
            let rhoca = tcgre::rhoca::solve(&problem, horizon).unwrap();
            assert_rechecks(&problem, &rhoca, "rhoca");
            prop_assert!(jsg.total_cost <= rhoca.total_cost);
            prop_assert!(rhoca.total_cost <= no_coordination.total_cost);
        }
        prop_assert!(jsg.total_cost <= no_coordination.total_cost);
        if n_robots == 1 {
            prop_assert_eq!(jsg.total_cost, no_coordination.total_cost);
        }
    }

    #[test]
    fn jsg_is_optimal(seed in any::<u64>(), n_nodes in 3usize..=6, n_types in 1usize..=2, n_robots in 1usize..=3) {
        let problem = instance(seed, n_nodes, n_types, n_robots);
        let jsg = tcgre::jsg::solve(&problem, &JsgOptions::default()).unwrap();
        prop_assert_eq!(jsg.total_cost, brute_force_optimum(&problem));
    }

    #[test]
    fn exact_is_optimal(seed in any::<u64>(), n_nodes in 3usize..=7, n_types in 1usize..=3, n_robots in 1usize..=4) {
        let problem = instance(seed, n_nodes, n_types, n_robots);
        let optimum = brute_force_optimum(&problem);
        let exact = tcgre::exact::solve_with(&problem, 1 << 22, &mut DistanceCache::new()).unwrap();
        assert_rechecks(&problem, &exact, "exact");
        prop_assert_eq!(exact.total_cost, optimum);
        let relaxation = tcgre::exact::relaxation_bound(&problem, &mut DistanceCache::new()).unwrap();
        prop_assert!(relaxation <= optimum);
        // Told of a plan of the optimal cost, it proves that nothing is cheaper; told of a
        // dearer one, it finds the optimum; out of budget, it bounds the optimum from below.
        let bounded = |upper_bound, max_states| {
            let options = ExactOptions { max_states, upper_bound };
            tcgre::exact::search(&problem, &options, &mut DistanceCache::new()).unwrap()
        };
        prop_assert_eq!(bounded(Some(optimum), 1 << 22), Outcome::BoundIsOptimal);
        match bounded(Some(optimum + 1), 1 << 22) {
            Outcome::Optimal(found) => prop_assert_eq!(found.total_cost, optimum),
            other => prop_assert!(false, "{:?}", other),
        }
        match bounded(None, 2) {
            Outcome::Unfinished { lower_bound } => prop_assert!(relaxation <= lower_bound && lower_bound <= optimum),
            Outcome::Optimal(found) => prop_assert_eq!(found.total_cost, optimum),
            Outcome::BoundIsOptimal => prop_assert!(false, "no bound was given"),
        }
    }

    #[test]
    fn larger_teams_stay_valid(
        seed in any::<u64>(),
        n_nodes in 4usize..=10,
        n_types in 1usize..=3,
        n_robots in 4usize..=7,
    ) {
        let problem = instance(seed, n_nodes, n_types, n_robots);
        let no_coordination = nocoord::no_coordination_cost(&problem).unwrap();
        let ces = tcgre::ces::solve(&problem).unwrap();
        assert_rechecks(&problem, &ces, "ces");
        prop_assert!(ces.total_cost <= no_coordination);
        let rhoca = tcgre::rhoca::solve(&problem, 3).unwrap();
        assert_rechecks(&problem, &rhoca, "rhoca");
        prop_assert!(rhoca.total_cost <= no_coordination);
        // With no room for the pair searches' tables: one table per robot, same guarantees.
        let options = tcgre::rhoca::RhocaOptions { table_budget: 0, ..Default::default() };
        let local = tcgre::rhoca::solve_with_options(&problem, &options, &mut DistanceCache::new()).unwrap();
        assert_rechecks(&problem, &local, "rhoca, over its table budget");
        prop_assert!(local.total_cost <= no_coordination);
        let options = ExactOptions { max_states: 200_000, upper_bound: None };
        match tcgre::exact::search(&problem, &options, &mut DistanceCache::new()).unwrap() {
            Outcome::Optimal(exact) => {
                assert_rechecks(&problem, &exact, "exact");
                prop_assert!(exact.total_cost <= ces.total_cost.min(rhoca.total_cost));
            }
            Outcome::Unfinished { lower_bound } => prop_assert!(lower_bound <= ces.total_cost.min(rhoca.total_cost)),
            Outcome::BoundIsOptimal => prop_assert!(false, "no bound was given"),
        }
    }

    #[test]
    fn over_its_table_budget_rhoca_still_coordinates(seed in any::<u64>(), n_nodes in 5usize..=12, n_robots in 3usize..=8) {
        // Following each pair's best coordination must find savings where they are plain: it is
        // never worse than no coordination, and on some instances strictly better.
        let problem = instance(seed, n_nodes, 2, n_robots);
        let no_coordination = nocoord::no_coordination_cost(&problem).unwrap();
        let options = tcgre::rhoca::RhocaOptions { table_budget: 0, ..Default::default() };
        let local = tcgre::rhoca::solve_with_options(&problem, &options, &mut DistanceCache::new()).unwrap();
        assert_rechecks(&problem, &local, "rhoca, over its table budget");
        prop_assert!(local.total_cost <= no_coordination);
        let ces = tcgre::ces::solve(&problem).unwrap();
        if ces.total_cost < no_coordination && ces.plan.supports.len() == 1 {
            // One coordination pays from the starts: following it must pay too.
            prop_assert!(local.total_cost < no_coordination, "local {} ces {} alone {}", local.total_cost, ces.total_cost, no_coordination);
        }
    }

    #[test]
    fn a_shared_cache_changes_nothing(seed in any::<u64>(), n_nodes in 3usize..=8, n_robots in 2usize..=3) {
        // The Alg. 2 pattern: one cache, one graph, many goal combinations.
        let mut problem = instance(seed, n_nodes, 2, n_robots);
        let mut cache = DistanceCache::new();
        let mut rng = SplitMix::new(seed ^ 0x5555);
        for _ in 0..4 {
            for robot in problem.robots.iter_mut().filter(|r| !r.frozen) {
                robot.goal = rng.below(n_nodes as u64) as Node;
            }
            prop_assert_eq!(
                tcgre::ces::solve_with(&problem, &mut cache).unwrap(),
                tcgre::ces::solve(&problem).unwrap()
            );
            prop_assert_eq!(
                tcgre::rhoca::solve_with(&problem, 2, &mut cache).unwrap(),
                tcgre::rhoca::solve(&problem, 2).unwrap()
            );
            prop_assert_eq!(
                tcgre::jsg::solve_with(&problem, &JsgOptions::default(), &mut cache).unwrap(),
                tcgre::jsg::solve(&problem, &JsgOptions::default()).unwrap()
            );
            prop_assert_eq!(
                nocoord::no_coordination_cost_with(&problem, &mut cache).unwrap(),
                nocoord::no_coordination_cost(&problem).unwrap()
            );
        }
    }
}

/// Found by `over_its_table_budget_rhoca_still_coordinates` (seed 9057964871253990105): over
/// its table budget RHOC-A* left out supporters frozen at their goals, whose type no moving
/// robot had, so robot 0 never took the support robot 2 offers from node 0 (CES: 1.6, alone 1.9).
#[test]
fn over_its_table_budget_rhoca_takes_a_frozen_robot_s_support() {
    let problem = instance(9057964871253990105, 5, 2, 3);
    assert!(problem.robots[2].frozen);
    let no_coordination = nocoord::no_coordination_cost(&problem).unwrap();
    let options = tcgre::rhoca::RhocaOptions { table_budget: 0, ..Default::default() };
    let local = tcgre::rhoca::solve_with_options(&problem, &options, &mut DistanceCache::new()).unwrap();
    assert_rechecks(&problem, &local, "rhoca, over its table budget");
    assert_eq!(local.plan.supports.len(), 1);
    assert!(local.total_cost < no_coordination, "local {} alone {no_coordination}", local.total_cost);
}
