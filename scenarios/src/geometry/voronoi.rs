//! The Voronoi diagram of sites in the square `[0, side]^2`, clipped to the square, as a graph:
//! nodes are the diagram's vertices inside the square, the points where its edges cross the
//! border, and the four corners; edges are the diagram's edges (clipped) and the border
//! between consecutive border nodes.
//!
//! The diagram is read off the Delaunay triangulation ([`super::delaunay`]), its dual: a
//! vertex per triangle (the circumcentre; triangles whose circumcircles coincide exactly, four
//! cocircular sites, share one), an edge per interior Delaunay edge between the circumcentres
//! of its two triangles, and a ray per hull edge from its triangle's circumcentre outwards.
//! Segments and rays are clipped to the square (Liang-Barsky); border crossings are computed
//! with the crossed side's coordinate set exactly. Every cell is a convex polygon and the cells
//! tile the square, so the graph is connected and planar.

use petgraph::unionfind::UnionFind;

use super::delaunay::{delaunay, Triangulation};
use super::predicates::{incircle, Lattice};
use crate::model::Point;

/// A clipped Voronoi diagram: node positions and edges `(low, high)`, sorted, no duplicates.
pub struct VoronoiGraph {
    pub nodes: Vec<Point>,
    pub edges: Vec<(usize, usize)>,
}

/// Which side of the square a border point is on.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Side {
    Bottom,
    Right,
    Top,
    Left,
}

/// One end of a clipped piece: a diagram vertex (by triangle group) or a border point.
#[derive(Clone, Copy, Debug)]
enum End {
    Vertex(usize),
    Border(Side, Point),
}

/// The Voronoi graph of `sites` (distinct; `lattice[i]` is the exact position of `points[i]`,
/// used for the triangulation's predicates) clipped to `[0, side]^2`.
pub fn voronoi_graph(lattice: &[Lattice], points: &[Point], side: f64) -> VoronoiGraph {
    let triangulation = delaunay(lattice);
    let mut pieces: Vec<(End, End)> = Vec::new();
    let mut vertex_of_group: Vec<Option<Point>> = Vec::new();
    if triangulation.triangles.is_empty() {
        // One site: no diagram edges. Collinear sites: the bisector of each consecutive pair
        // is a whole line.
        for pair in triangulation.chain.windows(2) {
            let (a, b) = (points[pair[0] as usize], points[pair[1] as usize]);
            let middle = Point { x: (a.x + b.x) / 2.0, y: (a.y + b.y) / 2.0 };
            let direction = (-(b.y - a.y), b.x - a.x);
            if let Some(piece) = clip(middle, direction, f64::NEG_INFINITY, f64::INFINITY, side, None, None) {
                pieces.push(piece);
            }
        }
    } else {
        dual_pieces(&triangulation, lattice, points, side, &mut pieces, &mut vertex_of_group);
    }
    assemble(pieces, &vertex_of_group, side)
}

fn circumcentre(a: Point, b: Point, c: Point) -> Point {
    let (bx, by) = (b.x - a.x, b.y - a.y);
    let (cx, cy) = (c.x - a.x, c.y - a.y);
    let d = 2.0 * (bx * cy - by * cx);
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    Point { x: a.x + (cy * b2 - by * c2) / d, y: a.y + (bx * c2 - cx * b2) / d }
}

fn strictly_inside(p: Point, side: f64) -> bool {
    p.x > 0.0 && p.x < side && p.y > 0.0 && p.y < side
}

fn dual_pieces(
    triangulation: &Triangulation,
    lattice: &[Lattice],
    points: &[Point],
    side: f64,
    pieces: &mut Vec<(End, End)>,
    vertex_of_group: &mut Vec<Option<Point>>,
) {
    let triangles = &triangulation.triangles;
    // Triangles with exactly the same circumcircle are one diagram vertex.
    let mut groups = UnionFind::<usize>::new(triangles.len());
    for t in triangulation.finite() {
        let triangle = triangles[t];
        let [a, b, c] = triangle.vertices.map(|v| lattice[v as usize]);
        for i in 0..3 {
            let u = triangle.neighbours[i] as usize;
            if u > t && !triangles[u].is_ghost() {
                let far = triangles[u].vertices.iter().copied().find(|v| !triangle.vertices.contains(v));
                if let Some(far) = far {
                    if incircle(a, b, c, lattice[far as usize]) == 0 {
                        groups.union(t, u);
                    }
                }
            }
        }
    }
    let mut centre_of_root: Vec<Option<Point>> = vec![None; triangles.len()];
    for t in triangulation.finite() {
        let root = groups.find(t);
        if centre_of_root[root].is_none() {
            let [a, b, c] = triangles[root].vertices.map(|v| points[v as usize]);
            centre_of_root[root] = Some(circumcentre(a, b, c));
        }
    }
    let mut group_index: Vec<usize> = vec![usize::MAX; triangles.len()];
    let start_of = |t: usize, group_index: &mut Vec<usize>, vertex_of_group: &mut Vec<Option<Point>>| {
        let root = groups.find(t);
        let centre = centre_of_root[root].unwrap_or(Point { x: f64::NAN, y: f64::NAN });
        if group_index[root] == usize::MAX {
            group_index[root] = vertex_of_group.len();
            vertex_of_group.push(strictly_inside(centre, side).then_some(centre));
        }
        (centre, group_index[root])
    };
    for t in triangulation.finite() {
        let triangle = triangles[t];
        for i in 0..3 {
            let u = triangle.neighbours[i] as usize;
            let (from, from_group) = start_of(t, &mut group_index, vertex_of_group);
            if !from.x.is_finite() || !from.y.is_finite() {
                continue;
            }
            let from_end = vertex_of_group[from_group].map(|_| End::Vertex(from_group));
            if triangles[u].is_ghost() {
                // A hull edge (x, y), interior on its left: the ray goes right, outwards.
                let (x, y) =
                    (points[triangle.vertices[(i + 1) % 3] as usize], points[triangle.vertices[(i + 2) % 3] as usize]);
                let direction = (y.y - x.y, -(y.x - x.x));
                if let Some(piece) = clip(from, direction, 0.0, f64::INFINITY, side, from_end, None) {
                    pieces.push(piece);
                }
            } else if u > t {
                let (to, to_group) = start_of(u, &mut group_index, vertex_of_group);
                if to_group == from_group || !to.x.is_finite() || !to.y.is_finite() {
                    continue;
                }
                let to_end = vertex_of_group[to_group].map(|_| End::Vertex(to_group));
                let direction = (to.x - from.x, to.y - from.y);
                if let Some(piece) = clip(from, direction, 0.0, 1.0, side, from_end, to_end) {
                    pieces.push(piece);
                }
            }
        }
    }
}

/// The part of `origin + t * direction`, `t` in `[t_min, t_max]`, inside the square, or `None`
/// if it misses (or only touches) it. An end that is not clipped is `start_end`/`stop_end`
/// (a diagram vertex inside the square); a clipped end is a border point.
fn clip(
    origin: Point,
    direction: (f64, f64),
    t_min: f64,
    t_max: f64,
    side: f64,
    start_end: Option<End>,
    stop_end: Option<End>,
) -> Option<(End, End)> {
    let (dx, dy) = direction;
    let constraints = [
        (-dx, origin.x, Side::Left),
        (dx, side - origin.x, Side::Right),
        (-dy, origin.y, Side::Bottom),
        (dy, side - origin.y, Side::Top),
    ];
    let (mut t0, mut t1) = (t_min, t_max);
    let (mut side0, mut side1) = (None, None);
    for (p, q, border) in constraints {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else if p < 0.0 {
            let t = q / p;
            if t >= t0 {
                t0 = t;
                side0 = Some(border);
            }
        } else {
            let t = q / p;
            if t <= t1 {
                t1 = t;
                side1 = Some(border);
            }
        }
    }
    // Also when either is NaN (a degenerate direction).
    if t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    let at = |t: f64, border: Side| {
        let raw = Point { x: origin.x + t * dx, y: origin.y + t * dy };
        let clamp = |v: f64| v.clamp(0.0, side);
        let point = match border {
            Side::Left => Point { x: 0.0, y: clamp(raw.y) },
            Side::Right => Point { x: side, y: clamp(raw.y) },
            Side::Bottom => Point { x: clamp(raw.x), y: 0.0 },
            Side::Top => Point { x: clamp(raw.x), y: side },
        };
        End::Border(border, point)
    };
    let start = match (side0, start_end) {
        (Some(border), _) => at(t0, border),
        (None, Some(end)) => end,
        (None, None) => return None,
    };
    let stop = match (side1, stop_end) {
        (Some(border), _) => at(t1, border),
        (None, Some(end)) => end,
        (None, None) => return None,
    };
    Some((start, stop))
}

/// The position of a border point along the perimeter, counter-clockwise from `(0, 0)`, in
/// `[0, 4 side)`.
fn perimeter_position(border: Side, p: Point, side: f64) -> f64 {
    let position = match border {
        Side::Bottom => p.x,
        Side::Right => side + p.y,
        Side::Top => 2.0 * side + (side - p.x),
        Side::Left => 3.0 * side + (side - p.y),
    };
    if position >= 4.0 * side {
        position - 4.0 * side
    } else {
        position
    }
}

fn assemble(pieces: Vec<(End, End)>, vertex_of_group: &[Option<Point>], side: f64) -> VoronoiGraph {
    let mut nodes: Vec<Point> = Vec::new();
    let mut node_of_group = vec![usize::MAX; vertex_of_group.len()];
    for (group, vertex) in vertex_of_group.iter().enumerate() {
        if let Some(p) = vertex {
            node_of_group[group] = nodes.len();
            nodes.push(*p);
        }
    }
    // Border points (and the corners), merged where they coincide, in perimeter order.
    let mut border: Vec<(f64, Point)> = vec![
        (0.0, Point { x: 0.0, y: 0.0 }),
        (side, Point { x: side, y: 0.0 }),
        (2.0 * side, Point { x: side, y: side }),
        (3.0 * side, Point { x: 0.0, y: side }),
    ];
    for (start, stop) in &pieces {
        for end in [start, stop] {
            if let End::Border(which, p) = *end {
                border.push((perimeter_position(which, p, side), p));
            }
        }
    }
    border.sort_by(|a, b| a.0.total_cmp(&b.0));
    border.dedup_by(|later, earlier| later.0 == earlier.0);
    let first_border = nodes.len();
    nodes.extend(border.iter().map(|&(_, p)| p));
    let border_node = |which: Side, p: Point| {
        let position = perimeter_position(which, p, side);
        first_border + border.partition_point(|b| b.0 < position)
    };
    let mut edges: Vec<(usize, usize)> = Vec::new();
    for (start, stop) in pieces {
        let node = |end: End| match end {
            End::Vertex(group) => node_of_group[group],
            End::Border(which, p) => border_node(which, p),
        };
        let (a, b) = (node(start), node(stop));
        if a != b {
            edges.push((a.min(b), a.max(b)));
        }
    }
    let n_border = border.len();
    for k in 0..n_border {
        let (a, b) = (first_border + k, first_border + (k + 1) % n_border);
        if a != b {
            edges.push((a.min(b), a.max(b)));
        }
    }
    edges.sort_unstable();
    edges.dedup();
    VoronoiGraph { nodes, edges }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::rng_for_seed;
    use rand_core::RngCore;

    fn sites(seed: u64, n: usize) -> (Vec<Lattice>, Vec<Point>) {
        let mut rng = rng_for_seed(seed);
        let lattice: Vec<Lattice> =
            (0..n).map(|_| ((rng.next_u64() >> 11) as i64, (rng.next_u64() >> 11) as i64)).collect();
        let scale = 1.0 / (1u64 << 53) as f64;
        let points = lattice.iter().map(|&(x, y)| Point { x: x as f64 * scale, y: y as f64 * scale }).collect();
        (lattice, points)
    }

    fn connected(n: usize, edges: &[(usize, usize)]) -> bool {
        let mut components = UnionFind::<usize>::new(n);
        for &(a, b) in edges {
            components.union(a, b);
        }
        (1..n).all(|i| components.equiv(0, i))
    }

    #[test]
    fn one_and_two_sites() {
        let (lattice, points) = sites(1, 1);
        let graph = voronoi_graph(&lattice, &points, 1.0);
        assert_eq!(graph.nodes.len(), 4);
        assert_eq!(graph.edges, vec![(0, 1), (0, 3), (1, 2), (2, 3)]);
        let (lattice, points) = sites(2, 2);
        let graph = voronoi_graph(&lattice, &points, 1.0);
        assert_eq!(graph.nodes.len(), 6, "the bisector crosses the square: two border nodes");
        assert_eq!(graph.edges.len(), 7);
    }

    #[test]
    fn vertices_are_equidistant_from_their_nearest_sites_and_the_graph_is_planar_and_connected() {
        for seed in 0..10 {
            let n = 5 + 10 * seed as usize;
            let (lattice, points) = sites(seed, n);
            let graph = voronoi_graph(&lattice, &points, 1.0);
            assert!(connected(graph.nodes.len(), &graph.edges), "seed {seed}");
            for p in &graph.nodes {
                assert!((0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y));
                let mut d: Vec<f64> = points.iter().map(|s| s.distance(*p)).collect();
                d.sort_by(f64::total_cmp);
                // An interior vertex is equidistant from its three nearest sites; a border
                // node from two (corners: one).
                let on_x_border = p.x == 0.0 || p.x == 1.0;
                let on_y_border = p.y == 0.0 || p.y == 1.0;
                let ties = match (on_x_border, on_y_border) {
                    (false, false) => 3,
                    (true, true) => 1,
                    _ => 2,
                };
                assert!((d[ties.min(n) - 1] - d[0]).abs() < 1e-9, "seed {seed}: node {p:?}: {:?}", &d[..ties.min(n)]);
            }
            // Planar: Euler's formula with the outer face, V - E + F = 2, and every bounded
            // face is a site's cell.
            assert_eq!(graph.nodes.len() + n + 1, graph.edges.len() + 2, "seed {seed}");
        }
    }
}
