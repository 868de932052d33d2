//! A scenario from a graph read from a file ([`GraphData`]), and what was done to get it.
//!
//! 1. **Coordinates** from each node's `pos` (`[x, y]`) or `x` and `y` (numbers, or strings
//!    holding numbers: osmnx writes every attribute as a string). Longitude/latitude (the graph's
//!    `crs` names EPSG:4326, or [`Coordinates::LonLat`] is asked for) are projected to metres,
//!    equirectangular about the mean latitude (`x = R (lon - lon0) cos(lat0)`,
//!    `y = R (lat - lat0)`, R = 6,371,008.8 m): good to a fraction of a percent across a city.
//! 2. **Edges**: self-loops dropped; a directed or multigraph collapsed to an undirected simple
//!    graph, keeping of each node pair's edges the cheapest (the first among equals).
//! 3. **The largest connected component** is kept (ties: the one holding the earliest node);
//!    the others are dropped, and said so.
//! 4. **Scale**: shifted so the smallest x and y are 0 and scaled so the larger extent is the
//!    scenario's side (1 by default), unless the graph is an hpr export (it has a `side`
//!    attribute), which is taken as it is, or `keep_units` keeps the file's units.
//! 5. **Lengths**: the base length `b_e` is the length attribute (`weight`, else `length`,
//!    else the Euclidean length; or the one named by [`ImportOptions::length_attr`]), scaled
//!    with the coordinates so costs and distances stay in one unit (Alg. 1 adds them); a note
//!    names the attribute used and any other of the two the edges have. Per-type costs derive
//!    from it as for any scenario (docs/model.md section 2). Explicit per-type costs (`cost_0`, ...,
//!    `c_hat_R_S`, or the lists `cost`/`c_hat` of hpr's first export format) are kept, scaled
//!    alike.
//! 6. **Where nodes came from**: each kept node's id in the file (or its `file_id` attribute,
//!    which hpr's exports write) becomes [`Scenario::file_ids`] unless every id is the node's
//!    index; longitude/latitude (projected ones, or `lon`/`lat` attributes) become
//!    [`Scenario::lonlat`]. An export writes both back, so OSM ids and degrees survive
//!    import, export and import again.
//! 7. **Risky edges** from the `risky` (boolean) and `support` (node ids) attributes where any
//!    edge has one; a risky edge without a support node gets one drawn as in docs/model.md section 7.
//!    Without such attributes, `risky_fraction` of the edges are drawn risky exactly as the
//!    generator draws them (its steps 3-4), then the robots (its steps 5-6), from the seed.
//!
//! [`import_graph`] runs the steps in the order 1, 2, 3, 6, 4, 5, 7, then places the robots,
//! each a method of one `Import` (the input and the notes so far) that adds its sentences to
//! [`Imported::notes`] in that order: steps 1 and 4 are in `coordinates.rs`, 2 and 5 in
//! `edges.rs`, 3 and 6 in `component.rs`, 7 and the robots in `robots.rs`.

mod component;
mod coordinates;
mod edges;
mod robots;

use super::{attr, element_error, Attr, GraphData, Place};
use crate::error::{InvalidKind, ScenarioError};
use crate::generate::{default_types, rng_for_seed};
use crate::model::{RunParams, Scenario};
use crate::validate::validate;

/// The Earth's mean radius in metres (IUGG).
pub const EARTH_RADIUS_M: f64 = 6_371_008.8;

/// How to read node coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Coordinates {
    /// Longitude/latitude if the graph's `crs` attribute names EPSG:4326 (as osmnx writes),
    /// planar otherwise.
    #[default]
    Auto,
    LonLat,
    Planar,
}

/// The length attribute that means "the straight-line length".
pub const EUCLIDEAN: &str = "euclidean";

#[derive(Clone, Debug)]
pub struct ImportOptions {
    pub n_robots: usize,
    pub n_types: usize,
    /// The fraction of edges drawn risky when no edge has `risky` or `support`.
    pub risky_fraction: f64,
    pub seed: u64,
    /// The edge attribute holding the base length; `None`: `weight`, else `length`, else the
    /// Euclidean length; [`EUCLIDEAN`]: the Euclidean length.
    pub length_attr: Option<String>,
    pub coordinates: Coordinates,
    /// The side to scale to; `None`: the file's `side` (hpr exports, then no scaling), else 1.
    pub side: Option<f64>,
    /// Keep the file's units (metres for longitude/latitude): shifted, not scaled.
    pub keep_units: bool,
    pub name: Option<String>,
    pub params: RunParams,
    /// Where to place the robots (a MovingAI `.scen`) instead of drawing them.
    pub placements: Option<Placements>,
}

/// Start/goal pairs for the robots, by the file ids of their nodes, each with the line it is
/// on in `origin`. Robot `i` takes the `i`-th usable pair: pairs whose start or goal is outside
/// the kept component, whose goal is their start, or whose start or goal an earlier robot
/// already has, are skipped (a scenario's robots have distinct starts and distinct goals).
#[derive(Clone, Debug, PartialEq)]
pub struct Placements {
    pub origin: String,
    pub pairs: Vec<(usize, String, String)>,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            n_robots: 1,
            n_types: 1,
            risky_fraction: 0.2,
            seed: 0,
            length_attr: None,
            coordinates: Coordinates::Auto,
            side: None,
            keep_units: false,
            name: None,
            params: RunParams::default(),
            placements: None,
        }
    }
}

/// An imported scenario, what was done to make it (one sentence each), and the file's id of
/// every scenario node.
#[derive(Clone, Debug)]
pub struct Imported {
    pub scenario: Scenario,
    pub notes: Vec<String>,
    pub node_ids: Vec<String>,
}

/// An attribute of the wrong type.
fn wrong_type(origin: &str, place: &Place, attribute: &str, expected: &'static str, found: &Attr) -> ScenarioError {
    element_error(origin, place, attribute, InvalidKind::WrongType { expected, found: found.describe() })
}

/// An attribute's value as a finite number.
fn number(origin: &str, node_or_edge: &Place, name: &str, value: &Attr) -> Result<f64, ScenarioError> {
    let number = value.as_number().ok_or_else(|| wrong_type(origin, node_or_edge, name, "a number", value))?;
    if !number.is_finite() {
        return Err(element_error(origin, node_or_edge, name, InvalidKind::NonFinite { value: number }));
    }
    Ok(number)
}

/// One import under way: what it reads, and what it has said it did so far.
struct Import<'a> {
    data: &'a GraphData,
    options: &'a ImportOptions,
    origin: &'a str,
    notes: Vec<String>,
}

/// Imports `data` (read from `origin`) as a scenario.
pub fn import_graph(data: &GraphData, options: &ImportOptions, origin: &str) -> Result<Imported, ScenarioError> {
    let mut import = Import { data, options, origin, notes: Vec::new() };
    import.read()?;
    let positions = import.positions()?; // 1
    let pairs = import.one_edge_per_pair(&positions.planar)?; // 2
    let component = import.largest_component(&pairs.order); // 3
    let origins = import.node_origins(&positions, &component)?; // 6
    let frame = import.frame(&component.kept_positions(&positions.planar), positions.lonlat)?; // 4
    let (mut edges, sources) = import.edge_specs(&pairs, &component.new_index, &frame)?; // 5
    let n_nodes = frame.coordinates.len();
    import.check_robot_count(n_nodes)?;
    let mut rng = rng_for_seed(options.seed);
    import.risky_edges(&mut rng, &mut edges, &sources, &component.new_index, n_nodes)?; // 7
    let robots = import.robots(&mut rng, &component.new_index, n_nodes)?;
    let scenario = Scenario {
        name: import.name(),
        side: frame.side,
        n_nodes,
        coordinates: Some(frame.coordinates),
        file_ids: origins.file_ids,
        lonlat: origins.lonlat,
        edges,
        types: default_types(options.n_types),
        robots,
        params: options.params.clone(),
    };
    validate(&scenario, origin)?;
    Ok(Imported { scenario, notes: import.notes, node_ids: component.node_ids })
}

impl Import<'_> {
    /// An error about the graph as a whole (`field` is `nodes`, `edges` or `robots`).
    fn top(&self, field: &str, kind: InvalidKind) -> ScenarioError {
        ScenarioError::Invalid { origin: self.origin.to_string(), line: None, field: field.to_string(), kind }
    }

    /// Refuses a graph without nodes and says what was read.
    fn read(&mut self) -> Result<(), ScenarioError> {
        let data = self.data;
        if data.nodes.is_empty() {
            return Err(self.top("nodes", InvalidKind::NoNodes));
        }
        let kind = match (data.directed, data.multigraph) {
            (false, false) => "graph",
            (true, false) => "directed graph",
            (false, true) => "multigraph",
            (true, true) => "directed multigraph",
        };
        self.notes.push(format!("read {} nodes and {} edges ({kind})", data.nodes.len(), data.edges.len()));
        Ok(())
    }

    /// The scenario's name: the one asked for, else the graph's `name`, else the file's stem.
    fn name(&self) -> String {
        let name = self.options.name.clone().or_else(|| match attr(&self.data.graph, "name") {
            Some(Attr::Text(name)) if !name.is_empty() => Some(name.clone()),
            _ => None,
        });
        name.unwrap_or_else(|| crate::toml_format::name_from_origin(self.origin))
    }
}

/// The attributes taken as edge lengths by default, in order of preference.
pub const LENGTH_NAMES: [&str; 2] = ["weight", "length"];

/// `x` to 4 significant digits, for the notes.
fn significant(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let magnitude = x.abs().log10().floor() as i32;
    if (-4..6).contains(&magnitude) {
        let decimals = (3 - magnitude).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// The plural ending of `count` things.
fn plural(count: usize) -> &'static str {
    if count == 1 {
        ""
    } else {
        "s"
    }
}
