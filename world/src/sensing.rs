//! What a robot senses (docs/model.md section 3): every node within its sensing radius of its current
//! node, every edge with at least one sensed endpoint, and the far endpoints of those edges as
//! known nodes. The current node and its incident edges are always observed.
//!
//! Computed when asked, from a uniform grid over the nodes (cells about a sensing radius wide),
//! so a query costs what it finds: nothing is stored per (type, node).

use protocol::{EdgeList, NodeId};
use scenarios::{Point, Scenario};
use tcgre::Graph;

/// One observation, by node and edge index of the true graph, each list sorted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Observation {
    pub sensed: Vec<u32>,
    /// Sensed nodes and the far endpoints of their edges.
    pub known: Vec<u32>,
    pub edges: Vec<u32>,
}

impl Observation {
    /// The whole observation as a map delta.
    pub fn delta(&self, graph: &Graph, points: &[Point]) -> protocol::MapDelta {
        protocol::MapDelta {
            nodes: self
                .known
                .iter()
                .map(|&n| protocol::NodeInfo { id: NodeId(n), x: points[n as usize].x, y: points[n as usize].y })
                .collect(),
            sensed: self.sensed.iter().map(|&n| NodeId(n)).collect(),
            edges: {
                let mut edges = EdgeList::new();
                for &e in &self.edges {
                    push_edge(&mut edges, &graph.edges[e as usize]);
                }
                edges
            },
        }
    }
}

pub struct Sensing {
    radius: Vec<f64>,
    grid: Grid,
}

impl Sensing {
    pub fn new(scenario: &Scenario) -> Sensing {
        let points = scenario.coordinates.as_ref().expect("checked simulatable");
        let radius: Vec<f64> = (0..scenario.n_types()).map(|t| scenario.sensing_radius(t)).collect();
        let widest = radius.iter().copied().fold(0.0, f64::max);
        Sensing { grid: Grid::new(points, widest), radius }
    }

    /// What a robot of `robot_type` at `here` senses.
    pub fn observe(&self, points: &[Point], graph: &Graph, robot_type: usize, here: u32) -> Observation {
        let radius = self.radius[robot_type];
        let centre = points[here as usize];
        let mut sensed = self.grid.within(points, centre, radius);
        if let Err(at) = sensed.binary_search(&here) {
            sensed.insert(at, here);
        }
        let mut known = sensed.clone();
        let mut edges = Vec::new();
        for &node in &sensed {
            for &(other, edge) in graph.neighbours(node) {
                edges.push(edge);
                known.push(other);
            }
        }
        edges.sort_unstable();
        edges.dedup();
        known.sort_unstable();
        known.dedup();
        Observation { sensed, known, edges }
    }
}

/// Nodes bucketed by square cells.
struct Grid {
    min: (f64, f64),
    cell: f64,
    width: usize,
    height: usize,
    /// Node indices per cell, row-major.
    cells: Vec<Vec<u32>>,
}

impl Grid {
    fn new(points: &[Point], radius: f64) -> Grid {
        let (mut min, mut max) = ((f64::INFINITY, f64::INFINITY), (f64::NEG_INFINITY, f64::NEG_INFINITY));
        for p in points {
            min = (min.0.min(p.x), min.1.min(p.y));
            max = (max.0.max(p.x), max.1.max(p.y));
        }
        if points.is_empty() {
            min = (0.0, 0.0);
            max = (0.0, 0.0);
        }
        let extent = (max.0 - min.0).max(max.1 - min.1).max(f64::MIN_POSITIVE);
        // No more cells than about four per node, however small the radius.
        let floor = extent / ((4 * points.len().max(1)) as f64).sqrt();
        let cell = radius.max(floor).max(f64::MIN_POSITIVE);
        let width = (((max.0 - min.0) / cell) as usize + 1).max(1);
        let height = (((max.1 - min.1) / cell) as usize + 1).max(1);
        let mut cells = vec![Vec::new(); width * height];
        let mut grid = Grid { min, cell, width, height, cells: Vec::new() };
        for (index, p) in points.iter().enumerate() {
            let (cx, cy) = grid.cell_of(p.x, p.y);
            cells[cy * width + cx].push(index as u32);
        }
        grid.cells = cells;
        grid
    }

    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let clamp = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
        (clamp((x - self.min.0) / self.cell, self.width), clamp((y - self.min.1) / self.cell, self.height))
    }

    /// Nodes within `radius` of `centre` (the same test as `Point::distance(..) <= radius`),
    /// sorted.
    fn within(&self, points: &[Point], centre: Point, radius: f64) -> Vec<u32> {
        let (x0, y0) = self.cell_of(centre.x - radius, centre.y - radius);
        let (x1, y1) = self.cell_of(centre.x + radius, centre.y + radius);
        let mut found = Vec::new();
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                for &node in &self.cells[cy * self.width + cx] {
                    if points[node as usize].distance(centre) <= radius {
                        found.push(node);
                    }
                }
            }
        }
        found.sort_unstable();
        found
    }
}

/// Appends a graph edge to `list` as it goes on the wire, endpoints ordered (built in place:
/// no `EdgeInfo` on the way).
pub fn push_edge(list: &mut EdgeList, edge: &tcgre::Edge) {
    let (u, v) = if edge.u < edge.v { (edge.u, edge.v) } else { (edge.v, edge.u) };
    list.push_with(NodeId(u), NodeId(v), |w| {
        edge.cost.iter().for_each(|&c| w.cost(c));
        edge.support.iter().for_each(|&s| w.support(NodeId(s)));
        edge.c_hat.iter().for_each(|&c| w.c_hat(c));
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_finds_exactly_the_nodes_a_scan_finds() {
        let config = scenarios::generate::GeneratorConfig { n_nodes: 300, seed: 5, ..Default::default() };
        let scenario = scenarios::generate::generate(&config);
        let points = scenario.coordinates.clone().unwrap();
        for radius in [0.0, 0.003, 0.05, 0.3, 2.0] {
            let grid = Grid::new(&points, radius);
            for here in (0..300).step_by(37) {
                let centre = points[here];
                let scan: Vec<u32> =
                    (0..300).filter(|&n| points[n].distance(centre) <= radius).map(|n| n as u32).collect();
                assert_eq!(grid.within(&points, centre, radius), scan, "radius {radius}, node {here}");
            }
        }
    }
}
