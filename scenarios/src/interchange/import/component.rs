//! Steps 3 and 6 of an import: the largest connected component is kept (ties: the one holding
//! the earliest node), and what is known of where its nodes came from (their ids in the file,
//! their longitude/latitude) is kept with it.

use std::collections::HashMap;

use petgraph::unionfind::UnionFind;

use super::coordinates::Positions;
use super::{number, plural, Import};
use crate::error::ScenarioError;
use crate::interchange::{attr, Attr, NodeData};
use crate::model::Point;

/// Step 3's result: which nodes of the file the scenario keeps.
pub(super) struct Component {
    /// Each file node's index in the scenario; `usize::MAX` for a dropped node.
    pub(super) new_index: Vec<usize>,
    /// The file id of each kept node, in scenario order.
    pub(super) node_ids: Vec<String>,
}

/// Step 6's result: what the scenario keeps of where its nodes came from.
pub(super) struct NodeOrigins {
    /// Each kept node's id in the file; `None` when every id is the node's index.
    pub(super) file_ids: Option<Vec<String>>,
    /// Each kept node's longitude and latitude, when every one has them.
    pub(super) lonlat: Option<Vec<Point>>,
}

impl Component {
    /// The file nodes that are kept, in order.
    fn kept(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.new_index.len()).filter(|&n| self.new_index[n] != usize::MAX)
    }

    /// The entries of `positions` (one per file node) of the kept nodes.
    pub(super) fn kept_positions(&self, positions: &[(f64, f64)]) -> Vec<(f64, f64)> {
        self.kept().map(|n| positions[n]).collect()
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

impl Import<'_> {
    /// Step 3: the largest connected component of the edges `order` (the earliest node's on a
    /// tie), numbered in file order; says what it dropped.
    pub(super) fn largest_component(&mut self, order: &[(usize, usize)]) -> Component {
        let n_file = self.data.nodes.len();
        let mut components = UnionFind::<usize>::new(n_file);
        for &(u, v) in order {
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
            self.notes.push(format!(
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
                node_ids.push(file_id(&self.data.nodes[node]));
            }
        }
        Component { new_index, node_ids }
    }

    /// Step 6: the kept nodes' file ids unless every id is the node's index, and their
    /// longitude/latitude (as read when the graph is lon/lat, else from `lon` and `lat`
    /// attributes if every kept node has both); says which it keeps.
    pub(super) fn node_origins(
        &mut self,
        positions: &Positions,
        component: &Component,
    ) -> Result<NodeOrigins, ScenarioError> {
        let node_ids = &component.node_ids;
        let file_ids = node_ids.iter().enumerate().any(|(node, id)| *id != node.to_string()).then(|| node_ids.clone());
        let lonlat_points: Option<Vec<Point>> = if positions.lonlat {
            Some(component.kept().map(|n| Point { x: positions.raw[n].0, y: positions.raw[n].1 }).collect())
        } else {
            self.lonlat_attributes(component)?
        };
        if file_ids.is_some() || lonlat_points.is_some() {
            let what = match (file_ids.is_some(), lonlat_points.is_some()) {
                (true, true) => "each node's id in the file and its longitude/latitude",
                (true, false) => "each node's id in the file",
                _ => "each node's longitude/latitude",
            };
            self.notes.push(format!("kept {what} (hpr export writes them back as node attributes)"));
        }
        Ok(NodeOrigins { file_ids, lonlat: lonlat_points })
    }

    /// The kept nodes' `lon` and `lat` attributes, if every kept node has both (read up to the
    /// first that does not).
    fn lonlat_attributes(&self, component: &Component) -> Result<Option<Vec<Point>>, ScenarioError> {
        let origin = self.origin;
        let degrees = |node: &NodeData, name: &str| -> Result<Option<f64>, ScenarioError> {
            attr(&node.attrs, name).map(|value| number(origin, &node.place, name, value)).transpose()
        };
        let kept_nodes = component.node_ids.len();
        let mut points = Vec::with_capacity(kept_nodes);
        for n in component.kept() {
            match (degrees(&self.data.nodes[n], "lon")?, degrees(&self.data.nodes[n], "lat")?) {
                (Some(x), Some(y)) => points.push(Point { x, y }),
                _ => break,
            }
        }
        Ok((points.len() == kept_nodes).then_some(points))
    }
}
