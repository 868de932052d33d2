//! A run folder: `summary.json` (the deterministic summary plus a separate `timing` object)
//! and `events.jsonl` (one line per step, appended and flushed as steps complete).

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use world::report::{StepEvent, Summary};

/// Creates a fresh folder `runs/<name>-<n>` (the first free n) under `base`.
pub fn fresh_run_dir(base: &Path, name: &str) -> std::io::Result<PathBuf> {
    fs::create_dir_all(base)?;
    for n in 1.. {
        let dir = base.join(format!("{name}-{n:03}"));
        match fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    unreachable!("the loop only ends by returning")
}

/// Appends step events to `events.jsonl`, flushing after every batch.
pub struct EventWriter {
    out: BufWriter<File>,
}

impl EventWriter {
    pub fn create(dir: &Path) -> std::io::Result<EventWriter> {
        Ok(EventWriter { out: BufWriter::new(File::create(dir.join("events.jsonl"))?) })
    }

    pub fn write(&mut self, events: &[StepEvent]) -> std::io::Result<()> {
        for event in events {
            serde_json::to_writer(&mut self.out, event)?;
            self.out.write_all(b"\n")?;
        }
        self.out.flush()
    }
}

/// Writes `summary.json`, whole or not at all: into a temporary file renamed over it, so a
/// reader (or a full disk) never sees half a summary.
pub fn write_summary(dir: &Path, summary: &Summary) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(summary)?;
    text.push('\n');
    write_atomically(&dir.join("summary.json"), text.as_bytes())
}

/// Writes `path` through a hidden `.NAME.tmp` beside it and a rename; on an error the temporary
/// file is removed and `path` is as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp"));
    let written = fs::write(&tmp, bytes).and_then(|()| fs::rename(&tmp, path));
    if written.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    written
}

/// How many violations the terminal account of a run quotes (all are in summary.json).
const VIOLATIONS_QUOTED: usize = 3;

/// A short readable account of a run: the totals, and the first reasons robots failed or broke
/// the rules, so that a run that went wrong says why where it is read.
pub fn describe(summary: &Summary) -> String {
    let m = &summary.messages;
    let failed = summary.robots.iter().filter(|r| r.failed).count();
    let mut text = format!(
        "scenario {} ({}), algo {}, seed {}\n\
         total cost   {:.3}\n\
         robots home  {}/{} ({:.0}%){}\n\
         steps        {} of {} ({})\n\
         supports     {}\n\
         messages     {} sent, {} delivered, {} dropped, {} bytes, {} rounds\n\
         violations   {}",
        summary.scenario,
        summary.scenario_hash,
        summary.algo,
        summary.seed,
        summary.total_cost,
        summary.robots_at_goal,
        summary.n_robots,
        summary.success_rate * 100.0,
        if failed > 0 { format!(", {failed} failed") } else { String::new() },
        summary.steps,
        summary.step_limit,
        summary.end_reason.name(),
        summary.supports,
        m.sent,
        m.delivered,
        m.dropped,
        m.bytes,
        m.rounds,
        summary.violations.len(),
    );
    for violation in summary.violations.iter().take(VIOLATIONS_QUOTED) {
        text += &format!("\n  robot {} at step {}: {}", violation.robot, violation.step, violation.what);
    }
    if summary.violations.len() > VIOLATIONS_QUOTED {
        text += &format!("\n  ... {} more in summary.json", summary.violations.len() - VIOLATIONS_QUOTED);
    }
    text += &format!("\nplanning     {:.1} ms, wall {:.1} ms", summary.timing.planning_ms, summary.timing.wall_ms);
    text
}

/// What a run whose every robot failed says, the first reason with it: such a run computed
/// nothing, and a script that only looks at the exit status must see it (the binary exits 3).
/// `None` for any other run.
pub fn all_failed(summary: &Summary) -> Option<String> {
    let failed = summary.robots.iter().filter(|r| r.failed).count();
    if summary.n_robots == 0 || failed < summary.n_robots as usize {
        return None;
    }
    let first = summary.violations.first().map_or(String::new(), |v| format!(": robot {}: {}", v.robot, v.what));
    Some(format!("every robot failed{first}"))
}
