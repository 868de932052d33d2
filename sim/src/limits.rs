//! What a run will need, and refusing up front the runs this machine cannot hold, so that a run
//! too big ends at once (the binary's exit 2) and a message naming the limit, instead of being killed for
//! memory an hour in.
//!
//! The model is an upper bound of the big items, with factors measured on the scale ladder
//! (`hpr bench scale`): every robot holding the whole map (about 20 bytes per edge and 40 per
//! node, the edge descriptions once per process), the world's record of every map (two bits per
//! node and one per edge per robot), a leader's distance tables (at most
//! `RhocaOptions::table_budget` entries, plus one table per robot), a fixed cost per agent, and
//! for processes each agent's own edge descriptions and a fixed cost per process and its
//! shared-memory buffers. At 1000 robots on 10,000 nodes it says 3.2 GB in one
//! process; the run's peak was 3.0 GB.

use scenarios::Scenario;

/// A scenario or a scenario file that this machine cannot hold: what it needs and what is
/// available, in words.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct TooBig(pub String);

/// Bytes per robot that do not depend on the map (agent, exchange, world state, frames).
const PER_ROBOT: u64 = 24 << 10;
/// Bytes of one agent process besides its map and edge descriptions: binary pages it does not
/// share, thread stacks, its bus segments, a frame being decoded. Measured at 10,000 nodes (64
/// agents, every robot knowing all 50,000 edges by the end): the median agent's peak 4.3 MB,
/// of which about 3 MB are its map and descriptions; 3.4 MB at the last sample. An agent
/// process's edge pool keeps no index (`agent::pool::EdgePool::private`), its bus gives back
/// the pages long frames left in shared memory, it decodes rounds in place a message at a time
/// into compact edge lists and encodes its answers into the sample, so 10,000 nodes with 1000 agent processes
/// peaked at 8.0 GB summed (12.2 GB before; this model, with its slack: 10.7 GB).
const PER_PROCESS: u64 = 3 << 20;
/// Bytes per distance-table entry.
const PER_TABLE_ENTRY: u64 = 24;
/// Room left to everything the model does not count (allocator slack, transient messages).
const SLACK: f64 = 1.5;

/// The estimate for a scenario: in one process, or as one world and an agent process per robot.
pub fn estimate_bytes(scenario: &Scenario, processes: bool) -> u64 {
    let robots = scenario.robots.len() as u64;
    let nodes = scenario.n_nodes as u64;
    let edges = scenario.edges.len() as u64;
    let map = 20 * edges + 40 * nodes;
    let descriptions = (6 + 9 * scenario.n_types() as u64) * edges;
    let record = robots * (2 * nodes + edges) / 8;
    let tables = (tcgre::rhoca::DEFAULT_TABLE_BUDGET as u64 + robots * nodes * 2) * PER_TABLE_ENTRY;
    let base = if processes { robots * (map + descriptions + PER_PROCESS) } else { robots * map + descriptions };
    ((base + record + tables + robots * PER_ROBOT) as f64 * SLACK) as u64
}

/// Bytes of memory per byte of scenario file while it is read (TOML parsing holds the whole
/// document as a tree): measured 62 (a 39 MB file took 2.4 GB) and 134 (50 MB took 6.7 GB).
const PARSE_BYTES_PER_FILE_BYTE: u64 = 150;

/// Refuses a scenario file too big to read on this machine (exit 2), before reading it.
pub fn check_file_fits(path: &std::path::Path) -> Result<(), TooBig> {
    let (Ok(meta), Some(available)) = (std::fs::metadata(path), available_bytes()) else { return Ok(()) };
    let needed = meta.len().saturating_mul(PARSE_BYTES_PER_FILE_BYTE);
    if needed <= available {
        return Ok(());
    }
    Err(TooBig(format!(
        "{}: a scenario file of {:.0} MB needs about {:.1} GB to read, and the machine has {:.1} GB available",
        path.display(),
        meta.len() as f64 / 1e6,
        needed as f64 / 1e9,
        available as f64 / 1e9
    )))
}

/// The memory this machine has available now (`MemAvailable`), if it can be read.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb: u64 = text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// Refuses a run whose estimate exceeds what the machine has available (exit 2).
pub fn check_fits(scenario: &Scenario, processes: bool) -> Result<(), TooBig> {
    let Some(available) = available_bytes() else { return Ok(()) };
    check_fits_within(scenario, processes, available)
}

pub fn check_fits_within(scenario: &Scenario, processes: bool, available: u64) -> Result<(), TooBig> {
    let needed = estimate_bytes(scenario, processes);
    if needed <= available {
        return Ok(());
    }
    let gb = |b: u64| b as f64 / 1e9;
    let how = if processes { "as processes" } else { "in one process" };
    let advice = if processes { "; try --in-process, which shares what robots know" } else { "" };
    Err(TooBig(format!(
        "this run needs about {:.1} GB {how} ({} robots, each may hold a map of {} nodes and {} edges), \
         and the machine has {:.1} GB available: use fewer robots or a smaller graph{advice}",
        gb(needed),
        scenario.robots.len(),
        scenario.n_nodes,
        scenario.edges.len(),
        gb(available)
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenarios::generate::{generate, GeneratorConfig};

    #[test]
    fn a_run_that_does_not_fit_is_refused_naming_the_limit() {
        let scenario = generate(&GeneratorConfig { n_nodes: 200, n_robots: 100, ..GeneratorConfig::default() });
        let needed = estimate_bytes(&scenario, false);
        assert!(check_fits_within(&scenario, false, needed).is_ok());
        let TooBig(refused) = check_fits_within(&scenario, false, needed - 1).unwrap_err();
        assert!(refused.contains("100 robots") && refused.contains("GB available"), "{refused}");
        assert!(estimate_bytes(&scenario, true) > needed, "processes need more than one process");
    }

    #[test]
    fn the_ladder_fits_this_kind_of_machine() {
        // 1000 robots on 10,000 nodes, as measured: a 3.0 GB peak in one process.
        let config = GeneratorConfig {
            n_nodes: 10_000,
            edge_prob: 0.001,
            n_robots: 1000,
            n_types: 3,
            seed: 3,
            ..Default::default()
        };
        let scenario = generate(&config);
        let needed = estimate_bytes(&scenario, false);
        assert!((2_500_000_000..6_000_000_000).contains(&needed), "{needed}");
        // As processes: 8.0-8.3 GB measured (`hpr bench scale --cases 10000/1000@0.001
        // --processes always`); the estimate is above it and within this machine's 24 GB.
        let as_processes = estimate_bytes(&scenario, true);
        assert!((8_300_000_000..20_000_000_000).contains(&as_processes), "{as_processes}");
    }
}
