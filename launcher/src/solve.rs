//! `hpr solve`: full-knowledge TCGRE on a scenario or instance, with the plan re-checked by
//! the independent checker before it is reported.

use crate::ExitError;
use scenarios::Scenario;
use serde::Serialize;
use std::time::Instant;
use tcgre::{cost_to_f64, SolveError, SolverKind};

#[derive(Clone, Debug, Serialize)]
pub struct SolveReport {
    pub solver: String,
    pub cost: f64,
    pub no_coordination_cost: f64,
    pub robots: Vec<RobotLine>,
    pub supports: Vec<SupportLine>,
    pub time_ms: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct RobotLine {
    pub id: usize,
    pub path: Vec<u32>,
    pub cost: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SupportLine {
    pub step: usize,
    pub receiver: usize,
    pub supporter: usize,
    pub edge: [u32; 2],
    pub support_node: u32,
}

pub fn solver_name(kind: SolverKind) -> &'static str {
    match kind {
        SolverKind::Jsg => "jsg",
        SolverKind::Ces => "ces",
        SolverKind::Rhoca => "rhoca",
    }
}

/// Solves `scenario` and checks the plan. A problem the solver cannot solve (JSG past its state
/// budget) gives exit code 1.
pub fn solve_scenario(
    scenario: &Scenario,
    kind: SolverKind,
    horizon: usize,
    max_states: usize,
) -> Result<SolveReport, ExitError> {
    let problem = scenario.to_problem();
    let unsolvable = |e: SolveError| ExitError::unsolvable(format!("{}: {e}", scenario.name));
    let no_coordination = tcgre::nocoord::no_coordination_cost(&problem).map_err(unsolvable)?;
    let t0 = Instant::now();
    let solution = match kind {
        SolverKind::Jsg => tcgre::jsg::solve(&problem, &tcgre::jsg::JsgOptions { max_expansions: max_states }),
        other => tcgre::solve(&problem, other, horizon),
    }
    .map_err(unsolvable)?;
    let time_ms = t0.elapsed().as_secs_f64() * 1e3;
    let checked = tcgre::check_plan(&problem, &solution.plan).map_err(|e| ExitError {
        code: 3,
        message: format!("internal error: the {} plan does not check: {e}", solver_name(kind)),
    })?;
    if checked.total != solution.total_cost {
        return Err(ExitError {
            code: 3,
            message: format!(
                "internal error: {} reports cost {} but the checker charges {}",
                solver_name(kind),
                cost_to_f64(solution.total_cost),
                cost_to_f64(checked.total)
            ),
        });
    }
    let plan = &solution.plan;
    Ok(SolveReport {
        solver: solver_name(kind).to_string(),
        cost: cost_to_f64(checked.total),
        no_coordination_cost: cost_to_f64(no_coordination),
        robots: plan
            .paths
            .iter()
            .enumerate()
            .map(|(id, path)| RobotLine { id, path: path.clone(), cost: cost_to_f64(checked.per_robot[id]) })
            .collect(),
        supports: plan
            .supports
            .iter()
            .map(|s| {
                let edge = &problem.graph.edges[s.edge as usize];
                SupportLine {
                    step: s.step,
                    receiver: s.receiver,
                    supporter: s.supporter,
                    edge: [edge.u.min(edge.v), edge.u.max(edge.v)],
                    support_node: s.support_node,
                }
            })
            .collect(),
        time_ms,
    })
}

/// The readable table.
pub fn describe(report: &SolveReport) -> String {
    let mut out = format!(
        "solver {}: cost {} (no coordination {}), {:.3} ms\n",
        report.solver, report.cost, report.no_coordination_cost, report.time_ms
    );
    out.push_str("robot  cost        path\n");
    for robot in &report.robots {
        let path: Vec<String> = robot.path.iter().map(u32::to_string).collect();
        out.push_str(&format!("{:<6} {:<11} {}\n", robot.id, robot.cost, path.join(" ")));
    }
    if report.supports.is_empty() {
        out.push_str("no supports\n");
    } else {
        out.push_str("step  receiver  supporter  edge      support node\n");
        for s in &report.supports {
            out.push_str(&format!(
                "{:<5} {:<9} {:<10} {:<9} {}\n",
                s.step,
                s.receiver,
                s.supporter,
                format!("{}-{}", s.edge[0], s.edge[1]),
                s.support_node
            ));
        }
    }
    out
}
