//! Golden tests on `vectors/*.json` (docs/model.md section 8): JSG must reach the reference
//! optimum, the no-coordination cost must match, and every solver's plan must re-check to the
//! cost it reports. Costs are compared, never paths (ties are arbitrary).

use serde_json::Value;
use std::path::{Path, PathBuf};
use tcgre::solvers::{find, SolverParams};
use tcgre::{check_plan, nocoord, Cost, Edge, Graph, Problem, Robot, Solution, COST_SCALE};

struct Vector {
    name: String,
    problem: Problem,
    optimal_cost: Cost,
    no_coordination_cost: Cost,
}

fn vectors_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../vectors")
}

/// An integer or real JSON number in scenario units, as fixed point.
fn fixed(value: &Value, what: &str) -> Cost {
    let number = value.as_f64().unwrap_or_else(|| panic!("{what} is not a number"));
    tcgre::cost_from_f64(number)
}

fn load(path: &Path) -> Vector {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    let json: Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {}: {e}", path.display()));
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    let rule = json.get("c_hat_rule").and_then(Value::as_str).unwrap_or("floor_half");
    let n_nodes = json["num_nodes"].as_u64().expect("num_nodes") as usize;
    let edges = json["edges"]
        .as_array()
        .expect("edges")
        .iter()
        .map(|e| {
            let cost = fixed(&e["cost"], "cost");
            let support: Vec<u32> = e
                .get("support")
                .and_then(Value::as_array)
                .map(|s| s.iter().map(|n| n.as_u64().expect("support node") as u32).collect())
                .unwrap_or_default();
            let c_hat = if support.is_empty() {
                vec![]
            } else {
                vec![match rule {
                    "floor_half" => {
                        let units = e["cost"].as_f64().expect("cost");
                        (units / 2.0).floor() as Cost * COST_SCALE
                    }
                    "half" => cost / 2,
                    "explicit" => fixed(&e["c_hat"], "c_hat"),
                    other => panic!("{name}: unknown c_hat_rule {other}"),
                }]
            };
            Edge {
                u: e["u"].as_u64().expect("u") as u32,
                v: e["v"].as_u64().expect("v") as u32,
                cost: vec![cost],
                support,
                c_hat,
            }
        })
        .collect();
    let nodes = |key: &str| -> Vec<u32> {
        json[key].as_array().expect(key).iter().map(|n| n.as_u64().expect("node") as u32).collect()
    };
    let robots = nodes("starts")
        .into_iter()
        .zip(nodes("goals"))
        .map(|(start, goal)| Robot { robot_type: 0, start, goal, frozen: false })
        .collect();
    Vector {
        name,
        problem: Problem { graph: Graph::new(n_nodes, 1, edges), robots },
        optimal_cost: fixed(&json["expected"]["optimal_cost"], "optimal_cost"),
        no_coordination_cost: fixed(&json["expected"]["no_coordination_cost"], "no_coordination_cost"),
    }
}

fn all_vectors() -> Vec<Vector> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(vectors_dir())
        .expect("shared/vectors exists")
        .map(|entry| entry.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no vectors found");
    paths.iter().map(|p| load(p)).collect()
}

fn assert_checks(vector: &Vector, solver: &str, solution: &Solution) {
    let checked = check_plan(&vector.problem, &solution.plan)
        .unwrap_or_else(|e| panic!("{}: {solver} plan is invalid: {e}", vector.name));
    assert_eq!(checked.total, solution.total_cost, "{}: {solver} total", vector.name);
    assert_eq!(checked.per_robot, solution.robot_costs, "{}: {solver} per robot", vector.name);
}

#[test]
fn exact_solvers_match_reference_optimum() {
    for vector in all_vectors() {
        for solver in ["jsg", "exact"] {
            let solution = find(solver).unwrap().run(&vector.problem, &SolverParams::default()).unwrap();
            assert_checks(&vector, solver, &solution);
            assert_eq!(solution.total_cost, vector.optimal_cost, "{}: {solver} optimum", vector.name);
        }
    }
}

#[test]
fn no_coordination_matches_reference() {
    for vector in all_vectors() {
        let cost = nocoord::no_coordination_cost(&vector.problem).unwrap();
        assert_eq!(cost, vector.no_coordination_cost, "{}: no-coordination cost", vector.name);
        let solution = nocoord::no_coordination_solution(&vector.problem).unwrap();
        assert_checks(&vector, "nocoord", &solution);
        assert_eq!(solution.total_cost, cost, "{}", vector.name);
    }
}

#[test]
fn heuristic_solvers_are_valid_and_bounded() {
    for vector in all_vectors() {
        for name in ["ces", "rhoca"] {
            for horizon in [1, 2, 4] {
                let solution = find(name)
                    .unwrap()
                    .run(&vector.problem, &SolverParams { horizon, ..SolverParams::default() })
                    .unwrap();
                assert_checks(&vector, name, &solution);
                assert!(solution.total_cost >= vector.optimal_cost, "{}: {name} beats the optimum", vector.name);
                assert!(
                    solution.total_cost <= vector.no_coordination_cost,
                    "{}: {name} worse than no coordination",
                    vector.name
                );
            }
        }
    }
}

#[test]
fn rhoca_reaches_the_optimum_with_two_robots() {
    // Pairs are all RHOC-A* coordinates, so with two robots it can chain every support the
    // optimum uses (demo6 needs two, one in each direction). With three robots it cannot.
    for vector in all_vectors().iter().filter(|v| v.problem.robots.len() == 2) {
        let solution = tcgre::rhoca::solve(&vector.problem, tcgre::rhoca::DEFAULT_HORIZON).unwrap();
        assert_eq!(solution.total_cost, vector.optimal_cost, "{}", vector.name);
    }
}
