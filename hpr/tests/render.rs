//! `hpr render` as a user types it, on folders written by `hpr run` (one process and many) and
//! by `hpr experiment --keep-runs`, and the pages in headless Chromium (`browser/`, driven over
//! the DevTools pipe): the existing checks, pan and zoom with real input events, a large run
//! on a canvas, a sidecar. Without Chromium the browser checks print `SKIPPED ...: headless
//! Chromium is needed and ...` and pass; `.ci/run` installs it (`apt-get install -y chromium`),
//! and `HPR_CHROMIUM=/nonexistent` shows the skip path.

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

mod browser;
mod common;
use browser::Chromium;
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
    assert_loads_at_most_its_sidecar(&run.join("replay.html"));
    assert!(!html.contains("<script src"), "a small run's page is self-contained");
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

/// A page loads nothing from the network, and no file but its own sidecar (`NAME.data.js`
/// next to it, which must exist).
fn assert_loads_at_most_its_sidecar(page: &Path) {
    let html = std::fs::read_to_string(page).unwrap();
    for fetch in ["src=\"http", "href=\"http", "url(http", "<link ", "import(", "fetch(", "XMLHttpRequest"] {
        assert!(!html.contains(fetch), "the page must load nothing, found {fetch}");
    }
    let sidecar = page.with_extension("data.js");
    let name = sidecar.file_name().unwrap().to_str().unwrap();
    for (i, _) in html.match_indices("<script src=\"") {
        let rest = &html[i + "<script src=\"".len()..];
        let src = &rest[..rest.find('"').unwrap()];
        assert_eq!(src, name, "the only script a page may load is its own sidecar");
        assert!(sidecar.is_file(), "{} is missing", sidecar.display());
    }
}

/// A run of `hpr run` and its page, under `dir`.
fn rendered_run(dir: &Path, run_args: &[&str]) -> PathBuf {
    let run = dir.join("run");
    let mut args = vec!["run"];
    args.extend_from_slice(run_args);
    args.extend_from_slice(&["--in-process", "--out", run.to_str().unwrap(), "-q"]);
    let output = hpr(&args);
    assert!(output.status.success(), "{}", text(&output));
    let output = hpr(&["render", run.to_str().unwrap()]);
    assert!(output.status.success(), "{}", text(&output));
    run
}

/// A scratch folder removed when the test ends, passed or failed (the browser's own folder is
/// inside: `Chromium` is dropped first, since it is declared after).
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn url(page: &Path, fragment: &str) -> String {
    format!("file://{}{fragment}", page.display())
}

/// Opens `url`, waits until the page has drawn (its step counter holds `/ T`) and returns the
/// text of the page and the script errors it raised.
fn open_page(chromium: &mut Chromium, url: &str) -> (String, Vec<String>) {
    chromium.navigate("about:blank");
    chromium.navigate(url);
    let body = chromium.eval("document.body.innerText");
    let mut errors = chromium.page_errors();
    let probe = chromium.eval("window.__hprProbe ? window.__hprProbe.errors : []");
    errors.extend(probe.as_array().into_iter().flatten().map(|e| e.to_string()));
    (body.as_str().unwrap_or("").to_string(), errors)
}

fn view(chromium: &mut Chromium) -> Value {
    chromium.eval("window.hprReplay.view()")
}

fn number(value: &Value, key: &str) -> f64 {
    value[key].as_f64().unwrap_or_else(|| panic!("{key} in {value}"))
}

/// The centre of the graph's view, in window coordinates.
fn view_centre(chromium: &mut Chromium) -> (f64, f64) {
    let rect = chromium.eval(
        "(function () { var r = document.getElementById('view').getBoundingClientRect(); \
         return [r.left + r.width / 2, r.top + r.height / 2]; })()",
    );
    (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap())
}

fn world_at(chromium: &mut Chromium, x: f64, y: f64) -> (f64, f64) {
    let p = chromium.eval(&format!("window.hprReplay.worldAt({x}, {y})"));
    (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())
}

/// A browser of these tests keeps what it writes to itself: its process singleton's
/// `org.chromium.Chromium.*` folder (which Chromium removes only when it exits cleanly, so every
/// killed browser used to leave one in `/tmp`) is made under the `TMPDIR` it was given, inside
/// its own folder, and nothing of it outlives [`Chromium::close`], which every browser test ends
/// with. Only this browser's folders are looked at (found through its profile's
/// `SingletonSocket` and its own `TMPDIR`): other browsers may make theirs in `/tmp` meanwhile.
#[test]
fn a_browser_leaves_nothing_behind() {
    let Some(binary) = browser::find_or_skip("a_browser_leaves_nothing_behind") else { return };
    let dir = scratch("leftovers");
    let _cleanup = Scratch(dir.clone());
    let mut chromium = Chromium::launch(&binary, &dir, 800, 600);
    chromium.open(800, 600, "");
    chromium.navigate("about:blank");
    let made = chromium.own_temp_folders();
    eprintln!("chromium's own temporary folders: {made:?}");
    // Fails if any of them is outside the browser's own folder (and removes it).
    chromium.close();
    for folder in &made {
        assert!(!folder.exists(), "{} outlived the browser", folder.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The page in a real browser: its script runs, draws the step asked for in the URL and shows
/// the chosen robot's partial map, without a script error; playing and a malformed fragment
/// draw too, and the screenshot script writes a picture.
#[test]
fn the_page_works_in_headless_chromium() {
    let Some(binary) = browser::find_or_skip("the_page_works_in_headless_chromium") else { return };
    let dir = scratch("chromium");
    let _cleanup = Scratch(dir.clone());
    let run = rendered_run(&dir, &[&shipped("support-pays.toml")]);
    let page = run.join("replay.html");
    let mut chromium = Chromium::launch(&binary, &dir, 1400, 900);
    chromium.open(1400, 900, browser::PROBE);
    let (body, errors) = open_page(&mut chromium, &url(&page, "#step=1&robot=0"));
    assert!(errors.is_empty(), "script errors: {errors:?}");
    assert!(body.contains("step 1 / 3"), "the script did not draw step 1: {body}");
    assert!(body.contains("robot 1 supports robot 0"), "step 1's support is not shown: {body}");
    assert!(body.contains("partial map of robot 0"), "robot 0's map is not shown: {body}");
    assert_eq!(chromium.eval("window.hprReplay.renderer"), json!("svg"), "a small run stays SVG");
    // Playing without a chosen robot, and a malformed fragment, draw without a script error.
    for fragment in ["#play=1", "#robot=%E0&step=2"] {
        let (body, errors) = open_page(&mut chromium, &url(&page, fragment));
        assert!(errors.is_empty(), "{fragment}: script errors: {errors:?}");
        assert!(body.contains(" / 3"), "{fragment}: the page did not draw: {body}");
    }
    chromium.close();
    let output = Command::new("bash")
        .args([
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../scripts/screenshot-replay.sh").to_str().unwrap(),
            run.to_str().unwrap(),
            "--step",
            "1",
        ])
        .env("HPR", HPR)
        .env("CHROMIUM", &binary)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", text(&output));
    let png = std::fs::read(run.join("replay-step-001.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Wheel, drag, keys and the fit button move the view of an SVG page and of a canvas page with
/// real input events: the wheel keeps the point under the pointer in place, a drag moves the
/// drawing with the pointer (and selects nothing), `+` `-` `0` and Shift+arrows work, fit
/// returns to the whole graph, and labels appear only when zoomed in on a big graph.
#[test]
fn pan_and_zoom_in_headless_chromium() {
    let Some(binary) = browser::find_or_skip("pan_and_zoom_in_headless_chromium") else { return };
    let dir = scratch("panzoom");
    let _cleanup = Scratch(dir.clone());
    let small = rendered_run(&dir.join("small"), &[]);
    let config = dir.join("big.toml");
    let generated = hpr(&["generate", "--nodes", "600", "--robots", "40", "--edge-prob", "0.01", "--seed", "3"]);
    assert!(generated.status.success(), "{}", text(&generated));
    std::fs::write(&config, &generated.stdout).unwrap();
    let big = rendered_run(&dir.join("big"), &[config.to_str().unwrap()]);
    let mut chromium = Chromium::launch(&binary, &dir, 1400, 900);
    chromium.open(1400, 900, browser::PROBE);
    for (run, renderer) in [(&small, "svg"), (&big, "canvas")] {
        let (_, errors) = open_page(&mut chromium, &url(&run.join("replay.html"), ""));
        assert!(errors.is_empty(), "{renderer}: script errors: {errors:?}");
        assert_eq!(chromium.eval("window.hprReplay.renderer"), json!(renderer));
        let fitted = view(&mut chromium);
        assert_eq!(number(&fitted, "zoom"), 1.0);
        let (cx, cy) = view_centre(&mut chromium);
        // The wheel zooms in at the pointer: the drawing's point under it stays there.
        let (px, py) = (cx - 150.0, cy + 80.0);
        let before = world_at(&mut chromium, px, py);
        for _ in 0..3 {
            chromium.wheel(px, py, -240.0);
        }
        let zoomed = view(&mut chromium);
        assert!(number(&zoomed, "zoom") > 2.0, "{renderer}: the wheel did not zoom in: {zoomed}");
        let after = world_at(&mut chromium, px, py);
        assert!((before.0 - after.0).abs() < 0.5 && (before.1 - after.1).abs() < 0.5, "{before:?} moved to {after:?}");
        // A drag moves the drawing with the pointer and selects nothing.
        let k = number(&zoomed, "pixelsPerUnit");
        chromium.drag((cx, cy), (cx + 120.0, cy + 60.0), 6);
        let dragged = view(&mut chromium);
        assert!((number(&zoomed, "cx") - number(&dragged, "cx") - 120.0 / k).abs() < 0.5, "{zoomed} -> {dragged}");
        assert!((number(&zoomed, "cy") - number(&dragged, "cy") - 60.0 / k).abs() < 0.5, "{zoomed} -> {dragged}");
        assert_eq!(number(&dragged, "robot"), -1.0, "the click that ends a drag selected a robot");
        // Keys: + zooms in, - out, Shift+Right pans, 0 fits.
        chromium.key("+", "Equal");
        let plus = view(&mut chromium);
        assert!(number(&plus, "zoom") > number(&dragged, "zoom") * 1.4, "{dragged} -> {plus}");
        chromium.key("-", "Minus");
        let minus = view(&mut chromium);
        assert!((number(&minus, "zoom") - number(&dragged, "zoom")).abs() < 1e-6, "{plus} -> {minus}");
        let shift_right = json!({ "type": "rawKeyDown", "key": "ArrowRight", "code": "ArrowRight", "modifiers": 8 });
        chromium.call("Input.dispatchKeyEvent", shift_right);
        chromium.call("Input.dispatchKeyEvent", json!({ "type": "keyUp", "key": "ArrowRight", "code": "ArrowRight" }));
        let panned = view(&mut chromium);
        assert!(number(&panned, "cx") > number(&minus, "cx"), "Shift+Right did not pan: {minus} -> {panned}");
        assert_eq!(number(&panned, "step"), 0.0, "Shift+Right must not step");
        chromium.key("0", "Digit0");
        assert_eq!(number(&view(&mut chromium), "zoom"), 1.0, "0 did not fit");
        // The fit button, after zooming again.
        chromium.wheel(cx, cy, -500.0);
        let rect = chromium.eval(
            "(function () { var r = document.getElementById('fit').getBoundingClientRect(); \
             return [r.left + r.width / 2, r.top + r.height / 2]; })()",
        );
        chromium.click(rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap());
        let refitted = view(&mut chromium);
        assert_eq!(number(&refitted, "zoom"), 1.0, "the fit button did not fit");
        assert!((number(&refitted, "cx") - number(&fitted, "cx")).abs() < 1e-6);
        if renderer == "canvas" {
            // Level of detail: 600 nodes fitted leave no room for ids; zoomed in they show.
            assert_eq!(refitted["labels"], json!(false), "{refitted}");
            for _ in 0..8 {
                chromium.wheel(cx, cy, -300.0);
            }
            assert_eq!(view(&mut chromium)["labels"], json!(true));
        }
        let errors = chromium.page_errors();
        assert!(errors.is_empty(), "{renderer}: script errors: {errors:?}");
    }
    chromium.close();
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A 128-robot, 1000-node run loads on a canvas and plays to its last step in Chromium without
/// a script error; the same page with its data in a sidecar works too, and without the sidecar
/// it says which file is missing. (Budgets are measured by `scripts/replay-bench.sh`, not
/// asserted.)
#[test]
fn a_large_run_plays_in_headless_chromium() {
    let Some(binary) = browser::find_or_skip("a_large_run_plays_in_headless_chromium") else { return };
    let dir = scratch("large");
    let _cleanup = Scratch(dir.clone());
    let config = dir.join("large.toml");
    let generated = hpr(&["generate", "--nodes", "1000", "--robots", "128", "--edge-prob", "0.01"]);
    assert!(generated.status.success(), "{}", text(&generated));
    std::fs::write(&config, &generated.stdout).unwrap();
    let run = rendered_run(&dir, &[config.to_str().unwrap()]);
    let page = run.join("replay.html");
    assert_loads_at_most_its_sidecar(&page);
    let mut chromium = Chromium::launch(&binary, &dir, 1400, 900);
    chromium.set_watchdog(std::time::Duration::from_secs(180));
    chromium.open(1400, 900, browser::PROBE);
    let (body, errors) = open_page(&mut chromium, &url(&page, "?play=1&speed=4"));
    assert!(errors.is_empty(), "script errors: {errors:?}");
    assert_eq!(chromium.eval("window.hprReplay.renderer"), json!("canvas"));
    let steps = chromium.eval("window.hprReplay.steps").as_u64().unwrap();
    assert!(steps > 0, "{body}");
    let frames = chromium.eval(&browser::RECORD_FRAMES.replace("LIMIT", "120000"));
    let frames =
        browser::Frames::from_times(&frames.as_array().unwrap().iter().filter_map(Value::as_f64).collect::<Vec<_>>());
    let shown = view(&mut chromium);
    assert_eq!(number(&shown, "step") as u64, steps, "playing did not reach the last step: {shown}");
    // The canvas draws the step the view shows on its next animation frame: wait for it.
    let drawn_step =
        |chromium: &mut Chromium| chromium.eval("document.getElementById('view').getAttribute('data-drawn-step')");
    let mut drawn = drawn_step(&mut chromium);
    for _ in 0..100 {
        if drawn == json!(steps.to_string()) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
        drawn = drawn_step(&mut chromium);
    }
    assert_eq!(drawn, json!(steps.to_string()), "the canvas did not draw the last step");
    eprintln!(
        "128 robots, 1000 nodes: {} frames while playing, p50 {:.1} ms, p95 {:.1} ms",
        frames.n, frames.p50, frames.p95
    );
    let errors = chromium.page_errors();
    assert!(errors.is_empty(), "script errors while playing: {errors:?}");

    // The same run with its data in a sidecar (as a run past SIDECAR_BYTES is written).
    let record = viz::replay::RunRecord::load(&run).unwrap();
    let side = viz::replay::replay_page(&record, "side.data.js", viz::replay::DataPlacement::Sidecar).unwrap();
    let side_page = dir.join("side.html");
    std::fs::write(&side_page, &side.html).unwrap();
    std::fs::write(dir.join("side.data.js"), side.sidecar.as_ref().unwrap()).unwrap();
    assert_loads_at_most_its_sidecar(&side_page);
    let (body, errors) = open_page(&mut chromium, &url(&side_page, "#step=end"));
    assert!(errors.is_empty(), "sidecar page: script errors: {errors:?}");
    assert!(body.contains(&format!("step {steps} / {steps}")), "the sidecar page did not draw: {body}");
    std::fs::remove_file(dir.join("side.data.js")).unwrap();
    let (body, _) = open_page(&mut chromium, &url(&side_page, ""));
    assert!(body.contains("side.data.js") && body.contains("next to it"), "no word on the missing sidecar: {body}");
    chromium.close();
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The centre of the first element matching `selector`, in window coordinates, after scrolling
/// it into view (the side panel scrolls).
fn centre_of(chromium: &mut Chromium, selector: &str) -> (f64, f64) {
    let rect = chromium.eval(&format!(
        "(function () {{ var e = document.querySelector({selector:?}); if (!e) return null; \
         e.scrollIntoView({{ block: 'center' }}); var r = e.getBoundingClientRect(); \
         return [r.left + r.width / 2, r.top + r.height / 2]; }})()"
    ));
    assert!(rect.is_array(), "no element {selector} on the page");
    (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap())
}

fn drawn(chromium: &mut Chromium) -> Value {
    chromium.eval("window.hprReplay.drawn()")
}

/// The layer keys and buttons in a page that shows every layer at the step open: each key and
/// each button turns its layer off (the view stops drawing it, the button and the URL say so)
/// and on again (the view draws what it drew before), and `#hide=` in the URL starts with the
/// layers it names off.
fn check_layer_toggles(chromium: &mut Chromium, page: &Path, fragment: &str, renderer: &str) {
    let (_, errors) = open_page(chromium, &url(page, fragment));
    assert!(errors.is_empty(), "{renderer}: script errors: {errors:?}");
    assert_eq!(chromium.eval("window.hprReplay.renderer"), json!(renderer));
    let all_on = json!({ "links": true, "groups": true, "risky": true, "labels": true });
    assert_eq!(view(chromium)["layers"], all_on);
    let before = drawn(chromium);
    for layer in ["links", "groups", "risky", "labels"] {
        assert!(number(&before, layer) > 0.0, "{renderer}: nothing of {layer} drawn to begin with: {before}");
    }
    let help = chromium.eval("document.getElementById('help-text').textContent");
    for (layer, key, code) in
        [("links", "r", "KeyR"), ("groups", "g", "KeyG"), ("risky", "e", "KeyE"), ("labels", "l", "KeyL")]
    {
        let words = match layer {
            "links" => "r: radio links",
            "groups" => "g: communication groups",
            "risky" => "e: risky edges",
            _ => "l: labels",
        };
        assert!(help.as_str().unwrap().contains(words), "the help does not list {words:?}: {help}");
        let pressed = format!("document.getElementById('layer-{layer}').getAttribute('aria-pressed')");
        // The key turns the layer off, and only that layer.
        chromium.key(key, code);
        let shown = view(chromium);
        assert_eq!(shown["layers"][layer], json!(false), "{renderer}: {key} did not turn {layer} off: {shown}");
        let off = drawn(chromium);
        assert_eq!(number(&off, layer), 0.0, "{renderer}: {layer} still drawn after {key}: {off}");
        for other in ["links", "groups", "risky", "labels"].iter().filter(|&&o| o != layer) {
            assert_eq!(shown["layers"][other], json!(true), "{renderer}: {key} turned {other} off too");
            assert_eq!(off[other], before[other], "{renderer}: {key} changed what {other} draws");
        }
        assert_eq!(chromium.eval(&pressed), json!("false"), "{renderer}: the {layer} button does not show it is off");
        let hash = chromium.eval("location.hash");
        assert!(hash.as_str().unwrap().contains(&format!("hide={layer}")), "{renderer}: {hash}");
        // Again: on, drawn as before.
        chromium.key(key, code);
        assert_eq!(view(chromium)["layers"][layer], json!(true), "{renderer}: {key} did not turn {layer} on again");
        assert_eq!(drawn(chromium), before, "{renderer}: {layer} is not drawn as before once on again");
        assert_eq!(chromium.eval(&pressed), json!("true"));
        // The button does the same.
        let (x, y) = centre_of(chromium, &format!("#layer-{layer}"));
        chromium.click(x, y);
        assert_eq!(view(chromium)["layers"][layer], json!(false), "{renderer}: the {layer} button did not turn it off");
        assert_eq!(number(&drawn(chromium), layer), 0.0);
        chromium.click(x, y);
        assert_eq!(view(chromium)["layers"][layer], json!(true), "{renderer}: the {layer} button did not turn it on");
        assert_eq!(drawn(chromium), before);
    }
    // The URL names the layers off.
    let hidden = format!("{fragment}&hide=links,risky");
    let (_, errors) = open_page(chromium, &url(page, &hidden));
    assert!(errors.is_empty(), "{renderer}: script errors: {errors:?}");
    assert_eq!(view(chromium)["layers"], json!({ "links": false, "groups": true, "risky": false, "labels": true }));
    let partly = drawn(chromium);
    assert_eq!((number(&partly, "links"), number(&partly, "risky")), (0.0, 0.0), "{renderer}: {partly}");
    assert_eq!(chromium.eval("document.getElementById('layer-risky').getAttribute('aria-pressed')"), json!("false"));
    let errors = chromium.page_errors();
    assert!(errors.is_empty(), "{renderer}: script errors: {errors:?}");
}

/// Radio links, groups, risky edges and labels turn off and on with their keys (r g e l) and
/// their buttons, on an SVG page and on a canvas page, and the help lists the keys.
#[test]
fn layers_toggle_in_headless_chromium() {
    let Some(binary) = browser::find_or_skip("layers_toggle_in_headless_chromium") else { return };
    let dir = scratch("layers");
    let _cleanup = Scratch(dir.clone());
    // support-pays at step 1: one link, one group of two, a risky edge, ids.
    let small = rendered_run(&dir.join("small"), &[&shipped("support-pays.toml")]);
    let big = three_hundred_robots(&dir.join("big"));
    let mut chromium = Chromium::launch(&binary, &dir, 1400, 900);
    chromium.open(1400, 900, browser::PROBE);
    check_layer_toggles(&mut chromium, &small.join("replay.html"), "#step=1", "svg");
    check_layer_toggles(&mut chromium, &big.join("replay.html"), "#step=1", "canvas");
    chromium.close();
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run of 300 robots on 400 nodes whose radio reaches little (a communication factor of
/// 0.03: a hundred groups and dozens of robots alone a step), three steps long, rendered.
fn three_hundred_robots(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let config = dir.join("s.toml");
    let args = ["generate", "--nodes", "400", "--robots", "300", "--family", "geometric", "--comm-factor", "0.03"];
    let output = hpr(&[&args[..], &["--step-limit", "3", "-o", config.to_str().unwrap()]].concat());
    assert!(output.status.success(), "{}", text(&output));
    rendered_run(dir, &[config.to_str().unwrap()])
}

/// Step `t`'s groups of two or more robots, largest first (ties: lowest id), and the robots
/// alone, from the run's events.
fn groups_at(run: &Path, t: usize) -> (Vec<Vec<u64>>, Vec<u64>) {
    let events = std::fs::read_to_string(run.join("events.jsonl")).unwrap();
    let event: Value = serde_json::from_str(events.lines().nth(t).unwrap()).unwrap();
    let mut groups: Vec<Vec<u64>> = event["groups"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            let mut members: Vec<u64> = g.as_array().unwrap().iter().map(|r| r.as_u64().unwrap()).collect();
            members.sort_unstable();
            members
        })
        .collect();
    let mut alone: Vec<u64> = groups.iter().filter(|g| g.len() == 1).map(|g| g[0]).collect();
    alone.sort_unstable();
    groups.retain(|g| g.len() >= 2);
    groups.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    (groups, alone)
}

/// The communication panel of a 300-robot run stays readable: a summary with counts, one
/// collapsed row per group (largest first) in a list that scrolls on its own, so the panel
/// stays short; a click opens a row and lists its robots as tags, a click on a tag chooses that
/// robot (its group is then marked) and the row stays open; "show" highlights the group on the
/// map, also with the groups layer off; the list keeps its scroll position when the page
/// redraws.
#[test]
fn the_groups_panel_at_300_robots_in_headless_chromium() {
    let Some(binary) = browser::find_or_skip("the_groups_panel_at_300_robots_in_headless_chromium") else { return };
    let dir = scratch("groups");
    let _cleanup = Scratch(dir.clone());
    let run = three_hundred_robots(&dir);
    let (groups, alone) = groups_at(&run, 1);
    assert!(
        groups.len() > 20 && !alone.is_empty(),
        "the run should have many groups: {} and {} alone",
        groups.len(),
        alone.len()
    );
    let mut chromium = Chromium::launch(&binary, &dir, 1400, 900);
    chromium.open(1400, 900, browser::PROBE);
    let (body, errors) = open_page(&mut chromium, &url(&run.join("replay.html"), "#step=1"));
    assert!(errors.is_empty(), "script errors: {errors:?}");
    let summary = format!("{} groups (largest {}), {} alone", groups.len(), groups[0].len(), alone.len());
    assert!(body.contains(&summary), "no summary {summary:?} in the panel: {body}");

    // One row per group, largest first, with its size and leader, then one for the robots alone.
    let rows = chromium.eval(
        "Array.prototype.map.call(document.querySelectorAll('#groups-list details'), function (d) { \
         return [d.getAttribute('data-key'), Number(d.querySelector('.gsize').textContent), d.open]; })",
    );
    let rows = rows.as_array().unwrap();
    let listed = groups.len().min(60);
    assert_eq!(rows.len(), listed + 1, "{rows:?}");
    for (row, group) in rows[..listed].iter().zip(&groups) {
        assert_eq!(row, &json!([group[0].to_string(), group.len(), false]), "rows are groups, largest first, closed");
    }
    assert_eq!(rows[listed], json!(["alone", alone.len(), false]));
    // Short: the list scrolls inside a panel section of bounded height.
    let sizes = chromium.eval(
        "(function () { var l = document.getElementById('groups-list'); \
         return [l.scrollHeight, l.clientHeight, document.getElementById('groups').getBoundingClientRect().height]; })()",
    );
    let (scroll_height, client_height, section) =
        (sizes[0].as_f64().unwrap(), sizes[1].as_f64().unwrap(), sizes[2].as_f64().unwrap());
    assert!(scroll_height > client_height && client_height <= 320.0, "the groups list does not scroll: {sizes}");
    assert!(section < 480.0, "the communication section is {section} px high");

    // A click on a row opens it: its robots as tags.
    let (x, y) = centre_of(&mut chromium, "#groups-list details:nth-child(2) summary .gsize");
    chromium.click(x, y);
    let tags = chromium.eval_until(
        "Array.prototype.map.call(document.querySelectorAll('#groups-list details:nth-child(2) .rtag'), \
         function (t) { return Number(t.textContent); })",
        |tags| tags.as_array().is_some_and(|t| !t.is_empty()),
    );
    assert_eq!(tags, json!(groups[1]), "the opened row does not list its robots");
    // A click on a tag chooses that robot; the row stays open, marked as the robot's group.
    let robot = groups[1][1];
    let (x, y) = centre_of(&mut chromium, "#groups-list details:nth-child(2) .rtag:nth-child(2)");
    chromium.click(x, y);
    assert_eq!(number(&view(&mut chromium), "robot") as u64, robot);
    let row = chromium.eval(
        "(function () { var d = document.querySelectorAll('#groups-list details')[1]; return [d.open, d.className]; })()",
    );
    assert_eq!(row[0], json!(true), "the row closed when the page redrew");
    assert!(row[1].as_str().unwrap().contains("mine"), "the chosen robot's group is not marked: {row}");
    let mine = chromium.eval("document.getElementById('groups-mine').textContent");
    let words = format!("robot {robot}: in a group of {} (leader {})", groups[1].len(), groups[1][0]);
    assert!(mine.as_str().unwrap().contains(&words), "{mine}");

    // "show" highlights the group on the map, with the groups layer off too; again: off.
    assert_eq!(number(&drawn(&mut chromium), "focus"), 0.0);
    let (x, y) = centre_of(&mut chromium, "#groups-list details:nth-child(1) button.show");
    chromium.click(x, y);
    let shown = view(&mut chromium);
    assert_eq!(number(&shown, "group") as u64, groups[0][0], "{shown}");
    assert_eq!(number(&drawn(&mut chromium), "focus"), 1.0);
    assert!(chromium.eval("location.hash").as_str().unwrap().contains(&format!("group={}", groups[0][0])));
    chromium.key("g", "KeyG");
    let without_groups = drawn(&mut chromium);
    assert_eq!((number(&without_groups, "groups"), number(&without_groups, "focus")), (0.0, 1.0), "{without_groups}");
    chromium.key("g", "KeyG");
    let (x, y) = centre_of(&mut chromium, "#groups-list details:nth-child(1) button.show");
    chromium.click(x, y);
    assert_eq!(number(&view(&mut chromium), "group"), -1.0);
    assert_eq!(number(&drawn(&mut chromium), "focus"), 0.0);

    // The wheel scrolls the list, and a redraw (a layer toggled) keeps its place.
    let (x, y) = centre_of(&mut chromium, "#groups-list");
    chromium.wheel(x, y, 300.0);
    // The browser scrolls on its own time (smoothly): wait until it has settled.
    let mut top = 0.0;
    for _ in 0..100 {
        std::thread::sleep(std::time::Duration::from_millis(50));
        let now = chromium.eval("document.getElementById('groups-list').scrollTop").as_f64().unwrap();
        if now > 0.0 && now == top {
            break;
        }
        top = now;
    }
    assert!(top > 0.0, "the wheel did not scroll the groups list");
    chromium.key("r", "KeyR");
    chromium.key("r", "KeyR");
    let after = chromium.eval("document.getElementById('groups-list').scrollTop").as_f64().unwrap();
    assert_eq!(after, top, "the groups list jumped when the page redrew");

    // Stepping on draws the next step's groups.
    chromium.key("ArrowRight", "ArrowRight");
    let (next, next_alone) = groups_at(&run, 2);
    let body = chromium.eval("document.getElementById('groups-summary').textContent");
    let summary = format!("{} groups (largest {}), {} alone", next.len(), next[0].len(), next_alone.len());
    assert!(body.as_str().unwrap().contains(&summary), "{body} should say {summary}");
    let errors = chromium.page_errors();
    assert!(errors.is_empty(), "script errors: {errors:?}");
    chromium.close();
    std::fs::remove_dir_all(&dir).unwrap();
}
