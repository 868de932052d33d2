//! Steps 1 and 4 of an import: each node's coordinates as the file has them, projected to
//! metres when they are longitude/latitude, and the frame of the kept nodes (shifted to 0 and
//! scaled into the scenario's square, unless the file's side or units are kept).

use super::{number, significant, wrong_type, Coordinates, Import, EARTH_RADIUS_M};
use crate::error::{InvalidKind, ScenarioError};
use crate::interchange::{attr, element_error, Attr, NodeData};
use crate::model::Point;

/// Step 1's result: where every node of the file is.
pub(super) struct Positions {
    /// As written in the file (longitude and latitude when `lonlat`).
    pub(super) raw: Vec<(f64, f64)>,
    /// In a plane: `raw` projected to metres when `lonlat`, else `raw`.
    pub(super) planar: Vec<(f64, f64)>,
    /// Whether the file's coordinates are longitude/latitude.
    pub(super) lonlat: bool,
}

/// Step 4's result: the kept nodes' scenario coordinates, the factor applied to file lengths,
/// and the side of the square.
pub(super) struct Frame {
    pub(super) coordinates: Vec<Point>,
    pub(super) scale: f64,
    pub(super) side: f64,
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

fn crs_is_lonlat(crs: &str) -> bool {
    let crs = crs.to_ascii_lowercase();
    crs.contains("4326") || crs.contains("wgs84") || crs.contains("wgs 84") || crs.contains("crs84")
}

/// The smallest x and y and the largest x and y of `points`.
fn bounds(points: &[(f64, f64)]) -> (f64, f64, f64, f64) {
    points.iter().fold((f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY), |(a, b, c, d), &(x, y)| {
        (a.min(x), b.min(y), c.max(x), d.max(y))
    })
}

impl Import<'_> {
    /// Step 1: every node's position, read, and projected when the graph is longitude/latitude
    /// (the graph's `crs`, or as asked); says which, or that planar ones look like lon/lat.
    pub(super) fn positions(&mut self) -> Result<Positions, ScenarioError> {
        let mut raw: Vec<(f64, f64)> = Vec::with_capacity(self.data.nodes.len());
        for node in &self.data.nodes {
            raw.push(raw_position(self.origin, node)?);
        }
        let crs = attr(&self.data.graph, "crs").and_then(|c| match c {
            Attr::Text(text) => Some(text.clone()),
            _ => None,
        });
        let lonlat = match self.options.coordinates {
            Coordinates::LonLat => true,
            Coordinates::Planar => false,
            Coordinates::Auto => crs.as_deref().is_some_and(crs_is_lonlat),
        };
        let planar = if lonlat {
            self.project(&raw, crs.as_deref())?
        } else {
            self.note_looks_lonlat(&raw, crs.is_none());
            raw.clone()
        };
        Ok(Positions { raw, planar, lonlat })
    }

    /// Longitudes and latitudes checked and projected to metres, equirectangular about their
    /// mean (see the module docs), with the note saying so.
    fn project(&mut self, raw: &[(f64, f64)], crs: Option<&str>) -> Result<Vec<(f64, f64)>, ScenarioError> {
        for (node, &(lon, lat)) in self.data.nodes.iter().zip(raw) {
            if !(-180.0..=180.0).contains(&lon) {
                return Err(element_error(
                    self.origin,
                    &node.place,
                    "x",
                    InvalidKind::OutOfRange { value: lon.to_string(), range: "a longitude from -180 to 180" },
                ));
            }
            if !(-90.0..=90.0).contains(&lat) {
                return Err(element_error(
                    self.origin,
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
        let projected = raw
            .iter()
            .map(|&(lon, lat)| ((lon - lon0).to_radians() * scale_x, (lat - lat0).to_radians() * scale_y))
            .collect();
        let why = match (crs, self.options.coordinates) {
            (_, Coordinates::LonLat) => "as asked".to_string(),
            (Some(crs), _) => format!("graph crs {crs:?}"),
            (None, _) => "as asked".to_string(),
        };
        self.notes.push(format!(
            "coordinates: longitude/latitude ({why}), projected to metres equirectangular about latitude {lat0:.5}°"
        ));
        Ok(projected)
    }

    /// Notes planar coordinates read on their own (`--coords auto`, no crs) that look like
    /// longitude/latitude.
    fn note_looks_lonlat(&mut self, raw: &[(f64, f64)], no_crs: bool) {
        let looks_lonlat = self.options.coordinates == Coordinates::Auto
            && no_crs
            && self.data.nodes.iter().all(|n| attr(&n.attrs, "x").is_some() && attr(&n.attrs, "pos").is_none())
            && raw.iter().all(|&(x, y)| (-180.0..=180.0).contains(&x) && (-90.0..=90.0).contains(&y))
            && raw.iter().any(|&(x, y)| x.abs() > 1.5 || y.abs() > 1.5);
        if looks_lonlat {
            self.notes.push(
                "coordinates: planar (x and y look like longitude/latitude, but the graph has no crs; \
                 --coords lonlat projects them)"
                    .to_string(),
            );
        }
    }

    /// Step 4: the kept nodes (`kept`, planar) as they are when the graph has its own `side`
    /// and fits in it (an hpr export), shifted only with `keep_units`, else shifted and scaled
    /// into a square of the asked side (1 by default); says which.
    pub(super) fn frame(&mut self, kept: &[(f64, f64)], lonlat: bool) -> Result<Frame, ScenarioError> {
        let file_side = attr(&self.data.graph, "side").and_then(Attr::as_number).filter(|s| s.is_finite() && *s > 0.0);
        let within = |side: f64| kept.iter().all(|&(x, y)| (0.0..=side).contains(&x) && (0.0..=side).contains(&y));
        let (min_x, min_y, max_x, max_y) = bounds(kept);
        let extent = (max_x - min_x).max(max_y - min_y);
        let unit = if lonlat { " m" } else { "" };
        let (shift, scale, side) = match (file_side, self.options.side, self.options.keep_units) {
            (Some(side), None, false) if !lonlat && within(side) => {
                self.notes.push(format!("coordinates kept as they are, side {side} (the graph's side attribute)"));
                ((0.0, 0.0), 1.0, side)
            }
            (_, _, true) => {
                self.check_extent(extent)?;
                self.notes.push(format!(
                    "coordinates shifted to start at 0 and kept in their units: side {}{unit}",
                    significant(extent)
                ));
                ((min_x, min_y), 1.0, extent)
            }
            (_, side, false) => {
                let side = side.unwrap_or(1.0);
                self.check_extent(extent)?;
                let scale = side / extent;
                self.notes.push(format!(
                    "coordinates: {} x {}{unit}, shifted to start at 0 and scaled by {} into a square of side {side}",
                    significant(max_x - min_x),
                    significant(max_y - min_y),
                    significant(scale)
                ));
                ((min_x, min_y), scale, side)
            }
        };
        let coordinates = kept
            .iter()
            .map(|&(x, y)| Point { x: ((x - shift.0) * scale).max(0.0), y: ((y - shift.1) * scale).max(0.0) })
            .collect();
        Ok(Frame { coordinates, scale, side })
    }

    /// Refuses kept nodes that are all at one place (nothing to shift or scale from).
    fn check_extent(&self, extent: f64) -> Result<(), ScenarioError> {
        if extent <= 0.0 {
            return Err(self.top(
                "nodes",
                InvalidKind::OutOfRange {
                    value: "0".into(),
                    range: "an extent above 0: every node is at the same place",
                },
            ));
        }
        Ok(())
    }
}
