//! The Delaunay triangulation of distinct lattice points, by Bowyer-Watson insertion.
//!
//! The triangulation is closed with one *ghost* vertex at infinity: every hull edge `(a, b)`
//! carries a ghost triangle `(a, b, GHOST)`, so each triangle has three neighbours and the
//! hull needs no special case. A new point deletes every triangle in conflict with it (a
//! finite triangle whose circumcircle strictly contains it; a ghost triangle whose hull edge
//! it is strictly outside of, or on the inside of the segment) and joins the cavity's boundary
//! to itself. Points are inserted along a Hilbert curve, and each is located by walking from
//! the last triangle made, so the whole costs about O(n log n).
//!
//! **Invariant:** with exact predicates ([`super::predicates`]) the result is the Delaunay
//! triangulation: no point lies strictly inside any triangle's circumcircle. Where four or more
//! points are exactly cocircular the choice among the valid triangulations depends on the
//! insertion order, which is fixed, so the result is still a function of the input.

use std::collections::HashMap;

use super::predicates::{incircle, orient, Lattice};

/// The vertex at infinity.
pub const GHOST: u32 = u32::MAX;

/// A triangle: vertices counter-clockwise, `neighbours[i]` across the edge opposite
/// `vertices[i]`. One vertex is [`GHOST`] for the triangles outside the hull.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Triangle {
    pub vertices: [u32; 3],
    pub neighbours: [u32; 3],
}

impl Triangle {
    pub fn is_ghost(&self) -> bool {
        self.vertices.contains(&GHOST)
    }
}

/// A triangulation: triangles (finite and ghost) with their adjacency; for fewer than three
/// points or collinear points, no triangles and the points in order along their line.
#[derive(Clone, Debug, Default)]
pub struct Triangulation {
    pub triangles: Vec<Triangle>,
    /// Set when there are no triangles: the points sorted along their common line.
    pub chain: Vec<u32>,
}

impl Triangulation {
    /// The finite triangles' indices.
    pub fn finite(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.triangles.len()).filter(|&t| !self.triangles[t].is_ghost())
    }

    /// Every edge between two points once, as `(low, high)`, sorted.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = if self.triangles.is_empty() {
            self.chain.windows(2).map(|w| (w[0].min(w[1]), w[0].max(w[1]))).collect()
        } else {
            let mut edges = Vec::with_capacity(self.triangles.len() * 3 / 2);
            for triangle in &self.triangles {
                for i in 0..3 {
                    let (a, b) = (triangle.vertices[(i + 1) % 3], triangle.vertices[(i + 2) % 3]);
                    // Each edge is in two triangles, once in each direction: keep one.
                    if a != GHOST && b != GHOST && a < b {
                        edges.push((a, b));
                    }
                }
            }
            edges
        };
        edges.sort_unstable();
        edges
    }
}

/// The Delaunay triangulation of `points`, which must be distinct.
pub fn delaunay(points: &[Lattice]) -> Triangulation {
    let order = hilbert_order(points);
    let Some(first) = initial_triangle(points, &order) else {
        let mut chain = order;
        // Collinear: sort along the line (by x, then y, which orders any line).
        chain.sort_by_key(|&i| points[i as usize]);
        return Triangulation { triangles: Vec::new(), chain };
    };
    let mut builder = Builder::new(points, first);
    for &point in &order {
        if !first.contains(&point) {
            builder.insert(point);
        }
    }
    Triangulation { triangles: builder.triangles, chain: Vec::new() }
}

/// The first three points of `order` that are not collinear, counter-clockwise: the first two,
/// and the first point off their line.
fn initial_triangle(points: &[Lattice], order: &[u32]) -> Option<[u32; 3]> {
    if order.len() < 3 {
        return None;
    }
    let (a, b) = (order[0], order[1]);
    let c = order[2..]
        .iter()
        .copied()
        .find(|&c| orient(points[a as usize], points[b as usize], points[c as usize]) != 0)?;
    if orient(points[a as usize], points[b as usize], points[c as usize]) > 0 {
        Some([a, b, c])
    } else {
        Some([a, c, b])
    }
}

/// The points' indices along a Hilbert curve over their bounding box (16 bits a side), ties by
/// index: consecutive points are close, so each walk is short.
fn hilbert_order(points: &[Lattice]) -> Vec<u32> {
    let (mut min_x, mut min_y, mut max_x, mut max_y) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for &(x, y) in points {
        min_x = min_x.min(x);
        min_y = min_y.min(y);
        max_x = max_x.max(x);
        max_y = max_y.max(y);
    }
    let span = (max_x - min_x).max(max_y - min_y).max(1) as i128;
    let cell = |value: i64, min: i64| ((i128::from(value - min) * 65535) / span) as u32;
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| (hilbert_index(cell(x, min_x), cell(y, min_y)), i as u32))
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// The position of cell `(x, y)` (each below 2^16) along the Hilbert curve.
fn hilbert_index(mut x: u32, mut y: u32) -> u64 {
    let mut index = 0u64;
    let mut s = 1u32 << 15;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        index += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = s.wrapping_mul(2).wrapping_sub(1).wrapping_sub(x) & 0xffff;
                y = s.wrapping_mul(2).wrapping_sub(1).wrapping_sub(y) & 0xffff;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    index
}

struct Builder<'a> {
    points: &'a [Lattice],
    triangles: Vec<Triangle>,
    /// The insertion during which each triangle was last visited (cavity search marks).
    visited: Vec<u32>,
    in_cavity: Vec<bool>,
    stamp: u32,
    last: u32,
    // Scratch space reused by every insertion.
    cavity: Vec<u32>,
    stack: Vec<u32>,
    boundary: Vec<(u32, u32, u32)>,
    by_start: HashMap<u32, u32>,
}

impl<'a> Builder<'a> {
    fn new(points: &'a [Lattice], [a, b, c]: [u32; 3]) -> Self {
        let triangles = vec![
            Triangle { vertices: [a, b, c], neighbours: [1, 2, 3] },
            // Across each edge of the first triangle, the ghost of that hull edge, the edge
            // reversed so that the ghost is on its left.
            Triangle { vertices: [c, b, GHOST], neighbours: [3, 2, 0] },
            Triangle { vertices: [a, c, GHOST], neighbours: [1, 3, 0] },
            Triangle { vertices: [b, a, GHOST], neighbours: [2, 1, 0] },
        ];
        let count = triangles.len();
        Builder {
            points,
            triangles,
            visited: vec![0; count],
            in_cavity: vec![false; count],
            stamp: 0,
            last: 0,
            cavity: Vec::new(),
            stack: Vec::new(),
            boundary: Vec::new(),
            by_start: HashMap::new(),
        }
    }

    fn point(&self, vertex: u32) -> Lattice {
        self.points[vertex as usize]
    }

    /// Whether `p` conflicts with triangle `t` (see the module docs).
    fn conflicts(&self, t: u32, p: Lattice) -> bool {
        let [a, b, c] = self.triangles[t as usize].vertices;
        if let Some(ghost_at) = [a, b, c].iter().position(|&v| v == GHOST) {
            let vertices = [a, b, c];
            let (x, y) = (self.point(vertices[(ghost_at + 1) % 3]), self.point(vertices[(ghost_at + 2) % 3]));
            return match orient(x, y, p) {
                1 => true,
                0 => {
                    // On the hull edge's line: in conflict only strictly inside the segment.
                    let dot = |from: Lattice, to: Lattice| {
                        i128::from(p.0 - from.0) * i128::from(to.0 - from.0)
                            + i128::from(p.1 - from.1) * i128::from(to.1 - from.1)
                    };
                    dot(x, y) > 0 && dot(y, x) > 0
                }
                _ => false,
            };
        }
        incircle(self.point(a), self.point(b), self.point(c), p) > 0
    }

    /// A triangle in conflict with `p`: a straight walk from the last triangle made (which
    /// ends on a Delaunay triangulation), with a scan of every triangle as a backstop.
    fn locate(&self, p: Lattice) -> u32 {
        let mut t = self.last;
        if self.triangles[t as usize].is_ghost() {
            let ghost_at = self.triangles[t as usize].vertices.iter().position(|&v| v == GHOST).unwrap_or(0);
            t = self.triangles[t as usize].neighbours[ghost_at];
        }
        let limit = self.triangles.len() + 16;
        'walk: for _ in 0..limit {
            let triangle = self.triangles[t as usize];
            if triangle.is_ghost() {
                // Reached by crossing a hull edge that p is strictly outside of.
                return t;
            }
            for i in 0..3 {
                let (x, y) = (triangle.vertices[(i + 1) % 3], triangle.vertices[(i + 2) % 3]);
                if orient(self.point(x), self.point(y), p) < 0 {
                    t = triangle.neighbours[i];
                    continue 'walk;
                }
            }
            // p is in the closed triangle (not at a vertex: points are distinct), so strictly
            // inside its circumcircle.
            return t;
        }
        (0..self.triangles.len() as u32).find(|&t| self.conflicts(t, p)).unwrap_or(0)
    }

    fn insert(&mut self, vertex: u32) {
        let p = self.point(vertex);
        let start = self.locate(p);
        self.stamp += 1;
        self.cavity.clear();
        self.stack.clear();
        self.stack.push(start);
        self.visited[start as usize] = self.stamp;
        while let Some(t) = self.stack.pop() {
            self.cavity.push(t);
            self.in_cavity[t as usize] = true;
            for i in 0..3 {
                let neighbour = self.triangles[t as usize].neighbours[i];
                if self.visited[neighbour as usize] != self.stamp {
                    self.visited[neighbour as usize] = self.stamp;
                    if self.conflicts(neighbour, p) {
                        self.stack.push(neighbour);
                    }
                }
            }
        }
        // The cavity's boundary edges (x, y), counter-clockwise around it, with the triangle
        // outside each.
        self.boundary.clear();
        for &t in &self.cavity {
            let triangle = self.triangles[t as usize];
            for i in 0..3 {
                let outside = triangle.neighbours[i];
                if !self.in_cavity[outside as usize] {
                    self.boundary.push((triangle.vertices[(i + 1) % 3], triangle.vertices[(i + 2) % 3], outside));
                }
            }
        }
        for &t in &self.cavity {
            self.in_cavity[t as usize] = false;
        }
        // One new triangle (x, y, p) per boundary edge, in the cavity's slots first.
        let mut slots = std::mem::take(&mut self.cavity);
        while slots.len() < self.boundary.len() {
            slots.push(self.triangles.len() as u32);
            self.triangles.push(Triangle { vertices: [0; 3], neighbours: [0; 3] });
            self.visited.push(0);
            self.in_cavity.push(false);
        }
        self.by_start.clear();
        for (k, &(x, y, outside)) in self.boundary.iter().enumerate() {
            let t = slots[k];
            self.triangles[t as usize] = Triangle { vertices: [x, y, vertex], neighbours: [0, 0, outside] };
            self.by_start.insert(x, t);
            // The outside triangle's neighbour across (y, x) is now t.
            let back = &mut self.triangles[outside as usize];
            for i in 0..3 {
                if back.vertices[(i + 1) % 3] == y && back.vertices[(i + 2) % 3] == x {
                    back.neighbours[i] = t;
                }
            }
        }
        for (&(_, y, _), &t) in self.boundary.iter().zip(&slots) {
            // Edge (y, p) of t is edge (p, y) of the new triangle that starts at y.
            let next = self.by_start[&y];
            self.triangles[t as usize].neighbours[0] = next;
            self.triangles[next as usize].neighbours[1] = t;
        }
        self.last = slots[0];
        slots.clear();
        self.cavity = slots;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::rng_for_seed;
    use rand_core::RngCore;

    fn random_points(seed: u64, n: usize, bits: u32) -> Vec<Lattice> {
        let mut rng = rng_for_seed(seed);
        let mut seen = std::collections::BTreeSet::new();
        let mut points = Vec::new();
        while points.len() < n {
            let p = ((rng.next_u64() >> (64 - bits)) as i64, (rng.next_u64() >> (64 - bits)) as i64);
            if seen.insert(p) {
                points.push(p);
            }
        }
        points
    }

    /// Checks adjacency, orientation, the empty-circle property against every point, and
    /// Euler's count of edges, independently of the builder.
    fn check(points: &[Lattice], triangulation: &Triangulation) {
        let triangles = &triangulation.triangles;
        for (t, triangle) in triangles.iter().enumerate() {
            for i in 0..3 {
                let (x, y) = (triangle.vertices[(i + 1) % 3], triangle.vertices[(i + 2) % 3]);
                let across = &triangles[triangle.neighbours[i] as usize];
                let back = (0..3).find(|&j| across.vertices[(j + 1) % 3] == y && across.vertices[(j + 2) % 3] == x);
                let j = back.unwrap_or_else(|| panic!("triangle {t} edge {i}: the neighbour lacks the edge"));
                assert_eq!(across.neighbours[j] as usize, t);
            }
            if !triangle.is_ghost() {
                let [a, b, c] = triangle.vertices.map(|v| points[v as usize]);
                assert_eq!(orient(a, b, c), 1, "triangle {t} is not counter-clockwise");
                for (q, &p) in points.iter().enumerate() {
                    assert!(incircle(a, b, c, p) <= 0, "point {q} is inside triangle {t}'s circumcircle");
                }
            }
        }
        let hull = triangles.iter().filter(|t| t.is_ghost()).count();
        let finite = triangles.len() - hull;
        // Euler: a triangulation of n points with h on the hull has 2n - 2 - h triangles.
        assert_eq!(finite, 2 * points.len() - 2 - hull);
        assert_eq!(triangulation.edges().len(), 3 * points.len() - 3 - hull);
    }

    #[test]
    fn random_points_are_triangulated_exactly() {
        for seed in 0..20 {
            let points = random_points(seed, 3 + seed as usize * 7, 53);
            check(&points, &delaunay(&points));
        }
    }

    #[test]
    fn grids_full_of_cocircular_and_collinear_points_are_triangulated() {
        // A 7 x 6 lattice: every unit square's corners are cocircular, every row collinear.
        let points: Vec<Lattice> = (0..42).map(|i| ((i % 7) * 1000, (i / 7) * 1000)).collect();
        let triangulation = delaunay(&points);
        check(&points, &triangulation);
        // Dense small coordinates: many collinear and cocircular points at random.
        let points = random_points(7, 200, 4 + 1);
        let points: Vec<Lattice> = points.into_iter().collect();
        check(&points, &delaunay(&points));
    }

    #[test]
    fn collinear_and_tiny_inputs_give_chains() {
        let line: Vec<Lattice> = [(4, 4), (0, 0), (2, 2), (9, 9)].to_vec();
        let triangulation = delaunay(&line);
        assert!(triangulation.triangles.is_empty());
        assert_eq!(triangulation.edges(), vec![(0, 2), (0, 3), (1, 2)]);
        assert_eq!(delaunay(&[(0, 0), (5, 1)]).edges(), vec![(0, 1)]);
        assert!(delaunay(&[(3, 3)]).edges().is_empty());
        assert!(delaunay(&[]).edges().is_empty());
        // Collinear first points, then one off the line.
        let points = [(0, 0), (1, 0), (2, 0), (3, 0), (1, 5)];
        check(&points, &delaunay(&points));
    }
}
