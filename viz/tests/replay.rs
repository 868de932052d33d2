//! The replay page and step pictures of hand-made run folders: loading (and its errors), the
//! embedded data, determinism, escaping, the static SVG, and the partial maps.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use viz::replay::{replay_html, step_svg, LoadError, ReplayError, RunRecord};
use world::report::{
    ActionEvent, EndReason, Learned, MessageCounts, RobotReport, StepEvent, Summary, SupportEvent, Timing,
};

/// A small scenario: a row 0-1-2-3 with a risky edge 1~2 supported from node 6, a detour via 4,
/// and a second row 5-6-7; two robot types.
const SCENARIO: &str = r#"
format = 1
name = "tiny"
side = 1.0

types = [
  { name = "ground", kappa = 1.0, rho = 3.0, sigma = 1.0, tau = 1.0, beta = [0.5, 0.5], gamma = 0.1 },
  { name = "aerial", kappa = 1.2, rho = 2.0, sigma = 1.5, tau = 1.2, beta = [0.6, 0.6], gamma = 0.2 },
]

nodes = [
  [0.1, 0.5],
  [0.4, 0.5],
  [0.6, 0.5],
  [0.9, 0.5],
  [0.5, 0.75],
  [0.1, 0.3],
  [0.5, 0.3],
  [0.9, 0.3],
]

edges = [
  { u = 0, v = 1 },
  { u = 1, v = 2, support = [6] },
  { u = 2, v = 3 },
  { u = 1, v = 4 },
  { u = 4, v = 2 },
  { u = 5, v = 6 },
  { u = 6, v = 7 },
  { u = 3, v = 7 },
]

robots = [
  { type = 0, start = 0, goal = 3 },
  { type = 1, start = 5, goal = 7 },
]

[params]
sensing_factor = 0.25
comm_factor = 0.5
step_limit = 40
"#;

fn learned(nodes: &[u32], sensed: &[u32], edges: &[(u32, u32)]) -> Learned {
    Learned { nodes: nodes.to_vec(), sensed: sensed.to_vec(), edges: edges.to_vec() }
}

fn event(step: u32, positions: [u32; 2], next: [u32; 2], costs: [f64; 2], cost_before: f64) -> StepEvent {
    let step_cost = costs[0] + costs[1];
    StepEvent {
        step,
        positions: positions.to_vec(),
        next_positions: next.to_vec(),
        actions: (0..2)
            .map(|r| ActionEvent { move_to: (positions[r] != next[r]).then_some(next[r]), supports: None })
            .collect(),
        costs: costs.to_vec(),
        step_cost,
        step_cost_micro: (step_cost * 1e6).round() as i64,
        cost_so_far: cost_before + step_cost,
        supports: vec![],
        groups: vec![vec![0, 1]],
        links: vec![(0, 1)],
        messages: MessageCounts::default(),
        active: vec![0, 1],
        learned: vec![Learned::default(), Learned::default()],
    }
}

/// Three steps: robot 0 goes 0-1-2-3 and is supported on 1~2 by robot 1 standing on 6.
fn events() -> Vec<StepEvent> {
    let mut e0 = event(0, [0, 5], [1, 6], [0.3, 0.48], 0.0);
    e0.learned =
        vec![learned(&[0, 1, 5, 6], &[0, 5], &[(0, 1), (5, 6)]), learned(&[0, 1, 5, 6, 4], &[0, 5], &[(0, 1), (5, 6)])];
    let mut e1 = event(1, [1, 6], [2, 6], [0.32, 0.0], e0.cost_so_far);
    e1.actions[1].supports = Some(0);
    e1.supports = vec![SupportEvent { step: 1, receiver: 0, supporter: 1, edge: (1, 2), support_node: 6 }];
    e1.learned = vec![
        learned(&[2, 3, 4, 7], &[1, 2, 6], &[(1, 2), (1, 4), (2, 3), (2, 4), (6, 7)]),
        learned(&[2, 3, 7], &[1, 6], &[(1, 2), (6, 7)]),
    ];
    let mut e2 = event(2, [2, 6], [3, 7], [0.3, 0.48], e1.cost_so_far);
    e2.groups = vec![vec![0], vec![1]];
    e2.links = vec![];
    e2.learned = vec![learned(&[], &[3], &[(3, 7)]), learned(&[], &[2, 7], &[(2, 3), (3, 7)])];
    vec![e0, e1, e2]
}

fn robot_report(id: u32, robot_type: u32, path: &[u32], cost: f64) -> RobotReport {
    RobotReport {
        id,
        robot_type,
        start: path[0],
        goal: *path.last().unwrap(),
        reached: true,
        cost,
        path: path.to_vec(),
        arrival_step: Some(path.len() as u32 - 1),
        map_nodes: 8,
        map_sensed: 5,
        map_edges: 7,
        ..RobotReport::default()
    }
}

fn summary(events: &[StepEvent]) -> Summary {
    let total = events.last().map(|e| e.cost_so_far).unwrap_or(0.0);
    Summary {
        scenario: "tiny".into(),
        scenario_hash: "0000000000000000".into(),
        algo: "hpr".into(),
        solver: "rhoca".into(),
        seed: 0,
        total_cost: total,
        total_cost_micro: (total * 1e6).round() as i64,
        robots_at_goal: 2,
        n_robots: 2,
        success_rate: 1.0,
        steps: events.len() as u32,
        step_limit: 40,
        end_reason: EndReason::AllHome,
        supports: 1,
        robots: vec![robot_report(0, 0, &[0, 1, 2, 3], 0.92), robot_report(1, 1, &[5, 6, 6, 7], 0.96)],
        messages: MessageCounts::default(),
        violations: vec![],
        rounds_capped: 0,
        bad_messages: 0,
        maps_recorded: true,
        oracle: None,
        timing: Timing::default(),
    }
}

/// A fresh, empty folder under the system's temporary directory (removed by [`Folder`]'s drop).
struct Folder(PathBuf);

impl Folder {
    fn new(name: &str) -> Folder {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("viz-replay-{}-{name}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Folder(dir)
    }

    fn path(&self) -> &Path {
        &self.0
    }

    fn write(&self, file: &str, text: &str) {
        std::fs::write(self.0.join(file), text).unwrap();
    }
}

impl Drop for Folder {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn events_text(events: &[StepEvent]) -> String {
    events.iter().map(|e| serde_json::to_string(e).unwrap() + "\n").collect()
}

/// A complete run folder of the tiny scenario (its name replaced by `name`).
fn run_folder(tag: &str, scenario_text: &str, events: &[StepEvent]) -> Folder {
    let folder = Folder::new(tag);
    folder.write("scenario.toml", scenario_text);
    folder.write("summary.json", &serde_json::to_string_pretty(&summary(events)).unwrap());
    folder.write("events.jsonl", &events_text(events));
    folder
}

fn record() -> RunRecord {
    let folder = run_folder("record", SCENARIO, &events());
    RunRecord::load(folder.path()).unwrap()
}

/// The text of `<script type="application/json" id="run-data">`.
fn embedded_data(html: &str) -> &str {
    let open = r#"<script type="application/json" id="run-data">"#;
    let start = html.find(open).expect("the page embeds its data") + open.len();
    let end = start + html[start..].find("</script>").expect("the data element is closed");
    &html[start..end]
}

/// The embedded data with its packed lists unpacked into the arrays the page's script builds
/// (the layout the page embedded before packing: `edges` as `[u, v, [support nodes]]`, `pos`
/// and `next` as arrays, `links` as pairs, maps as first steps with -1 for never).
fn embedded_json(html: &str) -> serde_json::Value {
    use serde_json::{json, Value};
    use viz::replay::pack::{unpack, unpack_deltas, unpack_either, unpack_increasing};
    let mut data: Value = serde_json::from_str(embedded_data(html)).expect("the embedded data is JSON");
    assert_eq!(data["version"], 2);
    let text = |v: &Value| v.as_str().expect("a packed list").to_string();
    let scenario = &mut data["scenario"];
    let us = unpack_deltas(&text(&scenario["edge_u"])).unwrap();
    let vs = unpack_deltas(&text(&scenario["edge_v"])).unwrap();
    let mut edges: Vec<Value> = us.iter().zip(&vs).map(|(u, v)| json!([u, v, []])).collect();
    for risky in scenario["risky"].as_array().unwrap() {
        edges[risky[0].as_u64().unwrap() as usize][2] = risky[1].clone();
    }
    scenario["edges"] = Value::Array(edges);
    let n_robots = scenario["robots"].as_array().unwrap().len() as u64 / 3;
    let layout = &mut data["layout"];
    let xs = unpack(&text(&layout["x10"])).unwrap();
    let ys = unpack(&text(&layout["y10"])).unwrap();
    layout["nodes"] = xs.iter().zip(&ys).map(|(x, y)| json!([*x as f64 / 10.0, *y as f64 / 10.0])).collect();
    for step in data["steps"].as_array_mut().unwrap() {
        for key in ["pos", "next"] {
            step[key] = json!(unpack(&text(&step[key])).unwrap());
        }
        step["active"] = json!(unpack_increasing(&text(&step["active"])).unwrap());
        let links = unpack_increasing(&text(&step["links"])).unwrap();
        step["links"] = links.iter().map(|code| json!([code / n_robots, code % n_robots])).collect();
    }
    for map in data["maps"].as_array_mut().unwrap() {
        for key in ["nodes", "sensed", "edges"] {
            map[key] = unpack_either(&text(&map[key])).unwrap().iter().map(|&v| json!(v as i64 - 1)).collect();
        }
    }
    data
}

fn usvg_parses(svg: &str) {
    resvg::usvg::Tree::from_str(svg, &resvg::usvg::Options::default()).expect("usvg reads the step picture");
}

// ------------------------------------------------------------------------- loading

#[test]
fn a_complete_folder_loads() {
    let run = record();
    assert_eq!(run.scenario.name, "tiny");
    assert_eq!(run.events.len(), 3);
    assert_eq!(run.summary.steps, 3);
    assert_eq!(run.n_steps(), 3);
}

#[test]
fn a_missing_file_is_named_with_a_hint() {
    for missing in ["scenario.toml", "summary.json", "events.jsonl"] {
        let folder = run_folder("missing", SCENARIO, &events());
        std::fs::remove_file(folder.path().join(missing)).unwrap();
        let error = RunRecord::load(folder.path()).unwrap_err();
        let text = error.to_string();
        assert!(matches!(error, LoadError::File { .. }), "{text}");
        assert!(text.contains(missing) && text.contains("missing"), "{text}");
        // A folder with its events but no summary is a run killed before it wrote one.
        let hint = if missing == "summary.json" { "hpr recover" } else { "hpr run" };
        assert!(text.contains(hint), "{text}");
    }
}

#[test]
fn a_missing_folder_says_so() {
    let folder = Folder::new("gone");
    let dir = folder.path().join("nothing-here");
    let text = RunRecord::load(&dir).unwrap_err().to_string();
    assert!(text.contains("nothing-here") && text.contains("does not exist") && text.contains("hpr run"), "{text}");
}

#[test]
fn bad_json_names_the_line_of_events_jsonl() {
    let folder = run_folder("bad-json", SCENARIO, &events());
    let mut lines: Vec<String> = events_text(&events()).lines().map(str::to_string).collect();
    lines[1] = lines[1].replace("\"positions\":[", "\"positions\":[,");
    folder.write("events.jsonl", &(lines.join("\n") + "\n"));
    let error = RunRecord::load(folder.path()).unwrap_err();
    match &error {
        LoadError::Line { path, line, .. } => {
            assert_eq!(*line, 2);
            assert!(path.ends_with("events.jsonl"));
        }
        other => panic!("expected a line error, got {other}"),
    }
    let text = error.to_string();
    assert!(text.contains("events.jsonl:2:") && text.contains("invalid JSON"), "{text}");
}

#[test]
fn a_truncated_last_line_is_reported_not_panicked_on() {
    let folder = run_folder("truncated", SCENARIO, &events());
    let text = events_text(&events());
    folder.write("events.jsonl", &text[..text.len() - 40]);
    let error = RunRecord::load(folder.path()).unwrap_err();
    let message = error.to_string();
    assert!(matches!(error, LoadError::Line { line: 3, .. }), "{message}");
    assert!(message.contains("truncated JSON"), "{message}");
}

/// A killed run's last line, cut short, is left out when its summary (rebuilt by `hpr recover`
/// from the whole lines) covers only the steps before it.
#[test]
fn a_last_line_cut_short_is_left_out_when_the_summary_left_it_out() {
    let all = events();
    let folder = run_folder("cut-short", SCENARIO, &all[..2]);
    let text = events_text(&all);
    folder.write("events.jsonl", &text[..text.len() - 40]);
    let run = RunRecord::load(folder.path()).unwrap();
    assert_eq!(run.events, all[..2].to_vec());
    assert_eq!(run.n_steps(), 2);
}

#[test]
fn bad_summary_json_names_the_file() {
    let folder = run_folder("bad-summary", SCENARIO, &events());
    folder.write("summary.json", "{\n  \"scenario\": 12\n}\n");
    let text = RunRecord::load(folder.path()).unwrap_err().to_string();
    assert!(text.contains("summary.json") && text.contains("line 2"), "{text}");
}

#[test]
fn a_bad_scenario_names_file_line_and_field() {
    let folder = run_folder("bad-scenario", &SCENARIO.replace("{ u = 6, v = 7 }", "{ u = 6, v = 70 }"), &events());
    let error = RunRecord::load(folder.path()).unwrap_err();
    let text = error.to_string();
    assert!(matches!(error, LoadError::Scenario(_)), "{text}");
    assert!(text.contains("scenario.toml") && text.contains("edges[6].v") && text.contains("70"), "{text}");
}

#[test]
fn robot_counts_must_match_the_scenario() {
    // The summary.
    let folder = run_folder("count-summary", SCENARIO, &events());
    let mut wrong = summary(&events());
    wrong.n_robots = 3;
    folder.write("summary.json", &serde_json::to_string(&wrong).unwrap());
    let text = RunRecord::load(folder.path()).unwrap_err().to_string();
    assert!(text.contains("summary.json") && text.contains("3") && text.contains("2 robots"), "{text}");

    // An event.
    let mut evs = events();
    evs[2].positions.push(0);
    let folder = run_folder("count-event", SCENARIO, &evs);
    let error = RunRecord::load(folder.path()).unwrap_err();
    let text = error.to_string();
    assert!(matches!(error, LoadError::Line { line: 3, .. }), "{text}");
    assert!(text.contains("positions has 3 entries") && text.contains("2 robots"), "{text}");
}

#[test]
fn ids_out_of_range_are_line_errors() {
    type Change = Box<dyn Fn(&mut StepEvent)>;
    let cases: Vec<(Change, &str)> = vec![
        (Box::new(|e| e.next_positions[0] = 99), "node 99 does not exist"),
        (Box::new(|e| e.links.push((0, 7))), "robot 7 does not exist"),
        (
            Box::new(|e| {
                e.supports.push(SupportEvent { step: 1, receiver: 0, supporter: 1, edge: (1, 2), support_node: 8 })
            }),
            "node 8 does not exist",
        ),
        (Box::new(|e| e.learned[1].sensed.push(1000)), "node 1000 does not exist"),
        (Box::new(|e| e.learned[0].edges.push((0, 3))), "(0,3) is not an edge"),
        (Box::new(|e| e.groups.push(vec![5])), "robot 5 does not exist"),
    ];
    for (change, expected) in cases {
        let mut evs = events();
        change(&mut evs[1]);
        let folder = run_folder("range", SCENARIO, &evs);
        let error = RunRecord::load(folder.path()).unwrap_err();
        let text = error.to_string();
        assert!(matches!(error, LoadError::Line { line: 2, .. }), "{text}");
        assert!(text.contains(expected), "{text} should say {expected}");
    }
}

#[test]
fn steps_must_come_in_order() {
    let mut evs = events();
    evs.swap(1, 2);
    let folder = run_folder("order", SCENARIO, &evs);
    let text = RunRecord::load(folder.path()).unwrap_err().to_string();
    assert!(text.contains("events.jsonl:2:") && text.contains("step 2 where step 1 was expected"), "{text}");

    // Fewer events than the summary says.
    let folder = run_folder("short", SCENARIO, &events());
    folder.write("events.jsonl", &events_text(&events()[..2]));
    let text = RunRecord::load(folder.path()).unwrap_err().to_string();
    assert!(text.contains("steps is 3 but events.jsonl holds 2"), "{text}");
}

#[test]
fn a_run_of_zero_steps_draws_the_start() {
    let folder = run_folder("empty", SCENARIO, &[]);
    let run = RunRecord::load(folder.path()).unwrap();
    assert_eq!(run.n_steps(), 0);
    let html = replay_html(&run).unwrap();
    let data = embedded_json(&html);
    assert_eq!(data["steps"].as_array().unwrap().len(), 0);
    let svg = step_svg(&run, 0).unwrap();
    usvg_parses(&svg);
    assert!(svg.contains("step 0 / 0"));
    assert!(matches!(step_svg(&run, 1), Err(ReplayError::NoSuchStep { step: 1, last: 0 })));
}

#[test]
fn events_without_learned_still_load_and_render() {
    let folder = run_folder("no-learned", SCENARIO, &events());
    let text: String = events()
        .iter()
        .map(|e| {
            let mut value = serde_json::to_value(e).unwrap();
            value.as_object_mut().unwrap().remove("learned");
            value.to_string() + "\n"
        })
        .collect();
    folder.write("events.jsonl", &text);
    let run = RunRecord::load(folder.path()).unwrap();
    let data = embedded_json(&replay_html(&run).unwrap());
    assert_eq!(data["maps"], serde_json::json!([]));
}

// ------------------------------------------------------------------------- the page

/// A run whose maps were left out (`--maps auto` on a big run, or `--maps none`) says so in the
/// page's title, where one looks for why the map panel is empty.
#[test]
fn the_title_says_when_partial_maps_were_not_recorded() {
    let run = record();
    assert!(replay_html(&run).unwrap().contains("<title>hpr replay: tiny (hpr)</title>"));
    let folder = run_folder("maps-left-out", SCENARIO, &events());
    let mut summary = summary(&events());
    summary.maps_recorded = false;
    folder.write("summary.json", &serde_json::to_string_pretty(&summary).unwrap());
    let html = replay_html(&RunRecord::load(folder.path()).unwrap()).unwrap();
    assert!(html.contains("<title>hpr replay: tiny (hpr, partial maps not recorded)</title>"), "{}", &html[..400]);
}

#[test]
fn the_page_is_self_contained_and_embeds_the_run() {
    let run = record();
    let html = replay_html(&run).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<svg id=\"graph\"") && html.contains("<style>") && html.contains("<script>\n"));
    // Nothing to fetch: the only URL is the SVG namespace.
    assert_eq!(html.matches("http://").count(), html.matches("http://www.w3.org/2000/svg").count());
    for external in ["https://", " src=", "<link", "@import"] {
        assert!(!html.contains(external), "the page must not load anything ({external})");
    }
    // `url(...)` only for an element of the page itself (`url(#focus-mask)`).
    assert_eq!(html.matches("url(").count(), html.matches("url(#").count(), "the page must not load anything (url()");
    let data = embedded_json(&html);
    assert_eq!(data["scenario"]["name"], "tiny");
    assert_eq!(data["scenario"]["n_nodes"], 8);
    assert_eq!(data["scenario"]["edges"].as_array().unwrap().len(), 8);
    assert_eq!(data["scenario"]["edges"][1], serde_json::json!([1, 2, [6]]));
    assert_eq!(data["scenario"]["types"][1]["name"], "aerial");
    assert_eq!(data["run"]["end_reason"], "all_home");
    assert_eq!(data["run"]["algo"], "hpr");
    let steps = data["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 3);
    assert_eq!(steps[1]["pos"], serde_json::json!([1, 6]));
    assert_eq!(steps[1]["supports"], serde_json::json!([[0, 1, 1, 2, 6]]));
    assert_eq!(steps[0]["links"], serde_json::json!([[0, 1]]));
    assert_eq!(steps[2]["groups"], serde_json::json!([[0], [1]]));
    assert_eq!(data["layout"]["nodes"].as_array().unwrap().len(), 8);
    // The page's controls are there for the script.
    for id in [
        "play",
        "prev",
        "next",
        "scrubber",
        "counter",
        "robot-select",
        "robots",
        "legend",
        "groups",
        "layer-links",
        "layer-groups",
        "layer-risky",
        "layer-labels",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "missing #{id}");
    }
}

#[test]
fn the_page_is_deterministic() {
    let a = replay_html(&record()).unwrap();
    let b = replay_html(&record()).unwrap();
    assert_eq!(a, b);
    let svg_a = step_svg(&record(), 1).unwrap();
    assert_eq!(svg_a, step_svg(&record(), 1).unwrap());
}

#[test]
fn a_script_end_tag_in_the_scenario_name_cannot_break_the_page() {
    let name = "evil </script><script>alert(1)</script> <!-- & \"quotes\"";
    let toml_name = name.replace('\\', "\\\\").replace('"', "\\\"");
    let text = SCENARIO.replace("name = \"tiny\"", &format!("name = \"{toml_name}\""));
    let folder = run_folder("evil", &text, &events());
    let mut run = RunRecord::load(folder.path()).unwrap();
    assert_eq!(run.scenario.name, name);
    run.summary.algo = "</SCRIPT>".into();
    run.scenario.types[0].name = "<b>ground</b></script>".into();
    let html = replay_html(&run).unwrap();
    // Exactly the page's own two scripts end, and the data is still whole JSON.
    assert_eq!(html.matches("</script>").count(), 2);
    assert!(!html.to_ascii_lowercase().contains("</script><script>alert"));
    let data = embedded_json(&html);
    assert_eq!(data["scenario"]["name"], name);
    assert_eq!(data["run"]["algo"], "</SCRIPT>");
    assert_eq!(data["scenario"]["types"][0]["name"], "<b>ground</b></script>");
    assert!(!embedded_data(&html).contains("<!--"));
    assert!(html.contains("<title>hpr replay: evil &lt;/script&gt;"));
    // The step picture escapes it too.
    usvg_parses(&step_svg(&run, 0).unwrap());
}

#[test]
fn partial_maps_in_the_page_are_the_union_of_learned() {
    let run = record();
    let data = embedded_json(&replay_html(&run).unwrap());
    let maps = data["maps"].as_array().unwrap();
    assert_eq!(maps.len(), 2);
    let edge_ends: Vec<(u32, u32)> = run.scenario.edges.iter().map(|e| (e.u as u32, e.v as u32)).collect();
    let known_at = |list: &serde_json::Value, t: i64| -> BTreeSet<usize> {
        list.as_array()
            .unwrap()
            .iter()
            .enumerate()
            .filter(|(_, first)| (0..=t).contains(&first.as_i64().unwrap()))
            .map(|(i, _)| i)
            .collect()
    };
    for (r, map) in maps.iter().enumerate() {
        for t in 0..run.events.len() {
            let mut nodes = BTreeSet::new();
            let mut sensed = BTreeSet::new();
            let mut edges = BTreeSet::new();
            for event in &run.events[..=t] {
                nodes.extend(event.learned[r].nodes.iter().map(|&n| n as usize));
                sensed.extend(event.learned[r].sensed.iter().map(|&n| n as usize));
                edges.extend(event.learned[r].edges.iter().map(|&(u, v)| (u.min(v), u.max(v))));
            }
            let t = t as i64;
            assert_eq!(known_at(&map["nodes"], t), nodes, "robot {r} step {t} nodes");
            assert_eq!(known_at(&map["sensed"], t), sensed, "robot {r} step {t} sensed");
            let embedded_edges: BTreeSet<(u32, u32)> = known_at(&map["edges"], t)
                .into_iter()
                .map(|i| edge_ends[i])
                .map(|(u, v)| (u.min(v), u.max(v)))
                .collect();
            assert_eq!(embedded_edges, edges, "robot {r} step {t} edges");
        }
    }
    // Spot check: robot 1 heard of node 4 at step 0, robot 0 only at step 1.
    assert_eq!(maps[1]["nodes"][4], 0);
    assert_eq!(maps[0]["nodes"][4], 1);
    assert_eq!(maps[0]["sensed"][3], 2);
    assert_eq!(maps[0]["nodes"][3], 1);
}

// ------------------------------------------------------------------------- the step picture

#[test]
fn every_step_picture_parses_with_usvg() {
    let run = record();
    for step in 0..=run.n_steps() {
        let svg = step_svg(&run, step).unwrap();
        assert!(svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
        assert!(svg.contains("font-family=\"DejaVu Sans, Arial, sans-serif\""));
        assert!(svg.contains(&format!("step {step} / 3")));
        usvg_parses(&svg);
    }
    let support = step_svg(&run, 1).unwrap();
    assert!(support.contains("robot 1 supports robot 0 on edge (1,2) from node 6"));
    assert!(support.contains("cost so far 0.780"));
    let last = step_svg(&run, 3).unwrap();
    assert!(last.contains("final positions: all_home, total cost 1.880"));
}

#[test]
fn a_step_after_the_end_is_no_such_step() {
    let run = record();
    match step_svg(&run, 4) {
        Err(ReplayError::NoSuchStep { step: 4, last: 3 }) => {}
        other => panic!("expected NoSuchStep, got {other:?}"),
    }
    let text = step_svg(&run, 99).unwrap_err().to_string();
    assert_eq!(text, "step 99 does not exist: the run has steps 0 to 3");
}

#[test]
fn a_hand_made_inconsistent_record_is_an_error_not_a_panic() {
    let mut run = record();
    run.events[1].positions[1] = 42;
    assert!(matches!(replay_html(&run), Err(ReplayError::Inconsistent(_))));
    assert!(matches!(step_svg(&run, 1), Err(ReplayError::Inconsistent(_))));

    let mut run = record();
    run.scenario.coordinates = None;
    assert!(matches!(replay_html(&run), Err(ReplayError::Inconsistent(_))));

    let mut run = record();
    run.summary.robots.pop();
    let text = step_svg(&run, 0).unwrap_err().to_string();
    assert!(text.contains("robots lists 1 robots"), "{text}");
}

// ------------------------------------------------------------------------- no input panics

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any bytes in place of events.jsonl: an error or a record, never a panic.
    #[test]
    fn garbage_events_never_panic(text in ".{0,300}") {
        let folder = run_folder("garbage", SCENARIO, &events());
        folder.write("events.jsonl", &text);
        if let Ok(run) = RunRecord::load(folder.path()) {
            prop_assert!(replay_html(&run).is_ok());
        }
    }

    /// A valid events.jsonl with a few bytes replaced (numbers, brackets, signs): most such
    /// files still parse as JSON, so this reaches the checks and the drawing code.
    #[test]
    fn mutated_events_are_rejected_or_drawn(
        edits in proptest::collection::vec((0usize..100_000, "[0-9]{1,6}|-1|[\\[\\]{},:]|1e9|null"), 1..4),
    ) {
        let folder = run_folder("mutated", SCENARIO, &events());
        let mut text = events_text(&events());
        for (at, replacement) in &edits {
            let digits: Vec<usize> = text.char_indices().filter(|(_, c)| c.is_ascii_digit()).map(|(i, _)| i).collect();
            let i = digits[at % digits.len()];
            text.replace_range(i..i + 1, replacement);
        }
        folder.write("events.jsonl", &text);
        if let Ok(run) = RunRecord::load(folder.path()) {
            prop_assert!(replay_html(&run).is_ok());
            for step in 0..=run.n_steps() {
                let svg = step_svg(&run, step).unwrap();
                prop_assert!(resvg::usvg::Tree::from_str(&svg, &resvg::usvg::Options::default()).is_ok());
            }
        }
    }

    /// Random ids in an otherwise valid run: either rejected by load or drawable at every step.
    #[test]
    fn random_ids_are_rejected_or_drawn(node in 0u32..12, robot in 0u32..4, which in 0usize..5) {
        let mut evs = events();
        match which {
            0 => evs[1].positions[0] = node,
            1 => evs[2].next_positions[1] = node,
            2 => evs[0].links.push((robot, 0)),
            3 => evs[1].learned[0].nodes.push(node),
            _ => evs[1].supports.push(SupportEvent { step: 1, receiver: robot, supporter: 0, edge: (1, 2), support_node: node }),
        }
        let folder = run_folder("ids", SCENARIO, &evs);
        if let Ok(run) = RunRecord::load(folder.path()) {
            prop_assert!(replay_html(&run).is_ok());
            for step in 0..=run.n_steps() {
                let svg = step_svg(&run, step).unwrap();
                prop_assert!(resvg::usvg::Tree::from_str(&svg, &resvg::usvg::Options::default()).is_ok());
            }
        }
    }
}

#[test]
fn a_sidecar_holds_the_same_data_and_the_page_loads_only_it() {
    use viz::replay::{replay_page, DataPlacement};
    let run = record();
    let inline = replay_page(&run, "replay.data.js", DataPlacement::Auto).unwrap();
    assert!(inline.sidecar.is_none(), "a small run stays in one file");
    assert_eq!(inline.html, replay_html(&run).unwrap());
    let page = replay_page(&run, "my run.data.js", DataPlacement::Sidecar).unwrap();
    assert!(!page.html.contains("id=\"run-data\">"), "the data is not in the page as well");
    assert_eq!(page.html.matches("<script src=").count(), 1);
    assert!(page.html.contains("<script src=\"my%20run.data.js\" id=\"run-data-file\"></script>"));
    let sidecar = page.sidecar.expect("the sidecar's text");
    let json = sidecar
        .split_once("window.hprReplayData = ")
        .and_then(|(_, rest)| rest.strip_suffix(";\n"))
        .expect("the sidecar assigns the data");
    assert_eq!(json, embedded_data(&inline.html), "the sidecar holds what the page would embed");
    assert_eq!(replay_page(&run, "my run.data.js", DataPlacement::Sidecar).unwrap().sidecar.unwrap(), sidecar);
}
