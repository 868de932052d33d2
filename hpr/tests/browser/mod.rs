//! Headless Chromium driven over the DevTools protocol on a pipe (`--remote-debugging-pipe`:
//! Chromium reads commands on fd 3 and writes answers and events on fd 4, each a JSON text
//! ended by a NUL byte), so the tests need no websocket crate and no open port.
//!
//! [`Chromium::find`] names the browser or says why there is none (the tests then print a skip
//! line); [`Chromium::launch`] starts it in its own process group with a folder of its own
//! (its profile, its `TMPDIR` and its home), and dropping the [`Chromium`] kills the whole group,
//! reaps it and removes that folder, on every path (a failed assertion unwinds through the drop).
//! The browser also dies with the test's thread (`PR_SET_PDEATHSIG`) and exits by itself when
//! its pipe closes.
//!
//! What Chromium writes outside its `--user-data-dir` goes into that folder too: its process
//! singleton's socket in a fresh `org.chromium.Chromium.XXXXXX` under `TMPDIR` (removed only
//! when the browser exits cleanly, so every killed browser used to leave one in `/tmp`), shared
//! memory files under `TMPDIR` where `/dev/shm` is small, its crash database under
//! `$XDG_CONFIG_HOME/chromium`, dconf's cache under `$XDG_CACHE_HOME` or `$XDG_RUNTIME_DIR`.
//! [`Chromium::close`] ends the browser as the drop does and fails the test if it left
//! anything.
//!
//! Every wait has a watchdog (a minute by default, [`Chromium::set_watchdog`]) that fails the
//! test with what it was waiting for; no test asserts a running time.

#![allow(dead_code)]

use serde_json::{json, Value};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{FromRawFd, RawFd};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// Where the browser is: `$HPR_CHROMIUM` if set (a path that does not exist makes the browser
/// checks skip, which is how the skip path is tested), else the first of `chromium`,
/// `chromium-browser`, `google-chrome` on the `PATH`.
pub fn find() -> Result<PathBuf, String> {
    if let Some(path) = std::env::var_os("HPR_CHROMIUM") {
        let path = PathBuf::from(path);
        return if path.is_file() { Ok(path) } else { Err(format!("HPR_CHROMIUM={} is not a file", path.display())) };
    }
    let dirs = std::env::var_os("PATH").unwrap_or_default();
    for name in ["chromium", "chromium-browser", "google-chrome"] {
        for dir in std::env::split_paths(&dirs) {
            let candidate = dir.join(name);
            if candidate.is_file() {
                return Ok(candidate);
            }
        }
    }
    Err("no chromium, chromium-browser or google-chrome on the PATH (apt-get install -y chromium; \
         .ci/run installs it)"
        .into())
}

/// The browser, or a line saying the check is skipped and why (and `None`).
pub fn find_or_skip(test: &str) -> Option<PathBuf> {
    match find() {
        Ok(path) => Some(path),
        Err(why) => {
            // Straight to the process's stderr: the test harness captures `eprintln!` of a
            // passing test, and a skip must be seen.
            let _ = writeln!(std::io::stderr(), "SKIPPED {test}: headless Chromium is needed and {why}");
            None
        }
    }
}

pub struct Chromium {
    child: Child,
    to_browser: File,
    from_browser: Receiver<Value>,
    /// Events that arrived while waiting for something else.
    events: VecDeque<Value>,
    next_id: u64,
    /// The page's session (after [`Chromium::open`]).
    session: Option<String>,
    /// The browser's own folder: `profile/` (`--user-data-dir`), `tmp/` (`TMPDIR`), `home/`
    /// (`HOME` and the XDG folders), `run/` (`XDG_RUNTIME_DIR`).
    root: PathBuf,
    watchdog: Duration,
}

/// A pipe whose ends are at fd 10 or above and close on exec (the child gets its own copies at
/// 3 and 4 in `pre_exec`), so neither end can sit at 3 or 4 and be overwritten there.
fn high_pipe() -> std::io::Result<(RawFd, RawFd)> {
    let mut fds = [0 as RawFd; 2];
    // SAFETY: plain system calls on descriptors this function owns.
    unsafe {
        if libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        let mut high = [0 as RawFd; 2];
        for (i, &fd) in fds.iter().enumerate() {
            high[i] = libc::fcntl(fd, libc::F_DUPFD_CLOEXEC, 10);
            libc::close(fd);
            if high[i] < 0 {
                return Err(std::io::Error::last_os_error());
            }
        }
        Ok((high[0], high[1]))
    }
}

impl Chromium {
    /// Starts `binary` headless with a window of `width` x `height` and a fresh folder of its
    /// own under `scratch`.
    pub fn launch(binary: &Path, scratch: &Path, width: u32, height: u32) -> Chromium {
        static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let root = scratch.join(format!("chromium-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let profile = root.join("profile");
        let home = root.join("home");
        for dir in
            [&profile, &root.join("tmp"), &home.join(".config"), &home.join(".cache"), &home.join(".local/share")]
        {
            std::fs::create_dir_all(dir).unwrap();
        }
        let runtime = root.join("run");
        std::fs::create_dir_all(&runtime).unwrap();
        // XDG_RUNTIME_DIR must be private to its user.
        std::fs::set_permissions(&runtime, std::os::unix::fs::PermissionsExt::from_mode(0o700)).unwrap();
        let (commands_read, commands_write) = high_pipe().expect("a pipe for the browser's commands");
        let (answers_read, answers_write) = high_pipe().expect("a pipe for the browser's answers");
        let mut command = Command::new(binary);
        command
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-extensions",
                "--hide-scrollbars",
                "--mute-audio",
                "--remote-debugging-pipe",
                &format!("--window-size={width},{height}"),
                &format!("--user-data-dir={}", profile.display()),
                "about:blank",
            ])
            .env("TMPDIR", root.join("tmp"))
            .env("HOME", &home)
            .env("XDG_CONFIG_HOME", home.join(".config"))
            .env("XDG_CACHE_HOME", home.join(".cache"))
            .env("XDG_DATA_HOME", home.join(".local/share"))
            .env("XDG_RUNTIME_DIR", &runtime)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .process_group(0);
        // SAFETY: between fork and exec only async-signal-safe calls (dup2, prctl).
        unsafe {
            command.pre_exec(move || {
                if libc::dup2(commands_read, 3) < 0 || libc::dup2(answers_write, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
                Ok(())
            });
        }
        let child = command.spawn();
        // SAFETY: the parent's copies of the child's ends are closed once it is started.
        unsafe {
            libc::close(commands_read);
            libc::close(answers_write);
        }
        let child = match child {
            Ok(child) => child,
            Err(error) => {
                let _ = std::fs::remove_dir_all(&root);
                panic!("starting {}: {error}", binary.display());
            }
        };
        // SAFETY: these descriptors are ours alone from here on.
        let to_browser = unsafe { File::from_raw_fd(commands_write) };
        let mut answers = unsafe { File::from_raw_fd(answers_read) };
        let (sender, from_browser) = channel();
        std::thread::spawn(move || {
            let mut pending = Vec::new();
            let mut buffer = vec![0u8; 1 << 16];
            loop {
                let n = match answers.read(&mut buffer) {
                    Ok(0) | Err(_) => return,
                    Ok(n) => n,
                };
                pending.extend_from_slice(&buffer[..n]);
                while let Some(end) = pending.iter().position(|&b| b == 0) {
                    let message: Vec<u8> = pending.drain(..=end).collect();
                    if let Ok(value) = serde_json::from_slice::<Value>(&message[..end]) {
                        if sender.send(value).is_err() {
                            return;
                        }
                    }
                }
            }
        });
        Chromium {
            child,
            to_browser,
            from_browser,
            events: VecDeque::new(),
            next_id: 1,
            session: None,
            root,
            watchdog: Duration::from_secs(60),
        }
    }

    pub fn set_watchdog(&mut self, watchdog: Duration) {
        self.watchdog = watchdog;
    }

    /// The `TMPDIR` the browser was given (inside its own folder).
    pub fn temp_dir(&self) -> PathBuf {
        self.root.join("tmp")
    }

    /// The temporary folders the running browser made for itself: the folder of its process
    /// singleton's socket (where `SingletonSocket` in its profile points, wherever that is) and
    /// whatever it made in its `TMPDIR`.
    pub fn own_temp_folders(&self) -> Vec<PathBuf> {
        let mut folders = Vec::new();
        if let Ok(target) = std::fs::read_link(self.root.join("profile/SingletonSocket")) {
            if let Some(parent) = target.parent() {
                folders.push(parent.to_path_buf());
            }
        }
        if let Ok(entries) = std::fs::read_dir(self.temp_dir()) {
            let mut made: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
            made.sort();
            for path in made {
                if !folders.contains(&path) {
                    folders.push(path);
                }
            }
        }
        folders
    }

    /// Ends the browser as dropping it does and fails the test if it left anything behind:
    /// every temporary folder it made (its singleton's, in `/tmp` unless `TMPDIR` says
    /// otherwise) must have been inside its own folder, and that folder must be gone. Another
    /// browser's `/tmp/org.chromium.Chromium.*` (a parallel test, a user's browser) does not
    /// count: only this browser's are looked at.
    pub fn close(self) {
        let made = self.own_temp_folders();
        let root = self.root.clone();
        drop(self);
        let outside: Vec<&PathBuf> = made.iter().filter(|f| !f.starts_with(&root)).collect();
        for folder in &outside {
            let _ = std::fs::remove_dir_all(folder);
        }
        assert!(
            outside.is_empty(),
            "chromium made temporary folders outside its own folder {}: {outside:?}",
            root.display()
        );
        let left: Vec<&PathBuf> = made.iter().filter(|f| f.exists()).collect();
        assert!(left.is_empty(), "chromium's temporary folders outlived it: {left:?}");
        assert!(!root.exists(), "{} outlived the browser", root.display());
    }

    fn send(&mut self, session: Option<String>, method: &str, params: Value) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(session) = session {
            message["sessionId"] = Value::String(session);
        }
        let mut bytes = serde_json::to_vec(&message).unwrap();
        bytes.push(0);
        self.to_browser.write_all(&bytes).unwrap_or_else(|e| panic!("sending {method} to chromium: {e}"));
        id
    }

    fn receive(&mut self, what: &str, deadline: Instant) -> Value {
        let left = deadline.saturating_duration_since(Instant::now());
        match self.from_browser.recv_timeout(left) {
            Ok(value) => value,
            Err(RecvTimeoutError::Timeout) => panic!("chromium: no answer for {what} within {:?}", self.watchdog),
            Err(RecvTimeoutError::Disconnected) => panic!("chromium exited while waiting for {what}"),
        }
    }

    fn call_in(&mut self, session: Option<String>, method: &str, params: Value) -> Value {
        let id = self.send(session, method, params);
        let deadline = Instant::now() + self.watchdog;
        loop {
            let message = self.receive(method, deadline);
            if message["id"].as_u64() == Some(id) {
                if let Some(error) = message.get("error") {
                    panic!("chromium: {method} failed: {error}");
                }
                return message["result"].clone();
            }
            if message.get("method").is_some() {
                self.events.push_back(message);
            }
        }
    }

    /// A command to the browser itself.
    pub fn browser_call(&mut self, method: &str, params: Value) -> Value {
        self.call_in(None, method, params)
    }

    /// A command to the page opened by [`Chromium::open`].
    pub fn call(&mut self, method: &str, params: Value) -> Value {
        let session = self.session.clone().expect("a page is open");
        self.call_in(Some(session), method, params)
    }

    /// The next event `method` of the page (earlier events of other kinds are kept).
    pub fn wait_event(&mut self, method: &str) -> Value {
        if let Some(i) = self.events.iter().position(|e| e["method"] == method) {
            return self.events.remove(i).unwrap();
        }
        let deadline = Instant::now() + self.watchdog;
        loop {
            let message = self.receive(method, deadline);
            if message["method"] == method {
                return message;
            }
            if message.get("method").is_some() {
                self.events.push_back(message);
            }
        }
    }

    /// Events of kind `method` received so far, removed from the queue.
    pub fn take_events(&mut self, method: &str) -> Vec<Value> {
        let (taken, kept): (Vec<Value>, Vec<Value>) = self.events.drain(..).partition(|e| e["method"] == method);
        self.events = kept.into();
        taken
    }

    /// Opens a page target of `width` x `height` and attaches to it; `on_new_document` runs in
    /// every document before the page's own scripts.
    pub fn open(&mut self, width: u32, height: u32, on_new_document: &str) {
        let target = self.browser_call("Target.createTarget", json!({ "url": "about:blank" }));
        let target_id = target["targetId"].as_str().expect("a target id").to_string();
        let attached = self.browser_call("Target.attachToTarget", json!({ "targetId": target_id, "flatten": true }));
        self.session = Some(attached["sessionId"].as_str().expect("a session id").to_string());
        self.call("Page.enable", json!({}));
        self.call("Runtime.enable", json!({}));
        self.call(
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        );
        if !on_new_document.is_empty() {
            self.call("Page.addScriptToEvaluateOnNewDocument", json!({ "source": on_new_document }));
        }
    }

    /// Navigates and waits for the load event.
    pub fn navigate(&mut self, url: &str) {
        let _ = self.take_events("Page.loadEventFired");
        let result = self.call("Page.navigate", json!({ "url": url }));
        if let Some(error) = result.get("errorText") {
            panic!("chromium could not open {url}: {error}");
        }
        self.wait_event("Page.loadEventFired");
    }

    /// Evaluates `expression` (awaiting a promise) and returns its value; an exception fails the
    /// test with its text.
    pub fn eval(&mut self, expression: &str) -> Value {
        let result = self
            .call("Runtime.evaluate", json!({ "expression": expression, "awaitPromise": true, "returnByValue": true }));
        if let Some(details) = result.get("exceptionDetails") {
            panic!("script failed: {details}\n{expression}");
        }
        result["result"]["value"].clone()
    }

    /// Evaluates `expression` until `done` holds of its value or ten seconds passed, and returns
    /// the last value: what input changes, the page may draw in a task of its own (a
    /// `<details>` element's `toggle` event comes after the click), later on a loaded machine.
    pub fn eval_until(&mut self, expression: &str, done: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let value = self.eval(expression);
            if done(&value) || Instant::now() >= deadline {
                return value;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Uncaught exceptions and console errors of the page so far, as text.
    pub fn page_errors(&mut self) -> Vec<String> {
        let mut errors: Vec<String> = self
            .take_events("Runtime.exceptionThrown")
            .iter()
            .map(|e| {
                let details = &e["params"]["exceptionDetails"];
                let description = details["exception"]["description"].as_str().unwrap_or("");
                format!("{} {description}", details["text"].as_str().unwrap_or("exception"))
            })
            .collect();
        for event in self.take_events("Runtime.consoleAPICalled") {
            if event["params"]["type"] == "error" {
                errors.push(format!("console.error: {}", event["params"]["args"]));
            }
        }
        errors
    }

    pub fn mouse(&mut self, kind: &str, x: f64, y: f64, extra: Value) {
        let mut params = json!({ "type": kind, "x": x, "y": y });
        if let (Some(params), Some(extra)) = (params.as_object_mut(), extra.as_object()) {
            params.extend(extra.clone());
        }
        self.call("Input.dispatchMouseEvent", params);
    }

    pub fn wheel(&mut self, x: f64, y: f64, delta_y: f64) {
        self.mouse("mouseWheel", x, y, json!({ "deltaX": 0, "deltaY": delta_y }));
    }

    /// A left-button drag from `from` to `to` in `moves` moves.
    pub fn drag(&mut self, from: (f64, f64), to: (f64, f64), moves: u32) {
        self.mouse("mousePressed", from.0, from.1, json!({ "button": "left", "buttons": 1, "clickCount": 1 }));
        for i in 1..=moves {
            let f = i as f64 / moves as f64;
            let (x, y) = (from.0 + (to.0 - from.0) * f, from.1 + (to.1 - from.1) * f);
            self.mouse("mouseMoved", x, y, json!({ "button": "left", "buttons": 1 }));
        }
        self.mouse("mouseReleased", to.0, to.1, json!({ "button": "left", "buttons": 0, "clickCount": 1 }));
    }

    pub fn click(&mut self, x: f64, y: f64) {
        self.mouse("mouseMoved", x, y, json!({}));
        self.mouse("mousePressed", x, y, json!({ "button": "left", "buttons": 1, "clickCount": 1 }));
        self.mouse("mouseReleased", x, y, json!({ "button": "left", "buttons": 0, "clickCount": 1 }));
    }

    /// A key press with its `key` value (`"+"`, `"0"`, `"ArrowRight"`, `" "`).
    pub fn key(&mut self, key: &str, code: &str) {
        let text = if key.chars().count() == 1 { key } else { "" };
        let down = if text.is_empty() { "rawKeyDown" } else { "keyDown" };
        self.call("Input.dispatchKeyEvent", json!({ "type": down, "key": key, "code": code, "text": text }));
        self.call("Input.dispatchKeyEvent", json!({ "type": "keyUp", "key": key, "code": code }));
    }
}

impl Drop for Chromium {
    fn drop(&mut self) {
        // The whole group: the browser and its renderer, GPU and utility processes.
        let pid = self.child.id() as i32;
        // SAFETY: a signal to the process group this struct started (its id is the child's pid).
        unsafe {
            libc::kill(-pid, libc::SIGKILL);
        }
        let _ = self.child.wait();
        // Children of the browser that outlive it for a moment are still in the group; wait
        // until the group is empty before removing the folder they may be writing to.
        let deadline = Instant::now() + Duration::from_secs(10);
        // SAFETY: signal 0 only asks whether the group still has members.
        while unsafe { libc::kill(-pid, 0) } == 0 && Instant::now() < deadline {
            unsafe {
                libc::kill(-pid, libc::SIGKILL);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = std::fs::remove_dir_all(&self.root);
    }
}

// ------------------------------------------------------------------ measuring a replay page

/// Runs in every document before the page's scripts: notes script errors and the time (from
/// navigation start, `performance.now()`) of the first frame after the one in which the page's
/// step counter first read `step T / T` (T > 0: the page's markup reads `step 0 / 0` before
/// its script runs), i.e. when the last step has been painted. It reads only what any version
/// of the page shows (`#counter`), so old and new pages are measured alike.
pub const PROBE: &str = r#"(function () {
  var probe = window.__hprProbe = { lastStepAt: null, errors: [] };
  window.addEventListener('error', function (e) { probe.errors.push(String(e.message)); });
  var seen = false;
  function atLast() {
    var c = document.getElementById('counter');
    var m = c && /^step (\d+) \/ (\d+)/.exec(c.textContent);
    return !!m && m[1] === m[2] && m[2] !== '0';
  }
  function frame() {
    if (seen) { probe.lastStepAt = performance.now(); return; }
    if (atLast()) seen = true;
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})();"#;

/// Records the time of every animation frame until the step counter reads `step T / T` (or
/// `limit_ms` passed) and returns the frame times in ms.
pub const RECORD_FRAMES: &str = r#"new Promise(function (resolve) {
  var times = [], start = performance.now();
  function atLast() {
    var c = document.getElementById('counter');
    var m = c && /^step (\d+) \/ (\d+)/.exec(c.textContent);
    return !!m && m[1] === m[2] && m[2] !== '0';
  }
  function frame(ts) {
    times.push(ts);
    if ((atLast() && times.length > 1) || ts - start > LIMIT) { resolve(times); return; }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
})"#;

/// Frame intervals in ms: median, 95th percentile, worst, and how many took over 50 ms.
#[derive(Clone, Debug)]
pub struct Frames {
    pub n: usize,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
    pub over_50ms: usize,
}

impl Frames {
    pub fn from_times(times: &[f64]) -> Frames {
        let mut intervals: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
        intervals.sort_by(f64::total_cmp);
        let at = |q: f64| -> f64 {
            if intervals.is_empty() {
                return f64::NAN;
            }
            intervals[((intervals.len() - 1) as f64 * q).round() as usize]
        };
        Frames {
            n: intervals.len(),
            p50: at(0.5),
            p95: at(0.95),
            max: intervals.last().copied().unwrap_or(f64::NAN),
            over_50ms: intervals.iter().filter(|&&d| d > 50.0).count(),
        }
    }
}

/// What [`measure`] found for one page.
#[derive(Clone, Debug)]
pub struct Measured {
    /// From navigation start to the first frame painted with the last step shown (`?step=end`).
    pub last_step_ms: f64,
    /// While playing at speed 4 (`?play=1&speed=4`) from step 0 to the end.
    pub playing: Frames,
    /// While the view is zoomed in with 10 wheel notches, dragged in 20 moves and zoomed out
    /// with 10 notches, as fast as the browser takes the events, and 600 ms after (the canvas
    /// redraws its graph once the view settles).
    pub panning: Frames,
    pub errors: Vec<String>,
}

fn times(value: &Value) -> Vec<f64> {
    value.as_array().map(|a| a.iter().filter_map(Value::as_f64).collect()).unwrap_or_default()
}

/// Opens `page` (a file path) twice in a fresh tab of `chromium`: once at its last step, to time
/// the load, once playing, to time the frames.
pub fn measure(chromium: &mut Chromium, page: &Path) -> Measured {
    let url = format!("file://{}", page.display());
    chromium.navigate("about:blank");
    chromium.navigate(&format!("{url}?step=end"));
    let mut last_step_ms = Value::Null;
    for _ in 0..600 {
        last_step_ms = chromium.eval("window.__hprProbe && window.__hprProbe.lastStepAt");
        if !last_step_ms.is_null() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    chromium.eval(
        "window.__frames = []; window.__stopFrames = false; \
         (function f(t) { window.__frames.push(t); if (!window.__stopFrames) requestAnimationFrame(f); })(performance.now()); 0",
    );
    let centre = chromium.eval(
        "(function () { var r = document.getElementById('view').getBoundingClientRect(); \
         return [r.left + r.width / 2, r.top + r.height / 2]; })()",
    );
    let (cx, cy) = (centre[0].as_f64().unwrap_or(400.0), centre[1].as_f64().unwrap_or(400.0));
    for _ in 0..10 {
        chromium.wheel(cx, cy, -120.0);
    }
    chromium.drag((cx, cy), (cx + 300.0, cy + 150.0), 20);
    for _ in 0..10 {
        chromium.wheel(cx, cy, 120.0);
    }
    std::thread::sleep(Duration::from_millis(600));
    let panning = times(&chromium.eval("window.__stopFrames = true; window.__frames"));
    let mut errors = chromium.page_errors();
    chromium.navigate("about:blank");
    chromium.navigate(&format!("{url}?play=1&speed=4"));
    let frames = times(&chromium.eval(&RECORD_FRAMES.replace("LIMIT", "60000")));
    errors.extend(chromium.page_errors());
    Measured {
        last_step_ms: last_step_ms.as_f64().unwrap_or(f64::NAN),
        playing: Frames::from_times(&frames),
        panning: Frames::from_times(&panning),
        errors,
    }
}
