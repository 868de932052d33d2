//! The crates' dependency rules (ARCHITECTURE.md, "Crates and what they may depend on"), read
//! from `cargo tree`: a crate's dependency list tells what it does, and Cargo itself then keeps
//! an agent from naming the true graph or the run core from linking a transport.
//!
//! Each crate's dependencies are resolved for that crate alone (`cargo tree -p CRATE`), as
//! `cargo build -p CRATE` or `cargo test -p CRATE` builds it: features the binary turns on
//! elsewhere in the workspace (the bus's transports) do not count against a crate that does not
//! ask for them.

use std::collections::BTreeSet;
use std::process::Command;

/// The packages `krate` depends on through normal dependencies (not dev, not build), down to
/// `depth` levels (`None`: all).
fn dependencies(krate: &str, depth: Option<usize>) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut command = Command::new(cargo);
    command.args(["tree", "--offline", "-e", "normal", "--prefix", "none", "-p", krate]);
    if let Some(depth) = depth {
        command.arg("--depth").arg(depth.to_string());
    }
    let output = command.current_dir(env!("CARGO_MANIFEST_DIR")).output().expect("cargo tree");
    assert!(output.status.success(), "cargo tree -p {krate}: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .skip(1)
        .filter_map(|line| line.split_whitespace().next().map(str::to_string))
        .collect()
}

struct Graph;

impl Graph {
    fn load() -> Graph {
        Graph
    }

    fn closure(&self, name: &str) -> BTreeSet<String> {
        dependencies(name, None)
    }

    fn direct(&self, name: &str) -> BTreeSet<String> {
        dependencies(name, Some(1))
    }
}

/// `crate` may not depend on any of `forbidden`, directly or not.
fn never(graph: &Graph, krate: &str, forbidden: &[&str], why: &str) -> Vec<String> {
    let closure = graph.closure(krate);
    forbidden
        .iter()
        .filter(|f| closure.contains(**f))
        .map(|f| format!("{krate} depends on {f} (through its dependencies or directly): {why}"))
        .collect()
}

#[test]
fn every_crate_depends_only_on_what_it_needs() {
    let graph = Graph::load();
    let transports = ["iceoryx2", "zenoh", "tokio"];
    let shell = ["clap", "anyhow", "resvg", "indicatif", "tracing-subscriber"];
    let mut broken = Vec::new();
    // The pure core: no transport, no shell, no other side of the model.
    for pure in ["tcgre", "protocol", "scenarios", "world", "agent"] {
        broken.extend(never(&graph, pure, &transports, "the pure crates are state machines fed with values"));
        broken.extend(never(&graph, pure, &shell, "the pure crates have no command line or pictures"));
        broken.extend(never(&graph, pure, &["bus", "sim", "procs", "experiment", "viz", "hpr"], "nothing above it"));
    }
    broken.extend(never(&graph, "agent", &["world", "scenarios"], "an agent never names the true graph"));
    broken.extend(never(&graph, "world", &["agent"], "the world does not run the robots' decisions"));
    // The run core: the bus's traits only.
    broken.extend(never(&graph, "sim", &transports, "the run core needs no transport: the bus without features"));
    broken.extend(never(&graph, "sim", &shell, "the run core has no command line or renderer"));
    broken.extend(never(&graph, "sim", &["procs", "experiment", "viz", "hpr"], "sim is below them"));
    // Sweeps: handed a runner, so no transport; charts through viz.
    broken.extend(never(&graph, "experiment", &transports, "a sweep is handed its runner"));
    broken.extend(never(&graph, "experiment", &["procs", "hpr", "clap", "anyhow"], "a sweep is a library"));
    broken.extend(never(&graph, "procs", &["experiment", "viz", "hpr", "clap", "resvg"], "processes only"));
    broken.extend(never(&graph, "viz", &["sim", "procs", "experiment", "hpr", "bus"], "pictures of outputs"));
    // The Python wheel: the run core and PyO3, nothing of the transports or the shell.
    broken.extend(never(&graph, "hpr-sim-py", &transports, "the wheel is the simulation core (no transport)"));
    broken.extend(never(&graph, "hpr-sim-py", &shell, "the wheel has no command line or renderer"));
    broken.extend(never(&graph, "hpr-sim-py", &["procs", "experiment", "viz", "hpr"], "the wheel is built on sim"));
    // Only the binary holds the command line, and only it turns errors into untyped ones
    // (Zenoh itself uses anyhow inside the bus's closure: only direct dependencies count).
    for library in ["bus", "viz"] {
        broken.extend(never(&graph, library, &["clap"], "only the binary (hpr) parses arguments"));
    }
    for library in ["tcgre", "protocol", "scenarios", "world", "agent", "bus", "sim", "procs", "experiment", "viz"] {
        if graph.direct(library).contains("anyhow") {
            broken.push(format!("{library} uses anyhow: library crates return typed errors (thiserror)"));
        }
    }
    // An agent knows the messages and the solvers, nothing else of the project.
    let agent_may: BTreeSet<String> = ["protocol", "tcgre", "serde", "thiserror"].map(String::from).into();
    if !graph.direct("agent").is_subset(&agent_may) {
        broken.push(format!("agent depends on {:?}; it may depend on {agent_may:?}", graph.direct("agent")));
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

#[test]
fn the_in_process_tests_build_without_the_binary_or_a_transport() {
    let manifest = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/Cargo.toml")).unwrap();
    for line in manifest.lines() {
        let name = line.split(['.', ' ', '=']).next().unwrap_or("");
        assert!(!["hpr", "procs", "bus"].contains(&name), "the tests crate depends on {name}: {line}");
    }
}
