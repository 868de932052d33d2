//! One Alg. 2 re-plan for a 7-robot group: 20 nodes, the merged map of what the seven robots
//! sense at their starts, every goal still unknown, k = 3 candidates each, so 3^7 = 2187
//! sub-goal combinations, each solved with the chosen TCGRE solver.
//!
//! And one on a road-like map (issue 21): a 64x64 grid with 30% of its edges removed, 20% of
//! the rest risky, three robot types, 256 robots; the group is robot 0 and the 15 robots
//! nearest to it, on the merged map of what they sense at their starts (5 cells), k = 3.

use agent::map::PartialMap;
use agent::planner::{candidates, coordinate, Alg2, FrontierCandidates, Member, NoWaits, PlanCache, ShortestPaths};
use criterion::{criterion_group, criterion_main, Criterion};
use protocol::NodeId;
use scenarios::generate::{generate, GeneratorConfig};
use world::sensing::Sensing;

/// A group whose robots know only what they sense at their starts, with at least three
/// candidates each (seeds where some goal is already visible are skipped).
fn group() -> (PartialMap, Vec<Member>) {
    for seed in 0..100_000 {
        // On the paper's dense graphs (edge probability 0.5) the goals are almost always in
        // the merged map from the first step, so every robot has a single candidate; a
        // sparser graph of the same size gives the full 3^7 product.
        let mut config = GeneratorConfig { seed, edge_prob: 0.2, ..GeneratorConfig::default() };
        config.params.sensing_factor = 0.1;
        let scenario = generate(&config);
        let goals: Vec<u32> = scenario.robots.iter().map(|r| r.goal as u32).collect();
        let problem = scenario.to_problem();
        let sensing = Sensing::new(&scenario);
        let points = scenario.coordinates.clone().unwrap();
        let mut map = PartialMap::new(scenario.n_types());
        // Leave the goals out of the map (as if they were out of sight) so that every robot
        // chooses among frontier nodes.
        for robot in &scenario.robots {
            let mut seen = sensing
                .observe(&points, &problem.graph, robot.robot_type, robot.start as u32)
                .delta(&problem.graph, &points);
            seen.nodes.retain(|n| !goals.contains(&n.id.0));
            seen.sensed.retain(|n| !goals.contains(&n.0));
            seen.edges.retain(|e| !goals.contains(&e.u.0) && !goals.contains(&e.v.0));
            map.merge(&seen);
        }
        let members: Vec<Member> = (0..scenario.robots.len()).map(|i| member(&scenario, i)).collect();
        let enough = members.iter().all(|m| {
            let paths = ShortestPaths::new(&map, m.node, m.robot_type);
            candidates(&map, &paths, m.goal, m.goal_point, 3).len() == 3 && !map.knows(m.goal)
        });
        if enough {
            return (map, members);
        }
    }
    panic!("no seed gives seven robots three candidates each")
}

/// The grid group: 16 robots of a 256-robot scenario on a thinned 64x64 grid.
fn grid_group() -> (PartialMap, Vec<Member>) {
    let mut config = GeneratorConfig {
        seed: 0,
        n_nodes: 64 * 64,
        family: scenarios::generate::GraphFamily::Grid,
        grid_rows: Some(64),
        grid_cols: Some(64),
        grid_removal: 0.3,
        risky_fraction: 0.2,
        n_robots: 256,
        n_types: 3,
        ..GeneratorConfig::default()
    };
    config.params.sensing_factor = 0.079;
    config.params.comm_factor = 0.157;
    let scenario = generate(&config);
    let problem = scenario.to_problem();
    let sensing = Sensing::new(&scenario);
    let points = scenario.coordinates.clone().unwrap();
    let at = |r: &scenarios::RobotSpec| (points[r.start].x, points[r.start].y);
    let (x0, y0) = at(&scenario.robots[0]);
    let mut near: Vec<(u64, usize)> = scenario
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (x, y) = at(r);
            (tcgre::cost_from_f64((x - x0).powi(2) + (y - y0).powi(2)) as u64, i)
        })
        .collect();
    near.sort_unstable();
    let mut group: Vec<usize> = near.iter().take(16).map(|&(_, i)| i).collect();
    group.sort_unstable();
    let mut map = PartialMap::new(scenario.n_types());
    for &i in &group {
        let robot = &scenario.robots[i];
        map.merge(
            &sensing
                .observe(&points, &problem.graph, robot.robot_type, robot.start as u32)
                .delta(&problem.graph, &points),
        );
    }
    let members = group.iter().map(|&i| member(&scenario, i)).collect();
    (map, members)
}

/// Robot `i` of `scenario` as a group member at its start, its goal unreached.
fn member(scenario: &scenarios::Scenario, i: usize) -> Member {
    let r = &scenario.robots[i];
    let goal = &scenario.coordinates.as_ref().expect("a generated scenario has coordinates")[r.goal];
    Member {
        robot: i as u32,
        robot_type: r.robot_type,
        node: NodeId(r.start as u32),
        goal: NodeId(r.goal as u32),
        goal_point: (goal.x, goal.y),
        finished: false,
    }
}

/// The paper's Alg. 2 with `solver`: alpha 1, k = 3, horizon 3, frontier candidates, no waits.
fn paper_config(solver: &tcgre::solvers::SolverEntry) -> Alg2<'_> {
    Alg2 {
        alpha: 1.0,
        epsilon: None,
        candidate_cap: 3,
        max_combinations: agent::planner::MAX_COMBINATIONS,
        solver,
        horizon: 3,
        candidates: &FrontierCandidates,
        waits: &NoWaits,
    }
}

fn bench(c: &mut Criterion) {
    let (map, members) = group();
    let mut g = c.benchmark_group("alg2_7_robots_2187_combinations");
    g.sample_size(10);
    for name in ["rhoca", "ces"] {
        let solver = tcgre::solvers::find(name).unwrap();
        let config = paper_config(solver);
        // A leader's first decision on this map: graph and distance tables built from scratch.
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut cache = PlanCache::default();
                let mut rng = agent::Stream::new(1);
                let decision = coordinate(&map, &mut cache, &members, &config, &mut rng).unwrap();
                assert_eq!(decision.combinations, 2187);
                decision
            })
        });
        // A later decision while the map has not grown: the leader's cache is warm.
        let mut cache = PlanCache::default();
        g.bench_function(format!("{name}_warm"), |b| {
            b.iter(|| {
                let mut rng = agent::Stream::new(1);
                coordinate(&map, &mut cache, &members, &config, &mut rng).unwrap()
            })
        });
    }
    g.finish();

    let (map, members) = grid_group();
    let mut g = c.benchmark_group("alg2_grid64_16_of_256_robots");
    g.sample_size(10);
    let solver = tcgre::solvers::find("rhoca").unwrap();
    let config = paper_config(solver);
    g.bench_function("rhoca", |b| {
        b.iter(|| {
            let mut cache = PlanCache::default();
            let mut rng = agent::Stream::new(1);
            coordinate(&map, &mut cache, &members, &config, &mut rng).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
