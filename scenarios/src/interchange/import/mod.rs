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

use std::collections::{HashMap, HashSet};

use petgraph::unionfind::UnionFind;

use super::{attr, element_error, Attr, EdgeData, GraphData, NodeData};
use crate::error::{InvalidKind, ScenarioError};
use crate::generate::{default_types, draw_risky_edges, draw_robots, draw_support, neighbourhoods, rng_for_seed};
use crate::model::{EdgeSpec, Point, RobotSpec, RunParams, Scenario};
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

fn wrong_type(
    origin: &str,
    place: &super::Place,
    attribute: &str,
    expected: &'static str,
    found: &Attr,
) -> ScenarioError {
    element_error(origin, place, attribute, InvalidKind::WrongType { expected, found: found.describe() })
}

fn number(origin: &str, node_or_edge: &super::Place, name: &str, value: &Attr) -> Result<f64, ScenarioError> {
    let number = value.as_number().ok_or_else(|| wrong_type(origin, node_or_edge, name, "a number", value))?;
    if !number.is_finite() {
        return Err(element_error(origin, node_or_edge, name, InvalidKind::NonFinite { value: number }));
    }
    Ok(number)
}

/// A node's `(x, y)` as written in the file.
fn raw_position(origin: &str, node: &NodeData) -> Result<(f64, f64), ScenarioError> {
    if let Some(pos) = attr(&node.attrs, "pos") {
        let items: Vec<Attr> = match pos {
            Attr::List(items) => items.clone(),
            Attr::Text(text) => text
                .trim()
                .trim_start_matches(['[', '('])
                .trim_end_matches([']', ')'])
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|t| !t.is_empty())
                .map(|t| Attr::Text(t.to_string()))
                .collect(),
            other => return Err(wrong_type(origin, &node.place, "pos", "[x, y]", other)),
        };
        if items.len() < 2 {
            return Err(wrong_type(origin, &node.place, "pos", "[x, y]", pos));
        }
        return Ok((
            number(origin, &node.place, "pos[0]", &items[0])?,
            number(origin, &node.place, "pos[1]", &items[1])?,
        ));
    }
    match (attr(&node.attrs, "x"), attr(&node.attrs, "y")) {
        (Some(x), Some(y)) => Ok((number(origin, &node.place, "x", x)?, number(origin, &node.place, "y", y)?)),
        _ => Err(element_error(origin, &node.place, "", InvalidKind::NoCoordinates)),
    }
}

/// A node's id in the file it came from: its `file_id` attribute (hpr's exports of imported
/// graphs), else its id in this file.
fn file_id(node: &NodeData) -> String {
    match attr(&node.attrs, "file_id") {
        Some(Attr::Text(id)) => id.clone(),
        Some(Attr::Int(id)) => id.to_string(),
        _ => node.id.clone(),
    }
}

fn crs_is_lonlat(crs: &str) -> bool {
    let crs = crs.to_ascii_lowercase();
    crs.contains("4326") || crs.contains("wgs84") || crs.contains("wgs 84") || crs.contains("crs84")
}

/// Imports `data` (read from `origin`) as a scenario.
pub fn import_graph(data: &GraphData, options: &ImportOptions, origin: &str) -> Result<Imported, ScenarioError> {
    let mut notes = Vec::new();
    let top = |field: &str, kind: InvalidKind| ScenarioError::Invalid {
        origin: origin.to_string(),
        line: None,
        field: field.to_string(),
        kind,
    };
    if data.nodes.is_empty() {
        return Err(top("nodes", InvalidKind::NoNodes));
    }
    let kind = match (data.directed, data.multigraph) {
        (false, false) => "graph",
        (true, false) => "directed graph",
        (false, true) => "multigraph",
        (true, true) => "directed multigraph",
    };
    notes.push(format!("read {} nodes and {} edges ({kind})", data.nodes.len(), data.edges.len()));

    // 1. Coordinates.
    let mut raw: Vec<(f64, f64)> = Vec::with_capacity(data.nodes.len());
    for node in &data.nodes {
        raw.push(raw_position(origin, node)?);
    }
    let crs = attr(&data.graph, "crs").and_then(|c| match c {
        Attr::Text(text) => Some(text.clone()),
        _ => None,
    });
    let lonlat = match options.coordinates {
        Coordinates::LonLat => true,
        Coordinates::Planar => false,
        Coordinates::Auto => crs.as_deref().is_some_and(crs_is_lonlat),
    };
    let mut positions = raw.clone();
    if lonlat {
        for (node, &(lon, lat)) in data.nodes.iter().zip(&raw) {
            if !(-180.0..=180.0).contains(&lon) {
                return Err(element_error(
                    origin,
                    &node.place,
                    "x",
                    InvalidKind::OutOfRange { value: lon.to_string(), range: "a longitude from -180 to 180" },
                ));
            }
            if !(-90.0..=90.0).contains(&lat) {
                return Err(element_error(
                    origin,
                    &node.place,
                    "y",
                    InvalidKind::OutOfRange { value: lat.to_string(), range: "a latitude from -90 to 90" },
                ));
            }
        }
        let n = raw.len() as f64;
        let lon0 = raw.iter().map(|p| p.0).sum::<f64>() / n;
        let lat0 = raw.iter().map(|p| p.1).sum::<f64>() / n;
        let (scale_x, scale_y) = (EARTH_RADIUS_M * lat0.to_radians().cos(), EARTH_RADIUS_M);
        positions = raw
            .iter()
            .map(|&(lon, lat)| ((lon - lon0).to_radians() * scale_x, (lat - lat0).to_radians() * scale_y))
            .collect();
        let why = match (&crs, options.coordinates) {
            (_, Coordinates::LonLat) => "as asked".to_string(),
            (Some(crs), _) => format!("graph crs {crs:?}"),
            (None, _) => "as asked".to_string(),
        };
        notes.push(format!(
            "coordinates: longitude/latitude ({why}), projected to metres equirectangular about latitude {lat0:.5}°"
        ));
    } else {
        let looks_lonlat = options.coordinates == Coordinates::Auto
            && crs.is_none()
            && data.nodes.iter().all(|n| attr(&n.attrs, "x").is_some() && attr(&n.attrs, "pos").is_none())
            && raw.iter().all(|&(x, y)| (-180.0..=180.0).contains(&x) && (-90.0..=90.0).contains(&y))
            && raw.iter().any(|&(x, y)| x.abs() > 1.5 || y.abs() > 1.5);
        if looks_lonlat {
            notes.push(
                "coordinates: planar (x and y look like longitude/latitude, but the graph has no crs; \
                 --coords lonlat projects them)"
                    .to_string(),
            );
        }
    }

    // 2. Edges: the length attribute, self-loops, one edge per node pair.
    let present: Vec<&str> =
        LENGTH_NAMES.iter().copied().filter(|name| data.edges.iter().any(|e| attr(&e.attrs, name).is_some())).collect();
    let cost_name: Option<String> = match options.length_attr.as_deref() {
        Some(EUCLIDEAN) => None,
        Some(name) => Some(name.to_string()),
        None => present.first().map(|name| name.to_string()),
    };
    let mut self_loops = 0usize;
    let mut merged = 0usize;
    let mut best: HashMap<(usize, usize), (usize, f64)> = HashMap::new();
    let mut order: Vec<(usize, usize)> = Vec::new();
    for (edge_idx, edge) in data.edges.iter().enumerate() {
        if edge.source == edge.target {
            self_loops += 1;
            continue;
        }
        let cost = match &cost_name {
            Some(name) => match attr(&edge.attrs, name) {
                Some(value) => {
                    let cost = number(origin, &edge.place, name, value)?;
                    if cost < 0.0 {
                        return Err(element_error(origin, &edge.place, name, InvalidKind::Negative { value: cost }));
                    }
                    cost
                }
                None => {
                    let hint = if options.length_attr.is_some() {
                        format!(" (--length-attr {name}; --length-attr {EUCLIDEAN} uses straight-line lengths)")
                    } else {
                        format!(" (other edges have it; --length-attr {EUCLIDEAN} uses straight-line lengths)")
                    };
                    return Err(element_error(origin, &edge.place, name, InvalidKind::Missing { hint }));
                }
            },
            None => {
                let (a, b) = (positions[edge.source], positions[edge.target]);
                ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt()
            }
        };
        let pair = (edge.source.min(edge.target), edge.source.max(edge.target));
        match best.get_mut(&pair) {
            Some(kept) => {
                merged += 1;
                if cost < kept.1 {
                    *kept = (edge_idx, cost);
                }
            }
            None => {
                best.insert(pair, (edge_idx, cost));
                order.push(pair);
            }
        }
    }
    if self_loops > 0 {
        notes.push(format!("dropped {self_loops} self-loop{}", plural(self_loops)));
    }
    if data.directed {
        notes.push("directed: edge directions dropped (a one-way street becomes two-way)".to_string());
    }
    if merged > 0 {
        notes.push(format!(
            "merged {merged} parallel or reverse edge{} into the undirected edge of their node pair, keeping the cheapest",
            plural(merged)
        ));
    }
    if order.is_empty() {
        return Err(top("edges", InvalidKind::NoEdges));
    }

    // 3. The largest component.
    let n_file = data.nodes.len();
    let mut components = UnionFind::<usize>::new(n_file);
    for &(u, v) in &order {
        components.union(u, v);
    }
    let mut size: HashMap<usize, (usize, usize)> = HashMap::new();
    for node in 0..n_file {
        let entry = size.entry(components.find(node)).or_insert((0, node));
        entry.0 += 1;
    }
    let (&keep_root, &(kept_nodes, _)) =
        size.iter().max_by(|a, b| a.1 .0.cmp(&b.1 .0).then(b.1 .1.cmp(&a.1 .1))).expect("at least one node");
    if size.len() > 1 {
        notes.push(format!(
            "kept the largest connected component: {kept_nodes} of {n_file} nodes ({} node{} in {} other component{} dropped)",
            n_file - kept_nodes,
            plural(n_file - kept_nodes),
            size.len() - 1,
            plural(size.len() - 1)
        ));
    }
    let mut new_index = vec![usize::MAX; n_file];
    let mut node_ids = Vec::with_capacity(kept_nodes);
    for (node, index) in new_index.iter_mut().enumerate() {
        if components.find(node) == keep_root {
            *index = node_ids.len();
            node_ids.push(file_id(&data.nodes[node]));
        }
    }
    let kept_positions: Vec<(f64, f64)> =
        (0..n_file).filter(|&n| new_index[n] != usize::MAX).map(|n| positions[n]).collect();
    let kept = || (0..n_file).filter(|&n| new_index[n] != usize::MAX);
    let file_ids = node_ids.iter().enumerate().any(|(node, id)| *id != node.to_string()).then(|| node_ids.clone());
    let lonlat_points: Option<Vec<Point>> = if lonlat {
        Some(kept().map(|n| Point { x: raw[n].0, y: raw[n].1 }).collect())
    } else {
        let degrees = |node: &NodeData, name: &str| -> Result<Option<f64>, ScenarioError> {
            attr(&node.attrs, name).map(|value| number(origin, &node.place, name, value)).transpose()
        };
        let mut points = Vec::with_capacity(kept_nodes);
        for n in kept() {
            match (degrees(&data.nodes[n], "lon")?, degrees(&data.nodes[n], "lat")?) {
                (Some(x), Some(y)) => points.push(Point { x, y }),
                _ => break,
            }
        }
        (points.len() == kept_nodes).then_some(points)
    };
    if file_ids.is_some() || lonlat_points.is_some() {
        let what = match (file_ids.is_some(), lonlat_points.is_some()) {
            (true, true) => "each node's id in the file and its longitude/latitude",
            (true, false) => "each node's id in the file",
            _ => "each node's longitude/latitude",
        };
        notes.push(format!("kept {what} (hpr export writes them back as node attributes)"));
    }

    // 4. Scale.
    let file_side = attr(&data.graph, "side").and_then(Attr::as_number).filter(|s| s.is_finite() && *s > 0.0);
    let within =
        |side: f64| kept_positions.iter().all(|&(x, y)| (0.0..=side).contains(&x) && (0.0..=side).contains(&y));
    let (min_x, min_y, max_x, max_y) = kept_positions
        .iter()
        .fold((f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY), |(a, b, c, d), &(x, y)| {
            (a.min(x), b.min(y), c.max(x), d.max(y))
        });
    let extent = (max_x - min_x).max(max_y - min_y);
    let unit = if lonlat { " m" } else { "" };
    let (shift, scale, side) = match (file_side, options.side, options.keep_units) {
        (Some(side), None, false) if !lonlat && within(side) => {
            notes.push(format!("coordinates kept as they are, side {side} (the graph's side attribute)"));
            ((0.0, 0.0), 1.0, side)
        }
        (_, _, true) => {
            if extent <= 0.0 {
                return Err(top(
                    "nodes",
                    InvalidKind::OutOfRange {
                        value: "0".into(),
                        range: "an extent above 0: every node is at the same place",
                    },
                ));
            }
            notes.push(format!(
                "coordinates shifted to start at 0 and kept in their units: side {}{unit}",
                significant(extent)
            ));
            ((min_x, min_y), 1.0, extent)
        }
        (_, side, false) => {
            let side = side.unwrap_or(1.0);
            if extent <= 0.0 {
                return Err(top(
                    "nodes",
                    InvalidKind::OutOfRange {
                        value: "0".into(),
                        range: "an extent above 0: every node is at the same place",
                    },
                ));
            }
            let scale = side / extent;
            notes.push(format!(
                "coordinates: {} x {}{unit}, shifted to start at 0 and scaled by {} into a square of side {side}",
                significant(max_x - min_x),
                significant(max_y - min_y),
                significant(scale)
            ));
            ((min_x, min_y), scale, side)
        }
    };
    let coordinates: Vec<Point> = kept_positions
        .iter()
        .map(|&(x, y)| Point { x: ((x - shift.0) * scale).max(0.0), y: ((y - shift.1) * scale).max(0.0) })
        .collect();

    // 5. Edges with their base lengths and explicit costs.
    let mut edges: Vec<EdgeSpec> = Vec::with_capacity(order.len());
    let mut sources: Vec<&EdgeData> = Vec::with_capacity(order.len());
    let mut shorter = (0usize, 0.0f64);
    for pair in &order {
        let (edge_idx, cost) = best[pair];
        let edge = &data.edges[edge_idx];
        let (u, v) = (new_index[edge.source], new_index[edge.target]);
        if u == usize::MAX {
            continue;
        }
        let euclidean = coordinates[u].distance(coordinates[v]);
        let length = cost_name.as_ref().map(|_| cost * scale).filter(|&length| length != euclidean);
        if let Some(length) = length {
            if length < 0.99 * euclidean {
                shorter.0 += 1;
                shorter.1 = shorter.1.max(1.0 - length / euclidean);
            }
        }
        let cost = explicit_costs(origin, edge, options.n_types, scale)?;
        let c_hat = explicit_c_hat(origin, edge, options.n_types, scale)?;
        edges.push(EdgeSpec { u, v, support: Vec::new(), cost, c_hat, length });
        sources.push(edge);
    }
    notes.push(lengths_note(cost_name.as_deref(), options.length_attr.is_some(), &present, scale != 1.0));
    if shorter.0 > 0 {
        notes.push(format!(
            "{} edge{} cost more than 1% less than the straight line between their ends (up to {:.0}% less): \
             Alg. 1's straight-line estimate C2 overestimates there",
            shorter.0,
            plural(shorter.0),
            100.0 * shorter.1
        ));
    }

    // 6. Risky edges and robots.
    let n_nodes = coordinates.len();
    if options.n_robots == 0 || options.n_robots > n_nodes {
        return Err(top(
            "robots",
            InvalidKind::OutOfRange {
                value: options.n_robots.to_string(),
                range: "from 1 to the number of nodes kept",
            },
        ));
    }
    let mut rng = rng_for_seed(options.seed);
    let from_attributes =
        sources.iter().any(|e| attr(&e.attrs, "risky").is_some() || attr(&e.attrs, "support").is_some());
    if from_attributes {
        let id_index: HashMap<&str, usize> = data.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect();
        let (mut dropped_supports, mut drawn_supports) = (0usize, 0usize);
        let mut lacking = Vec::new();
        for (edge_idx, source) in sources.iter().enumerate() {
            let risky_attr = match attr(&source.attrs, "risky") {
                Some(value) => Some(
                    value
                        .as_bool()
                        .ok_or_else(|| wrong_type(origin, &source.place, "risky", "true or false", value))?,
                ),
                None => None,
            };
            let mut support = Vec::new();
            if let Some(value) = attr(&source.attrs, "support") {
                let ids = value
                    .as_node_refs()
                    .ok_or_else(|| wrong_type(origin, &source.place, "support", "node ids", value))?;
                for id in ids {
                    let file_index = *id_index.get(id.as_str()).ok_or_else(|| {
                        element_error(origin, &source.place, "support", InvalidKind::UnknownNodeId { id: id.clone() })
                    })?;
                    match new_index[file_index] {
                        usize::MAX => dropped_supports += 1,
                        node if !support.contains(&node) => support.push(node),
                        _ => {}
                    }
                }
            }
            let risky = risky_attr.unwrap_or(!support.is_empty());
            if risky {
                if support.is_empty() {
                    lacking.push(edge_idx);
                }
                edges[edge_idx].support = support;
            } else {
                edges[edge_idx].support = Vec::new();
                edges[edge_idx].c_hat = None;
            }
        }
        let neighbours = neighbourhoods(n_nodes, &edges);
        for edge_idx in lacking {
            let (u, v) = (edges[edge_idx].u, edges[edge_idx].v);
            edges[edge_idx].support = vec![draw_support(&mut rng, &neighbours, u, v)];
            drawn_supports += 1;
        }
        let n_risky = edges.iter().filter(|e| e.is_risky()).count();
        let mut note = format!("risky edges: {n_risky} from the risky/support attributes");
        if drawn_supports > 0 {
            note +=
                &format!("; {drawn_supports} support node{} drawn with seed {}", plural(drawn_supports), options.seed);
        }
        if dropped_supports > 0 {
            note +=
                &format!("; {dropped_supports} support node{} outside the component dropped", plural(dropped_supports));
        }
        notes.push(note);
    } else {
        draw_risky_edges(&mut rng, &mut edges, n_nodes, options.risky_fraction);
        let n_risky = edges.iter().filter(|e| e.is_risky()).count();
        notes.push(format!(
            "risky edges: {n_risky} of {} drawn with seed {} (fraction {}, docs/model.md section 7)",
            edges.len(),
            options.seed,
            options.risky_fraction
        ));
    }
    let robots = match &options.placements {
        Some(placements) => {
            let id_index: HashMap<&str, usize> =
                data.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect();
            let (robots, note) = place_robots(placements, &id_index, &new_index, options)?;
            notes.push(note);
            robots
        }
        None => {
            notes.push(format!(
                "robots: {} of {} type{}, starts and goals drawn with seed {}",
                options.n_robots,
                options.n_types,
                plural(options.n_types),
                options.seed
            ));
            draw_robots(&mut rng, n_nodes, options.n_robots, options.n_types)
        }
    };

    let name = options.name.clone().or_else(|| match attr(&data.graph, "name") {
        Some(Attr::Text(name)) if !name.is_empty() => Some(name.clone()),
        _ => None,
    });
    let name = name.unwrap_or_else(|| crate::toml_format::name_from_origin(origin));
    let scenario = Scenario {
        name,
        side,
        n_nodes,
        coordinates: Some(coordinates),
        file_ids,
        lonlat: lonlat_points,
        edges,
        types: default_types(options.n_types),
        robots,
        params: options.params.clone(),
    };
    validate(&scenario, origin)?;
    Ok(Imported { scenario, notes, node_ids })
}

/// The robots of `placements` (robot `i` of type `i mod n_types`) and the note saying which
/// pairs they took.
fn place_robots(
    placements: &Placements,
    id_index: &HashMap<&str, usize>,
    new_index: &[usize],
    options: &ImportOptions,
) -> Result<(Vec<RobotSpec>, String), ScenarioError> {
    let kept = |id: &str| id_index.get(id).map(|&file| new_index[file]).filter(|&node| node != usize::MAX);
    let (mut starts, mut goals) = (HashSet::new(), HashSet::new());
    let mut robots = Vec::with_capacity(options.n_robots);
    let (mut outside, mut shared, mut at_goal, mut last_line) = (0usize, 0usize, 0usize, 0usize);
    for (line, start, goal) in &placements.pairs {
        if robots.len() == options.n_robots {
            break;
        }
        last_line = *line;
        let (Some(start), Some(goal)) = (kept(start), kept(goal)) else {
            outside += 1;
            continue;
        };
        if start == goal {
            at_goal += 1;
        } else if starts.contains(&start) || goals.contains(&goal) {
            shared += 1;
        } else {
            starts.insert(start);
            goals.insert(goal);
            robots.push(RobotSpec { robot_type: robots.len() % options.n_types, start, goal });
        }
    }
    let skipped = outside + shared + at_goal;
    let reasons: Vec<String> = [
        (shared, "sharing a start or goal with an earlier robot"),
        (at_goal, "starting at the goal"),
        (outside, "outside the kept component"),
    ]
    .iter()
    .filter(|(count, _)| *count > 0)
    .map(|(count, why)| format!("{count} {why}"))
    .collect();
    if robots.len() < options.n_robots {
        return Err(ScenarioError::Invalid {
            origin: placements.origin.clone(),
            line: None,
            field: "robots".to_string(),
            kind: InvalidKind::OutOfRange {
                value: options.n_robots.to_string(),
                range: if reasons.is_empty() {
                    "at most the number of lines of the scenario file"
                } else {
                    "at most the number of usable lines of the scenario file (lines sharing a start or goal with an earlier one, starting at the goal or outside the kept component are skipped)"
                },
            },
        });
    }
    let mut note = format!(
        "robots: {} of {} type{}, starts and goals from {} (its lines up to {last_line}",
        options.n_robots,
        options.n_types,
        plural(options.n_types),
        placements.origin,
    );
    if skipped > 0 {
        note += &format!("; {skipped} line{} skipped: {}", plural(skipped), reasons.join(", "));
    }
    note.push(')');
    Ok((robots, note))
}

/// The attributes taken as edge lengths by default, in order of preference.
pub const LENGTH_NAMES: [&str; 2] = ["weight", "length"];

/// The note saying where the edge lengths came from: the attribute `used` (`None`: the
/// straight lines), whether `--length-attr` named it, which of [`LENGTH_NAMES`] the edges have.
fn lengths_note(used: Option<&str>, asked: bool, present: &[&str], scaled: bool) -> String {
    let scaled = if scaled { ", scaled with the coordinates" } else { "" };
    match used {
        Some(name) if asked => format!("edge lengths: attribute {name:?} (--length-attr){scaled}"),
        Some(name) => {
            let others: Vec<String> = present.iter().filter(|&&p| p != name).map(|p| format!("{p:?}")).collect();
            match others.first() {
                Some(other) => format!(
                    "edge lengths: attribute {name:?}{scaled}; the edges also have {other}, \
                     which --length-attr {} would take instead",
                    other.trim_matches('"')
                ),
                None => format!("edge lengths: attribute {name:?}{scaled} (--length-attr picks another)"),
            }
        }
        None if asked => format!("edge lengths: the Euclidean length of each edge (--length-attr {EUCLIDEAN})"),
        None => {
            "edge lengths: the Euclidean length of each edge (no edge has a weight or length attribute)".to_string()
        }
    }
}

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

fn plural(count: usize) -> &'static str {
    if count == 1 {
        ""
    } else {
        "s"
    }
}

/// The edge's explicit per-type costs: `cost` (a list, node-link) or `cost_0`, `cost_1`, ...
/// (GraphML), one per type, scaled with the coordinates.
fn explicit_costs(
    origin: &str,
    edge: &EdgeData,
    n_types: usize,
    scale: f64,
) -> Result<Option<Vec<f64>>, ScenarioError> {
    let values: Vec<(String, Attr)> = match attr(&edge.attrs, "cost") {
        Some(Attr::List(items)) => items.iter().enumerate().map(|(h, v)| (format!("cost[{h}]"), v.clone())).collect(),
        Some(other) => return Err(wrong_type(origin, &edge.place, "cost", "a list of numbers, one per type", other)),
        None => (0..)
            .map_while(|h| attr(&edge.attrs, &format!("cost_{h}")).map(|v| (format!("cost_{h}"), v.clone())))
            .collect(),
    };
    if values.is_empty() {
        return Ok(None);
    }
    if values.len() != n_types {
        return Err(element_error(
            origin,
            &edge.place,
            "cost",
            InvalidKind::WrongLength { found: values.len(), expected: n_types, what: "one per robot type (--types)" },
        ));
    }
    let mut costs = Vec::with_capacity(n_types);
    for (name, value) in &values {
        costs.push(number(origin, &edge.place, name, value)? * scale);
    }
    Ok(Some(costs))
}

/// The edge's explicit supported costs: `c_hat` (a list of lists, node-link) or `c_hat_R_S`
/// (GraphML), scaled with the coordinates.
fn explicit_c_hat(
    origin: &str,
    edge: &EdgeData,
    n_types: usize,
    scale: f64,
) -> Result<Option<Vec<Vec<f64>>>, ScenarioError> {
    let mut rows = Vec::new();
    match attr(&edge.attrs, "c_hat") {
        Some(Attr::List(items)) => {
            for (r, row) in items.iter().enumerate() {
                let Attr::List(row) = row else {
                    return Err(wrong_type(origin, &edge.place, &format!("c_hat[{r}]"), "a list of numbers", row));
                };
                let mut values = Vec::new();
                for (s, value) in row.iter().enumerate() {
                    values.push(number(origin, &edge.place, &format!("c_hat[{r}][{s}]"), value)? * scale);
                }
                rows.push(values);
            }
        }
        Some(other) => return Err(wrong_type(origin, &edge.place, "c_hat", "a list of lists of numbers", other)),
        None => {
            if attr(&edge.attrs, "c_hat_0_0").is_none() {
                return Ok(None);
            }
            for r in 0..n_types {
                let mut values = Vec::new();
                for s in 0..n_types {
                    let name = format!("c_hat_{r}_{s}");
                    let value = attr(&edge.attrs, &name).ok_or_else(|| {
                        element_error(origin, &edge.place, &name, InvalidKind::Missing { hint: String::new() })
                    })?;
                    values.push(number(origin, &edge.place, &name, value)? * scale);
                }
                rows.push(values);
            }
        }
    }
    if rows.len() != n_types || rows.iter().any(|row| row.len() != n_types) {
        return Err(element_error(
            origin,
            &edge.place,
            "c_hat",
            InvalidKind::WrongLength {
                found: rows.len(),
                expected: n_types,
                what: "n_types rows of n_types (--types)",
            },
        ));
    }
    Ok(Some(rows))
}
