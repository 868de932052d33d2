//! Writing the TOML scenario format: a pure function of the scenario, floats in Rust's
//! shortest round-trip form, so that reading it back gives the same scenario.

use std::fmt::Write as _;

use super::FORMAT_VERSION;
use crate::model::{LossModel, Point, RunParams, Scenario};

/// A float in Rust's shortest round-trip form, always TOML-float shaped (`1.0`, `1e-7`).
pub(super) fn float(value: f64) -> String {
    if value.is_nan() {
        "nan".to_string()
    } else if value.is_infinite() {
        if value > 0.0 { "inf" } else { "-inf" }.to_string()
    } else {
        format!("{value:?}")
    }
}

fn floats(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| float(v)).collect();
    format!("[{}]", items.join(", "))
}

/// A TOML basic string.
pub(super) fn quoted(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Writes `scenario` in the TOML format. The output depends only on the scenario, so it is
/// what [`Scenario::fingerprint`] hashes.
pub fn to_toml(scenario: &Scenario) -> String {
    let mut out = String::new();
    let _ = write_toml(scenario, &mut out);
    out
}

/// The sections of the file in order, each followed by a blank line (the optional `file_ids`
/// and `lonlat` only when the scenario has them; `[params]` last, without one).
fn write_toml(s: &Scenario, out: &mut String) -> std::fmt::Result {
    write_header(s, out)?;
    write_types(s, out)?;
    write_nodes(s, out)?;
    if let Some(ids) = &s.file_ids {
        write_file_ids(ids, out)?;
    }
    if let Some(points) = &s.lonlat {
        write_lonlat(points, out)?;
    }
    write_edges(s, out)?;
    write_robots(s, out)?;
    write_params(&s.params, out)
}

/// The comment naming the format, its version, the scenario's name and side.
fn write_header(s: &Scenario, out: &mut String) -> std::fmt::Result {
    writeln!(out, "# HPR-TCGRE scenario; the format is described in docs/scenario-format.md.")?;
    writeln!(out, "format = {FORMAT_VERSION}")?;
    writeln!(out, "name = {}", quoted(&s.name))?;
    writeln!(out, "side = {}", float(s.side))?;
    writeln!(out)
}

/// The robot types, one inline table a line.
fn write_types(s: &Scenario, out: &mut String) -> std::fmt::Result {
    writeln!(out, "# Robot types; beta[j] applies when a robot of this type is supported by type j.")?;
    writeln!(out, "types = [")?;
    for t in &s.types {
        writeln!(
            out,
            "  {{ name = {}, kappa = {}, rho = {}, sigma = {}, tau = {}, beta = {}, gamma = {} }},",
            quoted(&t.name),
            float(t.kappa),
            float(t.rho),
            float(t.sigma),
            float(t.tau),
            floats(&t.beta),
            float(t.gamma)
        )?;
    }
    writeln!(out, "]")?;
    writeln!(out)
}

/// The nodes' coordinates, one a line with its id, or `n_nodes` for a scenario without them.
fn write_nodes(s: &Scenario, out: &mut String) -> std::fmt::Result {
    match &s.coordinates {
        Some(points) => {
            writeln!(out, "# [x, y] per node; a node's id is its position in this list.")?;
            writeln!(out, "nodes = [")?;
            for (node, p) in points.iter().enumerate() {
                writeln!(out, "  [{}, {}], # {node}", float(p.x), float(p.y))?;
            }
            writeln!(out, "]")?;
        }
        None => {
            writeln!(out, "# No coordinates: this scenario can be solved but not simulated.")?;
            writeln!(out, "n_nodes = {}", s.n_nodes)?;
        }
    }
    writeln!(out)
}

/// Each node's id in the graph file it was imported from.
fn write_file_ids(ids: &[String], out: &mut String) -> std::fmt::Result {
    writeln!(out, "# Each node's id in the graph file it was imported from (hpr import).")?;
    writeln!(out, "file_ids = [")?;
    for (node, id) in ids.iter().enumerate() {
        writeln!(out, "  {}, # {node}", quoted(id))?;
    }
    writeln!(out, "]")?;
    writeln!(out)
}

/// Each node's longitude and latitude, as the imported graph had them.
fn write_lonlat(points: &[Point], out: &mut String) -> std::fmt::Result {
    writeln!(out, "# [longitude, latitude] in degrees per node, as the imported graph had them.")?;
    writeln!(out, "lonlat = [")?;
    for (node, p) in points.iter().enumerate() {
        writeln!(out, "  [{}, {}], # {node}", float(p.x), float(p.y))?;
    }
    writeln!(out, "]")?;
    writeln!(out)
}

/// The edges, one inline table a line, with only the fields an edge has.
fn write_edges(s: &Scenario, out: &mut String) -> std::fmt::Result {
    writeln!(out, "# Undirected edges; a non-empty support list makes an edge risky.")?;
    writeln!(out, "edges = [")?;
    for e in &s.edges {
        write!(out, "  {{ u = {}, v = {}", e.u, e.v)?;
        if !e.support.is_empty() {
            let support: Vec<String> = e.support.iter().map(|n| n.to_string()).collect();
            write!(out, ", support = [{}]", support.join(", "))?;
        }
        if let Some(cost) = &e.cost {
            write!(out, ", cost = {}", floats(cost))?;
        }
        if let Some(c_hat) = &e.c_hat {
            let rows: Vec<String> = c_hat.iter().map(|row| floats(row)).collect();
            write!(out, ", c_hat = [{}]", rows.join(", "))?;
        }
        if let Some(length) = e.length {
            write!(out, ", length = {}", float(length))?;
        }
        writeln!(out, " }},")?;
    }
    writeln!(out, "]")?;
    writeln!(out)
}

/// The robots, one inline table a line with its id.
fn write_robots(s: &Scenario, out: &mut String) -> std::fmt::Result {
    writeln!(out, "robots = [")?;
    for (robot_idx, r) in s.robots.iter().enumerate() {
        writeln!(out, "  {{ type = {}, start = {}, goal = {} }}, # robot {robot_idx}", r.robot_type, r.start, r.goal)?;
    }
    writeln!(out, "]")?;
    writeln!(out)
}

/// The `[params]` table: every parameter of the paper, the radio's only when set.
fn write_params(p: &RunParams, out: &mut String) -> std::fmt::Result {
    writeln!(out, "[params]")?;
    writeln!(out, "sensing_factor = {}", float(p.sensing_factor))?;
    writeln!(out, "comm_factor = {}", float(p.comm_factor))?;
    match p.step_limit {
        Some(limit) => writeln!(out, "step_limit = {limit}")?,
        None => writeln!(out, "# step_limit defaults to 5 * n_nodes")?,
    }
    writeln!(out, "alpha = {}", float(p.alpha))?;
    writeln!(out, "candidate_cap = {}", p.candidate_cap)?;
    writeln!(out, "epsilon = {}", float(p.epsilon))?;
    if p.seed <= i64::MAX as u64 {
        writeln!(out, "seed = {}", p.seed)?;
    } else {
        writeln!(out, "seed = \"{}\"", p.seed)?;
    }
    writeln!(out, "finished_robots_support = {}", p.finished_robots_support)?;
    writeln!(out, "loss_probability = {}", float(p.loss_probability))?;
    writeln!(out, "horizon = {}", p.horizon)?;
    // The radio options beyond the paper are written only when set, so that the fingerprint
    // of every scenario that does not use them is what it was before they existed.
    if p.loss_model != LossModel::Uniform {
        writeln!(out, "loss_model = {}", quoted(p.loss_model.name()))?;
    }
    if p.radio_budget_bytes != 0 {
        writeln!(out, "radio_budget_bytes = {}", p.radio_budget_bytes)?;
    }
    if p.radio_delay_steps != 0 {
        writeln!(out, "radio_delay_steps = {}", p.radio_delay_steps)?;
    }
    Ok(())
}
