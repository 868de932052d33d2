//! Hand-made instances with known answers: CES finding the one coordination (with the timing
//! right), heterogeneous supported costs, frozen supporters, and the error cases.

use tcgre::jsg::JsgOptions;
use tcgre::solvers::{SolverParams, SOLVERS};
use tcgre::{check_plan, nocoord, Cost, Edge, Graph, Node, Problem, Robot, Solution, SolveError, Support};

const UNIT: Cost = tcgre::COST_SCALE;

fn plain(u: Node, v: Node, cost: Cost) -> Edge {
    Edge { u, v, cost: vec![cost * UNIT], support: vec![], c_hat: vec![] }
}

fn risky(u: Node, v: Node, cost: Cost, support: Vec<Node>, c_hat: Cost) -> Edge {
    Edge { u, v, cost: vec![cost * UNIT], support, c_hat: vec![c_hat * UNIT] }
}

fn robot(start: Node, goal: Node) -> Robot {
    Robot { robot_type: 0, start, goal, frozen: false }
}

fn checked(problem: &Problem, solution: &Solution) -> Cost {
    let cost = check_plan(problem, &solution.plan).expect("valid plan");
    assert_eq!(cost.total, solution.total_cost);
    assert_eq!(cost.per_robot, solution.robot_costs);
    solution.total_cost
}

fn jsg(problem: &Problem) -> Solution {
    tcgre::jsg::solve(problem, &JsgOptions::default()).unwrap()
}

/// Robot 0 goes 0 -> 3 over the risky edge 1-2 (40, 10 supported from node 4; the detour 0-5-3
/// costs 100); robot 1 goes 6 -> 7 through node 4. `approach` extra nodes make robot 0 arrive
/// later than robot 1 at the meeting.
fn crossing_instance(approach: usize) -> Problem {
    let mut edges = vec![
        risky(1, 2, 40, vec![4], 10),
        plain(2, 3, 10),
        plain(0, 5, 50),
        plain(5, 3, 50),
        plain(6, 4, 10),
        plain(4, 7, 10),
    ];
    // 0 -> (8, 9, ...) -> 1, 10 in total.
    let mut previous = 0;
    for extra in 0..approach {
        let node = 8 + extra as Node;
        edges.push(plain(previous, node, 0));
        previous = node;
    }
    edges.push(plain(previous, 1, 10));
    Problem { graph: Graph::new(8 + approach, 1, edges), robots: vec![robot(0, 3), robot(6, 7)] }
}

#[test]
fn ces_finds_the_one_coordination() {
    let problem = crossing_instance(0);
    assert_eq!(nocoord::no_coordination_cost(&problem).unwrap(), 80 * UNIT);
    let ces = tcgre::ces::solve(&problem).unwrap();
    assert_eq!(checked(&problem, &ces), 50 * UNIT);
    assert_eq!(ces.plan.supports, vec![Support { step: 1, receiver: 0, supporter: 1, edge: 0, support_node: 4 }]);
    assert_eq!(ces.robot_costs, vec![30 * UNIT, 20 * UNIT]);
    assert_eq!(jsg(&problem).total_cost, ces.total_cost);
    assert_eq!(checked(&problem, &tcgre::rhoca::solve(&problem, 3).unwrap()), 50 * UNIT);
}

#[test]
fn ces_makes_the_early_robot_wait() {
    // Robot 0 needs three steps to reach node 1; robot 1 is on node 4 after one and waits.
    let problem = crossing_instance(2);
    let ces = tcgre::ces::solve(&problem).unwrap();
    assert_eq!(checked(&problem, &ces), 50 * UNIT);
    let support = ces.plan.supports[0];
    assert_eq!(support.step, 3);
    assert_eq!(&ces.plan.paths[1][..6], &[6, 4, 4, 4, 4, 7]);
    assert_eq!(&ces.plan.paths[0][3..5], &[1, 2]);
    assert_eq!(jsg(&problem).total_cost, ces.total_cost);
}

#[test]
fn ces_uses_a_frozen_supporter_where_it_stands() {
    let mut problem = crossing_instance(0);
    problem.robots[1] = Robot { robot_type: 0, start: 4, goal: 4, frozen: true };
    let ces = tcgre::ces::solve(&problem).unwrap();
    assert_eq!(checked(&problem, &ces), 30 * UNIT);
    assert_eq!(ces.plan.supports.len(), 1);
    assert!(ces.plan.paths[1].iter().all(|&n| n == 4));
    assert_eq!(jsg(&problem).total_cost, 30 * UNIT);
    assert_eq!(checked(&problem, &tcgre::rhoca::solve(&problem, 2).unwrap()), 30 * UNIT);
}

#[test]
fn ces_picks_the_receiver_whose_types_save() {
    // Type 0 crossing 1-2 saves 30 when type 1 supports; type 1 saves nothing.
    let n_types = 2;
    let edges = vec![
        plain(0, 1, 0),
        Edge {
            u: 1,
            v: 2,
            cost: vec![40 * UNIT, 40 * UNIT],
            support: vec![1],
            c_hat: vec![40 * UNIT, 10 * UNIT, 40 * UNIT, 45 * UNIT],
        },
        plain(2, 3, 0),
    ];
    let mut edges_typed = Vec::new();
    for edge in edges {
        let cost = if edge.cost.len() == 1 { vec![edge.cost[0]; n_types] } else { edge.cost.clone() };
        edges_typed.push(Edge { cost, ..edge });
    }
    let graph = Graph::new(4, n_types, edges_typed);
    let robots = vec![
        Robot { robot_type: 1, start: 0, goal: 3, frozen: false },
        Robot { robot_type: 0, start: 0, goal: 3, frozen: false },
    ];
    let problem = Problem { graph, robots };
    let ces = tcgre::ces::solve(&problem).unwrap();
    assert_eq!(checked(&problem, &ces), 50 * UNIT);
    assert_eq!(ces.plan.supports[0].receiver, 1);
    assert_eq!(ces.plan.supports[0].supporter, 0);
    assert_eq!(jsg(&problem).total_cost, 50 * UNIT);
}

#[test]
fn nothing_to_coordinate() {
    // The risky edge's support node is off everybody's way and c_hat >= c elsewhere.
    let graph = Graph::new(4, 1, vec![risky(0, 1, 10, vec![3], 12), plain(1, 2, 10), risky(2, 3, 10, vec![0], 9)]);
    let problem = Problem { graph, robots: vec![robot(0, 2), robot(2, 0)] };
    let ces = tcgre::ces::solve(&problem).unwrap();
    assert!(ces.plan.supports.is_empty());
    assert_eq!(checked(&problem, &ces), nocoord::no_coordination_cost(&problem).unwrap());
}

#[test]
fn errors_are_reported() {
    let graph = Graph::new(4, 1, vec![plain(0, 1, 1), plain(2, 3, 1)]);
    let unreachable = Problem { graph: graph.clone(), robots: vec![robot(0, 1), robot(0, 3)] };
    for kind in SOLVERS {
        assert_eq!(
            kind.run(&unreachable, &SolverParams { horizon: 2, ..SolverParams::default() }),
            Err(SolveError::Unreachable { robot: 1, start: 0, goal: 3 }),
            "{}",
            kind.name
        );
        let frozen =
            Problem { graph: graph.clone(), robots: vec![Robot { robot_type: 0, start: 0, goal: 1, frozen: true }] };
        assert_eq!(
            kind.run(&frozen, &SolverParams { horizon: 2, ..SolverParams::default() }),
            Err(SolveError::FrozenOffGoal { robot: 0 }),
            "{}",
            kind.name
        );
        let out_of_range = Problem { graph: graph.clone(), robots: vec![robot(0, 9)] };
        assert!(
            matches!(
                kind.run(&out_of_range, &SolverParams { horizon: 2, ..SolverParams::default() }),
                Err(SolveError::Unreachable { .. })
            ),
            "{}",
            kind.name
        );
    }
    assert!(nocoord::no_coordination_cost(&unreachable).is_err());
}

#[test]
fn empty_and_finished_teams() {
    let graph = Graph::new(2, 1, vec![risky(0, 1, 10, vec![0], 2)]);
    for robots in [vec![], vec![robot(1, 1), Robot { robot_type: 0, start: 0, goal: 0, frozen: true }]] {
        let problem = Problem { graph: graph.clone(), robots };
        for kind in SOLVERS {
            let solution = kind.run(&problem, &SolverParams { horizon: 2, ..SolverParams::default() }).unwrap();
            assert_eq!(checked(&problem, &solution), 0, "{}", kind.name);
            assert_eq!(solution.plan.n_steps(), 0, "{}", kind.name);
        }
    }
}
