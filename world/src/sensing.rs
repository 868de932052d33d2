//! What a robot senses (SPEC section 3): every node within its sensing radius of its current
//! node, every edge with at least one sensed endpoint, and the far endpoints of those edges as
//! known nodes. The current node and its incident edges are always observed.

use protocol::{EdgeInfo, MapDelta, NodeId, NodeInfo};
use scenarios::Scenario;
use tcgre::Problem;

/// Precomputed observations for every (robot type, node): sensing depends on nothing else.
pub struct Sensing {
    /// `observations[robot_type][node]`.
    observations: Vec<Vec<MapDelta>>,
}

impl Sensing {
    pub fn new(scenario: &Scenario, problem: &Problem) -> Sensing {
        let points = scenario.coordinates.as_ref().expect("checked simulatable");
        let observations = (0..scenario.n_types())
            .map(|robot_type| {
                let radius = scenario.sensing_radius(robot_type);
                (0..scenario.n_nodes).map(|node| observe(points, problem, node, radius)).collect()
            })
            .collect();
        Sensing { observations }
    }

    pub fn observation(&self, robot_type: usize, node: usize) -> &MapDelta {
        &self.observations[robot_type][node]
    }
}

fn observe(points: &[scenarios::Point], problem: &Problem, here: usize, radius: f64) -> MapDelta {
    let sensed: Vec<usize> =
        (0..points.len()).filter(|&n| n == here || points[n].distance(points[here]) <= radius).collect();
    let mut is_sensed = vec![false; points.len()];
    for &n in &sensed {
        is_sensed[n] = true;
    }
    let mut known = is_sensed.clone();
    let mut edges = Vec::new();
    for edge in &problem.graph.edges {
        let (u, v) = (edge.u as usize, edge.v as usize);
        if is_sensed[u] || is_sensed[v] {
            known[u] = true;
            known[v] = true;
            edges.push(edge_info(edge));
        }
    }
    MapDelta {
        nodes: (0..points.len())
            .filter(|&n| known[n])
            .map(|n| NodeInfo { id: NodeId(n as u32), x: points[n].x, y: points[n].y })
            .collect(),
        sensed: sensed.into_iter().map(|n| NodeId(n as u32)).collect(),
        edges,
    }
}

/// An edge as it goes on the wire, endpoints ordered.
pub fn edge_info(edge: &tcgre::Edge) -> EdgeInfo {
    let (u, v) = if edge.u < edge.v { (edge.u, edge.v) } else { (edge.v, edge.u) };
    EdgeInfo {
        u: NodeId(u),
        v: NodeId(v),
        cost: edge.cost.clone(),
        support: edge.support.iter().map(|&s| NodeId(s)).collect(),
        c_hat: edge.c_hat.clone(),
    }
}
