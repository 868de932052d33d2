//! Steps 2 and 5 of an import: the length attribute and one edge per node pair (self-loops
//! dropped, of a pair's edges the cheapest kept), then the kept edges as [`EdgeSpec`]s with
//! their base lengths and explicit per-type costs, scaled with the coordinates.

use std::collections::HashMap;

use super::coordinates::Frame;
use super::{number, plural, wrong_type, Import, EUCLIDEAN, LENGTH_NAMES};
use crate::error::{InvalidKind, ScenarioError};
use crate::interchange::{attr, element_error, Attr, EdgeData};
use crate::model::EdgeSpec;

/// Step 2's result: the length attribute and the edge kept of each node pair.
pub(super) struct Pairs {
    /// The attribute the lengths are read from; `None`: the Euclidean lengths.
    pub(super) length_name: Option<String>,
    /// Which of [`LENGTH_NAMES`] some edge has.
    pub(super) present: Vec<&'static str>,
    /// Of each node pair (smaller end first), the kept edge's index and its length.
    pub(super) best: HashMap<(usize, usize), (usize, f64)>,
    /// The node pairs in the order of their first edge in the file.
    pub(super) order: Vec<(usize, usize)>,
}

impl Import<'_> {
    /// Step 2: picks the length attribute, drops self-loops and keeps of each node pair's
    /// edges the cheapest (the first among equals); says what it dropped and merged.
    pub(super) fn one_edge_per_pair(&mut self, positions: &[(f64, f64)]) -> Result<Pairs, ScenarioError> {
        let data = self.data;
        let present: Vec<&'static str> = LENGTH_NAMES
            .iter()
            .copied()
            .filter(|name| data.edges.iter().any(|e| attr(&e.attrs, name).is_some()))
            .collect();
        let length_name: Option<String> = match self.options.length_attr.as_deref() {
            Some(EUCLIDEAN) => None,
            Some(name) => Some(name.to_string()),
            None => present.first().map(|name| name.to_string()),
        };
        let (mut self_loops, mut merged) = (0usize, 0usize);
        let mut best: HashMap<(usize, usize), (usize, f64)> = HashMap::new();
        let mut order: Vec<(usize, usize)> = Vec::new();
        for (edge_idx, edge) in data.edges.iter().enumerate() {
            if edge.source == edge.target {
                self_loops += 1;
                continue;
            }
            let cost = self.edge_length(edge, length_name.as_deref(), positions)?;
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
        self.note_pairs(self_loops, merged);
        if order.is_empty() {
            return Err(self.top("edges", InvalidKind::NoEdges));
        }
        Ok(Pairs { length_name, present, best, order })
    }

    /// An edge's length as the file gives it: its `name` attribute (present, a number, not
    /// negative), or with `None` the straight line between its ends.
    fn edge_length(&self, edge: &EdgeData, name: Option<&str>, positions: &[(f64, f64)]) -> Result<f64, ScenarioError> {
        let origin = self.origin;
        let Some(name) = name else {
            let (a, b) = (positions[edge.source], positions[edge.target]);
            return Ok(((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt());
        };
        match attr(&edge.attrs, name) {
            Some(value) => {
                let cost = number(origin, &edge.place, name, value)?;
                if cost < 0.0 {
                    return Err(element_error(origin, &edge.place, name, InvalidKind::Negative { value: cost }));
                }
                Ok(cost)
            }
            None => {
                let hint = if self.options.length_attr.is_some() {
                    format!(" (--length-attr {name}; --length-attr {EUCLIDEAN} uses straight-line lengths)")
                } else {
                    format!(" (other edges have it; --length-attr {EUCLIDEAN} uses straight-line lengths)")
                };
                Err(element_error(origin, &edge.place, name, InvalidKind::Missing { hint }))
            }
        }
    }

    /// The notes of step 2: self-loops dropped, directions dropped, parallel edges merged.
    fn note_pairs(&mut self, self_loops: usize, merged: usize) {
        if self_loops > 0 {
            self.notes.push(format!("dropped {self_loops} self-loop{}", plural(self_loops)));
        }
        if self.data.directed {
            self.notes.push("directed: edge directions dropped (a one-way street becomes two-way)".to_string());
        }
        if merged > 0 {
            self.notes.push(format!(
                "merged {merged} parallel or reverse edge{} into the undirected edge of their node pair, keeping the cheapest",
                plural(merged)
            ));
        }
    }
}

impl<'a> Import<'a> {
    /// Step 5: the edges of the kept component, in pair order, with their base length (the
    /// file's, scaled, where it differs from the straight line) and explicit costs, and the
    /// file edge each came from; says where the lengths came from and where they undercut the
    /// straight line.
    pub(super) fn edge_specs(
        &mut self,
        pairs: &Pairs,
        new_index: &[usize],
        frame: &Frame,
    ) -> Result<(Vec<EdgeSpec>, Vec<&'a EdgeData>), ScenarioError> {
        let (origin, n_types, scale, coordinates) =
            (self.origin, self.options.n_types, frame.scale, &frame.coordinates);
        let mut edges: Vec<EdgeSpec> = Vec::with_capacity(pairs.order.len());
        let mut sources: Vec<&'a EdgeData> = Vec::with_capacity(pairs.order.len());
        let mut shorter = (0usize, 0.0f64);
        for pair in &pairs.order {
            let (edge_idx, cost) = pairs.best[pair];
            let edge = &self.data.edges[edge_idx];
            let (u, v) = (new_index[edge.source], new_index[edge.target]);
            if u == usize::MAX {
                continue;
            }
            let euclidean = coordinates[u].distance(coordinates[v]);
            let length = pairs.length_name.as_ref().map(|_| cost * scale).filter(|&length| length != euclidean);
            if let Some(length) = length {
                if length < 0.99 * euclidean {
                    shorter.0 += 1;
                    shorter.1 = shorter.1.max(1.0 - length / euclidean);
                }
            }
            let cost = explicit_costs(origin, edge, n_types, scale)?;
            let c_hat = explicit_c_hat(origin, edge, n_types, scale)?;
            edges.push(EdgeSpec { u, v, support: Vec::new(), cost, c_hat, length });
            sources.push(edge);
        }
        let asked = self.options.length_attr.is_some();
        self.notes.push(lengths_note(pairs.length_name.as_deref(), asked, &pairs.present, scale != 1.0));
        if shorter.0 > 0 {
            self.notes.push(format!(
                "{} edge{} cost more than 1% less than the straight line between their ends (up to {:.0}% less): \
                 Alg. 1's straight-line estimate C2 overestimates there",
                shorter.0,
                plural(shorter.0),
                100.0 * shorter.1
            ));
        }
        Ok((edges, sources))
    }
}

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
