//! A bucket grid over points in the square `[0, side]^2`, for radius and nearest-neighbour
//! queries in time proportional to the answer rather than to the number of points.

use crate::model::Point;

/// Points bucketed by square cells, each cell's points in increasing index order.
pub struct CellGrid<'a> {
    points: &'a [Point],
    cell: f64,
    cells_per_side: usize,
    /// `starts[c]..starts[c + 1]` indexes `members` for cell `c` (row-major).
    starts: Vec<usize>,
    members: Vec<u32>,
}

impl<'a> CellGrid<'a> {
    /// A grid of cells of side at least `cell` (and at most about `points.len()` cells).
    pub fn new(points: &'a [Point], side: f64, cell: f64) -> Self {
        let max_cells = ((points.len() as f64).sqrt().ceil() as usize).max(1);
        let cells_per_side = ((side / cell).floor() as usize).clamp(1, max_cells);
        let cell = side / cells_per_side as f64;
        let index = |p: &Point| -> usize {
            let cx = ((p.x / cell) as usize).min(cells_per_side - 1);
            let cy = ((p.y / cell) as usize).min(cells_per_side - 1);
            cy * cells_per_side + cx
        };
        let mut counts = vec![0usize; cells_per_side * cells_per_side + 1];
        for p in points {
            counts[index(p) + 1] += 1;
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let starts = counts.clone();
        let mut next = counts;
        let mut members = vec![0u32; points.len()];
        for (i, p) in points.iter().enumerate() {
            let c = index(p);
            members[next[c]] = i as u32;
            next[c] += 1;
        }
        CellGrid { points, cell, cells_per_side, starts, members }
    }

    fn cell_of(&self, p: Point) -> (usize, usize) {
        let cx = ((p.x / self.cell) as usize).min(self.cells_per_side - 1);
        let cy = ((p.y / self.cell) as usize).min(self.cells_per_side - 1);
        (cx, cy)
    }

    fn members(&self, cx: usize, cy: usize) -> &[u32] {
        let c = cy * self.cells_per_side + cx;
        &self.members[self.starts[c]..self.starts[c + 1]]
    }

    /// Every pair `(i, j)`, `i < j`, at distance at most `radius` (which must not exceed the
    /// cell side), sorted.
    pub fn pairs_within(&self, radius: f64) -> Vec<(usize, usize)> {
        debug_assert!(radius <= self.cell * (1.0 + 1e-12) || self.cells_per_side == 1);
        let n = self.cells_per_side;
        let mut pairs = Vec::new();
        for (i, &p) in self.points.iter().enumerate() {
            let (cx, cy) = self.cell_of(p);
            for ny in cy.saturating_sub(1)..=(cy + 1).min(n - 1) {
                for nx in cx.saturating_sub(1)..=(cx + 1).min(n - 1) {
                    for &j in self.members(nx, ny) {
                        let j = j as usize;
                        if j > i && p.distance(self.points[j]) <= radius {
                            pairs.push((i, j));
                        }
                    }
                }
            }
        }
        pairs.sort_unstable();
        pairs
    }

    /// The `k` points nearest to point `i` (itself excluded), nearest first, ties by index.
    pub fn nearest(&self, i: usize, k: usize) -> Vec<usize> {
        let p = self.points[i];
        let (cx, cy) = self.cell_of(p);
        let n = self.cells_per_side as i64;
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        let mut ring = 0i64;
        loop {
            // The cells at Chebyshev distance `ring` from p's cell.
            let (x0, y0, x1, y1) = (cx as i64 - ring, cy as i64 - ring, cx as i64 + ring, cy as i64 + ring);
            let mut any_cell = false;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let on_ring = x == x0 || x == x1 || y == y0 || y == y1;
                    if !on_ring || x < 0 || y < 0 || x >= n || y >= n {
                        continue;
                    }
                    any_cell = true;
                    for &j in self.members(x as usize, y as usize) {
                        let j = j as usize;
                        if j == i {
                            continue;
                        }
                        let candidate = (p.distance(self.points[j]), j);
                        if best.len() < k || candidate < best[best.len() - 1] {
                            let at = best.partition_point(|b| *b < candidate);
                            best.insert(at, candidate);
                            best.truncate(k);
                        }
                    }
                }
            }
            // Every point beyond this ring is at least `ring * cell` away.
            let full = best.len() == k && best[k - 1].0 < ring as f64 * self.cell;
            if full || !any_cell {
                break;
            }
            ring += 1;
        }
        best.into_iter().map(|(_, j)| j).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{rng_for_seed, unit_f64};

    fn points(seed: u64, n: usize) -> Vec<Point> {
        let mut rng = rng_for_seed(seed);
        (0..n).map(|_| Point { x: unit_f64(&mut rng), y: unit_f64(&mut rng) }).collect()
    }

    #[test]
    fn pairs_within_match_all_pairs() {
        for (seed, n, radius) in [(1, 300, 0.08), (2, 50, 0.3), (3, 5, 1.5)] {
            let pts = points(seed, n);
            let grid = CellGrid::new(&pts, 1.0, radius);
            let mut expected = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    if pts[i].distance(pts[j]) <= radius {
                        expected.push((i, j));
                    }
                }
            }
            assert_eq!(grid.pairs_within(radius), expected);
        }
    }

    #[test]
    fn nearest_matches_sorting_everything() {
        let pts = points(4, 400);
        let grid = CellGrid::new(&pts, 1.0, 1.0 / 14.0);
        for i in (0..400).step_by(7) {
            for k in [1, 4, 9] {
                let mut all: Vec<(f64, usize)> =
                    (0..400).filter(|&j| j != i).map(|j| (pts[i].distance(pts[j]), j)).collect();
                all.sort_by(|a, b| a.partial_cmp(b).unwrap());
                let expected: Vec<usize> = all.iter().take(k).map(|&(_, j)| j).collect();
                assert_eq!(grid.nearest(i, k), expected, "point {i}, k {k}");
            }
        }
        let few = points(5, 3);
        assert_eq!(CellGrid::new(&few, 1.0, 0.5).nearest(0, 10).len(), 2);
    }
}
