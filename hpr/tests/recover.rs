//! `hpr recover`: a run folder's summary rebuilt from `scenario.toml`, `run.json` and
//! `events.jsonl`, and the folders it refuses. (A run whose launcher was killed part-way is
//! recovered in `processes.rs`, which has the helpers for processes and shared memory.)

mod common;
use common::{hpr, summary, text, Scratch};
use std::path::Path;

/// A complete in-process run of the default scenario in `dir`, its summary as it wrote it.
fn complete_run(dir: &Path) -> serde_json::Value {
    let out = hpr(&["run", "--in-process", "-q", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    summary(dir)
}

#[test]
fn a_run_folder_records_how_the_run_was_made() {
    let scratch = Scratch::new("recover", "record");
    let run = scratch.path("run");
    let out = hpr(&["run", "--in-process", "-q", "--algo", "naive", "--seed", "5", "--out", run.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["algo"], "naive");
    assert_eq!(info["solver"], "rhoca");
    assert_eq!(info["seed"], 5);
    assert_eq!(info["mode"], "in-process");
    assert_eq!(summary(&run)["seed"], 5);
    // --force replaces a run whose folder holds run.json, and nothing is left over.
    let again = hpr(&["run", "--in-process", "-q", "--force", "--out", run.to_str().unwrap()]);
    assert!(again.status.success(), "{}", text(&again));
    let info = std::fs::read_to_string(run.join("run.json")).unwrap();
    assert!(info.contains("\"hpr\"") && info.contains("\"seed\": 0"), "{info}");
}

#[test]
fn a_summary_rebuilt_from_a_complete_run_has_its_paths_and_costs() {
    let scratch = Scratch::new("recover", "complete");
    let run = scratch.path("run");
    let original = complete_run(&run);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let out = hpr(&["recover", run.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out));
    let steps = original["steps"].as_u64().unwrap();
    assert!(text(&out).contains(&format!("from the {steps} steps in events.jsonl")), "{}", text(&out));
    let rebuilt = summary(&run);
    assert_eq!(rebuilt["end_reason"], "world_lost");
    let what = rebuilt["violations"][0]["what"].as_str().unwrap();
    assert!(what.contains("recovered") && what.contains(&format!("{steps} complete steps")), "{what}");
    // Everything the events know is the world's own, to the last bit.
    for key in
        ["scenario", "scenario_hash", "algo", "solver", "seed", "total_cost", "total_cost_micro", "steps", "messages"]
    {
        assert_eq!(rebuilt[key], original[key], "{key}");
    }
    for key in ["robots_at_goal", "n_robots", "success_rate", "step_limit", "supports", "maps_recorded"] {
        assert_eq!(rebuilt[key], original[key], "{key}");
    }
    let (before, after) = (original["robots"].as_array().unwrap(), rebuilt["robots"].as_array().unwrap());
    assert_eq!(before.len(), after.len());
    for (b, a) in before.iter().zip(after) {
        for key in [
            "id",
            "type",
            "start",
            "goal",
            "reached",
            "cost",
            "path",
            "arrival_step",
            "supports_given",
            "supports_received",
            "map_nodes",
            "map_sensed",
            "map_edges",
        ] {
            assert_eq!(a[key], b[key], "robot {}: {key}", b["id"]);
        }
    }
    let page = hpr(&["render", run.to_str().unwrap()]);
    assert!(page.status.success(), "{}", text(&page));
}

#[test]
fn render_of_a_folder_without_its_summary_points_at_recover() {
    let scratch = Scratch::new("recover", "render-hint");
    let run = scratch.path("run");
    complete_run(&run);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let out = hpr(&["render", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let said = text(&out);
    assert!(
        said.contains("summary.json: missing") && said.contains(&format!("hpr recover {}", run.display())),
        "{said}"
    );
}

#[test]
fn a_folder_that_has_its_summary_is_refused_unless_forced() {
    let scratch = Scratch::new("recover", "has-summary");
    let run = scratch.path("run");
    let original = complete_run(&run);
    let out = hpr(&["recover", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let said = text(&out);
    assert!(said.contains(&run.join("summary.json").display().to_string()) && said.contains("--force"), "{said}");
    assert_eq!(summary(&run), original, "a refused recover changed the summary");
    let forced = hpr(&["recover", "-q", "--force", run.to_str().unwrap()]);
    assert!(forced.status.success(), "{}", text(&forced));
    assert_eq!(summary(&run)["end_reason"], "world_lost");
}

#[test]
fn a_folder_without_run_json_needs_the_runs_flags() {
    let scratch = Scratch::new("recover", "no-record");
    let run = scratch.path("run");
    let original = complete_run(&run);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    std::fs::remove_file(run.join("run.json")).unwrap();
    let out = hpr(&["recover", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let said = text(&out);
    let path = run.join("run.json").display().to_string();
    assert!(said.contains(&path) && said.contains("older hpr") && said.contains("--algo"), "{said}");
    assert!(!run.join("summary.json").exists());
    // The flags fill in what the folder lacks (solver and seed as `hpr run`'s defaults).
    let filled = hpr(&["recover", "-q", "--algo", "hpr", run.to_str().unwrap()]);
    assert!(filled.status.success(), "{}", text(&filled));
    let rebuilt = summary(&run);
    for key in ["algo", "solver", "seed", "total_cost_micro"] {
        assert_eq!(rebuilt[key], original[key], "{key}");
    }
}

#[test]
fn flags_that_disagree_with_run_json_are_refused() {
    let scratch = Scratch::new("recover", "disagree");
    let run = scratch.path("run");
    complete_run(&run);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let out = hpr(&["recover", "--seed", "9", run.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let said = text(&out);
    assert!(said.contains("run.json") && said.contains("--seed 0, not 9"), "{said}");
    assert!(!run.join("summary.json").exists());
}

#[test]
fn malformed_files_and_a_missing_scenario_are_named() {
    let scratch = Scratch::new("recover", "malformed");
    let run = scratch.path("run");
    complete_run(&run);
    std::fs::remove_file(run.join("summary.json")).unwrap();
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    let run_arg = run.to_str().unwrap();

    // A last line cut short is what a killed run leaves: left out.
    let whole: Vec<&str> = events.lines().collect();
    let cut = format!("{}\n{}", whole[..whole.len() - 1].join("\n"), &whole[whole.len() - 1][..20]);
    std::fs::write(run.join("events.jsonl"), &cut).unwrap();
    let out = hpr(&["recover", run_arg]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("cut short"), "{}", text(&out));
    assert_eq!(summary(&run)["steps"], whole.len() - 1);
    let page = hpr(&["render", run_arg]);
    assert!(page.status.success(), "{}", text(&page));
    std::fs::remove_file(run.join("summary.json")).unwrap();

    // Any other line that is no step is named with its line.
    let broken = events.replacen("{\"step\":1,", "{\"step\":1,,", 1);
    std::fs::write(run.join("events.jsonl"), broken).unwrap();
    let out = hpr(&["recover", run_arg]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("events.jsonl:2:"), "{}", text(&out));
    assert!(!run.join("summary.json").exists());
    std::fs::write(run.join("events.jsonl"), &events).unwrap();

    std::fs::write(run.join("run.json"), "{\n  \"algo\": 3\n}\n").unwrap();
    let out = hpr(&["recover", run_arg]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("run.json") && text(&out).contains("line 2"), "{}", text(&out));

    std::fs::remove_file(run.join("scenario.toml")).unwrap();
    let out = hpr(&["recover", run_arg]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains(&run.join("scenario.toml").display().to_string()), "{}", text(&out));
    assert!(!run.join("summary.json").exists());
}
