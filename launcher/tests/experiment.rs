//! `hpr experiment` as a user types it: outputs, resuming, multi-process runs, bad input.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

mod common;
use common::{hpr, spawn_hpr, text};

fn scratch(name: &str) -> PathBuf {
    common::scratch("exp", name)
}

/// results.jsonl without the wall-clock fields, one value per row.
fn deterministic_rows(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|line| {
            let mut row: serde_json::Value = serde_json::from_str(line).unwrap();
            let object = row.as_object_mut().unwrap();
            object.remove("planning_ms");
            object.remove("wall_ms");
            object.remove("mode");
            row
        })
        .collect()
}

const SMALL: &str = r#"
name = "small"
algos = ["naive", "hpr", "oracle"]
graphs = 2
first_seed = 3
[scenario]
n_nodes = 10
n_robots = 3
[sweep]
n_types = [1, 2]
comm_factor = [0.2, 0.6]
"#;

#[test]
fn an_experiment_writes_every_output_and_a_second_invocation_reuses_it() {
    let dir = scratch("outputs");
    let config = dir.join("small.toml");
    std::fs::write(&config, SMALL).unwrap();
    let out = dir.join("out");
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--jobs", "2"]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("24 runs: 0 reused, 24 ran, 0 failed"), "{}", text(&output));
    for file in [
        "results.jsonl",
        "results.csv",
        "summary.md",
        "experiment.toml",
        "cost.svg",
        "cost.png",
        "runtime.svg",
        "runtime.png",
        "cost_vs_comm_factor.svg",
        "cost_vs_comm_factor.png",
        "cost_vs_n_types.svg",
        "runtime_vs_n_types.png",
    ] {
        let meta = std::fs::metadata(out.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(meta.len() > 0, "{file} is empty");
    }
    let rows = deterministic_rows(&out);
    assert_eq!(rows.len(), 24);
    // Plan order: setting by setting, seed by seed, algorithm by algorithm.
    let order: Vec<(String, u64, String)> = rows
        .iter()
        .map(|r| (r["setting"].to_string(), r["seed"].as_u64().unwrap(), r["algo"].as_str().unwrap().to_string()))
        .collect();
    assert_eq!(order[0].2, "naive");
    assert_eq!(order[1].2, "hpr");
    assert_eq!(order[2], (order[0].0.clone(), 3, "oracle".to_string()));
    assert_eq!(order[3].1, 4);
    for row in &rows {
        assert!(row["error"].is_null(), "{row}");
        assert_eq!(row["success_rate"], 1.0, "{row}");
        let ratio = row["ratio_to_oracle"].as_f64().expect("every run has its oracle");
        let cost = row["total_cost"].as_f64().unwrap();
        assert!(cost > 0.0);
        assert!(ratio >= 0.999_999, "a run beat the full-knowledge plan? {row}");
        if row["algo"] == "oracle" {
            assert_eq!(ratio, 1.0);
        }
        if row["algo"] == "naive" {
            assert_eq!(row["messages"], 0, "naive robots do not talk");
        }
        // The setting is an object of the swept keys; every other field is a plain value.
        let setting = row["setting"].as_object().expect("the setting is an object");
        assert_eq!(setting.keys().collect::<Vec<_>>(), ["comm_factor", "n_types"], "{row}");
        assert!(row.as_object().unwrap().iter().all(|(k, v)| k == "setting" || !(v.is_object() || v.is_array())));
        // Every robot home: a run ends when its last robot arrives, so the makespan is its
        // length (the oracle's robots may wait at their goals for the plan to end); the
        // flowtime is at least the makespan and at most robots x makespan.
        let (steps, makespan) = (row["steps"].as_u64().unwrap(), row["makespan"].as_u64().unwrap());
        assert_eq!(row["all_home"], 1, "{row}");
        if row["algo"] == "oracle" {
            assert!(makespan <= steps, "{row}");
        } else {
            assert_eq!(makespan, steps, "{row}");
        }
        let flowtime = row["sum_of_arrival_steps"].as_u64().unwrap();
        assert!(flowtime >= makespan && flowtime <= 3 * makespan, "{row}");
    }
    let first = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert!(first.starts_with("{\"setting\":{\"n_types\":1,\"comm_factor\":0.2},"), "in sweep order: {first}");
    // The CSV has the swept keys as columns, each column name once, and one line per run.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..4], ["n_types", "comm_factor", "seed", "algo"]);
    let mut unique = header.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), header.len(), "a column name repeats: {header:?}");
    for column in ["all_home", "makespan", "sum_of_arrival_steps", "total_cost_micro"] {
        assert!(header.contains(&column), "{column}: {header:?}");
    }
    assert_eq!(lines.count(), 24);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("24 of 24 planned runs (4 settings x 2 graphs x 3 algorithms)"), "{summary}");
    assert!(summary.contains("## By comm_factor") && summary.contains("### n_types = 2, comm_factor = 0.6"));
    // Paired against both references, pooled and per setting; ties shown, never folded in.
    assert!(summary.contains("### All settings pooled, against `hpr`"), "{summary}");
    assert!(summary.contains("### All settings pooled, against `naive`"), "{summary}");
    assert!(summary.contains("| naive − hpr | 2 |") && summary.contains("| oracle − naive | 2 |"), "{summary}");
    assert!(!summary.contains("<="), "{summary}");

    // Again: nothing to run, the same results.
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("24 runs: 24 reused, 0 ran"), "{}", text(&output));
    assert_eq!(deterministic_rows(&out), rows);

    // An interrupted sweep (rows missing, a torn last line) is finished without redoing the rest.
    let full = std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap();
    assert_eq!(full.lines().count(), 24);
    let kept: Vec<&str> = full.lines().take(10).collect();
    std::fs::write(out.join("all-runs.jsonl"), format!("{}\n{{\"setting\":{{\"n_ty", kept.join("\n"))).unwrap();
    std::fs::remove_file(out.join("results.jsonl")).unwrap();
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "-j", "1"]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("24 runs: 10 reused, 14 ran"), "{}", text(&output));
    assert_eq!(deterministic_rows(&out), rows, "a resumed sweep gives the same results");

    // Rows of an older hpr (no makespan, the setting as a list of pairs) are made again.
    let full = std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap();
    let aged: Vec<String> = full
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let mut row: serde_json::Value = serde_json::from_str(line).unwrap();
            if i < 5 {
                let object = row.as_object_mut().unwrap();
                object.remove("makespan");
                let pairs: Vec<serde_json::Value> =
                    object["setting"].as_object().unwrap().iter().map(|(k, v)| serde_json::json!([k, v])).collect();
                object.insert("setting".into(), serde_json::Value::Array(pairs));
            }
            row.to_string()
        })
        .collect();
    std::fs::write(out.join("all-runs.jsonl"), aged.join("\n") + "\n").unwrap();
    std::fs::remove_file(out.join("results.jsonl")).unwrap();
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "-j", "1"]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("5 rows in"), "{}", text(&output));
    assert!(text(&output).contains("24 runs: 19 reused, 5 ran"), "{}", text(&output));
    assert_eq!(deterministic_rows(&out), rows);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn quick_runs_the_paper_grid_on_fewer_graphs() {
    let dir = scratch("quick");
    let out = dir.join("out");
    let output = hpr(&["experiment", "--quick", "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let rows = deterministic_rows(&out);
    // 3 types x 3 sensing x 3 communication factors x 2 graphs x 6 algorithms.
    assert_eq!(rows.len(), 324);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for algo in ["naive", "no-c3", "eps", "hpr", "hpr-plus", "oracle"] {
        assert!(summary.contains(&format!("| {algo} | 54 |")), "{algo}: {summary}");
    }
    for chart in ["cost", "runtime", "cost_vs_comm_factor", "cost_vs_sensing_factor", "runtime_vs_n_types"] {
        let png = std::fs::read(out.join(format!("{chart}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{chart}.png");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn multi_process_runs_give_the_in_process_results_and_leave_nothing_behind() {
    let dir = scratch("processes");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "algos = [\"naive\", \"hpr\"]\ngraphs = 2\n[scenario]\nn_nodes = 10\nn_robots = 3\n[sweep]\ncomm_factor = [0.3, 0.6]\n",
    )
    .unwrap();
    let (a, b) = (dir.join("in-process"), dir.join("processes"));
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", a.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let child =
        spawn_hpr(&["experiment", config.to_str().unwrap(), "--out", b.to_str().unwrap(), "--processes", "-j", "2"]);
    let pid = child.id();
    let output = wait_with_watchdog(child, Duration::from_secs(120));
    assert!(output.status.success(), "{}", text(&output));
    assert_eq!(deterministic_rows(&a), deterministic_rows(&b));
    let modes: Vec<String> = std::fs::read_to_string(b.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["mode"].as_str().unwrap().to_string())
        .collect();
    assert!(modes.iter().all(|m| m == "multi-process"), "{modes:?}");
    // Every multi-process run keeps its folder, with the logs of every process.
    let run = b.join("runs/comm_factor-0.3/seed-1-hpr");
    for file in ["summary.json", "events.jsonl", "world.log", "agent-0.log", "agent-2.log", "scenario.toml"] {
        assert!(run.join(file).exists(), "{}/{file}", run.display());
    }
    // No shared memory of this launcher is left.
    let prefix = format!("hprrun_{pid:x}_");
    let mut left = Vec::new();
    for folder in ["/dev/shm", "/dev/shm/hpr_iceoryx2"] {
        if let Ok(entries) = std::fs::read_dir(folder) {
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if name.contains(&prefix) {
                    left.push(name);
                }
            }
        }
    }
    assert_eq!(left, Vec::<String>::new(), "shared memory left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn wait_with_watchdog(mut child: std::process::Child, limit: Duration) -> Output {
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("watchdog: the experiment did not finish in {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_bad_configuration_exits_with_2_and_names_the_place() {
    let dir = scratch("bad");
    let config = dir.join("bad.toml");
    std::fs::write(&config, "graphs = 2\n[sweep]\ncomm = [0.1]\n").unwrap();
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", dir.join("out").to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
    assert!(text(&output).contains("bad.toml:3: sweep.comm: not a scenario setting"), "{}", text(&output));
    assert!(!dir.join("out").exists(), "nothing is written for a bad configuration");
    let output = hpr(&["experiment", dir.join("missing.toml").to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2));
    assert!(text(&output).contains("missing.toml: cannot read"), "{}", text(&output));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_interrupted_multi_process_sweep_keeps_its_rows_and_resumes() {
    let dir = scratch("interrupt");
    let config = dir.join("sweep.toml");
    std::fs::write(
        &config,
        "algos = [\"naive\", \"hpr\", \"oracle\"]\ngraphs = 6\n[scenario]\nn_nodes = 10\nn_robots = 3\n[sweep]\ncomm_factor = [0.3, 0.6]\n",
    )
    .unwrap();
    let out = dir.join("out");
    let child =
        spawn_hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--processes", "-j", "1"]);
    let pid = child.id();
    // Wait for the first finished run, then interrupt.
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(out.join("all-runs.jsonl")).map_or(0, |t| t.lines().count()) < 1 {
        assert!(Instant::now() < deadline, "no run finished");
        std::thread::sleep(Duration::from_millis(5));
    }
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    let output = wait_with_watchdog(child, Duration::from_secs(60));
    let done = deterministic_rows(&out).len();
    eprintln!("interrupted after {done} of 36 runs");
    assert!(done < 36, "the sweep ended before the signal arrived");
    assert_eq!(output.status.code(), Some(3), "{}", text(&output));
    assert!(text(&output).contains("interrupted: run the same command again"), "{}", text(&output));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("**Partial:**"), "{summary}");
    // Nothing of the interrupted launcher is alive.
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) else { continue };
        let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
        let zombie = std::fs::read_to_string(entry.path().join("stat"))
            .map(|s| s.rsplit_once(')').is_some_and(|(_, r)| r.trim_start().starts_with('Z')))
            .unwrap_or(true);
        assert!(zombie || !cmdline.contains(out.to_str().unwrap()), "left running: {cmdline}");
    }
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains(&format!("36 runs: {done} reused, {} ran", 36 - done)), "{}", text(&output));
    let fresh = dir.join("fresh");
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", fresh.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    assert_eq!(deterministic_rows(&out), deterministic_rows(&fresh));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn runs_made_under_another_configuration_are_reused_with_this_one_s_settings_and_never_lost() {
    let dir = scratch("reuse");
    let out = dir.join("out");
    let fixed = dir.join("fixed.toml");
    std::fs::write(&fixed, "algos = [\"naive\", \"hpr\"]\ngraphs = 3\n[scenario]\nn_nodes = 10\nn_robots = 3\n")
        .unwrap();
    let swept = dir.join("swept.toml");
    std::fs::write(
        &swept,
        "algos = [\"naive\", \"hpr\"]\ngraphs = 3\n[scenario]\nn_nodes = 10\n[sweep]\nn_robots = [3, 4]\n",
    )
    .unwrap();
    let run = |config: &Path, extra: &[&str]| {
        let mut args = vec!["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        let output = hpr(&args);
        assert!(output.status.success(), "{}", text(&output));
        text(&output)
    };
    assert!(run(&fixed, &[]).contains("6 runs: 0 reused, 6 ran"));
    // The same runs are part of the sweep: reused, and listed under n_robots = 3.
    assert!(run(&swept, &[]).contains("12 runs: 6 reused, 6 ran"));
    let rows = deterministic_rows(&out);
    assert_eq!(rows.len(), 12);
    for row in &rows {
        let n_robots = row["n_robots"].as_u64().unwrap();
        assert_eq!(row["setting"], serde_json::json!({"n_robots": n_robots}), "{row}");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.lines().skip(1).all(|l| l.starts_with("3,") || l.starts_with("4,")), "{csv}");
    // A smaller plan in the same folder writes only its rows but loses none of the others.
    assert!(run(&swept, &["--quick"]).contains("8 runs: 8 reused, 0 ran"));
    assert_eq!(deterministic_rows(&out).len(), 8);
    assert_eq!(std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap().lines().count(), 12);
    assert!(run(&swept, &[]).contains("12 runs: 12 reused, 0 ran"));
    assert_eq!(deterministic_rows(&out), rows);
    std::fs::remove_dir_all(&dir).unwrap();
}
