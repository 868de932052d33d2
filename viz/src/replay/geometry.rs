//! Shared by the page and the step picture: where nodes go on the drawing, colours, where
//! robots sharing a node sit, hulls of communication groups, and text escaping.

use scenarios::Point;

/// Margin around the graph in drawing units, room for flags and labels.
pub const MARGIN: f64 = 48.0;
/// The graph is scaled to fit this box (inside the margins), keeping its aspect ratio.
pub const BOX_WIDTH: f64 = 920.0;
pub const BOX_HEIGHT: f64 = 780.0;
/// Robot circle radius and the distance of robots sharing a node from that node.
pub const ROBOT_RADIUS: f64 = 10.0;
pub const SHARE_OFFSET: f64 = 13.0;

/// Colours of robot types, in order (repeated for more types).
pub const TYPE_COLOURS: [&str; 8] =
    ["#1f5fbf", "#8e44ad", "#c0392b", "#138d75", "#b7950b", "#d35400", "#5d6d7e", "#e84393"];

pub const EDGE_COLOUR: &str = "#b3b3b3";
pub const RISKY_COLOUR: &str = "#e67e22";
pub const LINK_COLOUR: &str = "#17a9b8";
pub const GROUP_COLOUR: &str = "#5dade2";
pub const SUPPORT_COLOUR: &str = "#1e9e4a";

pub fn type_colour(robot_type: usize) -> &'static str {
    TYPE_COLOURS[robot_type % TYPE_COLOURS.len()]
}

/// Node positions in drawing units: y grows upwards in the scenario and downwards on screen.
#[derive(Clone, Debug)]
pub struct Layout {
    pub width: f64,
    pub height: f64,
    /// Drawing units per scenario unit.
    pub scale: f64,
    pub nodes: Vec<(f64, f64)>,
}

pub fn layout(points: &[Point], side: f64) -> Layout {
    let (mut min_x, mut max_x, mut min_y, mut max_y) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        min_x = min_x.min(p.x);
        max_x = max_x.max(p.x);
        min_y = min_y.min(p.y);
        max_y = max_y.max(p.y);
    }
    if points.is_empty() {
        (min_x, max_x, min_y, max_y) = (0.0, 1.0, 0.0, 1.0);
    }
    // A single node, or nodes on one line: give the flat direction some extent.
    let fallback = if side.is_finite() && side > 0.0 { side } else { 1.0 };
    let span = (max_x - min_x).max(max_y - min_y);
    let span = if span > 0.0 { span } else { fallback };
    let (mut dx, mut dy) = (max_x - min_x, max_y - min_y);
    if dx < span * 0.05 {
        min_x -= (span * 0.05 - dx) / 2.0;
        dx = span * 0.05;
    }
    if dy < span * 0.05 {
        min_y -= (span * 0.05 - dy) / 2.0;
        dy = span * 0.05;
    }
    let scale = (BOX_WIDTH / dx).min(BOX_HEIGHT / dy);
    let width = round1(dx * scale + 2.0 * MARGIN);
    let height = round1(dy * scale + 2.0 * MARGIN);
    let nodes = points
        .iter()
        .map(|p| (round1(MARGIN + (p.x - min_x) * scale), round1(MARGIN + (min_y + dy - p.y) * scale)))
        .collect();
    Layout { width, height, scale, nodes }
}

/// `x` rounded to one decimal (drawing units are about pixels).
pub fn round1(x: f64) -> f64 {
    let r = (x * 10.0).round() / 10.0;
    if r == 0.0 {
        0.0
    } else {
        r
    }
}

/// Where every robot is drawn: its node, or around it when robots share the node.
pub fn robot_points(layout: &Layout, positions: &[u32]) -> Vec<(f64, f64)> {
    positions
        .iter()
        .enumerate()
        .map(|(r, &node)| {
            let (x, y) = layout.nodes.get(node as usize).copied().unwrap_or((0.0, 0.0));
            let sharing: Vec<usize> =
                positions.iter().enumerate().filter(|(_, &n)| n == node).map(|(i, _)| i).collect();
            if sharing.len() < 2 {
                return (x, y);
            }
            let k = sharing.iter().position(|&i| i == r).unwrap_or(0) as f64;
            let angle = -std::f64::consts::FRAC_PI_2 + 2.0 * std::f64::consts::PI * k / sharing.len() as f64;
            (round1(x + SHARE_OFFSET * angle.cos()), round1(y + SHARE_OFFSET * angle.sin()))
        })
        .collect()
}

/// Convex hull (counter-clockwise on screen), collinear points dropped; fewer than three
/// distinct points come back as they are (deduplicated).
pub fn convex_hull(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut sorted: Vec<(f64, f64)> = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    sorted.dedup();
    if sorted.len() < 3 {
        return sorted;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> =
            if pass == 0 { Box::new(sorted.iter()) } else { Box::new(sorted.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

pub use crate::chart::escape;

/// A drawing coordinate as SVG text (one decimal, no "-0").
pub fn num(x: f64) -> String {
    let text = format!("{:.1}", round1(x));
    text.strip_suffix(".0").map(str::to_string).unwrap_or(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_a_middle_point() {
        let hull = convex_hull(&[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]);
        assert_eq!(hull.len(), 4);
        assert!(!hull.contains(&(0.5, 0.5)));
    }

    #[test]
    fn layout_flips_y_and_keeps_a_single_node_inside() {
        let l = layout(&[Point { x: 0.0, y: 0.0 }, Point { x: 1.0, y: 1.0 }], 1.0);
        assert!(l.nodes[0].1 > l.nodes[1].1);
        let single = layout(&[Point { x: 0.3, y: 0.3 }], 1.0);
        assert!(single.nodes[0].0 > 0.0 && single.nodes[0].0 < single.width);
    }

    #[test]
    fn escape_handles_markup_and_control_characters() {
        assert_eq!(escape("a<b>&\"'\u{1}"), "a&lt;b&gt;&amp;&quot;&apos; ");
        assert_eq!(num(-0.04), "0");
        assert_eq!(num(12.25), "12.3");
    }
}
