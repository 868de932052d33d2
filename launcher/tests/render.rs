//! `hpr render` as a user types it, on folders written by `hpr run` (one process and many) and
//! by `hpr experiment --keep-runs`. The check in a real browser is `#[ignore]`d: it needs
//! Chromium (`apt-get install -y chromium`) and runs with `cargo test -p launcher --test render
//! -- --ignored`.

use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{hpr, text, HPR};

fn scratch(name: &str) -> PathBuf {
    common::scratch("render", name)
}

fn shipped(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios").join(name).display().to_string()
}

/// The JSON embedded in a replay page.
fn embedded(html: &str) -> serde_json::Value {
    let start = html.find("id=\"run-data\">").expect("the page embeds its run") + "id=\"run-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    serde_json::from_str(&html[start..end].replace("<\\/", "</")).unwrap()
}

#[test]
fn a_run_renders_as_a_page_and_a_step_as_svg_and_png() {
    let dir = scratch("page");
    let run = dir.join("run");
    let output = hpr(&["run", &shipped("support-pays.toml"), "--in-process", "--out", run.to_str().unwrap(), "-q"]);
    assert!(output.status.success(), "{}", text(&output));
    let output = hpr(&["render", run.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    let html = std::fs::read_to_string(run.join("replay.html")).unwrap();
    for fetch in ["src=\"http", "href=\"http", "url(http", "<script src", "<link ", "import(", "fetch("] {
        assert!(!html.contains(fetch), "the page must load nothing, found {fetch}");
    }
    let data = embedded(&html);
    assert!(data.is_object());
    // The same folder renders to the same bytes.
    let again = dir.join("again.html");
    assert!(hpr(&["render", run.to_str().unwrap(), "-o", again.to_str().unwrap()]).status.success());
    assert_eq!(std::fs::read(&again).unwrap(), html.as_bytes());

    let output = hpr(&["render", run.to_str().unwrap(), "--step", "1"]);
    assert!(output.status.success(), "{}", text(&output));
    let svg = std::fs::read_to_string(run.join("step-001.svg")).unwrap();
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{}", &svg[..80.min(svg.len())]);
    assert!(svg.contains("supports robot 0"), "step 1 of support-pays has the support");
    let png = std::fs::read(run.join("step-001.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let custom = dir.join("figures/fig.svg");
    assert!(hpr(&["render", run.to_str().unwrap(), "--step", "0", "-o", custom.to_str().unwrap()]).status.success());
    assert!(custom.exists() && dir.join("figures/fig.png").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn multi_process_and_experiment_folders_render_too() {
    let dir = scratch("kinds");
    let run = dir.join("processes");
    let output = hpr(&["run", &shipped("three-types.toml"), "--out", run.to_str().unwrap(), "-q"]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(hpr(&["render", run.to_str().unwrap()]).status.success());
    let config = dir.join("tiny.toml");
    std::fs::write(&config, "algos = [\"hpr\"]\ngraphs = 1\n[scenario]\nn_nodes = 10\nn_robots = 3\n").unwrap();
    let out = dir.join("experiment");
    let output = hpr(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap(), "--keep-runs"]);
    assert!(output.status.success(), "{}", text(&output));
    let kept = out.join("runs/all/seed-1-hpr");
    let output = hpr(&["render", kept.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    assert!(kept.join("replay.html").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_run_folders_exit_with_2_and_name_the_file() {
    let dir = scratch("bad");
    let output = hpr(&["render", dir.join("nothing").to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
    let run = dir.join("run");
    assert!(hpr(&["run", "--in-process", "--out", run.to_str().unwrap(), "-q"]).status.success());
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    let mut lines: Vec<&str> = events.lines().collect();
    lines[1] = "{\"step\": 1, \"positions\": [";
    std::fs::write(run.join("events.jsonl"), lines.join("\n")).unwrap();
    let output = hpr(&["render", run.to_str().unwrap()]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
    assert!(text(&output).contains("events.jsonl:2"), "{}", text(&output));
    std::fs::write(run.join("events.jsonl"), events).unwrap();
    let output = hpr(&["render", run.to_str().unwrap(), "--step", "999"]);
    assert_eq!(output.status.code(), Some(2), "{}", text(&output));
    assert!(text(&output).contains("step 999 does not exist"), "{}", text(&output));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The page in a real browser: its script runs, draws the step asked for in the URL and shows
/// the chosen robot's partial map, without a script error.
#[test]
#[ignore = "needs Chromium (apt-get install -y chromium)"]
fn the_page_works_in_headless_chromium() {
    let dir = scratch("chromium");
    let run = dir.join("run");
    assert!(hpr(&["run", &shipped("support-pays.toml"), "--in-process", "--out", run.to_str().unwrap(), "-q"])
        .status
        .success());
    assert!(hpr(&["render", run.to_str().unwrap()]).status.success());
    let page = run.join("replay.html");
    let (dom, log) = chromium(&dir, &format!("file://{}#step=1&robot=0", page.display()));
    assert!(!log.contains("Uncaught"), "script error: {log}");
    assert!(dom.contains("step 1 / 3"), "the script did not draw step 1: {dom}");
    assert!(dom.contains("robot 1 supports robot 0"), "step 1's support is not shown");
    assert!(dom.contains("partial map of robot 0"), "robot 0's map is not shown");
    // Playing without a chosen robot, and a malformed fragment, draw without a script error.
    for fragment in ["#play=1", "#robot=%E0&step=2"] {
        let (dom, log) = chromium(&dir, &format!("file://{}{fragment}", page.display()));
        assert!(!log.contains("Uncaught"), "{fragment}: script error: {log}");
        assert!(dom.contains(" / 3"), "{fragment}: the page did not draw: {dom}");
    }
    let output = Command::new("bash")
        .args([
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/screenshot-replay.sh").to_str().unwrap(),
            run.to_str().unwrap(),
            "--step",
            "1",
        ])
        .env("HPR", HPR)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let png = std::fs::read(run.join("replay-step-001.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The DOM after the page's script ran, and Chromium's log.
fn chromium(dir: &Path, url: &str) -> (String, String) {
    let profile = tempdir_in(dir);
    let output = Command::new(std::env::var("CHROMIUM").unwrap_or_else(|_| "chromium".into()))
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=2000",
            &format!("--user-data-dir={}", profile.display()),
            "--dump-dom",
            url,
        ])
        .output()
        .expect("chromium is installed");
    let _ = std::fs::remove_dir_all(&profile);
    (String::from_utf8_lossy(&output.stdout).into_owned(), String::from_utf8_lossy(&output.stderr).into_owned())
}

fn tempdir_in(dir: &Path) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let profile = dir.join(format!("profile-{n}"));
    std::fs::create_dir_all(&profile).unwrap();
    profile
}
