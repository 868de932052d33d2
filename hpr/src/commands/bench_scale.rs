//! `hpr bench scale`: how a run's cost grows with robots and nodes, on a ladder of generated
//! scenarios, each run as a child `hpr run` measured from outside (so what is measured is what a
//! user gets, start-up and writing included).
//!
//! Per case and mode: wall time, CPU time (user + system, every process of the run), peak
//! memory (in one process: the run's peak resident set; as processes: the peak of the summed
//! proportional set sizes of the launcher, the world and every agent, sampled, plus the run's
//! shared memory), radio bytes and messages, and bytes per robot per map item (radio bytes over
//! robots times the graph's nodes plus edges), which stays about constant when the exchange
//! grows with what is new rather than with pairs of robots.

use crate::exit::ExitError;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The graph family of a rung.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Family {
    /// docs/model.md section 7's graphs, with this edge probability.
    ErdosRenyi {
        edge_prob: f64,
    },
    /// A road-like grid of `rows` x `cols` cells with 30% of its edges removed.
    Grid {
        rows: usize,
        cols: usize,
    },
    Geometric,
    Voronoi,
}

/// One rung of the ladder: a family, its nodes and the robots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Case {
    pub family: Family,
    pub nodes: usize,
    pub robots: usize,
}

/// The default ladder: the Erdős-Rényi rungs, then road-like grids and geometric and Voronoi
/// graphs.
pub const LADDER: &str =
    "100/16@0.1,400/64@0.02,1000/128@0.01,10000/1000@0.001,grid64/64,grid64/256,geometric1000/256,voronoi1000/256";

/// The fraction of the edges a grid rung removes (never disconnecting it).
pub const GRID_REMOVAL: f64 = 0.3;

impl Case {
    /// The case as it is written on the command line.
    pub fn label(&self) -> String {
        match self.family {
            Family::ErdosRenyi { edge_prob } => format!("{}/{}@{}", self.nodes, self.robots, edge_prob),
            Family::Grid { rows, cols } if rows == cols => format!("grid{rows}/{}", self.robots),
            Family::Grid { rows, cols } => format!("grid{rows}x{cols}/{}", self.robots),
            Family::Geometric => format!("geometric{}/{}", self.nodes, self.robots),
            Family::Voronoi => format!("voronoi{}/{}", self.nodes, self.robots),
        }
    }

    /// `hpr generate`'s arguments for the case (seed, types and output added by the caller).
    /// The map-like families sense 5 and hear 10 node spacings (on a 64x64 grid: factors 0.079
    /// and 0.157), the Erdős-Rényi rungs keep the model's default factors.
    pub fn generate_args(&self) -> Vec<String> {
        let mut args: Vec<String> = Vec::new();
        let mut push = |a: &str, b: String| {
            args.push(a.to_string());
            args.push(b);
        };
        push("--robots", self.robots.to_string());
        match self.family {
            Family::ErdosRenyi { edge_prob } => {
                push("--nodes", self.nodes.to_string());
                push("--edge-prob", edge_prob.to_string());
            }
            Family::Grid { rows, cols } => {
                push("--family", "grid".into());
                push("--grid-rows", rows.to_string());
                push("--grid-cols", cols.to_string());
                push("--grid-removal", GRID_REMOVAL.to_string());
            }
            Family::Geometric | Family::Voronoi => {
                let family = if self.family == Family::Geometric { "geometric" } else { "voronoi" };
                push("--family", family.into());
                push("--nodes", self.nodes.to_string());
            }
        }
        if !matches!(self.family, Family::ErdosRenyi { .. }) {
            // Nodes are about 1 / (sqrt(nodes) - 1) apart on the unit square.
            let spacing = 1.0 / ((self.nodes as f64).sqrt() - 1.0).max(1.0);
            push("--sensing-factor", format!("{:.3}", 5.0 * spacing));
            push("--comm-factor", format!("{:.3}", 10.0 * spacing));
        }
        args
    }
}

impl std::str::FromStr for Case {
    type Err = String;

    /// `NODES/ROBOTS[@EDGE_PROB]` (Erdős-Rényi; the edge probability defaults to ten over the
    /// nodes), `gridSIDE/ROBOTS` or `gridROWSxCOLS/ROBOTS`, `geometricNODES/ROBOTS`,
    /// `voronoiNODES/ROBOTS`.
    fn from_str(text: &str) -> Result<Case, String> {
        let bad = || {
            format!(
                "{text:?}: a case is NODES/ROBOTS[@EDGE_PROB] (Erdős-Rényi), gridSIDE/ROBOTS, gridROWSxCOLS/ROBOTS, \
                 geometricNODES/ROBOTS or voronoiNODES/ROBOTS, e.g. 1000/128@0.01 or grid64/256"
            )
        };
        let number = |t: &str| t.trim().parse::<usize>().map_err(|_| bad());
        let (sizes, edge_prob) = match text.split_once('@') {
            Some((sizes, p)) => (sizes, Some(p.parse::<f64>().map_err(|_| bad())?)),
            None => (text, None),
        };
        let (graph, robots) = sizes.split_once('/').ok_or_else(bad)?;
        let robots = number(robots)?;
        let graph = graph.trim();
        let (family, nodes) = if let Some(side) = graph.strip_prefix("grid") {
            let (rows, cols) = match side.split_once('x') {
                Some((rows, cols)) => (number(rows)?, number(cols)?),
                None => (number(side)?, number(side)?),
            };
            (Family::Grid { rows, cols }, rows.saturating_mul(cols))
        } else if let Some(nodes) = graph.strip_prefix("geometric") {
            (Family::Geometric, number(nodes)?)
        } else if let Some(nodes) = graph.strip_prefix("voronoi") {
            (Family::Voronoi, number(nodes)?)
        } else {
            let nodes = number(graph)?;
            (Family::ErdosRenyi { edge_prob: edge_prob.unwrap_or((10.0 / nodes.max(1) as f64).min(1.0)) }, nodes)
        };
        let edge_prob_ok = match family {
            Family::ErdosRenyi { edge_prob } => edge_prob > 0.0 && edge_prob <= 1.0,
            _ => edge_prob.is_none(),
        };
        if nodes < 2 || robots == 0 || robots > nodes || !edge_prob_ok {
            return Err(bad());
        }
        Ok(Case { family, nodes, robots })
    }
}

/// How a case is run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    InProcess,
    Processes,
}

/// One measured run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    /// The case as written on the command line (`1000/128@0.01`, `grid64/256`).
    pub case: String,
    pub algo: String,
    pub nodes: usize,
    pub edges: usize,
    pub robots: usize,
    pub mode: Mode,
    /// `hpr run`'s exit code.
    pub exit_code: i32,
    pub home: u32,
    pub violations: usize,
    pub steps: u32,
    pub end_reason: String,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub peak_mb: f64,
    pub radio_bytes: u64,
    pub messages: u64,
    pub deliveries: u64,
    pub rounds: u64,
    pub bytes_per_robot_per_item: f64,
    pub planning_s: f64,
}

/// What to run and how.
#[derive(Clone, Debug)]
pub struct Ladder {
    pub cases: Vec<Case>,
    /// The algorithm every run uses (`hpr run --algo`).
    pub algo: String,
    pub seed: u64,
    pub types: usize,
    /// Which cases also run as processes (`None`: those with at most `auto_processes` robots).
    pub processes: Option<bool>,
    pub auto_processes: usize,
    /// The `hpr` binary whose runs are measured (default: this one; scenarios are always
    /// generated by this one, so another build is measured on the same files).
    pub binary: Option<PathBuf>,
    /// A run still going after this long is killed and reported as such.
    pub timeout: Option<Duration>,
}

/// A run is killed when the machine's available memory falls below this many kilobytes, so a
/// benchmark of a build that does not scale cannot take the machine down with it.
const MEMORY_FLOOR_KB: u64 = 2 << 20;

/// Runs the ladder. Each row is handed to `report` as soon as it is measured.
pub fn run_ladder(ladder: &Ladder, dir: &Path, mut report: impl FnMut(&Row)) -> Result<Vec<Row>, ExitError> {
    let io = |what: String| move |e: std::io::Error| ExitError::failed(format!("{what}: {e}"));
    let generator = std::env::current_exe().map_err(io("finding the hpr binary".into()))?;
    let exe = ladder.binary.clone().unwrap_or_else(|| generator.clone());
    let Ladder { cases, seed, types, processes, auto_processes, .. } = ladder;
    std::fs::create_dir_all(dir).map_err(io(format!("creating {}", dir.display())))?;
    let mut rows = Vec::new();
    for case in cases {
        let name = case.label().replace(['/', '@'], "-");
        let file = dir.join(format!("scenario-{name}.toml"));
        let generated = Command::new(&generator)
            .arg("generate")
            .args(case.generate_args())
            .args(["--types", &types.to_string(), "--seed", &seed.to_string(), "-o"])
            .arg(&file)
            .stdout(std::process::Stdio::null())
            .status()
            .map_err(io("running hpr generate".into()))?;
        if !generated.success() {
            return Err(ExitError::failed(format!("hpr generate failed for {case:?}")));
        }
        let scenario = scenarios::load(&file).map_err(|e| ExitError::bad_input(e.to_string()))?;
        let edges = scenario.edges.len();
        let as_processes = processes.unwrap_or(case.robots <= *auto_processes);
        for mode in [Mode::InProcess, Mode::Processes] {
            if mode == Mode::Processes && !as_processes {
                continue;
            }
            let out = dir.join(format!(
                "run-{name}-{}-{}",
                ladder.algo,
                if mode == Mode::InProcess { "in-process" } else { "processes" }
            ));
            let _ = std::fs::remove_dir_all(&out);
            let run = Run { exe: &exe, scenario: &file, out: &out, mode, algo: &ladder.algo, timeout: ladder.timeout };
            let row = measure(&run, case, edges)?;
            report(&row);
            rows.push(row);
        }
    }
    Ok(rows)
}

/// One run to measure.
struct Run<'a> {
    exe: &'a Path,
    scenario: &'a Path,
    out: &'a Path,
    mode: Mode,
    algo: &'a str,
    timeout: Option<Duration>,
}

fn measure(run: &Run, case: &Case, edges: usize) -> Result<Row, ExitError> {
    let Run { exe, scenario, out, mode, algo, timeout } = *run;
    let (nodes, robots) = (case.nodes, case.robots);
    let mut command = Command::new(exe);
    command.arg("run").arg(scenario).arg("--out").arg(out).arg("-q").args(["--algo", algo]);
    if mode == Mode::InProcess {
        command.arg("--in-process");
    }
    let started = Instant::now();
    let child = command.spawn().map_err(|e| ExitError::failed(format!("running hpr run: {e}")))?;
    let pid = child.id() as libc::pid_t;
    let shm_before = shm_used_kb();
    let mut peak_kb = 0u64;
    let mut stopped = None;
    let (status, usage) = loop {
        if let Some(done) = try_wait4(pid)? {
            break done;
        }
        if stopped.is_none() {
            if timeout.is_some_and(|t| started.elapsed() > t) {
                stopped = Some("timeout");
            } else if available_kb().is_some_and(|kb| kb < MEMORY_FLOOR_KB) {
                stopped = Some("out_of_memory");
            }
            if stopped.is_some() {
                // SAFETY: signals a child of ours; its own children die with it (PDEATHSIG).
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        }
        if mode == Mode::Processes {
            let tree = tree_pss_kb(pid as u32) + shm_used_kb().saturating_sub(shm_before);
            peak_kb = peak_kb.max(tree);
        }
        // Often at first (a short run is over in a fraction of a second), then less (a sample
        // of a thousand processes costs a few milliseconds).
        let period = if mode == Mode::InProcess || started.elapsed() < Duration::from_secs(2) { 20 } else { 200 };
        std::thread::sleep(Duration::from_millis(period));
    };
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = timeval_s(usage.ru_utime) + timeval_s(usage.ru_stime);
    // Kilobytes on Linux: the peak of the run's biggest process (the launcher's children
    // included). In one process, the run's peak; as processes, a floor under the samples.
    let biggest_kb = usage.ru_maxrss as u64;
    peak_kb = if mode == Mode::InProcess { biggest_kb } else { peak_kb.max(biggest_kb) };
    let exit_code = if libc::WIFEXITED(status) { libc::WEXITSTATUS(status) } else { -1 };
    let summary: Option<serde_json::Value> =
        std::fs::read_to_string(out.join("summary.json")).ok().and_then(|text| serde_json::from_str(&text).ok());
    let get = |path: &[&str]| -> Option<&serde_json::Value> {
        let mut value = summary.as_ref()?;
        for key in path {
            value = value.get(key)?;
        }
        Some(value)
    };
    let number = |path: &[&str]| get(path).and_then(serde_json::Value::as_f64).unwrap_or(0.0);
    let radio_bytes = number(&["messages", "bytes"]) as u64;
    Ok(Row {
        case: case.label(),
        algo: algo.to_string(),
        nodes,
        edges,
        robots,
        mode,
        exit_code,
        home: number(&["robots_at_goal"]) as u32,
        violations: get(&["violations"]).and_then(|v| v.as_array()).map_or(0, Vec::len),
        steps: number(&["steps"]) as u32,
        end_reason: match stopped {
            Some(why) => why.to_string(),
            None => get(&["end_reason"]).and_then(|v| v.as_str()).unwrap_or("none").to_string(),
        },
        wall_s,
        cpu_s,
        peak_mb: peak_kb as f64 / 1024.0,
        radio_bytes,
        messages: number(&["messages", "sent"]) as u64,
        deliveries: number(&["messages", "delivered"]) as u64,
        rounds: number(&["messages", "rounds"]) as u64,
        bytes_per_robot_per_item: radio_bytes as f64 / (robots as f64 * (nodes + edges) as f64),
        planning_s: number(&["timing", "planning_ms"]) / 1e3,
    })
}

/// Waits for `pid` without blocking: its status and resource use (its own and every child's it
/// waited for) once it has exited.
fn try_wait4(pid: libc::pid_t) -> Result<Option<(i32, libc::rusage)>, ExitError> {
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value, and wait4 only writes into the two locals.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let got = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
    match got {
        0 => Ok(None),
        p if p == pid => Ok(Some((status, usage))),
        _ => Err(ExitError::failed(format!("waiting for hpr run: {}", std::io::Error::last_os_error()))),
    }
}

fn timeval_s(t: libc::timeval) -> f64 {
    t.tv_sec as f64 + t.tv_usec as f64 / 1e6
}

/// Proportional set size of `root` and its descendants, in kilobytes (shared pages split
/// between the processes that map them, so a thousand agents of one binary count it once).
fn tree_pss_kb(root: u32) -> u64 {
    let Ok(entries) = std::fs::read_dir("/proc") else { return 0 };
    let mut parent_of = Vec::new();
    for entry in entries.flatten() {
        let Some(pid) = entry.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else { continue };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else { continue };
        let ppid = stat.rsplit_once(')').and_then(|(_, rest)| rest.split_whitespace().nth(1)?.parse::<u32>().ok());
        if let Some(ppid) = ppid {
            parent_of.push((pid, ppid));
        }
    }
    let mut tree = vec![root];
    let mut added = true;
    while added {
        added = false;
        for &(pid, ppid) in &parent_of {
            if tree.contains(&ppid) && !tree.contains(&pid) {
                tree.push(pid);
                added = true;
            }
        }
    }
    tree.iter().map(|pid| pss_kb(*pid)).sum()
}

fn pss_kb(pid: u32) -> u64 {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/smaps_rollup")) else { return 0 };
    text.lines()
        .find_map(|line| line.strip_prefix("Pss:"))
        .and_then(|rest| rest.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// The machine's available memory, in kilobytes.
fn available_kb() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    text.lines().find_map(|l| l.strip_prefix("MemAvailable:"))?.trim().trim_end_matches("kB").trim().parse().ok()
}

/// Kilobytes in use on /dev/shm.
fn shm_used_kb() -> u64 {
    let Ok(path) = std::ffi::CString::new("/dev/shm") else { return 0 };
    // SAFETY: an all-zero statvfs is valid, and statvfs writes only into it.
    let mut stat: libc::statvfs = unsafe { std::mem::zeroed() };
    if unsafe { libc::statvfs(path.as_ptr(), &mut stat) } != 0 {
        return 0;
    }
    ((stat.f_blocks - stat.f_bfree) as u64 * stat.f_frsize as u64) / 1024
}

/// The table `hpr bench scale` prints.
pub fn header() -> String {
    format!(
        "{:<18} {:<8} {:>6} {:>7} {:>6} {:<11} {:>9} {:>8} {:>8} {:>9} {:>12} {:>9} {:>10} {:>7} {:>6}  {}",
        "case",
        "algo",
        "nodes",
        "edges",
        "robots",
        "mode",
        "home",
        "wall s",
        "cpu s",
        "peak MB",
        "radio bytes",
        "messages",
        "B/robot/it",
        "steps",
        "viol",
        "end"
    )
}

pub fn line(row: &Row) -> String {
    format!(
        "{:<18} {:<8} {:>6} {:>7} {:>6} {:<11} {:>9} {:>8.2} {:>8.2} {:>9.0} {:>12} {:>9} {:>10.2} {:>7} {:>6}  {}",
        row.case,
        row.algo,
        row.nodes,
        row.edges,
        row.robots,
        if row.mode == Mode::InProcess { "in-process" } else { "processes" },
        format!("{}/{}", row.home, row.robots),
        row.wall_s,
        row.cpu_s,
        row.peak_mb,
        row.radio_bytes,
        row.messages,
        row.bytes_per_robot_per_item,
        row.steps,
        row.violations,
        row.end_reason
    )
}

/// Where the ladder's scenarios and runs go by default.
pub fn default_dir() -> PathBuf {
    std::env::temp_dir().join(format!("hpr-bench-scale-{}", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_parse_with_and_without_an_edge_probability() {
        let er = |edge_prob| Family::ErdosRenyi { edge_prob };
        assert_eq!("400/64@0.02".parse::<Case>(), Ok(Case { family: er(0.02), nodes: 400, robots: 64 }));
        assert_eq!("1000/128".parse::<Case>(), Ok(Case { family: er(0.01), nodes: 1000, robots: 128 }));
        assert!("10/20".parse::<Case>().is_err(), "more robots than nodes");
        assert!("100x16".parse::<Case>().is_err());
        assert!("grid64/16@0.1".parse::<Case>().is_err(), "an edge probability is Erdős-Rényi's");
        assert_eq!(LADDER.split(',').filter_map(|c| c.parse::<Case>().ok()).count(), 8);
    }

    #[test]
    fn family_cases_parse_and_print_as_written() {
        let grid = "grid64/256".parse::<Case>().unwrap();
        assert_eq!(grid, Case { family: Family::Grid { rows: 64, cols: 64 }, nodes: 4096, robots: 256 });
        let wide = "grid32x64/16".parse::<Case>().unwrap();
        assert_eq!(wide.family, Family::Grid { rows: 32, cols: 64 });
        assert_eq!(wide.nodes, 2048);
        for text in ["grid64/256", "grid32x64/16", "geometric1000/256", "voronoi1000/256", "400/64@0.02"] {
            assert_eq!(text.parse::<Case>().unwrap().label(), text);
        }
        assert!("geometric/16".parse::<Case>().is_err());
        assert!("hex64/16".parse::<Case>().is_err());
    }

    #[test]
    fn map_like_rungs_sense_five_and_hear_ten_spacings() {
        let args = "grid64/256".parse::<Case>().unwrap().generate_args();
        let value = |flag: &str| args.iter().position(|a| a == flag).map(|i| args[i + 1].clone());
        assert_eq!(value("--sensing-factor").as_deref(), Some("0.079"));
        assert_eq!(value("--comm-factor").as_deref(), Some("0.159"));
        assert_eq!(value("--grid-removal").as_deref(), Some("0.3"));
        let er = "1000/128".parse::<Case>().unwrap().generate_args();
        assert!(!er.iter().any(|a| a == "--sensing-factor"), "Erdős-Rényi rungs keep the model's factors");
    }
}
