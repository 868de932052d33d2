//! `hpr experiment` as a user types it: outputs, resuming, multi-process runs, bad input.
//!
//! (About 900 lines on purpose: one suite per command, as the other suites of the binary; its
//! tests share the small sweep configurations and row readers at the top.)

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
        .map(|r| {
            let setting = format!("{} {}", r["n_types"], r["comm_factor"]);
            (setting, r["seed"].as_u64().unwrap(), r["algo"].as_str().unwrap().to_string())
        })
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
        // Flat: every swept key is a field of its own, every field a plain value.
        assert!(row.get("setting").is_none(), "{row}");
        assert!(row.as_object().unwrap().values().all(|v| !(v.is_object() || v.is_array())), "{row}");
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
    assert!(
        first.starts_with("{\"n_nodes\":10,\"n_robots\":3,\"n_types\":1,\"comm_factor\":0.2,\"seed\":3,\"algo\":"),
        "the settings first: {first}"
    );
    // The CSV has the swept keys as columns, each column name once, and one line per run.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(&header[..6], ["n_nodes", "n_robots", "n_types", "comm_factor", "seed", "algo"]);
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
    // Paired against both references, pooled (per graph, and per run as a description) and per
    // setting (per graph, with q); ties shown, never folded in.
    for reference in ["hpr", "naive"] {
        for table in ["per graph", "per run (descriptive)"] {
            assert!(summary.contains(&format!("### All settings pooled, {table}, against `{reference}`")), "{summary}");
        }
    }
    assert!(summary.contains("| naive − hpr | 2 (2) |") && summary.contains("| oracle − naive | 2 (2) |"), "{summary}");
    assert!(summary.contains("### Per-setting tests after Benjamini-Hochberg"), "{summary}");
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

    // Rows of the previous format (the swept keys in a `setting` object, or a list of pairs)
    // are reused; those of an older hpr still (no makespan) are made again.
    let full = std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap();
    let aged: Vec<String> = full
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let mut row: serde_json::Value = serde_json::from_str(line).unwrap();
            if i >= 15 {
                return row.to_string();
            }
            let object = row.as_object_mut().unwrap();
            let comm_factor = object.remove("comm_factor").unwrap();
            let n_types = object["n_types"].clone();
            if i < 5 {
                object.remove("makespan");
            }
            let setting = if i < 10 {
                serde_json::json!([["n_types", n_types], ["comm_factor", comm_factor]])
            } else {
                serde_json::json!({"n_types": n_types, "comm_factor": comm_factor})
            };
            object.insert("setting".into(), setting);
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
    // 3 types x 3 sensing x 3 communication factors x 2 graphs x 7 algorithms.
    assert_eq!(rows.len(), 378);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for algo in ["naive", "no-c3", "eps", "hpr", "hpr-stay", "hpr-plus", "oracle"] {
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
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert!(csv.starts_with("n_nodes,n_robots,n_types,seed,"), "{csv}");
    assert!(csv.lines().skip(1).all(|l| l.starts_with("10,3,") || l.starts_with("10,4,")), "{csv}");
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("### n_robots = 3\n") && summary.contains("### n_robots = 4\n"), "{summary}");
    // A smaller plan in the same folder writes only its rows but loses none of the others.
    assert!(run(&swept, &["--quick"]).contains("8 runs: 8 reused, 0 ran"));
    assert_eq!(deterministic_rows(&out).len(), 8);
    assert_eq!(std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap().lines().count(), 12);
    assert!(run(&swept, &[]).contains("12 runs: 12 reused, 0 ran"));
    assert_eq!(deterministic_rows(&out), rows);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `line` with the number after `"field":` replaced by `*`.
fn mask_json_number(line: &str, field: &str) -> String {
    let tag = format!("\"{field}\":");
    let Some(start) = line.find(&tag).map(|i| i + tag.len()) else { return line.to_string() };
    let end = line[start..].find([',', '}']).map_or(line.len(), |i| start + i);
    format!("{}*{}", &line[..start], &line[end..])
}

/// A sweep folder's outputs with their wall-clock parts masked, by file name: the
/// `planning_ms` and `wall_ms` values of results.jsonl and results.csv, summary.md's planning
/// and wall ms columns and the end of its counts line (mode and jobs); the runtime charts,
/// `all-runs.jsonl` (finish order) and `sweep.json` (the folder's share) are left out, every
/// other file is taken byte for byte.
fn outputs_without_the_wall_clock(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut files = std::collections::BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with("runtime") || name == "all-runs.jsonl" || name == "sweep.json" || entry.path().is_dir() {
            continue;
        }
        let bytes = std::fs::read(entry.path()).unwrap();
        let masked = match name.as_str() {
            "results.jsonl" => String::from_utf8(bytes)
                .unwrap()
                .lines()
                .map(|line| mask_json_number(&mask_json_number(line, "planning_ms"), "wall_ms") + "\n")
                .collect::<String>()
                .into_bytes(),
            "results.csv" => {
                let text = String::from_utf8(bytes).unwrap();
                let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
                let timed: Vec<usize> = header
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c == "planning_ms" || **c == "wall_ms")
                    .map(|(i, _)| i)
                    .collect();
                assert_eq!(timed.len(), 2, "{header:?}");
                text.lines()
                    .enumerate()
                    .map(|(n, line)| {
                        let mut fields: Vec<&str> = line.split(',').collect();
                        assert_eq!(fields.len(), header.len(), "{line}");
                        if n > 0 {
                            for &i in &timed {
                                fields[i] = "*";
                            }
                        }
                        fields.join(",") + "\n"
                    })
                    .collect::<String>()
                    .into_bytes()
            }
            "summary.md" => {
                let mut masked = String::new();
                let mut in_timed_table = false;
                for line in String::from_utf8(bytes).unwrap().lines() {
                    if !line.starts_with('|') {
                        in_timed_table = false;
                    } else if line.contains("| planning ms (mean ± sd) | wall ms |") {
                        in_timed_table = true;
                    }
                    let line = if let Some((counts, _)) = line.split_once(" failed; ") {
                        format!("{counts} failed; *")
                    } else if in_timed_table {
                        let mut cells: Vec<&str> = line.split('|').collect();
                        let n = cells.len();
                        cells[n - 3] = " * ";
                        cells[n - 2] = " * ";
                        cells.join("|")
                    } else {
                        line.to_string()
                    };
                    masked.push_str(&line);
                    masked.push('\n');
                }
                masked.into_bytes()
            }
            _ => bytes,
        };
        files.insert(name, masked);
    }
    files
}

fn sweep(config: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec!["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let output = hpr(&args);
    assert!(output.status.success(), "{args:?}: {}", text(&output));
    text(&output)
}

fn merge(out: &Path, dirs: &[&Path]) -> Output {
    let mut args = vec!["experiment", "merge", out.to_str().unwrap()];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    hpr(&args)
}

#[test]
fn three_shards_merge_to_the_single_machine_sweep_byte_for_byte_but_the_wall_clock() {
    let dir = scratch("shards");
    let config = dir.join("small.toml");
    std::fs::write(&config, SMALL).unwrap();
    let whole = dir.join("whole");
    sweep(&config, &whole, &["-j", "2"]);
    let shards: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("shard-{i}"))).collect();
    let mut keys_of_shards = Vec::new();
    for (i, shard) in shards.iter().enumerate() {
        let said = sweep(&config, shard, &["--shard", &format!("{i}/3"), "-j", "1"]);
        assert!(
            said.contains(&format!(
                "experiment small: shard {i} of 3, 8 of the plan's 24 runs, 0 done before, 8 to run"
            )),
            "{said}"
        );
        assert!(said.contains("8 runs: 0 reused, 8 ran, 0 failed"), "{said}");
        let summary = std::fs::read_to_string(shard.join("summary.md")).unwrap();
        assert!(summary.contains("8 of 8 planned runs"), "{summary}");
        assert!(
            summary.contains(&format!("**Shard {i} of 3** (`--shard {i}/3`): 8 of the sweep's 24 runs")),
            "{summary}"
        );
        assert!(!summary.contains("**Partial:**"), "{summary}");
        let record: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(shard.join("sweep.json")).unwrap()).unwrap();
        assert_eq!(record, serde_json::json!({"quick": false, "shard": i, "shards": 3, "runs": 8, "planned": 24}));
        // Every shard makes every algorithm (8 runs of 3 algorithms: 3, 3 and 2).
        let rows = deterministic_rows(shard);
        for algo in ["naive", "hpr", "oracle"] {
            let count = rows.iter().filter(|r| r["algo"] == algo).count();
            assert!((2..=3).contains(&count), "shard {i}: {count} {algo} runs");
        }
        keys_of_shards.extend(rows.iter().map(|r| (r["scenario_hash"].to_string(), r["algo"].to_string())));
    }
    // The shards are a partition of the plan.
    let mut whole_keys: Vec<(String, String)> =
        deterministic_rows(&whole).iter().map(|r| (r["scenario_hash"].to_string(), r["algo"].to_string())).collect();
    whole_keys.sort();
    keys_of_shards.sort();
    assert_eq!(keys_of_shards, whole_keys);

    // Merged in any order of the folders: the single-machine outputs.
    let merged = dir.join("merged");
    let output = merge(&merged, &[&shards[2], &shards[0], &shards[1]]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(
        text(&output).contains("merged 24 of 24 runs of experiment small (3 shards), 0 failed"),
        "{}",
        text(&output)
    );
    let expected = outputs_without_the_wall_clock(&whole);
    let names: Vec<&String> = expected.keys().collect();
    assert_eq!(names.len(), 10, "{names:?}");
    for name in ["results.jsonl", "results.csv", "summary.md", "experiment.toml", "cost.svg", "cost_vs_n_types.png"] {
        assert!(expected.contains_key(name), "{name}: {names:?}");
    }
    let got = outputs_without_the_wall_clock(&merged);
    assert_eq!(got.keys().collect::<Vec<_>>(), names);
    for (name, bytes) in &expected {
        assert!(
            &got[name] == bytes,
            "{name} differs:\n{}\n---\n{}",
            String::from_utf8_lossy(bytes),
            String::from_utf8_lossy(&got[name])
        );
    }
    let files = |dir: &Path| {
        let mut names: Vec<String> =
            std::fs::read_dir(dir).unwrap().flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        names.sort();
        names
    };
    assert_eq!(files(&merged), files(&whole), "the same files, runtime charts too");
    let summary = std::fs::read_to_string(merged.join("summary.md")).unwrap();
    assert!(summary.contains("0 failed; in-process runs, merged from 3 folders.\n"), "{summary}");
    // all-runs.jsonl holds the same runs, in plan order.
    let masked_lines = |dir: &Path| {
        let text = std::fs::read_to_string(dir.join("all-runs.jsonl")).unwrap();
        let mut lines: Vec<String> =
            text.lines().map(|l| mask_json_number(&mask_json_number(l, "planning_ms"), "wall_ms")).collect();
        lines.sort();
        lines
    };
    assert_eq!(masked_lines(&merged), masked_lines(&whole));

    // Merging again into the same folder changes nothing, the runtime charts included.
    let before: Vec<(String, Vec<u8>)> =
        files(&merged).into_iter().map(|n| (n.clone(), std::fs::read(merged.join(&n)).unwrap())).collect();
    let output = merge(&merged, &[&shards[2], &shards[0], &shards[1]]);
    assert!(output.status.success(), "{}", text(&output));
    for (name, bytes) in &before {
        assert!(&std::fs::read(merged.join(name)).unwrap() == bytes, "{name} changed on a second merge");
    }
    // The merged folder is a sweep folder: resuming it makes nothing.
    let said = sweep(&config, &merged, &[]);
    assert!(said.contains("24 runs: 24 reused, 0 ran"), "{said}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_merge_refuses_folders_of_different_sweeps_and_names_them() {
    let dir = scratch("merge-refuses");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    let other = dir.join("other.toml");
    std::fs::write(&other, TINY.replace("graphs = 2", "graphs = 3")).unwrap();
    let (a, b, quick, changed, four) =
        (dir.join("a"), dir.join("b"), dir.join("quick"), dir.join("changed"), dir.join("four"));
    sweep(&config, &a, &["--shard", "0/2"]);
    sweep(&config, &b, &["--shard", "1/2"]);
    sweep(&config, &quick, &["--shard", "1/2", "--quick"]);
    sweep(&other, &changed, &["--shard", "1/2"]);
    sweep(&config, &four, &["--shard", "1/4"]);
    let out = dir.join("out");
    let refused = |dirs: &[&Path], expected: &[String]| {
        let output = merge(&out, dirs);
        assert_eq!(output.status.code(), Some(2), "{}", text(&output));
        for part in expected {
            assert!(text(&output).contains(part), "{part}: {}", text(&output));
        }
        assert!(!out.exists(), "nothing is written for folders of different sweeps");
    };
    let (a_, b_) = (a.display().to_string(), b.display().to_string());
    let head = "the folders are not shards of one sweep (one experiment.toml, --quick or not, one shard count): ";
    refused(
        &[&a, &b, &quick],
        &[
            format!("{head}{a_}, {b_}: the experiment.toml of {a_}, not --quick, 2 shards; "),
            format!("{}: the experiment.toml of {a_}, --quick, 2 shards", quick.display()),
        ],
    );
    refused(
        &[&a, &changed],
        &[format!("{}: an experiment.toml unlike {a_}'s, not --quick, 2 shards", changed.display())],
    );
    refused(&[&a, &four], &[format!("{}: the experiment.toml of {a_}, not --quick, 4 shards", four.display())]);
    // A folder that is not a sweep's.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    refused(&[&a, &empty], &[format!("{}: cannot read", empty.join("experiment.toml").display())]);
    std::fs::remove_file(b.join("sweep.json")).unwrap();
    refused(
        &[&a, &b],
        &[
            format!("{}: cannot read", b.join("sweep.json").display()),
            "run the same `hpr experiment` command once more".into(),
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two algorithms on 2 graphs x 2 settings: 8 runs.
const TINY: &str = "name = \"tiny\"\nalgos = [\"naive\", \"hpr\"]\ngraphs = 2\n[scenario]\nn_nodes = 10\nn_robots = 3\n[sweep]\ncomm_factor = [0.3, 0.6]\n";

#[test]
fn a_missing_shard_is_named_with_its_index_and_the_rest_is_written() {
    let dir = scratch("merge-missing");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    let shards: Vec<PathBuf> = (0..4).map(|i| dir.join(format!("s{i}"))).collect();
    for i in [0, 1, 3] {
        sweep(&config, &shards[i], &["--shard", &format!("{i}/4")]);
    }
    // Shard 1 stopped after one of its two runs.
    let log = std::fs::read_to_string(shards[1].join("all-runs.jsonl")).unwrap();
    std::fs::write(shards[1].join("all-runs.jsonl"), log.lines().next().unwrap().to_string() + "\n").unwrap();
    std::fs::remove_file(shards[1].join("results.jsonl")).unwrap();
    let out = dir.join("out");
    let output = merge(&out, &[&shards[0], &shards[1], &shards[3]]);
    assert_eq!(output.status.code(), Some(3), "{}", text(&output));
    let said = text(&output);
    assert!(said.contains("merged 5 of 8 runs of experiment tiny (4 shards)"), "{said}");
    assert!(said.contains("3 of the plan's 8 runs are in none of the folders:"), "{said}");
    let config_copy = out.join("experiment.toml").display().to_string();
    let s1 = shards[1].display().to_string();
    assert!(said.contains("  shard 1 of 4: 1 of its 2 runs, e.g. comm_factor="), "{said}");
    assert!(
        said.contains(&format!("; {s1} stopped early: hpr experiment {config_copy} --shard 1/4 --out {s1}\n")),
        "{said}"
    );
    assert!(said.contains("  shard 2 of 4: 2 of its 2 runs, e.g. comm_factor="), "{said}");
    assert!(
        said.contains(&format!("; no folder made shard 2: hpr experiment {config_copy} --shard 2/4 --out DIR\n")),
        "{said}"
    );
    assert!(!said.contains("shard 0 of 4:") && !said.contains("shard 3 of 4:"), "{said}");
    // What there is is written, marked partial with the shards to make.
    assert_eq!(deterministic_rows(&out).len(), 5);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("5 of 8 planned runs"), "{summary}");
    assert!(
        summary.contains("**Partial:** 3 of the plan's runs are in none of the merged folders: shard 1 of 4 (1 run), shard 2 of 4 (2 runs);"),
        "{summary}"
    );
    // Make what is missing as the message says, merge again: the whole sweep.
    let command = |shard: &str, folder: &Path| sweep(Path::new(&config_copy), folder, &["--shard", shard]);
    assert!(command("1/4", &shards[1]).contains("2 runs: 1 reused, 1 ran"));
    command("2/4", &shards[2]);
    let output = merge(&out, &[&shards[0], &shards[1], &shards[2], &shards[3]]);
    assert!(output.status.success(), "{}", text(&output));
    let whole = dir.join("whole");
    sweep(&config, &whole, &[]);
    assert_eq!(outputs_without_the_wall_clock(&out), outputs_without_the_wall_clock(&whole));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_shard_resumes_like_any_sweep_and_bad_shards_are_refused() {
    let dir = scratch("shard-resume");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    let out = dir.join("s1");
    assert!(sweep(&config, &out, &["--shard", "1/2"]).contains("4 runs: 0 reused, 4 ran"));
    let rows = deterministic_rows(&out);
    assert_eq!(rows.len(), 4);
    assert!(sweep(&config, &out, &["--shard", "1/2"]).contains("4 runs: 4 reused, 0 ran"));
    // Interrupted (one row and a torn line left): the rest is made, with the same results.
    let log = std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap();
    std::fs::write(out.join("all-runs.jsonl"), log.lines().next().unwrap().to_string() + "\n{\"setting\":{\"co")
        .unwrap();
    std::fs::remove_file(out.join("results.jsonl")).unwrap();
    assert!(sweep(&config, &out, &["--shard", "1/2"]).contains("4 runs: 1 reused, 3 ran"));
    assert_eq!(deterministic_rows(&out), rows);
    // The other shard in the same folder: its runs are added, none of shard 1's is lost.
    assert!(sweep(&config, &out, &["--shard", "0/2"]).contains("4 runs: 0 reused, 4 ran"));
    assert_eq!(std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap().lines().count(), 8);
    // Without --shard, the folder holds the whole sweep.
    assert!(sweep(&config, &out, &[]).contains("8 runs: 8 reused, 0 ran"));
    for (shard, expected) in [
        ("2/2", "invalid value '2/2' for '--shard <I/N>': I must be below N: shards are numbered 0 to 1"),
        ("0/0", "invalid value '0/0' for '--shard <I/N>': N must be at least 1"),
        ("1", "invalid value '1' for '--shard <I/N>': not I/N"),
        ("one/2", "invalid value 'one/2' for '--shard <I/N>': I is not a whole number"),
    ] {
        let output = hpr(&[
            "experiment",
            config.to_str().unwrap(),
            "--shard",
            shard,
            "--out",
            dir.join("bad").to_str().unwrap(),
        ]);
        assert_eq!(output.status.code(), Some(2), "{shard}: {}", text(&output));
        assert!(text(&output).contains(expected), "{shard}: {}", text(&output));
    }
    assert!(!dir.join("bad").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_row_without_failure_beats_a_failed_one_and_rows_that_disagree_are_reported() {
    let dir = scratch("merge-duplicates");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).unwrap();
    let (s0, s1, edited) = (dir.join("s0"), dir.join("s1"), dir.join("s1-edited"));
    sweep(&config, &s0, &["--shard", "0/2"]);
    sweep(&config, &s1, &["--shard", "1/2"]);
    // A copy of shard 1 whose first run failed and whose second cost something else.
    std::fs::create_dir_all(&edited).unwrap();
    for file in ["experiment.toml", "sweep.json"] {
        std::fs::copy(s1.join(file), edited.join(file)).unwrap();
    }
    let lines: Vec<String> = std::fs::read_to_string(s1.join("all-runs.jsonl"))
        .unwrap()
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let mut row: serde_json::Value = serde_json::from_str(line).unwrap();
            match i {
                0 => row["error"] = "the agent of robot 0 failed".into(),
                1 => row["total_cost"] = 99.5.into(),
                _ => {}
            }
            serde_json::to_string(&row).unwrap()
        })
        .collect();
    std::fs::write(edited.join("all-runs.jsonl"), lines.join("\n") + "\n").unwrap();
    let first: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    let out = dir.join("out");
    let row_of = |out: &Path, algo: &serde_json::Value, hash: &serde_json::Value| {
        deterministic_rows(out).into_iter().find(|r| &r["algo"] == algo && &r["scenario_hash"] == hash).unwrap()
    };
    let second: serde_json::Value = serde_json::from_str(&lines[1]).unwrap();
    // OUT held a sweep of other graphs: its rows are kept beside the merged ones.
    let elsewhere = dir.join("elsewhere.toml");
    std::fs::write(&elsewhere, TINY.replace("graphs = 2", "graphs = 1\nfirst_seed = 9")).unwrap();
    sweep(&elsewhere, &out, &[]);

    // The edited folder first: its failed run is taken from s1, its other cost is kept.
    let output = merge(&out, &[&s0, &edited, &s1]);
    assert!(output.status.success(), "{}", text(&output));
    let said = text(&output);
    assert!(said.contains("merged 8 of 8 runs of experiment tiny (2 shards), 0 failed"), "{said}");
    assert!(said.contains("1 run has rows that differ in more than the wall-clock columns"), "{said}");
    assert!(said.contains("total cost 99.5 and "), "{said}");
    assert!(row_of(&out, &first["algo"], &first["scenario_hash"])["error"].is_null());
    assert_eq!(row_of(&out, &second["algo"], &second["scenario_hash"])["total_cost"], 99.5);
    assert_eq!(std::fs::read_to_string(out.join("all-runs.jsonl")).unwrap().lines().count(), 8 + 4);
    assert!(sweep(&elsewhere, &out, &[]).contains("4 runs: 4 reused, 0 ran"));

    // The edited folder last: the merge is the sweep's.
    let out = dir.join("out-2");
    let output = merge(&out, &[&s0, &s1, &edited]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("1 run has rows that differ"), "{}", text(&output));
    let whole = dir.join("whole");
    sweep(&config, &whole, &[]);
    assert_eq!(outputs_without_the_wall_clock(&out), outputs_without_the_wall_clock(&whole));

    // Only a failed row: the run is there, failed, as a sweep lists it (not missing).
    let out = dir.join("out-3");
    let output = merge(&out, &[&s0, &edited]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(text(&output).contains("merged 8 of 8 runs of experiment tiny (2 shards), 1 failed"), "{}", text(&output));
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## Failed runs") && summary.contains("the agent of robot 0 failed"), "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every column `results.csv` can have, in the order docs/experiments.md gives.
fn documented_columns() -> Vec<String> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/experiments.md")).unwrap();
    let section = doc.split_once("### Columns of `results.csv` and `results.jsonl`").expect("the section").1;
    let block = section.split_once("```text\n").unwrap().1.split_once("```").unwrap().0;
    block.split(',').map(|name| name.trim().to_string()).filter(|name| !name.is_empty()).collect()
}

/// A flat JSON object's keys and values in the order of the text (a `Value` sorts its keys).
fn entries_in_order(line: &str) -> Vec<(String, serde_json::Value)> {
    struct Entries;
    impl<'de> serde::de::Visitor<'de> for Entries {
        type Value = Vec<(String, serde_json::Value)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("an object")
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::new();
            while let Some(entry) = map.next_entry::<String, serde_json::Value>()? {
                out.push(entry);
            }
            Ok(out)
        }
    }
    serde::Deserializer::deserialize_map(&mut serde_json::Deserializer::from_str(line), Entries).unwrap()
}

/// The fields of a CSV line (quoted fields unquoted).
fn csv_fields(line: &str) -> Vec<String> {
    let (mut fields, mut field, mut quoted, mut chars) = (Vec::new(), String::new(), false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    fields.push(field);
    fields
}

#[test]
fn sweeps_of_different_keys_write_one_column_order_and_jsonl_lines_have_the_csv_columns() {
    let dir = scratch("columns");
    let configs = [
        // The paper's shape, the sparse preset's (n_types fixed), and others: the number of
        // robots and the radio budget swept, and a program that fails every robot.
        "algos = [\"naive\", \"hpr\"]\ngraphs = 1\n[scenario]\nn_nodes = 10\nn_robots = 3\n\
         [sweep]\ncomm_factor = [0.3, 0.6]\nn_types = [1, 2]\n",
        "algos = [\"naive\", \"hpr\"]\ngraphs = 1\n[scenario]\nn_nodes = 10\nn_robots = 3\nn_types = 2\n\
         [sweep]\nsensing_factor = [0.1]\ncomm_factor = [0.3, 0.6]\n",
        "algos = [\"naive\", { name = \"broken\", agent_cmd = \"false\", like = \"naive\" }]\ngraphs = 1\n\
         [scenario]\nn_nodes = 10\n[sweep]\nradio_budget_bytes = [0, 100]\nn_robots = [2, 3]\n",
    ];
    let order = documented_columns();
    let mut headers = Vec::new();
    for (i, config_text) in configs.iter().enumerate() {
        let config = dir.join(format!("{i}.toml"));
        std::fs::write(&config, config_text).unwrap();
        let out = dir.join(format!("out-{i}"));
        let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert!(output.status.success(), "{}", text(&output));
        let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
        let header: Vec<String> = csv.lines().next().unwrap().split(',').map(String::from).collect();
        // The documented order, less the keys not swept; the scenario's numbers always.
        let positions: Vec<usize> = header
            .iter()
            .map(|c| order.iter().position(|o| o == c).unwrap_or_else(|| panic!("{c} is not documented")))
            .collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "{header:?}");
        assert_eq!(header[..3], ["n_nodes", "n_robots", "n_types"]);
        assert_eq!(header[header.len() - 23..], order[order.len() - 23..], "every column from seed on");
        // Each line of results.jsonl: the CSV's columns in the CSV's order, with its values.
        let jsonl = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
        assert_eq!(jsonl.lines().count(), csv.lines().count() - 1);
        for (line, csv_line) in jsonl.lines().zip(csv.lines().skip(1)) {
            let entries = entries_in_order(line);
            assert_eq!(entries.iter().map(|(k, _)| k).collect::<Vec<_>>(), header.iter().collect::<Vec<_>>(), "{line}");
            let fields = csv_fields(csv_line);
            assert_eq!(fields.len(), header.len(), "{csv_line}");
            for ((key, value), field) in entries.iter().zip(&fields) {
                match value {
                    serde_json::Value::String(s) => assert_eq!(s, field, "{key}"),
                    serde_json::Value::Null => assert_eq!(field, "", "{key}"),
                    serde_json::Value::Number(n) if n.is_u64() || n.is_i64() => assert_eq!(&n.to_string(), field),
                    number => {
                        let parsed: f64 = field.parse().unwrap();
                        assert!((number.as_f64().unwrap() - parsed).abs() < 1e-3, "{key}: {number} {field}");
                    }
                }
            }
            // The error column: empty for a run that did not fail, the reason for one that did.
            let error = &fields[header.len() - 1];
            if line.contains("\"algo\":\"broken\"") {
                assert!(error.starts_with("the agent of robot 0, 1"), "{csv_line}");
            } else {
                assert_eq!(error, "", "{csv_line}");
            }
        }
        headers.push(header);
    }
    assert_eq!(headers[0][3..5], ["comm_factor", "seed"]);
    assert_eq!(headers[1][3..6], ["sensing_factor", "comm_factor", "seed"]);
    assert_eq!(headers[2][3..5], ["radio_budget_bytes", "seed"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
