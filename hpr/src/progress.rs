//! The progress line of a long run on a terminal: step, robots home, messages and elapsed time
//! on stderr, shown once a run has taken [`SHOW_AFTER`], redrawn in place and cleared at the
//! end. Nothing is drawn when stderr is not a terminal or with `-q`.
//!
//! A run in one process feeds it from the step events as they come; a run as processes from
//! `events.jsonl`, which the world process appends and flushes step by step
//! ([`follow_events`]).

use std::io::{BufRead, IsTerminal, Seek};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long a run goes before its progress line appears (so short runs print nothing extra).
pub const SHOW_AFTER: Duration = Duration::from_secs(2);

/// Overrides [`SHOW_AFTER`], in milliseconds, and draws on a terminal even under `CI` (for the
/// test that runs `hpr run` on a pseudo-terminal).
pub const SHOW_AFTER_ENV: &str = "HPR_PROGRESS_AFTER_MS";

/// What the line shows, summed over the steps seen so far.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counts {
    /// The last step completed (counted from 1).
    pub steps: u32,
    pub home: usize,
    pub robots: usize,
    pub messages: u64,
}

impl Counts {
    /// Adds one step: its number (from 0), how many robots are at their goal after it, and
    /// the messages sent in it.
    pub fn add_step(&mut self, step: u32, home: usize, messages: u64) {
        self.steps = self.steps.max(step + 1);
        self.home = home;
        self.messages += messages;
    }

    /// The line, e.g. `step 41  home 12/256  messages 3,210  0:07 elapsed`.
    pub fn line(&self, elapsed: Duration) -> String {
        let secs = elapsed.as_secs();
        format!(
            "step {}  home {}/{}  messages {}  {}:{:02} elapsed",
            self.steps,
            self.home,
            self.robots,
            thousands(self.messages),
            secs / 60,
            secs % 60
        )
    }
}

fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The progress line of one run.
pub struct Progress {
    enabled: bool,
    show_after: Duration,
    started: Instant,
    goals: Vec<u32>,
    counts: Counts,
    bar: Option<indicatif::ProgressBar>,
    drawn: Option<Instant>,
}

impl Progress {
    /// A line for a run of robots with these goal nodes; drawn only if `enabled` (not `-q`)
    /// and stderr is a terminal.
    pub fn new(enabled: bool, goals: Vec<u32>) -> Progress {
        let forced = std::env::var(SHOW_AFTER_ENV).ok().and_then(|v| v.parse::<u64>().ok());
        let terminal = std::io::stderr().is_terminal() && (forced.is_some() || std::env::var_os("CI").is_none());
        let counts = Counts { robots: goals.len(), ..Counts::default() };
        Progress {
            enabled: enabled && terminal,
            show_after: forced.map_or(SHOW_AFTER, Duration::from_millis),
            started: Instant::now(),
            goals,
            counts,
            bar: None,
            drawn: None,
        }
    }

    /// Whether anything will be drawn.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// One step seen: its number, every robot's node after it, the messages sent in it.
    pub fn step(&mut self, step: u32, next_positions: &[u32], messages: u64) {
        if !self.enabled {
            return;
        }
        let home = next_positions.iter().zip(&self.goals).filter(|(at, goal)| at == goal).count();
        self.counts.add_step(step, home, messages);
        self.draw();
    }

    /// Redraws at most ten times a second, once the run has gone on for the delay.
    fn draw(&mut self) {
        let now = Instant::now();
        let elapsed = now.duration_since(self.started);
        if elapsed < self.show_after || self.drawn.is_some_and(|at| now.duration_since(at) < Duration::from_millis(100))
        {
            return;
        }
        let bar = self.bar.get_or_insert_with(|| {
            let bar = indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
            bar.set_style(indicatif::ProgressStyle::with_template("{msg}").expect("a valid template"));
            bar
        });
        bar.set_message(self.counts.line(elapsed));
        self.drawn = Some(now);
    }

    /// Clears the line.
    pub fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

/// The fields of an `events.jsonl` line the line needs (the rest is skipped unread).
#[derive(serde::Deserialize)]
struct StepLine {
    step: u32,
    next_positions: Vec<u32>,
    messages: Sent,
}

#[derive(serde::Deserialize)]
struct Sent {
    sent: u64,
}

/// Follows `events.jsonl` in a thread, feeding `progress` with every complete line, until the
/// returned guard is dropped. Lines that do not parse (another version's, a torn one) are
/// skipped: the line is a view, never a result.
pub fn follow_events(path: &Path, mut progress: Progress) -> Follow {
    let stop = Arc::new(AtomicBool::new(false));
    let path = path.to_path_buf();
    let thread = progress.enabled().then(|| {
        let stop = Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut offset = 0u64;
            let mut pending = Vec::new();
            // One last pass after the stop, so the steps of a short run are seen too.
            loop {
                let stopping = stop.load(Ordering::Relaxed);
                read_new_lines(&path, &mut offset, &mut pending, &mut progress);
                if stopping {
                    break;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            progress.finish();
        })
    });
    Follow { stop, thread }
}

/// Feeds `progress` with the complete lines added to `path` since `offset` (a line still
/// being written waits in `pending`).
fn read_new_lines(path: &Path, offset: &mut u64, pending: &mut Vec<u8>, progress: &mut Progress) {
    let Ok(mut file) = std::fs::File::open(path) else { return };
    if file.seek(std::io::SeekFrom::Start(*offset)).is_err() {
        return;
    }
    let mut reader = std::io::BufReader::new(file);
    while let Ok(n @ 1..) = reader.read_until(b'\n', pending) {
        *offset += n as u64;
        if pending.ends_with(b"\n") {
            if let Ok(line) = serde_json::from_slice::<StepLine>(pending) {
                progress.step(line.step, &line.next_positions, line.messages.sent);
            }
            pending.clear();
        }
    }
}

/// Stops [`follow_events`]'s thread (and clears its line) when dropped.
pub struct Follow {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Follow {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_sums_messages_and_keeps_the_last_home_count() {
        let mut counts = Counts { robots: 256, ..Counts::default() };
        counts.add_step(0, 3, 1200);
        counts.add_step(1, 12, 2010);
        assert_eq!(counts.line(Duration::from_secs(67)), "step 2  home 12/256  messages 3,210  1:07 elapsed");
    }

    #[test]
    fn thousands_are_grouped() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(999), "999");
        assert_eq!(thousands(1000), "1,000");
        assert_eq!(thousands(1234567), "1,234,567");
    }

    #[test]
    fn an_event_line_gives_what_the_line_needs_and_ignores_the_rest() {
        let text =
            r#"{"step":4,"positions":[1,2],"next_positions":[2,9],"messages":{"sent":7,"bytes":90},"groups":[[0,1]]}"#;
        let line: StepLine = serde_json::from_str(text).unwrap();
        assert_eq!((line.step, line.next_positions, line.messages.sent), (4, vec![2, 9], 7));
    }
}
