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

/// Writes `summary.json`.
pub fn write_summary(dir: &Path, summary: &Summary) -> std::io::Result<()> {
    let mut text = serde_json::to_string_pretty(summary)?;
    text.push('\n');
    fs::write(dir.join("summary.json"), text)
}

/// A short readable account of a run.
pub fn describe(summary: &Summary) -> String {
    let m = &summary.messages;
    format!(
        "scenario {} ({}), algo {}, seed {}\n\
         total cost   {:.3}\n\
         robots home  {}/{} ({:.0}%)\n\
         steps        {} of {} ({})\n\
         supports     {}\n\
         messages     {} sent, {} delivered, {} dropped, {} bytes, {} rounds\n\
         violations   {}\n\
         planning     {:.1} ms, wall {:.1} ms",
        summary.scenario,
        summary.scenario_hash,
        summary.algo,
        summary.seed,
        summary.total_cost,
        summary.robots_at_goal,
        summary.n_robots,
        summary.success_rate * 100.0,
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
        summary.timing.planning_ms,
        summary.timing.wall_ms,
    )
}
