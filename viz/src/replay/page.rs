//! The replay page: a fixed HTML skeleton, the style and script of `viz/assets/`, and the run's
//! data as compact JSON in `<script type="application/json" id="run-data">`.

use serde::Serialize;
use world::report::EndReason;

use super::geometry::{
    escape, layout, round1, type_colour, EDGE_COLOUR, GROUP_COLOUR, LINK_COLOUR, RISKY_COLOUR, ROBOT_RADIUS,
    SHARE_OFFSET, SUPPORT_COLOUR,
};
use super::{first_known, FirstKnown, RunRecord};

const STYLE: &str = include_str!("../../assets/replay.css");
const SCRIPT: &str = include_str!("../../assets/replay.js");

/// Version of the embedded data layout (bump when the page's script changes what it reads).
const DATA_VERSION: u32 = 1;

#[derive(Serialize)]
struct PageData<'a> {
    version: u32,
    scenario: ScenarioData<'a>,
    run: RunData<'a>,
    layout: LayoutData,
    style: StyleData,
    /// One per step.
    steps: Vec<StepData>,
    /// Per robot, the first step its partial map held each node / sensed node / edge (-1:
    /// never); empty when the run did not record maps.
    maps: Vec<FirstKnown>,
}

#[derive(Serialize)]
struct ScenarioData<'a> {
    name: &'a str,
    side: f64,
    n_nodes: usize,
    /// `[x, y]` in scenario units, per node.
    coordinates: Vec<(f64, f64)>,
    /// `[u, v, [support nodes]]`.
    edges: Vec<(usize, usize, &'a [usize])>,
    types: Vec<TypeData<'a>>,
    /// `[type, start, goal]`.
    robots: Vec<(usize, usize, usize)>,
    sensing_factor: f64,
    comm_factor: f64,
}

#[derive(Serialize)]
struct TypeData<'a> {
    name: &'a str,
    colour: &'static str,
    /// Sensing radius and communication distance in scenario units.
    sensing: f64,
    comm: f64,
}

#[derive(Serialize)]
struct RunData<'a> {
    algo: &'a str,
    solver: &'a str,
    /// As text: it may not fit a JavaScript number.
    seed: String,
    scenario_hash: &'a str,
    steps: u32,
    step_limit: u32,
    end_reason: EndReason,
    total_cost: f64,
    robots_at_goal: u32,
    n_robots: u32,
    supports: u32,
    violations: usize,
    messages_sent: u64,
    messages_delivered: u64,
    robots: Vec<RobotEnd>,
}

#[derive(Serialize)]
struct RobotEnd {
    reached: bool,
    failed: bool,
    cost: f64,
    arrival_step: Option<u32>,
    supports_given: u32,
    supports_received: u32,
}

#[derive(Serialize)]
struct LayoutData {
    width: f64,
    height: f64,
    /// Drawing units per scenario unit.
    scale: f64,
    /// `[x, y]` in drawing units (y down), per node.
    nodes: Vec<(f64, f64)>,
}

#[derive(Serialize)]
struct StyleData {
    edge: &'static str,
    risky: &'static str,
    link: &'static str,
    group: &'static str,
    support: &'static str,
    robot_radius: f64,
    share_offset: f64,
}

#[derive(Serialize)]
struct StepData {
    pos: Vec<u32>,
    next: Vec<u32>,
    costs: Vec<f64>,
    step_cost: f64,
    cost_so_far: f64,
    /// `[receiver, supporter, u, v, support node]`.
    supports: Vec<(u32, u32, u32, u32, u32)>,
    groups: Vec<Vec<u32>>,
    links: Vec<(u32, u32)>,
    active: Vec<u32>,
}

/// The run's data as the page's script reads it.
fn page_data(run: &RunRecord) -> PageData<'_> {
    let scenario = &run.scenario;
    let points = scenario.coordinates.as_deref().unwrap_or(&[]);
    let lay = layout(points, scenario.side);
    PageData {
        version: DATA_VERSION,
        scenario: ScenarioData {
            name: &scenario.name,
            side: scenario.side,
            n_nodes: scenario.n_nodes,
            coordinates: points.iter().map(|p| (p.x, p.y)).collect(),
            edges: scenario.edges.iter().map(|e| (e.u, e.v, e.support.as_slice())).collect(),
            types: scenario
                .types
                .iter()
                .enumerate()
                .map(|(t, ty)| TypeData {
                    name: &ty.name,
                    colour: type_colour(t),
                    sensing: scenario.sensing_radius(t),
                    comm: scenario.comm_distance(t),
                })
                .collect(),
            robots: scenario.robots.iter().map(|r| (r.robot_type, r.start, r.goal)).collect(),
            sensing_factor: scenario.params.sensing_factor,
            comm_factor: scenario.params.comm_factor,
        },
        run: RunData {
            algo: &run.summary.algo,
            solver: &run.summary.solver,
            seed: run.summary.seed.to_string(),
            scenario_hash: &run.summary.scenario_hash,
            steps: run.n_steps(),
            step_limit: run.summary.step_limit,
            end_reason: run.summary.end_reason,
            total_cost: run.summary.total_cost,
            robots_at_goal: run.summary.robots_at_goal,
            n_robots: run.summary.n_robots,
            supports: run.summary.supports,
            violations: run.summary.violations.len(),
            messages_sent: run.summary.messages.sent,
            messages_delivered: run.summary.messages.delivered,
            robots: run
                .summary
                .robots
                .iter()
                .map(|r| RobotEnd {
                    reached: r.reached,
                    failed: r.failed,
                    cost: r.cost,
                    arrival_step: r.arrival_step,
                    supports_given: r.supports_given,
                    supports_received: r.supports_received,
                })
                .collect(),
        },
        layout: LayoutData {
            width: lay.width,
            height: lay.height,
            scale: round1(lay.scale * 1000.0) / 1000.0,
            nodes: lay.nodes,
        },
        style: StyleData {
            edge: EDGE_COLOUR,
            risky: RISKY_COLOUR,
            link: LINK_COLOUR,
            group: GROUP_COLOUR,
            support: SUPPORT_COLOUR,
            robot_radius: ROBOT_RADIUS,
            share_offset: SHARE_OFFSET,
        },
        steps: run
            .events
            .iter()
            .map(|e| StepData {
                pos: e.positions.clone(),
                next: e.next_positions.clone(),
                costs: e.costs.clone(),
                step_cost: e.step_cost,
                cost_so_far: e.cost_so_far,
                supports: e
                    .supports
                    .iter()
                    .map(|s| (s.receiver, s.supporter, s.edge.0, s.edge.1, s.support_node))
                    .collect(),
                groups: e.groups.clone(),
                links: e.links.clone(),
                active: e.active.clone(),
            })
            .collect(),
        maps: first_known(run),
    }
}

/// JSON that can sit inside a `<script>` element: no `</` (so no `</script>`) and no `<!--`.
fn script_safe_json(json: &str) -> String {
    json.replace("</", "<\\/").replace("<!--", "<\\u0021--")
}

pub fn html(run: &RunRecord) -> String {
    let data = page_data(run);
    // Serialising plain structs of numbers, strings and vectors cannot fail.
    let json = serde_json::to_string(&data).unwrap_or_else(|_| "null".to_string());
    let title = format!("hpr replay: {} ({})", run.scenario.name, run.summary.algo);
    let mut out = String::with_capacity(json.len() + STYLE.len() + SCRIPT.len() + 4096);
    out.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    out.push_str("<title>");
    out.push_str(&escape(&title));
    out.push_str("</title>\n<style>\n");
    out.push_str(STYLE);
    out.push_str("</style>\n</head>\n<body>\n");
    out.push_str(BODY);
    out.push_str("<script type=\"application/json\" id=\"run-data\">");
    out.push_str(&script_safe_json(&json));
    out.push_str("</script>\n<script>\n");
    out.push_str(SCRIPT);
    out.push_str("</script>\n</body>\n</html>\n");
    out
}

/// The page's fixed markup; the script fills it in from the data.
const BODY: &str = r#"<div id="app">
<main id="stage">
<div id="view"><svg id="graph" xmlns="http://www.w3.org/2000/svg" preserveAspectRatio="xMidYMid meet" role="img" aria-label="the run's graph and robots"></svg>
<div id="caption"></div></div>
<div id="controls">
<button type="button" id="first" title="first step (Home)">&laquo;</button>
<button type="button" id="prev" title="previous step (left arrow)">&lsaquo; prev</button>
<button type="button" id="play" title="play / pause (space)">&#x25B6; play</button>
<button type="button" id="next" title="next step (right arrow)">next &rsaquo;</button>
<button type="button" id="last" title="last step (End)">&raquo;</button>
<input type="range" id="scrubber" min="0" max="0" value="0" step="1" aria-label="step">
<span id="counter">step 0 / 0</span>
<label class="speed">speed <select id="speed"><option value="0.5">0.5&times;</option><option value="1" selected>1&times;</option><option value="2">2&times;</option><option value="4">4&times;</option></select></label>
</div>
</main>
<aside id="panel">
<header id="head"></header>
<section><h2>Step</h2><div id="step-info"></div></section>
<section><h2>Supports</h2><div id="supports"></div></section>
<section><h2>Communication</h2><div id="groups"></div></section>
<section><h2>Partial map</h2><label>robot <select id="robot-select"></select></label><div id="map-info"></div></section>
<section><h2>Robots</h2><table id="robots"></table></section>
<section><h2>Edge</h2><div id="edge-info" class="muted">hover or click an edge</div></section>
<section><h2>Legend</h2><div id="legend"></div></section>
<footer class="muted">Keys: &larr; &rarr; step, space play/pause, Home/End. URL: <code>#step=5&amp;robot=2</code></footer>
</aside>
</div>
"#;

#[cfg(test)]
mod tests {
    use super::script_safe_json;

    #[test]
    fn script_endings_are_escaped() {
        let text = serde_json::to_string("</script><!-- x").unwrap();
        let safe = script_safe_json(&text);
        assert!(!safe.contains("</"));
        assert!(!safe.contains("<!--"));
        assert_eq!(serde_json::from_str::<String>(&safe).unwrap(), "</script><!-- x");
    }
}
