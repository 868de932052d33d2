//! The TOML scenario format (docs/scenario-format.md): [`parse_toml`] and its inverse
//! [`to_toml`].
//!
//! Parsing walks toml's spanned document tree ([`toml::de::DeTable`]) by hand instead of
//! deriving serde, so that every error, from a misspelt key to a node that does not exist,
//! names the file, the line and the field path. Every value read records where it was, and
//! the shared validator ([`crate::validate()`]) looks its paths up there.
//!
//! **Invariant:** `parse_toml(&to_toml(s), _) == Ok(s)` for every valid scenario `s`: floats are
//! written in Rust's shortest round-trip form and read back exactly.
//!
//! [`parse_toml`] is in `read.rs`, [`to_toml`] in `write.rs`; this file holds what both
//! follow: the format's version and field names, and the defaults of what a file may leave out.

mod read;
mod write;

use std::path::Path;

use crate::model::RobotType;

pub use read::parse_toml;
pub use write::to_toml;

/// The version of the TOML format this build reads and writes (the `format` key).
pub const FORMAT_VERSION: i64 = 1;

const ROOT_FIELDS: &[&str] =
    &["format", "name", "side", "n_nodes", "nodes", "file_ids", "lonlat", "types", "edges", "robots", "params"];
const TYPE_FIELDS: &[&str] = &["name", "kappa", "rho", "sigma", "tau", "beta", "gamma"];
const EDGE_FIELDS: &[&str] = &["u", "v", "support", "cost", "c_hat", "length"];
const ROBOT_FIELDS: &[&str] = &["type", "start", "goal"];
/// The keys of a scenario's `[params]` table.
pub const PARAM_FIELDS: &[&str] = &[
    "sensing_factor",
    "comm_factor",
    "step_limit",
    "alpha",
    "candidate_cap",
    "epsilon",
    "seed",
    "finished_robots_support",
    "loss_probability",
    "horizon",
    "loss_model",
    "radio_budget_bytes",
    "radio_delay_steps",
];

/// The robot type used when a scenario has no `types`, and the defaults of each type field:
/// docs/model.md section 2's ground robot.
pub fn default_robot_type(n_types: usize) -> RobotType {
    RobotType {
        name: "ground".to_string(),
        kappa: 1.0,
        rho: 3.0,
        sigma: 1.0,
        tau: 1.0,
        beta: vec![0.5; n_types],
        gamma: 0.1,
    }
}

/// The scenario name used when the file gives none: its file stem.
pub(crate) fn name_from_origin(origin: &str) -> String {
    Path::new(origin)
        .file_stem()
        .and_then(|stem| stem.to_str())
        .filter(|stem| !stem.is_empty())
        .unwrap_or("scenario")
        .to_string()
}

/// What `radio_delay_steps` must be.
pub(crate) const RADIO_DELAY: &str = "a step count (an integer from 0 to 1000)";

#[cfg(test)]
mod tests {
    use super::write::{float, quoted};
    use super::*;
    use crate::model::{RobotSpec, RunParams};

    #[test]
    fn floats_are_written_as_toml_floats() {
        assert_eq!(float(1.0), "1.0");
        assert_eq!(float(0.1), "0.1");
        assert_eq!(float(1e-7), "1e-7");
        assert_eq!(float(1e20), "1e20");
        assert_eq!(float(-0.0), "-0.0");
    }

    #[test]
    fn strings_are_escaped() {
        assert_eq!(quoted("a\"b\\c\n\u{7}"), "\"a\\\"b\\\\c\\n\\u0007\"");
    }

    #[test]
    fn minimal_scenario_uses_defaults() {
        let text = "nodes = [[0, 0], [1, 0]]\nedges = [{ u = 0, v = 1 }]\nrobots = [{ start = 0, goal = 1 }]\n";
        let scenario = parse_toml(text, "dir/minimal.toml").unwrap();
        assert_eq!(scenario.name, "minimal");
        assert_eq!(scenario.side, 1.0);
        assert_eq!(scenario.types, vec![default_robot_type(1)]);
        assert_eq!(scenario.params, RunParams::default());
        assert_eq!(scenario.robots, vec![RobotSpec { robot_type: 0, start: 0, goal: 1 }]);
        assert_eq!(parse_toml(&to_toml(&scenario), "x").unwrap(), scenario);
    }

    #[test]
    fn beta_may_be_one_number() {
        let text = "nodes = [[0, 0], [1, 0]]\nedges = [{ u = 0, v = 1 }]\nrobots = [{ start = 0, goal = 1 }]\n\
                    [[types]]\nbeta = 0.25\n[[types]]\nname = \"b\"\n";
        let scenario = parse_toml(text, "x.toml").unwrap();
        assert_eq!(scenario.types[0].beta, vec![0.25, 0.25]);
        assert_eq!(scenario.types[1].beta, vec![0.5, 0.5]);
    }

    #[test]
    fn tables_may_be_written_as_arrays_of_tables() {
        let inline = "nodes = [[0, 0], [1, 0]]\nedges = [{ u = 0, v = 1, support = [0] }]\n\
                      robots = [{ type = 0, start = 0, goal = 1 }]\n";
        let tables = "nodes = [[0.0, 0.0], [1.0, 0.0]]\n\
                      [[robots]]\nstart = 0\ngoal = 1\n\
                      [[edges]]\nsupport = [0]\nv = 1\nu = 0\n";
        assert_eq!(parse_toml(inline, "x.toml").unwrap(), parse_toml(tables, "x.toml").unwrap());
    }

    #[test]
    fn large_seeds_round_trip_as_strings() {
        let text = "nodes = [[0, 0], [1, 0]]\nedges = [{ u = 0, v = 1 }]\nrobots = [{ start = 0, goal = 1 }]\n\
                    [params]\nseed = \"18446744073709551615\"\n";
        let scenario = parse_toml(text, "x.toml").unwrap();
        assert_eq!(scenario.params.seed, u64::MAX);
        assert_eq!(parse_toml(&to_toml(&scenario), "x").unwrap(), scenario);
    }
}
