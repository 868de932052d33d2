//! One test per kind of bad input: each asserts that the message names the file, the line and
//! the field (and, for JSON, the field path).

use scenarios::{load, parse_instance_json, parse_toml, InvalidKind, ScenarioError};

const ORIGIN: &str = "scenarios/bad.toml";

const GOOD: &str = r#"format = 1
name = "bad"
nodes = [
  [0.0, 0.0],
  [1.0, 0.0],
  [1.0, 1.0],
  [0.0, 1.0],
]
edges = [
  { u = 0, v = 1 },
  { u = 1, v = 2, support = [3] },
  { u = 2, v = 3 },
]
robots = [
  { type = 0, start = 0, goal = 2 },
  { type = 0, start = 3, goal = 1 },
]

[params]
sensing_factor = 0.25

[[types]]
name = "ground"
kappa = 1.0
beta = [0.5]
"#;

/// `GOOD` with `old` (which must occur) replaced by `new`.
fn with(old: &str, new: &str) -> String {
    assert!(GOOD.contains(old), "{old:?} is not in the template");
    GOOD.replacen(old, new, 1)
}

/// 1-based line of the first occurrence of `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    let offset = text.find(needle).unwrap_or_else(|| panic!("{needle:?} not in text"));
    text[..offset].matches('\n').count() + 1
}

fn rejected(text: &str) -> ScenarioError {
    match parse_toml(text, ORIGIN) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(error) => error,
    }
}

/// The message starts with `scenarios/bad.toml:LINE: FIELD: ` where LINE holds `needle`, and
/// contains `what`.
#[track_caller]
fn assert_names(error: &ScenarioError, text: &str, needle: &str, field: &str, what: &str) {
    let message = error.to_string();
    let place = format!("{ORIGIN}:{}: {field}: ", line_of(text, needle));
    assert!(message.starts_with(&place), "{message:?} should start with {place:?}");
    assert!(message.contains(what), "{message:?} should contain {what:?}");
    assert_eq!(error.field(), Some(field));
}

#[test]
fn the_template_is_valid() {
    let scenario = parse_toml(GOOD, ORIGIN).unwrap();
    assert_eq!(scenario.n_nodes, 4);
    assert_eq!(scenario.edges[1].support, vec![3]);
}

#[test]
fn syntax_error_names_file_line_and_column() {
    let text = with("  { u = 2, v = 3 },", "  { u = 2, v = },");
    let error = rejected(&text);
    assert!(matches!(error, ScenarioError::Syntax { .. }), "{error:?}");
    let message = error.to_string();
    let line = line_of(&text, "v = }");
    assert!(message.starts_with(&format!("{ORIGIN}:{line}:")), "{message}");
    assert!(message.contains("TOML syntax error"), "{message}");
    assert_eq!(error.line(), Some(line));
}

#[test]
fn duplicate_key_is_a_syntax_error_on_its_line() {
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nsensing_factor = 0.5");
    let error = rejected(&text);
    assert!(matches!(error, ScenarioError::Syntax { .. }), "{error:?}");
    assert_eq!(error.line(), Some(line_of(&text, "sensing_factor = 0.5")));
}

#[test]
fn unknown_field_is_rejected_naming_it() {
    let text = with("sensing_factor = 0.25", "sensing_facter = 0.25");
    let error = rejected(&text);
    assert_names(
        &error,
        &text,
        "sensing_facter",
        "params.sensing_facter",
        "unknown field (expected one of: sensing_factor",
    );

    let text = with("{ u = 1, v = 2, support = [3] }", "{ u = 1, v = 2, suport = [3] }");
    assert_names(&rejected(&text), &text, "suport", "edges[1].suport", "unknown field");

    let text = with("name = \"bad\"", "name = \"bad\"\nsides = 2.0");
    assert_names(&rejected(&text), &text, "sides", "sides", "unknown field (expected one of: format, name, side,");

    let text = with("kappa = 1.0", "kapa = 1.0");
    assert_names(&rejected(&text), &text, "kapa", "types[0].kapa", "unknown field");
}

#[test]
fn wrong_value_type_is_rejected() {
    let text = with("{ u = 2, v = 3 }", "{ u = 2, v = \"three\" }");
    assert_names(
        &rejected(&text),
        &text,
        "\"three\"",
        "edges[2].v",
        "expected a node id (an integer >= 0), found string \"three\"",
    );

    let text = with("{ u = 2, v = 3 }", "{ u = 2, v = -3 }");
    assert_names(&rejected(&text), &text, "-3", "edges[2].v", "found integer -3");

    let text = with("sensing_factor = 0.25", "sensing_factor = true");
    assert_names(&rejected(&text), &text, "sensing_factor", "params.sensing_factor", "expected a number");
}

#[test]
fn edge_naming_an_unknown_node() {
    let text = with("{ u = 2, v = 3 }", "{ u = 2, v = 42 }");
    let error = rejected(&text);
    assert_eq!(
        error.to_string(),
        format!("{ORIGIN}:{}: edges[2].v: node 42 does not exist (the scenario has 4 nodes)", line_of(&text, "v = 42"))
    );
    assert_eq!(error.kind(), Some(&InvalidKind::UnknownNode { node: 42, n_nodes: 4 }));
}

#[test]
fn support_naming_an_unknown_node() {
    let text = with("support = [3]", "support = [3, 7]");
    assert_names(&rejected(&text), &text, "[3, 7]", "edges[1].support[1]", "node 7 does not exist");
}

#[test]
fn robot_naming_an_unknown_node() {
    let text = with("start = 3, goal = 1", "start = 3, goal = 4");
    assert_names(
        &rejected(&text),
        &text,
        "goal = 4",
        "robots[1].goal",
        "node 4 does not exist (the scenario has 4 nodes)",
    );
    let text = with("start = 0, goal = 2", "start = 9, goal = 2");
    assert_names(&rejected(&text), &text, "start = 9", "robots[0].start", "node 9 does not exist");
}

#[test]
fn duplicate_edge_same_unordered_pair() {
    let text = with("{ u = 2, v = 3 },", "{ u = 2, v = 3 },\n  { u = 1, v = 0 },");
    assert_names(
        &rejected(&text),
        &text,
        "{ u = 1, v = 0 }",
        "edges[3]",
        "duplicate edge 1-0: edges[0] already joins these nodes",
    );
}

#[test]
fn self_loop() {
    let text = with("{ u = 2, v = 3 }", "{ u = 2, v = 2 }");
    assert_names(&rejected(&text), &text, "v = 2 }", "edges[2].v", "self-loop: both ends are node 2");
}

#[test]
fn negative_or_non_finite_cost() {
    let text = with("{ u = 0, v = 1 }", "{ u = 0, v = 1, cost = [-1.5] }");
    assert_names(&rejected(&text), &text, "cost = [-1.5]", "edges[0].cost[0]", "-1.5 is negative");
    let text = with("{ u = 0, v = 1 }", "{ u = 0, v = 1, cost = [inf] }");
    assert_names(&rejected(&text), &text, "cost = [inf]", "edges[0].cost[0]", "inf is not finite");
    let text = with("{ u = 0, v = 1 }", "{ u = 0, v = 1, cost = [1e10] }");
    assert_names(&rejected(&text), &text, "cost = [1e10]", "edges[0].cost[0]", "too large");
    let text = with("support = [3] }", "support = [3], c_hat = [[nan]] }");
    assert_names(&rejected(&text), &text, "c_hat", "edges[1].c_hat[0][0]", "NaN is not finite");
    let text = with("{ u = 0, v = 1 }", "{ u = 0, v = 1, cost = [1.0, 2.0] }");
    assert_names(&rejected(&text), &text, "cost = [1.0, 2.0]", "edges[0].cost", "2 entries, expected 1 (one per type)");
}

#[test]
fn c_hat_on_an_edge_that_is_not_risky() {
    let text = with("{ u = 0, v = 1 }", "{ u = 0, v = 1, c_hat = [[0.1]] }");
    assert_names(&rejected(&text), &text, "c_hat", "edges[0].c_hat", "not risky");
}

#[test]
fn negative_or_non_finite_coordinate() {
    let text = with("  [1.0, 1.0],", "  [1.0, -1.0],");
    assert_names(&rejected(&text), &text, "[1.0, -1.0]", "nodes[2][1]", "-1 is negative");
    let text = with("  [1.0, 1.0],", "  [nan, 1.0],");
    assert_names(&rejected(&text), &text, "[nan, 1.0]", "nodes[2][0]", "NaN is not finite");
    let text = with("  [1.0, 1.0],", "  [1.0],");
    assert_names(&rejected(&text), &text, "[1.0],", "nodes[2]", "a node is [x, y]");
}

#[test]
fn type_factors_are_checked() {
    let text = with("kappa = 1.0", "kappa = 0.5");
    assert_names(
        &rejected(&text),
        &text,
        "kappa = 0.5",
        "types[0].kappa",
        "0.5 is out of range: it must be finite and at least 1",
    );
    let text = with("kappa = 1.0", "kappa = -2");
    assert_names(&rejected(&text), &text, "kappa = -2", "types[0].kappa", "-2 is negative");
    let text = with("kappa = 1.0", "kappa = 1.0\nrho = 0.9");
    assert_names(&rejected(&text), &text, "rho = 0.9", "types[0].rho", "at least 1");
    let text = with("kappa = 1.0", "kappa = 1.0\nsigma = -inf");
    assert_names(&rejected(&text), &text, "sigma = -inf", "types[0].sigma", "-inf is not finite");
}

#[test]
fn type_index_out_of_range() {
    let text = with("{ type = 0, start = 3", "{ type = 1, start = 3");
    assert_names(
        &rejected(&text),
        &text,
        "type = 1",
        "robots[1].type",
        "type 1 does not exist (the scenario has 1 types)",
    );
}

#[test]
fn beta_list_of_the_wrong_length() {
    let text = with("beta = [0.5]", "beta = [0.5, 0.5]");
    assert_names(
        &rejected(&text),
        &text,
        "beta = [0.5, 0.5]",
        "types[0].beta",
        "2 entries, expected 1 (one per supporter type)",
    );
}

#[test]
fn no_robots() {
    let text = with(
        "robots = [\n  { type = 0, start = 0, goal = 2 },\n  { type = 0, start = 3, goal = 1 },\n]",
        "robots = []",
    );
    assert_names(&rejected(&text), &text, "robots = []", "robots", "the scenario has no robots");

    // Without the key there is no line to point at, but the field is still named.
    let text = with("robots = [\n  { type = 0, start = 0, goal = 2 },\n  { type = 0, start = 3, goal = 1 },\n]", "");
    assert_eq!(rejected(&text).to_string(), format!("{ORIGIN}: robots: the scenario has no robots"));
}

#[test]
fn unreachable_goal() {
    // Without edge 2-3, node 3 is cut off from node 1.
    let text = with("  { u = 2, v = 3 },\n", "");
    assert_names(
        &rejected(&text),
        &text,
        "goal = 1",
        "robots[1].goal",
        "goal 1 is unreachable from start 3 in the full graph",
    );
}

#[test]
fn missing_required_fields() {
    let text = with("{ u = 2, v = 3 }", "{ u = 2 }");
    assert_names(&rejected(&text), &text, "{ u = 2 }", "edges[2].v", "missing field");
    let text = with("{ type = 0, start = 0, goal = 2 }", "{ type = 0, goal = 2 }");
    assert_names(&rejected(&text), &text, "{ type = 0, goal = 2 }", "robots[0].start", "missing field");
}

#[test]
fn node_count_and_format_version() {
    let text = with("name = \"bad\"", "name = \"bad\"\nn_nodes = 5");
    assert_names(&rejected(&text), &text, "n_nodes = 5", "n_nodes", "n_nodes = 5 but 4 nodes are listed");
    let text = with("format = 1", "format = 2");
    assert_names(&rejected(&text), &text, "format = 2", "format", "unsupported format version 2");
    let text = with("format = 1", "format = 1\nn_nodes = 2000000");
    let text = text.replace("nodes = [\n  [0.0, 0.0],\n  [1.0, 0.0],\n  [1.0, 1.0],\n  [0.0, 1.0],\n]\n", "");
    assert_names(&rejected(&text), &text, "n_nodes", "n_nodes", "more than the limit");
}

#[test]
fn bad_params() {
    let text = with("sensing_factor = 0.25", "epsilon = 1.5");
    assert_names(&rejected(&text), &text, "epsilon", "params.epsilon", "between 0 and 1");
    let text = with("sensing_factor = 0.25", "candidate_cap = 0");
    assert_names(&rejected(&text), &text, "candidate_cap", "params.candidate_cap", "at least 1");
    let text = with("sensing_factor = 0.25", "step_limit = 5000000000");
    assert_names(&rejected(&text), &text, "step_limit", "params.step_limit", "found integer 5000000000");
}

#[test]
fn bad_radio_params() {
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nradio_budget_bytes = -5");
    assert_names(&rejected(&text), &text, "radio_budget_bytes", "params.radio_budget_bytes", "found integer -5");
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nradio_budget_bytes = 1.5");
    assert_names(&rejected(&text), &text, "radio_budget_bytes", "params.radio_budget_bytes", "a byte count");
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nradio_delay_steps = 5000");
    assert_names(&rejected(&text), &text, "radio_delay_steps", "params.radio_delay_steps", "from 0 to 1000");
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nradio_delay_steps = -1");
    assert_names(&rejected(&text), &text, "radio_delay_steps", "params.radio_delay_steps", "found integer -1");
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nloss_model = \"quadratic\"");
    let error = rejected(&text);
    assert_names(&error, &text, "loss_model", "params.loss_model", "unknown value \"quadratic\"");
    assert!(error.to_string().contains("\"uniform\", \"distance\""), "{error}");
    let text = with("sensing_factor = 0.25", "sensing_factor = 0.25\nloss_model = 1");
    assert_names(&rejected(&text), &text, "loss_model", "params.loss_model", "expected a string");
    // The good values.
    let text = with(
        "sensing_factor = 0.25",
        "loss_model = \"distance\"\nradio_budget_bytes = 300\nradio_delay_steps = 1000\nloss_probability = 0.5",
    );
    let scenario = parse_toml(&text, ORIGIN).unwrap();
    assert_eq!(scenario.params.loss_model, scenarios::LossModel::Distance);
    assert_eq!((scenario.params.radio_budget_bytes, scenario.params.radio_delay_steps), (300, 1000));
    assert_eq!(parse_toml(&scenarios::to_toml(&scenario), ORIGIN).unwrap(), scenario);
}

// ---- The TCGRE instance JSON ----

const JSON_ORIGIN: &str = "vectors/bad.json";

const JSON_GOOD: &str = r#"{
  "num_nodes": 4,
  "edges": [
    {"u": 0, "v": 1, "cost": 10, "support": [2]},
    {"u": 1, "v": 2, "cost": 10},
    {"u": 2, "v": 3, "cost": 10},
    {"u": 0, "v": 3, "cost": 40}
  ],
  "starts": [0, 0],
  "goals": [3, 2],
  "expected": {"optimal_cost": 1, "anything": [1, 2]}
}"#;

fn json_rejected(old: &str, new: &str) -> String {
    assert!(JSON_GOOD.contains(old), "{old:?} is not in the template");
    let text = JSON_GOOD.replacen(old, new, 1);
    match parse_instance_json(&text, JSON_ORIGIN) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(error) => error.to_string(),
    }
}

#[test]
fn json_template_is_valid_and_unknown_fields_are_ignored() {
    let scenario = parse_instance_json(JSON_GOOD, JSON_ORIGIN).unwrap();
    assert_eq!(scenario.robots.len(), 2);
    assert_eq!(scenario.name, "bad");
}

#[test]
fn json_syntax_error_names_line_and_column() {
    let message = json_rejected(r#""cost": 10},"#, r#""cost": 10,},"#);
    assert!(message.starts_with(&format!("{JSON_ORIGIN}:5:")), "{message}");
    let message = json_rejected(r#"{"u": 2, "v": 3"#, r#"{"u": 2, "v": -3"#);
    assert!(message.starts_with(&format!("{JSON_ORIGIN}:6:")), "{message}");
    assert!(message.contains("expected usize"), "{message}");
    let message = json_rejected(r#""goals": [3, 2],"#, "");
    assert!(message.contains("missing field `goals`"), "{message}");
}

#[test]
fn json_semantic_errors_name_the_field_path() {
    assert_eq!(
        json_rejected(r#"{"u": 0, "v": 3, "cost": 40}"#, r#"{"u": 0, "v": 42, "cost": 40}"#),
        format!("{JSON_ORIGIN}: edges[3].v: node 42 does not exist (the scenario has 4 nodes)")
    );
    assert_eq!(
        json_rejected(r#""starts": [0, 0]"#, r#""starts": [0, 5]"#),
        format!("{JSON_ORIGIN}: starts[1]: node 5 does not exist (the scenario has 4 nodes)")
    );
    assert!(json_rejected(r#""support": [2]"#, r#""support": [9]"#)
        .starts_with(&format!("{JSON_ORIGIN}: edges[0].support[0]: node 9")));
    assert!(json_rejected(r#"{"u": 0, "v": 3, "cost": 40}"#, r#"{"u": 3, "v": 2, "cost": 40}"#)
        .starts_with(&format!("{JSON_ORIGIN}: edges[3]: duplicate edge 3-2")));
    assert!(json_rejected(r#"{"u": 0, "v": 3, "cost": 40}"#, r#"{"u": 3, "v": 3, "cost": 40}"#)
        .starts_with(&format!("{JSON_ORIGIN}: edges[3].v: self-loop")));
    assert!(json_rejected(r#""cost": 40"#, r#""cost": -40"#)
        .starts_with(&format!("{JSON_ORIGIN}: edges[3].cost: -40 is negative")));
    assert!(json_rejected(r#""goals": [3, 2]"#, r#""goals": [3]"#)
        .starts_with(&format!("{JSON_ORIGIN}: goals: 1 goals for 2 starts")));
    assert!(json_rejected("\"starts\": [0, 0],\n  \"goals\": [3, 2],", "\"starts\": [],\n  \"goals\": [],")
        .starts_with(&format!("{JSON_ORIGIN}: starts: the scenario has no robots")));
    let text = JSON_GOOD.replace(r#""num_nodes": 4"#, r#""num_nodes": 5"#).replace("[3, 2]", "[3, 4]");
    assert_eq!(
        parse_instance_json(&text, JSON_ORIGIN).unwrap_err().to_string(),
        format!("{JSON_ORIGIN}: goals[1]: goal 4 is unreachable from start 0 in the full graph")
    );
    assert!(json_rejected(r#""num_nodes": 4,"#, r#""num_nodes": 4, "c_hat_rule": "explicit","#)
        .starts_with(&format!("{JSON_ORIGIN}: edges[0].c_hat: missing field")));
    assert!(json_rejected(r#""num_nodes": 4,"#, r#""num_nodes": 4, "x": [0, 1, 2, 3],"#)
        .starts_with(&format!("{JSON_ORIGIN}: y: x and y must be given together")));
    assert!(json_rejected(r#""num_nodes": 4,"#, r#""num_nodes": 4, "x": [0, 1, 2], "y": [0, 0, 0],"#)
        .starts_with(&format!("{JSON_ORIGIN}: x: 3 values for 4 nodes")));
    assert!(json_rejected(r#""num_nodes": 4,"#, r#""num_nodes": 4, "x": [0, 1, 2, -3], "y": [0, 0, 0, 0],"#)
        .starts_with(&format!("{JSON_ORIGIN}: x[3]: -3 is negative")));
}

#[test]
fn json_params_are_read_and_checked() {
    let with_params = |params: &str| {
        let text = JSON_GOOD.replacen(r#""num_nodes": 4,"#, &format!(r#""num_nodes": 4, "params": {params},"#), 1);
        parse_instance_json(&text, JSON_ORIGIN).map_err(|e| e.to_string())
    };
    let scenario = with_params(
        r#"{"loss_model": "distance", "loss_probability": 0.4, "radio_budget_bytes": 512, "radio_delay_steps": 2}"#,
    )
    .unwrap();
    assert_eq!(scenario.params.loss_model, scenarios::LossModel::Distance);
    assert_eq!(scenario.params.loss_probability, 0.4);
    assert_eq!((scenario.params.radio_budget_bytes, scenario.params.radio_delay_steps), (512, 2));
    assert!(scenario.params.finished_robots_support, "the instance default stays");
    let cases = [
        (r#"{"radio_budget_bytes": -1}"#, "params.radio_budget_bytes: expected a byte count"),
        (r#"{"radio_delay_steps": 1001}"#, "params.radio_delay_steps: 1001 is out of range: it must be from 0 to 1000"),
        (r#"{"loss_model": "quadratic"}"#, "params.loss_model: unknown value \"quadratic\""),
        (r#"{"loss_model": 3}"#, "params.loss_model: expected a string, found number 3"),
        (r#"{"loss_probabilty": 0.1}"#, "params.loss_probabilty: unknown field"),
        (r#"{"loss_probability": 2}"#, "params.loss_probability: 2 is out of range"),
        (r#"[1]"#, "params: expected an object"),
    ];
    for (params, expected) in cases {
        let message = with_params(params).expect_err(params);
        assert!(message.starts_with(&format!("{JSON_ORIGIN}: {expected}")), "{params}: {message}");
    }
}

#[test]
fn load_reports_missing_files_and_unknown_extensions() {
    let error = load(std::path::Path::new("/nonexistent/dir/s.toml")).unwrap_err();
    assert!(error.to_string().starts_with("/nonexistent/dir/s.toml: cannot read the file"), "{error}");
    let error = load(std::path::Path::new("scenario.yaml")).unwrap_err();
    assert!(matches!(error, ScenarioError::UnsupportedExtension { .. }));
    assert!(error.to_string().starts_with("scenario.yaml: "), "{error}");
}
