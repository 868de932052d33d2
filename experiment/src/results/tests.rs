use super::*;

pub(crate) fn row(algo: &str, hash: &str, cost: f64) -> Row {
    Row {
        setting: vec![("comm_factor".into(), Value::from(0.3))],
        seed: 1,
        algo: algo.into(),
        solver: "rhoca".into(),
        scenario: "s, \"quoted\"".into(),
        scenario_hash: hash.into(),
        n_nodes: 20,
        n_robots: 7,
        n_types: 2,
        total_cost: cost,
        total_cost_micro: (cost * 1e6).round() as i64,
        robots_at_goal: 7,
        success_rate: 1.0,
        steps: 4,
        all_home: true,
        makespan: 4,
        sum_of_arrival_steps: 20,
        end_reason: "all_home".into(),
        supports: 1,
        planning_ms: 1.5,
        wall_ms: 3.0,
        messages: 10,
        delivered: 20,
        bytes: 300,
        ratio_to_oracle: None,
        lower_bound: Some(cost * 0.5),
        oracle_optimal: None,
        oracle_in_range: None,
        alone_cost: cost * 1.25,
        support_savings: cost * 0.25,
        shortest_path_cost: cost * 1.5,
        mode: "in-process".into(),
        error: None,
    }
}

#[test]
fn mean_and_sample_sd() {
    assert_eq!(mean_sd(&[]), None);
    assert_eq!(mean_sd(&[3.0]), Some((3.0, 0.0)));
    let (m, sd) = mean_sd(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).unwrap();
    assert_eq!(m, 5.0);
    assert!((sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
}

#[test]
fn ratios_come_from_the_oracle_of_the_same_scenario() {
    let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0), row("naive", "a", 8.0)];
    rows[3].error = Some("boom".into());
    fill_ratios(&mut rows);
    assert_eq!(rows[0].ratio_to_oracle, Some(1.5));
    assert_eq!(rows[1].ratio_to_oracle, Some(1.0));
    assert_eq!(rows[2].ratio_to_oracle, None, "no oracle ran on b");
    assert_eq!(rows[3].ratio_to_oracle, None, "failed runs have no ratio");
}

#[test]
fn every_row_of_a_scenario_gets_the_oracle_s_cost_in_range() {
    let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0), row("naive", "a", 8.0)];
    rows[1].oracle_in_range = Some(4.75);
    rows[2].oracle_in_range = Some(9.0);
    fill_ratios(&mut rows);
    let in_range: Vec<_> = rows.iter().map(|r| r.oracle_in_range).collect();
    assert_eq!(in_range, [Some(4.75), Some(4.75), None, Some(4.75)], "b had no oracle: its stray value goes");
    let csv = to_csv(&rows, &["comm_factor".into()]);
    assert!(csv.lines().next().unwrap().contains(",oracle_optimal,oracle_in_range,alone_cost,"), "{csv}");
    assert!(csv.contains(",4.750000,"), "{csv}");
}

#[test]
fn a_scenario_s_rows_share_its_best_lower_bound_and_the_oracle_s_proof() {
    let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0), row("naive", "a", 8.0)];
    // The relaxation of scenario a is 2.0 in every row; the oracle's search proved 3.5.
    for r in &mut rows[..2] {
        r.lower_bound = Some(2.0);
    }
    rows[3].lower_bound = Some(2.0);
    rows[1].lower_bound = Some(3.5);
    rows[1].oracle_optimal = Some(false);
    fill_ratios(&mut rows);
    let bounds: Vec<_> = rows.iter().map(|r| (r.lower_bound, r.oracle_optimal)).collect();
    assert_eq!(
        bounds,
        [(Some(3.5), Some(false)), (Some(3.5), Some(false)), (Some(2.5), None), (Some(3.5), Some(false))]
    );
    // Filling again changes nothing.
    let before = rows.clone();
    fill_ratios(&mut rows);
    assert_eq!(rows, before);
}

#[test]
fn csv_quotes_what_needs_quoting_and_has_one_column_per_header() {
    let mut failed = row("naive", "b", 0.0);
    failed.error = Some("the agent of robot 0, 2 failed, \"see\" its log".into());
    let text = to_csv(&[row("hpr", "a", 6.0), failed], &["comm_factor".into()]);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("n_nodes,n_robots,n_types,comm_factor,seed,algo,"), "{}", lines[0]);
    assert!(lines[1].contains("\"s, \"\"quoted\"\"\""), "{}", lines[1]);
    assert!(lines[1].starts_with("20,7,2,0.3,1,hpr,rhoca,in-process,"), "{}", lines[1]);
    assert!(lines[0].contains(",total_cost,total_cost_micro,success_rate,robots_at_goal,all_home,steps,makespan,sum_of_arrival_steps,end_reason,"), "{}", lines[0]);
    assert!(lines[1].contains(",6.000000,6000000,1.0000,7,1,4,4,20,all_home,"), "{}", lines[1]);
    // The error column: empty without failure, the reason (quoted as needed) with one.
    assert!(
        lines[0].ends_with(
            ",ratio_to_oracle,lower_bound,oracle_optimal,oracle_in_range,alone_cost,support_savings,shortest_path_cost,error"
        ),
        "{}",
        lines[0]
    );
    assert!(lines[1].ends_with(",,3.000000,,,7.500000,1.500000,9.000000,"), "{}", lines[1]);
    assert!(lines[2].ends_with(",\"the agent of robot 0, 2 failed, \"\"see\"\" its log\""), "{}", lines[2]);
}

#[test]
fn csv_column_names_are_unique_when_generator_numbers_are_swept() {
    let mut r = row("hpr", "a", 6.0);
    r.scenario = "plain".into();
    r.setting = vec![
        ("n_nodes".into(), Value::from(20)),
        ("n_robots".into(), Value::from(7)),
        ("n_types".into(), Value::from(2)),
    ];
    let keys: Vec<String> = ["n_nodes", "n_robots", "n_types"].map(String::from).to_vec();
    let text = to_csv(&[r], &keys);
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let mut unique = header.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), header.len(), "{header:?}");
    assert_eq!(&header[..4], ["n_nodes", "n_robots", "n_types", "seed"]);
    let fields: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    assert_eq!(fields.len(), header.len());
    assert_eq!(&fields[..3], ["20", "7", "2"]);
    // Swept or not, the same header.
    assert_eq!(text.lines().next(), to_csv(&[], &[]).lines().next());
}

/// docs/experiments.md.
fn experiments_doc() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/experiments.md")).unwrap()
}

/// The column order docs/experiments.md documents: the `text` block under its "Columns"
/// heading, names separated by commas.
fn documented_order() -> Vec<String> {
    let doc = experiments_doc();
    let section = doc.split_once("### Columns of `results.csv` and `results.jsonl`").expect("the section").1;
    let block = section.split_once("```text\n").unwrap().1.split_once("```").unwrap().0;
    block.split(',').map(|name| name.trim().to_string()).filter(|name| !name.is_empty()).collect()
}

/// A row whose setting gives every key a value (text for the names).
fn row_with_every_setting() -> Row {
    let mut r = row("hpr", "a", 6.0);
    r.setting = setting_keys()
        .map(|k| {
            let value = match k {
                "family" => Value::from("grid"),
                "loss_model" => Value::from("distance"),
                "finished_robots_support" => Value::from(true),
                _ => Value::from(3),
            };
            (k.to_string(), value)
        })
        .collect();
    r
}

#[test]
fn the_columns_come_in_one_documented_order_whatever_is_swept() {
    let every: Vec<String> = setting_keys().map(String::from).collect();
    let full: Vec<String> =
        to_csv(&[row_with_every_setting()], &every).lines().next().unwrap().split(',').map(String::from).collect();
    assert_eq!(full, documented_order(), "docs/experiments.md's order is the files' order");
    let header = |keys: &[&str]| -> Vec<String> {
        let keys: Vec<String> = keys.iter().map(|k| k.to_string()).collect();
        to_csv(&[], &keys).lines().next().unwrap().split(',').map(String::from).collect()
    };
    // The paper's sweep and the sparse preset's (n_types fixed) have one header; every
    // header is the documented order less the keys not swept, in whatever order they were
    // given, and has the scenario's numbers.
    assert_eq!(header(&["n_types", "sensing_factor", "comm_factor"]), header(&["sensing_factor", "comm_factor"]));
    assert_eq!(header(&["comm_factor", "n_types"]), header(&["n_types", "comm_factor"]));
    for keys in [
        &[][..],
        &["comm_factor"],
        &["n_types", "sensing_factor", "comm_factor"],
        &["radio_budget_bytes"],
        &["n_robots", "sensing_factor"],
        &["loss_model", "family", "n_nodes"],
    ] {
        let names = header(keys);
        let wanted: Vec<&String> = full
            .iter()
            .filter(|c| keys.contains(&c.as_str()) || ALWAYS_SETTINGS.contains(&c.as_str()) || !every.contains(c))
            .collect();
        assert_eq!(names.iter().collect::<Vec<_>>(), wanted, "{keys:?}");
    }
    assert_eq!(header(&[])[..4], ["n_nodes", "n_robots", "n_types", "seed"]);
}

/// A JSON object's keys and values in the order of the text (a `Value` sorts its keys).
fn entries_in_order(line: &str) -> Vec<(String, Value)> {
    struct Entries;
    impl<'de> serde::de::Visitor<'de> for Entries {
        type Value = Vec<(String, Value)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(entry) = map.next_entry::<String, Value>()? {
                out.push(entry);
            }
            Ok(out)
        }
    }
    serde::Deserializer::deserialize_map(&mut serde_json::Deserializer::from_str(line), Entries).unwrap()
}

#[test]
fn a_jsonl_line_has_the_csv_columns_each_once_in_the_csv_order() {
    let mut r = row("hpr", "a", 6.0);
    r.setting = vec![("n_types".into(), Value::from(2)), ("comm_factor".into(), Value::from(0.3))];
    r.all_home = false;
    let line = to_jsonl(std::slice::from_ref(&r));
    let entries = entries_in_order(line.trim());
    let keys: Vec<&str> = entries.iter().map(|(k, _)| k.as_str()).collect();
    let csv = to_csv(std::slice::from_ref(&r), &["n_types".into(), "comm_factor".into()]);
    assert_eq!(keys, csv.lines().next().unwrap().split(',').collect::<Vec<_>>(), "{line}");
    assert!(line.starts_with("{\"n_nodes\":20,\"n_robots\":7,\"n_types\":2,\"comm_factor\":0.3,\"seed\":1,"), "{line}");
    assert!(entries.iter().all(|(_, v)| !v.is_object() && !v.is_array()), "{line}");
    let value: Value = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(value["all_home"], 0);
    assert_eq!(value["makespan"], 4);
    assert_eq!(value["error"], Value::Null);
    // Read back: the swept keys but the scenario's numbers, which are fields of the row.
    let back: Row = serde_json::from_str(line.trim()).unwrap();
    assert_eq!(back, Row { setting: vec![("comm_factor".into(), Value::from(0.3))], ..r });
}

#[test]
fn the_documented_pandas_text_columns_are_the_columns_of_text() {
    let mut r = row_with_every_setting();
    r.error = Some("boom".into());
    r.ratio_to_oracle = Some(1.5);
    let text: Vec<String> =
        entries_in_order(to_jsonl(&[r]).trim()).into_iter().filter(|(_, v)| v.is_string()).map(|(k, _)| k).collect();
    let doc = experiments_doc();
    let list = doc.split_once("TEXT = [").expect("the pandas example's TEXT list").1.split_once(']').unwrap().0;
    let documented: Vec<String> = list.split(',').map(|s| s.trim().trim_matches('"').to_string()).collect();
    assert_eq!(documented, text);
}

#[test]
fn jsonl_round_trips_and_a_torn_last_line_is_skipped() {
    let dir = std::env::temp_dir().join(format!("hpr-results-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("results.jsonl");
    let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0)];
    rows[1].setting = vec![("sensing_factor".into(), Value::from(0.15)), ("comm_factor".into(), Value::from(0.3))];
    rows[1].error = Some("boom".into());
    let mut text = to_jsonl(&rows);
    text.push_str("{\"n_nodes\":20,\"n_ro");
    std::fs::write(&path, &text).unwrap();
    assert_eq!(read_jsonl(&path).unwrap(), ReadRows { rows: rows.clone(), outdated: 0 });
    std::fs::write(&path, format!("garbage\n{text}")).unwrap();
    let error = read_jsonl(&path).unwrap_err();
    assert!(error.contains("results.jsonl:1: not a result row"), "{error}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rows_of_an_older_version_are_counted_and_left_out_and_its_setting_object_or_list_is_still_read() {
    let dir = std::env::temp_dir().join(format!("hpr-results-old-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("all-runs.jsonl");
    let mut current = row("hpr", "a", 6.0);
    current.setting = vec![("n_types".into(), Value::from(2)), ("comm_factor".into(), Value::from(0.3))];
    // The previous format: the swept keys in a `setting` object (or, before, a list of
    // pairs), not as columns.
    let mut old: Value = serde_json::to_value(&current).unwrap();
    old.as_object_mut().unwrap().remove("comm_factor");
    // (Written as text: a `Value` would sort the object's keys.)
    let with_object =
        format!("{{\"setting\":{{\"n_types\":2,\"comm_factor\":0.3}},{}", &serde_json::to_string(&old).unwrap()[1..]);
    old["setting"] = serde_json::json!([["n_types", 2], ["comm_factor", 0.3]]);
    let with_list = serde_json::to_string(&old).unwrap();
    for key in ["makespan", "sum_of_arrival_steps", "all_home"] {
        old.as_object_mut().unwrap().remove(key);
    }
    let outdated = serde_json::to_string(&old).unwrap();
    // A row of the version before the references and the decomposition.
    let mut before_references: Value = serde_json::to_value(&current).unwrap();
    for key in ["lower_bound", "oracle_optimal", "alone_cost", "support_savings", "shortest_path_cost"] {
        before_references.as_object_mut().unwrap().remove(key);
    }
    let before_references = serde_json::to_string(&before_references).unwrap();
    std::fs::write(&path, format!("{outdated}\n{with_object}\n{before_references}\n{with_list}\n")).unwrap();
    let read = read_jsonl(&path).unwrap();
    assert_eq!(read.outdated, 2);
    assert_eq!(read.rows, vec![current.clone(), current.clone()]);
    // Written again in this version's format.
    assert_eq!(to_jsonl(&read.rows[..1]), to_jsonl(std::slice::from_ref(&current)));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn robot(reached: bool, arrival_step: Option<u32>, path: &[u32]) -> world::report::RobotReport {
    world::report::RobotReport { goal: 1, reached, path: path.to_vec(), arrival_step, ..Default::default() }
}

#[test]
fn makespan_and_flowtime_count_arrivals_and_the_run_s_steps_for_robots_out() {
    let scenario = scenarios::builtin_default();
    let mut summary = sim::run_scenario(&scenario, &sim::RunOptions::default(), |_| {}).unwrap().summary;
    summary.steps = 9;
    // Goal 1. Arrived at step 3 and stayed; passed through its goal at step 1, left, came
    // back at step 7; at its goal from step 2 but told it arrived at 9 (an oracle robot
    // waiting for the team's plan to end): 2 counts; no path recorded: its arrival_step.
    summary.robots = vec![
        robot(true, Some(3), &[0, 2, 3, 1, 1, 1, 1, 1, 1, 1]),
        robot(true, Some(7), &[0, 1, 2, 3, 4, 2, 3, 1, 1, 1]),
        robot(true, Some(9), &[0, 2, 1, 1, 1, 1, 1, 1, 1, 1]),
        robot(true, Some(5), &[]),
    ];
    assert_eq!(arrivals(&summary), Arrivals { all_home: true, makespan: 7, sum_of_arrival_steps: 17 });
    summary.robots[1] = robot(false, None, &[0, 1, 2, 3, 4, 2, 3, 2, 3, 2]);
    assert_eq!(arrivals(&summary), Arrivals { all_home: false, makespan: 9, sum_of_arrival_steps: 19 });
}

#[test]
fn percentages_are_never_rounded_up_to_all() {
    assert_eq!(percent(Some(1.0)), "100%");
    assert_eq!(percent(Some(269.0 / 270.0)), "99.6%");
    assert_eq!(percent(Some(0.99999)), ">99.9%");
    assert_eq!(percent(Some(0.0)), "0.0%");
    assert_eq!(percent(None), "-");
}

/// A run of `algo` on graph `seed` at `comm_factor` = `comm`, costing `cost`.
fn run(algo: &str, seed: u64, comm: f64, cost: f64) -> Row {
    let mut r = row(algo, "h", cost);
    r.seed = seed;
    r.setting = vec![("comm_factor".into(), Value::from(comm))];
    r
}

/// `summary.md` of `rows` of `algos`, a sweep of `comm_factor` over `comms`.
fn summary_of(rows: &[Row], algos: &[&str], comms: &[f64]) -> String {
    let algos: Vec<String> = algos.iter().map(|a| a.to_string()).collect();
    let sweep = vec![("comm_factor".to_string(), comms.iter().map(|&c| Value::from(c)).collect::<Vec<_>>())];
    let settings: Vec<Vec<(String, Value)>> =
        sweep[0].1.iter().map(|v| vec![("comm_factor".to_string(), v.clone())]).collect();
    let ctx = SummaryContext {
        name: "t",
        algos: &algos,
        sweep: &sweep,
        settings: &settings,
        planned: rows.len(),
        made: "in-process runs, 1 jobs",
        note: "",
        partial: "",
    };
    summary_markdown(rows, &ctx)
}

#[test]
fn pairs_are_matched_by_setting_and_seed_and_ties_are_counted() {
    let mut rows = vec![
        run("hpr", 1, 0.3, 5.0),
        run("naive", 1, 0.3, 6.0),
        run("hpr", 2, 0.3, 5.0),
        run("naive", 2, 0.3, 5.0),
        run("hpr", 1, 0.6, 4.0),
        run("naive", 1, 0.6, 3.5),
        run("naive", 3, 0.6, 3.5), // no hpr run: no pair
        run("hpr", 2, 0.6, 4.0),
        run("naive", 2, 0.6, 9.0), // failed: no pair
    ];
    rows[8].error = Some("boom".into());
    rows[5].all_home = false;
    let refs: Vec<&Row> = rows.iter().collect();
    let pairs = paired_differences(&refs, "naive", "hpr");
    assert_eq!(pairs.diffs, vec![(1, 1_000_000), (2, 0), (1, -500_000)]);
    assert_eq!(pairs.not_home, 1);
    let md = summary_of(&rows, &["naive", "hpr"], &[0.3, 0.6]);
    // Pooled per run against hpr: differences 1, 0, -0.5: mean 1/6, sd sqrt(7/12), t(0.975, 2)
    // = 4.302653, half-width 4.302653 * sqrt(7/36) = 1.897; one better, one equal, one worse.
    // Signed ranks of (1, -0.5): W+ = 2 of {0, 1, 2, 3}, two-sided p = 2 * 2/4 = 1.
    assert!(md.contains("### All settings pooled, per run (descriptive), against `hpr`"), "{md}");
    assert!(md.contains("| naive | 3 | +0.167 | [-1.731, +2.064] | 1 | 1 | 1 | 1.000 | 1 |"), "{md}");
    assert!(md.contains("| hpr | 3 | -0.167 | [-2.064, +1.731] | 1 | 1 | 1 | 1.000 | 1 |"), "{md}");
    // Per graph: graph 1 has 1 and -0.5 (mean 0.25), graph 2 has 0; the bootstrap interval of
    // two graphs runs from one's mean to the other's.
    assert!(md.contains("### All settings pooled, per graph, against `hpr`"), "{md}");
    assert!(md.contains("| naive | 2 (3) | +0.125 | [0.000, +0.250] | 0 | 1 | 1 | 1.000 | 1 |"), "{md}");
    // Per setting, per graph (one pair each), both directions in one table: at 0.3 differences
    // 1 and 0, at 0.6 one pair, no interval; q of p = 1 and 1 is 1.
    assert!(md.contains("| naive − hpr | 2 (2) | +0.500 | [0.000, +1.000] | 0 | 1 | 1 | 1.000 | 1.000 | 0 |"), "{md}");
    assert!(md.contains("| hpr − naive | 1 (1) | +0.500 | - | 0 | 0 | 1 | 1.000 | 1.000 | 1 |"), "{md}");
    assert!(!md.contains("<="), "{md}");
    // Without either reference there are no paired tables.
    assert!(!summary_of(&rows, &["eps", "oracle"], &[0.3, 0.6]).contains("Paired"));
}

#[test]
fn paired_tests_take_the_graph_as_the_unit() {
    // Two settings x 3 graphs: naive - hpr is 1 and 0.5 on graph 1 (mean 0.75), 0 and -1 on
    // graph 2 (-0.5), 2 and 1 on graph 3 (1.5): 3 units of 2 pairs, mean 7/12. Ranks of
    // |-0.5| < 0.75 < 1.5: W+ = 5, which 2 of the 8 sign patterns reach: p = 2 * 2/8.
    let costs = [(1, 1.0, 0.5), (2, 0.0, -1.0), (3, 2.0, 1.0)];
    let mut rows = Vec::new();
    for (seed, at_low, at_high) in costs {
        for (comm, diff) in [(0.3, at_low), (0.6, at_high)] {
            rows.push(run("hpr", seed, comm, 5.0));
            rows.push(run("naive", seed, comm, 5.0 + diff));
        }
    }
    let refs: Vec<&Row> = rows.iter().collect();
    let means = paired_differences(&refs, "naive", "hpr").graph_means();
    let expected = [(1_500_000, 2), (-1_000_000, 2), (3_000_000, 2)];
    assert_eq!(means, expected.map(|(sum, count)| crate::stats::ExactMean { sum, count }));
    let md = summary_of(&rows, &["naive", "hpr"], &[0.3, 0.6]);
    let line = md.lines().find(|l| l.starts_with("| naive | 3 (6) |")).unwrap_or_else(|| panic!("{md}"));
    assert!(line.starts_with("| naive | 3 (6) | +0.583 | ["), "{line}");
    assert!(line.ends_with("| 1 | 0 | 2 | 0.500 | 0 |"), "{line}");
    let ci: Vec<f64> =
        line.split(" | ").nth(3).unwrap().trim_matches(['[', ']']).split(", ").map(|x| x.parse().unwrap()).collect();
    assert!(ci[0] >= -0.5 && ci[0] < 0.583 && ci[1] > 0.583 && ci[1] <= 1.5, "{line}");
    // The descriptive per-run table still counts the 6 pairs.
    assert!(md.contains("| naive | 6 | +0.583 |"), "{md}");
}

#[test]
fn per_setting_tests_get_benjamini_hochberg_q_within_their_comparison() {
    // naive - hpr: 10 graphs all dearer at 0.1 (exact p = 2/1024), 5 at 0.3 (2/32), +1 and -1
    // at 0.6 (p = 1). q: 3 * 0.00195 / 1 = 0.006, 3 * 0.0625 / 2 = 0.094, 1.
    let mut rows = Vec::new();
    for (comm, diffs) in [(0.1, vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10]), (0.3, vec![1, 2, 3, 4, 5]), (0.6, vec![1, -1])] {
        for (seed, diff) in (1..).zip(diffs) {
            rows.push(run("hpr", seed, comm, 20.0));
            rows.push(run("naive", seed, comm, 20.0 + f64::from(diff)));
        }
    }
    let md = summary_of(&rows, &["naive", "hpr"], &[0.1, 0.3, 0.6]);
    assert!(md.contains("| paired per graph: algo − reference | graphs (pairs) |"), "{md}");
    assert!(md.contains("| naive − hpr | 10 (10) | +5.500 | ["), "{md}");
    assert!(md.contains("| 0 | 0 | 10 | 0.002 | 0.006 | 0 |"), "{md}");
    assert!(md.contains("| 0 | 0 | 5 | 0.062 | 0.094 | 0 |"), "{md}");
    assert!(md.contains("| naive − hpr | 2 (2) | 0.000 | [-1.000, +1.000] | 1 | 0 | 1 | 1.000 | 1.000 | 0 |"), "{md}");
    assert!(md.contains("### Per-setting tests after Benjamini-Hochberg"), "{md}");
    assert!(md.contains("| naive − hpr | 3 | 1 | 1 | 0 | 1 |"), "{md}");
    assert!(md.contains("| hpr − naive | 3 | 1 | 1 | 1 | 0 |"), "{md}");
    assert!(md.contains("counting a comparison and its reverse once, 1 of 3 per-setting tests have q < 0.05."), "{md}");
    // One setting: no family, no q.
    let one: Vec<Row> = rows.iter().filter(|r| r.setting[0].1 == 0.1).cloned().collect();
    let md = summary_of(&one, &["naive", "hpr"], &[0.1]);
    assert!(!md.contains("Benjamini-Hochberg\n") && !md.contains("| q |"), "{md}");
    assert!(md.contains("| naive | 10 (10) | +5.500 |"), "{md}");
}

#[test]
fn the_gap_to_the_oracle_closed_against_hpr_stay_and_hpr() {
    // Graph 1: oracle 4, hpr-stay 6, hpr 7, hpr-plus 5; graph 2: 5, 5, 6, 5.
    let mut rows = Vec::new();
    for (seed, costs) in [(1, [4.0, 6.0, 7.0, 5.0]), (2, [5.0, 5.0, 6.0, 5.0])] {
        for (algo, cost) in ["oracle", "hpr-stay", "hpr", "hpr-plus"].into_iter().zip(costs) {
            rows.push(run(algo, seed, 0.3, cost));
        }
    }
    let algos = ["hpr", "hpr-stay", "hpr-plus", "oracle"];
    let md = summary_of(&rows, &algos, &[0.3]);
    assert!(md.contains("## Gap to the oracle closed"), "{md}");
    // Against hpr-stay: gaps 2 and 0; graph 2 alone has no gap, so no interval. hpr closes
    // -1 and -1, hpr-plus 1 and 0.
    assert!(md.contains("| hpr | `hpr-stay` (the fair baseline) | 2 (2) | 1.000 | -100.0% | -100.0% | - |"), "{md}");
    assert!(md.contains("| hpr-plus | `hpr-stay` (the fair baseline) | 2 (2) | 1.000 | 50.0% | 50.0% | - |"), "{md}");
    // Against hpr: gaps 3 and 1. hpr-stay closes 1 and 1 (2/4; a graph alone 1/3 or 1/1),
    // hpr-plus 2 and 1 (3/4; 2/3 or 1/1).
    assert!(
        md.contains("| hpr-stay | `hpr` (the paper's) | 2 (2) | 2.000 | 50.0% | 50.0% | [33.3%, 100.0%] |"),
        "{md}"
    );
    assert!(
        md.contains("| hpr-plus | `hpr` (the paper's) | 2 (2) | 2.000 | 75.0% | 75.0% | [66.7%, 100.0%] |"),
        "{md}"
    );
    assert!(!md.contains("| oracle | `"), "{md}");
    assert!(!md.contains(", to the oracle in range |"), "no oracle_in_range, no such rows: {md}");
    // The oracle's plans in range cost 5 on both graphs: against hpr-stay, gaps 1 and 0, which
    // hpr-plus closes (1 and 0: 100%); against hpr, gaps 2 and 1, of which hpr-plus closes 2 and 1.
    let mut ranged = rows.clone();
    ranged.iter_mut().filter(|r| r.algo == "oracle").for_each(|r| r.oracle_in_range = Some(5.0));
    let md = summary_of(&ranged, &algos, &[0.3]);
    assert!(md.contains("| hpr-plus | `hpr-stay` (the fair baseline) | 2 (2) | 1.000 | 50.0% | 50.0% | - |"), "{md}");
    assert!(
        md.contains(
            "| hpr-plus | `hpr-stay` (the fair baseline), to the oracle in range | 2 (2) | 0.500 | 100.0% | 100.0% | - |"
        ),
        "{md}"
    );
    assert!(
        md.contains("| hpr-plus | `hpr` (the paper's), to the oracle in range | 2 (2) | 1.500 | 100.0% | 100.0% |"),
        "{md}"
    );
    // The oracle no cheaper than hpr: no gap to close; one graph: no interval.
    let mut even: Vec<Row> = rows.iter().filter(|r| r.seed == 2 && r.algo != "hpr-stay").cloned().collect();
    even.iter_mut().filter(|r| r.algo == "oracle").for_each(|r| r.total_cost_micro = 6_000_000);
    let md = summary_of(&even, &["hpr", "hpr-plus", "oracle"], &[0.3]);
    assert!(md.contains("| hpr-plus | `hpr` (the paper's) | 1 (1) | 0.000 | no gap | no gap | - |"), "{md}");
    // Without the oracle, or without hpr and hpr-stay, no section.
    assert!(!summary_of(&rows, &["hpr", "hpr-stay", "hpr-plus"], &[0.3]).contains("## Gap"));
    assert!(!summary_of(&rows, &["hpr-plus", "oracle"], &[0.3]).contains("## Gap"));
}

#[test]
fn the_summary_of_nothing_or_of_equal_runs_does_not_fail() {
    let md = summary_of(&[], &["naive", "hpr", "hpr-stay", "oracle"], &[0.3, 0.6]);
    assert!(md.contains("| naive | 0 | - | - |"), "{md}");
    assert!(md.contains("| naive − hpr | 0 | - | - | - | - | - | - | - | - |"), "{md}");
    assert!(md.contains("| naive | `hpr-stay` (the fair baseline) | 0 | - | - | - | - |"), "{md}");
    let same = [run("hpr", 1, 0.3, 5.0), run("naive", 1, 0.3, 5.0), run("hpr", 2, 0.3, 5.0), run("naive", 2, 0.3, 5.0)];
    let md = summary_of(&same, &["naive", "hpr"], &[0.3]);
    assert!(md.contains("| naive | 2 (2) | 0.000 | [0.000, 0.000] | 0 | 2 | 0 | - | 0 |"), "{md}");
}

#[test]
fn the_summary_has_a_row_per_algorithm_and_marks_partial_sweeps() {
    let mut rows = vec![row("hpr", "a", 6.0), row("oracle", "a", 4.0), row("hpr", "b", 5.0)];
    rows[1].oracle_optimal = Some(true);
    fill_ratios(&mut rows);
    let algos = vec!["hpr".to_string(), "oracle".to_string()];
    let sweep = vec![("comm_factor".to_string(), vec![Value::from(0.3)])];
    let settings = vec![vec![("comm_factor".to_string(), Value::from(0.3))]];
    let ctx = SummaryContext {
        name: "t",
        algos: &algos,
        sweep: &sweep,
        settings: &settings,
        planned: 4,
        made: "in-process runs, 2 jobs",
        note: "**Shard 1 of 3** (`--shard 1/3`): ...",
        partial: "run it again.",
    };
    let md = summary_markdown(&rows, &ctx);
    assert!(md.contains("| hpr | 2 | 5.500 ± 0.707 | 1.500 | 100% | 100% | 4.0 | 20.0 |"), "{md}");
    assert!(md.contains("| oracle | 1 | 4.000 ± 0.000 | 1.000 |"), "{md}");
    assert!(md.contains("failed; in-process runs, 2 jobs.\n\n**Shard 1 of 3** (`--shard 1/3`): ...\n"), "{md}");
    assert!(md.contains("\n**Partial:** run it again.\n"), "{md}");
    // Scenario a's best lower bound is hpr's 3.0 (the helper's half of the cost): 4.0 / 3.0.
    assert!(
        md.contains("proven optimal on 1 of its 1 runs") && md.contains("lower bound (`lower_bound`) is 1.333."),
        "{md}"
    );
    let whole = SummaryContext { planned: 3, note: "", ..ctx };
    let md = summary_markdown(&rows, &whole);
    assert!(!md.contains("**Partial:**") && !md.contains("Shard"), "{md}");
}
