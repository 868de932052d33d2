//! `hpr solve`: full-knowledge TCGRE on a scenario or instance, with the plan re-checked by
//! the independent checker before it is reported.

use super::load;
use crate::exit::ExitError;
use scenarios::Scenario;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use tcgre::auto::{AutoSolution, Limits};
use tcgre::solvers::{SolverEntry, SolverParams};
use tcgre::{cost_to_f64, SolveError};

#[derive(Clone, Debug, Serialize)]
pub struct SolveReport {
    /// The solver whose plan this is.
    pub solver: String,
    /// What was asked for: `auto`, or the solver itself.
    pub requested: String,
    /// Whether the cost is proven optimal (JSG or the exact search answered, or the exact search
    /// proved that nothing is cheaper).
    pub optimal: bool,
    /// Why JSG did not answer under `auto`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jsg_skipped: Option<String>,
    pub cost: f64,
    /// No plan costs less: the cost when optimal, else the best bound known (the relaxation, or
    /// under `auto` what the exact search proved before its budget ran out).
    pub lower_bound: f64,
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

/// Which solver `hpr solve` uses.
#[derive(Clone, Copy, Debug)]
pub enum SolveChoice {
    /// JSG where it fits, otherwise the better of CES and RHOC-A*, improved on or proven by the
    /// exact search ([`tcgre::auto`]).
    Auto,
    /// One solver of the registry.
    Only(&'static SolverEntry),
}

/// Solves `scenario` and checks the plan. A problem the solver cannot solve gives exit code 1;
/// JSG past its state budget says so and names the alternatives.
pub fn solve_scenario(
    scenario: &Scenario,
    choice: SolveChoice,
    horizon: usize,
    max_states: Option<usize>,
) -> Result<SolveReport, ExitError> {
    let problem = scenario.to_problem();
    let unsolvable = |e: SolveError| match e {
        SolveError::TooLarge { .. } => ExitError::unsolvable(format!(
            "{}: {e}; --solver auto (the default) answers with the better of CES and RHOC-A* when JSG \
             does not fit, --solver rhoca or --solver ces answer at once, or raise --max-states",
            scenario.name
        )),
        other => ExitError::unsolvable(format!("{}: {other}", scenario.name)),
    };
    let no_coordination = tcgre::nocoord::no_coordination_cost(&problem).map_err(unsolvable)?;
    let t0 = Instant::now();
    let (requested, found) = match choice {
        SolveChoice::Auto => {
            let limits = max_states.map_or_else(Limits::default, |n| Limits { jsg_states: n, exact_states: n });
            ("auto", tcgre::auto::solve(&problem, horizon, &limits).map_err(unsolvable)?)
        }
        SolveChoice::Only(entry) => {
            let max_states = max_states.unwrap_or(SolverParams::default().max_states);
            let solution = entry.run(&problem, &SolverParams { horizon, max_states }).map_err(unsolvable)?;
            let lower_bound = if entry.optimal {
                solution.total_cost
            } else {
                tcgre::exact::relaxation_bound(&problem, &mut tcgre::DistanceCache::new()).map_err(unsolvable)?
            };
            let optimal = entry.optimal;
            (entry.name, AutoSolution { solution, solver: entry.name, optimal, lower_bound, jsg_skipped: None })
        }
    };
    let AutoSolution { solution, solver, optimal, lower_bound, jsg_skipped } = found;
    let time_ms = t0.elapsed().as_secs_f64() * 1e3;
    let checked = tcgre::check_plan(&problem, &solution.plan)
        .map_err(|e| ExitError::failed(format!("internal error: the {solver} plan does not check: {e}")))?;
    if checked.total != solution.total_cost {
        return Err(ExitError::failed(format!(
            "internal error: {solver} reports cost {} but the checker charges {}",
            cost_to_f64(solution.total_cost),
            cost_to_f64(checked.total)
        )));
    }
    let plan = &solution.plan;
    Ok(SolveReport {
        solver: solver.to_string(),
        requested: requested.to_string(),
        optimal,
        jsg_skipped,
        cost: cost_to_f64(checked.total),
        lower_bound: cost_to_f64(lower_bound),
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
    let how = if report.requested == report.solver {
        report.solver.clone()
    } else {
        format!("{} (chosen by {})", report.solver, report.requested)
    };
    let proof = if report.optimal {
        "optimal".to_string()
    } else {
        format!("not proven optimal, every plan costs at least {}", report.lower_bound)
    };
    let mut out = format!(
        "solver {how}: cost {} ({proof}; no coordination {}), {:.3} ms\n",
        report.cost, report.no_coordination_cost, report.time_ms
    );
    if let Some(why) = &report.jsg_skipped {
        out.push_str(&format!("JSG not used: {why}; the better of CES and RHOC-A*, then the exact search\n"));
    }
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

#[derive(clap::Args)]
pub struct SolveArgs {
    file: PathBuf,
    /// The solver.
    #[arg(long, default_value = "auto")]
    solver: String,
    /// RHOC-A* horizon (default: the scenario's).
    #[arg(long)]
    horizon: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// JSG and the exact search: states they may expand or store before giving up (auto: then
    /// CES and RHOC-A*, and the search stops with a lower bound; jsg, exact: exit code 1).
    /// Default: 5,000,000 for JSG and 2,000,000 for the exact search under auto, 20,000,000
    /// for jsg and exact.
    #[arg(long)]
    max_states: Option<usize>,
}

pub fn exec(args: SolveArgs) -> anyhow::Result<()> {
    let scenario = load(&args.file)?;
    let horizon = args.horizon.unwrap_or(scenario.params.horizon);
    let choice = match tcgre::solvers::find(&args.solver) {
        None => SolveChoice::Auto,
        Some(entry) => SolveChoice::Only(entry),
    };
    let report = solve_scenario(&scenario, choice, horizon, args.max_states)?;
    if args.json {
        out!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", describe(&report));
    }
    Ok(())
}
