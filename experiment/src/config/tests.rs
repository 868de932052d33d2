use super::*;
use std::collections::BTreeSet;

fn parse(text: &str) -> Result<ExperimentConfig, String> {
    parse_config("x.toml", text, false).map_err(|e| e.to_string())
}

#[test]
fn the_sparse_preset_plans_840_runs_on_connected_sparse_graphs() {
    let text = include_str!("../../../experiments/sparse.toml");
    let config = parse_config("experiments/sparse.toml", text, false).unwrap();
    assert_eq!(config.seeds, (1..=30).collect::<Vec<u64>>());
    let keys: Vec<&str> = config.sweep.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["sensing_factor", "comm_factor"]);
    let plan = config.plan().unwrap();
    assert_eq!(plan.runs.len(), 4 * 30 * 7);
    for scenario in plan.scenarios.iter().flatten() {
        assert_eq!((scenario.n_nodes, scenario.robots.len(), scenario.n_types()), (50, 7, 2));
        // Connected (the generator redraws until it is), and sparse: far fewer edges than
        // the paper's (edge probability 0.5).
        let mut seen = vec![false; scenario.n_nodes];
        let mut stack = vec![0usize];
        seen[0] = true;
        while let Some(node) = stack.pop() {
            for edge in &scenario.edges {
                for (a, b) in [(edge.u, edge.v), (edge.v, edge.u)] {
                    if a == node && !seen[b] {
                        seen[b] = true;
                        stack.push(b);
                    }
                }
            }
        }
        assert!(seen.iter().all(|&s| s), "{} is not connected", scenario.name);
        assert!(scenario.edges.len() < 50 * 49 / 2 / 5, "{}: {} edges", scenario.name, scenario.edges.len());
    }
}

#[test]
fn the_paper_configuration_is_the_paper_grid() {
    let config = parse_config("paper", PAPER_CONFIG, false).unwrap();
    let names: Vec<&str> = config.algos.iter().map(AlgoRun::name).collect();
    assert_eq!(names, ["naive", "no-c3", "eps", "hpr", "hpr-stay", "hpr-plus", "oracle"]);
    assert_eq!(config.seeds, (1..=10).collect::<Vec<u64>>());
    let keys: Vec<&str> = config.sweep.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["n_types", "sensing_factor", "comm_factor"]);
    assert_eq!(config.sweep[0].1, vec![Value::from(1), Value::from(2), Value::from(3)]);
    assert!(config.sweep[1..].iter().all(|(_, v)| v.len() == 3));
    assert_eq!(config.settings().len(), 27);
    let quick = parse_config("paper", PAPER_CONFIG, true).unwrap();
    assert!(quick.seeds.len() < config.seeds.len());
}

#[test]
fn ranges_expand_inclusively_without_float_noise() {
    let config = parse("[sweep]\ncomm_factor = { from = 0.1, to = 0.5, step = 0.1 }\nn_robots = { from = 2, to = 6, step = 2 }\nalpha = { from = 0, to = 1, count = 3 }\n").unwrap();
    let get = |k: &str| config.sweep.iter().find(|(key, _)| key == k).unwrap().1.clone();
    assert_eq!(get("comm_factor"), [0.1, 0.2, 0.3, 0.4, 0.5].map(Value::from).to_vec());
    assert_eq!(get("n_robots"), [2, 4, 6].map(Value::from).to_vec());
    assert_eq!(get("alpha"), [0.0, 0.5, 1.0].map(Value::from).to_vec());
    let counted = parse("[sweep]\nn_robots = { from = 2, to = 4, count = 3 }\n").unwrap();
    assert_eq!(counted.sweep[0].1, [2, 3, 4].map(Value::from).to_vec(), "whole-number ranges stay whole");
    assert_eq!(config.settings().len(), 45);
    // Settings vary the first key (in generator order) slowest.
    let first = &config.settings()[0];
    assert_eq!(first.label(), "n_robots=2 comm_factor=0.1 alpha=0.0");
}

#[test]
fn bad_configurations_name_the_line_and_the_field() {
    let cases = [
        ("algos = [\"naive\", \"fast\"]\n", "x.toml:1: algos: unknown algorithm \"fast\""),
        ("\n[sweep]\nsensing = [0.1]\n", "x.toml:3: sweep.sensing: not a scenario setting"),
        ("[sweep]\nseed = [1]\n", "graphs and seeds are set with"),
        (
            "[sweep]\ncomm_factor = { from = 0.5, to = 0.1, step = 0.1 }\n",
            "x.toml:2: sweep.comm_factor: the range goes down",
        ),
        ("[sweep]\ncomm_factor = { from = 0.1, to = 0.5 }\n", "needs step or count"),
        ("[sweep]\ncomm_factor = [\"far\"]\n", "sweep.comm_factor: expected a number"),
        ("graphs = 3\nseeds = [1]\n", "either graphs"),
        ("graphs = 0\n", "no graphs"),
        ("colour = 1\n", "x.toml:1: unknown field `colour`"),
        ("[scenario]\nn_types = 2\n[sweep]\nn_types = [1, 2]\n", "x.toml:2: scenario.n_types: also swept"),
        ("solver = \"fast\"\n", "x.toml:1: solver: unknown solver"),
        ("[sweep]\nn_nodes = { from = 1, to = 1e12, step = 1 }\n", "values"),
        ("[sweep]\ncomm_factor = [0.2, 0.3, 0.2]\n", "x.toml:2: sweep.comm_factor: the value 0.2 is listed twice"),
        ("[sweep]\nn_robots = [2, 2.0]\n", "the value 2.0 is listed twice"),
        ("[sweep]\nalpha = { from = 0, to = 1e-10, count = 3 }\n", "listed twice"),
        (
            "[sweep]\nloss_model = [\"uniform\", \"cubic\"]\n",
            "x.toml:2: sweep.loss_model: unknown loss model \"cubic\"",
        ),
        ("[scenario]\nloss_model = 1\n", "x.toml:2: scenario.loss_model: expected a loss model name"),
        ("[sweep]\nloss_model = [\"distance\", \"distance\"]\n", "the value distance is listed twice"),
        ("[sweep]\nradio_budget_bytes = [\"big\"]\n", "sweep.radio_budget_bytes: expected a whole number"),
        ("[sweep]\nradio_budget_bytes = [100, -5]\n", "x.toml:2: sweep.radio_budget_bytes: -5 is negative"),
        ("[scenario]\nradio_delay_steps = 1.5\n", "x.toml:2: scenario.radio_delay_steps: expected a whole number"),
    ];
    for (text, expected) in cases {
        let error = parse(text).expect_err(text);
        assert!(error.contains(expected), "{text:?}: {error}");
    }
}

#[test]
fn the_run_parameters_are_the_scenario_format_s_without_the_seed() {
    let expected: Vec<&str> = scenarios::PARAM_FIELDS.iter().copied().filter(|k| *k != "seed").collect();
    assert_eq!(PARAM_KEYS.to_vec(), expected);
}

#[test]
fn quick_takes_two_graphs_whether_given_as_a_count_or_a_list() {
    let config = parse_config("x.toml", "seeds = [9, 4, 7]\n", true).unwrap();
    assert_eq!(config.seeds, vec![9, 4]);
    let config = parse_config("x.toml", "graphs = 5\nfirst_seed = 3\n", true).unwrap();
    assert_eq!(config.seeds, vec![3, 4]);
    let text = "graphs = 5\n[quick]\nseeds = [8]\n[quick.sweep]\nalpha = [0.5]\n";
    let config = parse_config("x.toml", text, true).unwrap();
    assert_eq!(config.seeds, vec![8]);
    assert_eq!(config.sweep, vec![("alpha".to_string(), vec![Value::from(0.5)])]);
    let text = "[scenario]\nalpha = 1\n[quick.sweep]\nalpha = [0.5]\n";
    let error = parse_config("x.toml", text, true).unwrap_err();
    let error = error.to_string();
    assert!(error.contains("x.toml:2: scenario.alpha: also swept"), "{error}");
}

#[test]
fn a_bad_value_fails_before_any_run_and_names_the_setting() {
    let config = parse("graphs = 1\n[sweep]\nn_types = [1, 7]\n").unwrap();
    let error = config.plan().err().expect("7 types is too many").to_string();
    assert!(error.contains("setting n_types=7, graph seed 1"), "{error}");
    let config = parse("graphs = 1\n[sweep]\ncandidate_cap = [1.5]\n").unwrap();
    let error = config.plan().err().expect("a cap must be whole").to_string();
    assert!(error.contains("candidate_cap=1.5"), "{error}");
}

#[test]
fn the_radio_preset_sweeps_the_budget_for_naive_hpr_hpr_stay_hpr_plus_and_the_oracle() {
    let text = include_str!("../../../experiments/radio.toml");
    let config = parse_config("experiments/radio.toml", text, false).unwrap();
    let names: Vec<&str> = config.algos.iter().map(AlgoRun::name).collect();
    assert_eq!(names, ["naive", "hpr", "hpr-stay", "hpr-plus", "oracle"]);
    assert_eq!(config.sweep.len(), 1);
    assert_eq!(config.sweep[0].0, "radio_budget_bytes");
    assert_eq!(config.sweep[0].1[0], Value::from(0), "unlimited first");
    let plan = parse_config("experiments/radio.toml", text, true).unwrap().plan().unwrap();
    assert_eq!(plan.scenarios[0][0].n_nodes, 30);
}

#[test]
fn radio_options_reach_the_scenarios_and_bad_values_name_the_setting() {
    let text = "graphs = 1\n[scenario]\nloss_model = \"distance\"\nradio_delay_steps = 2\n\
                [sweep]\nradio_budget_bytes = [0, 400]\nloss_model_unused = 1\n";
    assert!(parse(text).unwrap_err().contains("sweep.loss_model_unused: not a scenario setting"));
    let text = "graphs = 1\n[scenario]\nloss_model = \"distance\"\nradio_delay_steps = 2\n\
                [sweep]\nradio_budget_bytes = [0, 400]\n";
    let plan = parse(text).unwrap().plan().unwrap();
    let params = &plan.scenarios[1][0].params;
    assert_eq!(params.loss_model, LossModel::Distance);
    assert_eq!((params.radio_budget_bytes, params.radio_delay_steps), (400, 2));
    assert_eq!(plan.scenarios[0][0].params.radio_budget_bytes, 0);
    assert_ne!(plan.hashes[0][0], plan.hashes[1][0], "the budget is part of the fingerprint");
    assert_eq!(plan.settings[1].label(), "radio_budget_bytes=400");
    let text = "graphs = 1\n[sweep]\nloss_model = [\"uniform\", \"distance\"]\n";
    assert_eq!(parse(text).unwrap().settings()[1].label(), "loss_model=distance");
    let text = "graphs = 1\n[sweep]\nradio_delay_steps = [5000]\n";
    let error = parse(text).unwrap().plan().err().expect(text).to_string();
    assert!(error.contains("params.radio_delay_steps: 5000 is out of range"), "{error}");
}

#[test]
fn graph_families_and_their_settings_are_swept_and_reach_the_fingerprint() {
    let text = "graphs = 1\nalgos = [\"hpr\"]\n[scenario]\nn_nodes = 30\n\
                [sweep]\nfamily = [\"erdos-renyi\", \"geometric\", \"voronoi\"]\n";
    let plan = parse(text).unwrap().plan().unwrap();
    let labels: Vec<String> = plan.settings.iter().map(Setting::label).collect();
    assert_eq!(labels, ["family=erdos-renyi", "family=geometric", "family=voronoi"]);
    assert!(plan.scenarios[1][0].name.starts_with("generated-geometric-n30-"));
    assert!(plan.scenarios.iter().all(|row| row[0].n_nodes == 30));
    let hashes: BTreeSet<&String> = plan.hashes.iter().map(|row| &row[0]).collect();
    assert_eq!(hashes.len(), 3, "the family is part of the fingerprint");
    assert_eq!(describe(&plan.settings[1].values, Style::Short), "geometric");

    let text = "graphs = 1\n[scenario]\nfamily = \"geometric\"\nn_nodes = 40\n[sweep]\nradius = [0.1, 0.2]\n";
    let plan = parse(text).unwrap().plan().unwrap();
    assert_ne!(plan.hashes[0][0], plan.hashes[1][0], "the radius is part of the fingerprint");
    assert!(plan.scenarios[0][0].edges.len() < plan.scenarios[1][0].edges.len());

    // A grid given as rows x columns has that many nodes.
    let text = "graphs = 1\n[scenario]\nfamily = \"grid\"\ngrid_cols = 6\n[sweep]\ngrid_rows = [2, 5]\n";
    let plan = parse(text).unwrap().plan().unwrap();
    assert_eq!((plan.scenarios[0][0].n_nodes, plan.scenarios[1][0].n_nodes), (12, 30));
}

#[test]
fn a_family_setting_needs_that_family_everywhere() {
    let cases = [
        ("[scenario]\nradius = 0.1\n", "x.toml:2: scenario.radius: only used by family \"geometric\", but this configuration makes \"erdos-renyi\" graphs"),
        (
            "[scenario]\nfamily = \"geometric\"\nedge_prob = 0.1\n",
            "x.toml:3: scenario.edge_prob: only used by family \"erdos-renyi\", but this configuration makes \"geometric\"",
        ),
        (
            "[sweep]\nfamily = [\"geometric\", \"knn\"]\nradius = [0.1, 0.2]\n",
            "x.toml:3: sweep.radius: only used by family \"geometric\", but this configuration makes \"knn\" graphs",
        ),
        ("[sweep]\nfamily = [\"geometric\", \"roads\"]\n", "x.toml:2: sweep.family: unknown graph family \"roads\""),
        ("[scenario]\nfamily = 3\n", "x.toml:2: scenario.family: expected a graph family name"),
        ("[sweep]\nfamily = { from = 1, to = 2, step = 1 }\n", "sweep.family: a family is swept as a list"),
    ];
    for (text, expected) in cases {
        let error = parse(text).expect_err(text);
        assert!(error.contains(expected), "{text:?}: {error}");
    }
    let config = parse("graphs = 1\n[scenario]\nfamily = \"knn\"\n[sweep]\nknn_k = [0, 2]\n").unwrap();
    let error = config.plan().err().expect("k = 0").to_string();
    assert!(error.contains("setting knn_k=0, graph seed 1: generator config: knn_k: 0 is out of range"), "{error}");
}

#[test]
fn settings_reach_the_generated_scenarios() {
    let config = parse(
        "graphs = 2\nfirst_seed = 5\n[scenario]\nn_nodes = 12\n[sweep]\nn_robots = [2, 3]\ncomm_factor = [0.2]\n",
    )
    .unwrap();
    let plan = config.plan().unwrap();
    assert_eq!(plan.runs.len(), 2 * 2 * agent::algorithms::BUILTIN.len());
    let scenario = &plan.scenarios[1][1];
    assert_eq!(scenario.n_nodes, 12);
    assert_eq!(scenario.robots.len(), 3);
    assert_eq!(scenario.params.comm_factor, 0.2);
    assert_eq!(scenario.params.seed, 6);
}

#[test]
fn the_gap_families_plan_320_runs_each_with_the_oracle() {
    let files = [
        ("dense20", include_str!("../../../experiments/gap/dense20.toml"), 20),
        ("dense50", include_str!("../../../experiments/gap/dense50.toml"), 50),
        ("sparse20", include_str!("../../../experiments/gap/sparse20.toml"), 20),
        ("sparse50", include_str!("../../../experiments/gap/sparse50.toml"), 50),
        ("geometric50", include_str!("../../../experiments/gap/geometric50.toml"), 50),
        ("knn50", include_str!("../../../experiments/gap/knn50.toml"), 50),
        ("delaunay50", include_str!("../../../experiments/gap/delaunay50.toml"), 50),
        ("grid49", include_str!("../../../experiments/gap/grid49.toml"), 49),
    ];
    let mut mean_edges = Vec::new();
    for (name, text, n_nodes) in files {
        let config = parse_config(&format!("experiments/gap/{name}.toml"), text, false).unwrap();
        let names: Vec<&str> = config.algos.iter().map(AlgoRun::name).collect();
        assert_eq!(names, ["hpr", "hpr-stay", "hpr-plus", "oracle"], "{name}");
        assert_eq!(config.seeds, (1..=20).collect::<Vec<u64>>(), "{name}");
        let plan = config.plan().unwrap();
        assert_eq!(plan.runs.len(), 4 * 20 * 4, "{name}");
        let scenarios: Vec<_> = plan.scenarios.iter().flatten().collect();
        assert!(scenarios.iter().all(|s| (s.n_nodes, s.robots.len(), s.n_types()) == (n_nodes, 7, 2)), "{name}");
        let edges: usize = scenarios.iter().map(|s| s.edges.len()).sum();
        mean_edges.push(edges as f64 / scenarios.len() as f64);
    }
    // Dense graphs have several times the edges of the sparse ones of the same size.
    assert!(mean_edges[0] > 1.5 * mean_edges[2] && mean_edges[1] > 3.0 * mean_edges[3], "{mean_edges:?}");
}
