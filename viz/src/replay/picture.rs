//! The static SVG of one step.

use std::collections::BTreeSet;
use std::fmt::Write;

use world::report::{StepEvent, SupportEvent};

use super::geometry::{
    convex_hull, escape, layout, num, robot_points, type_colour, Layout, EDGE_COLOUR, GROUP_COLOUR, LINK_COLOUR,
    RISKY_COLOUR, ROBOT_RADIUS, SHARE_OFFSET, SUPPORT_COLOUR,
};
use super::RunRecord;

const FONT: &str = "DejaVu Sans, Arial, sans-serif";
const CAPTION_HEIGHT: f64 = 52.0;
const LEGEND_WIDTH: f64 = 220.0;
const FOOTER_LINE: f64 = 18.0;

/// `step` is in `0..=T` and the record has been checked.
///
/// The picture is drawn bottom layer first: the caption, then (below it) groups, the edges
/// of supported moves, edges, radio links, supporters' lines, nodes, goals, moves, robots and
/// the supports in words, then the legend on the right.
pub fn step_svg(run: &RunRecord, step: usize) -> String {
    let view = StepView::new(run, step);
    let mut s = String::new();
    view.open(&mut s);
    view.caption(&mut s, step);
    let _ = writeln!(s, r#"<g transform="translate(0,{})">"#, num(CAPTION_HEIGHT));
    view.groups(&mut s);
    view.supported_edges(&mut s);
    view.edges(&mut s);
    view.links(&mut s);
    view.supporter_lines(&mut s);
    view.support_nodes(&mut s);
    view.nodes(&mut s);
    view.support_rings(&mut s);
    view.node_ids(&mut s);
    view.goals(&mut s);
    view.moves(&mut s);
    view.robots(&mut s);
    view.supports_in_words(&mut s);
    s.push_str("</g>\n");

    legend(&mut s, run, view.lay.width + 8.0, CAPTION_HEIGHT + 8.0);
    s.push_str("</svg>\n");
    s
}

/// One step of a run as it is drawn: the layout, where the robots are, what the step did
/// (`None` past the last step: the final positions).
struct StepView<'a> {
    run: &'a RunRecord,
    lay: Layout,
    /// Each robot's node.
    positions: Vec<u32>,
    /// Each robot's place in the picture.
    robots: Vec<(f64, f64)>,
    event: Option<&'a StepEvent>,
    supports: &'a [SupportEvent],
}

impl<'a> StepView<'a> {
    fn new(run: &'a RunRecord, step: usize) -> StepView<'a> {
        let scenario = &run.scenario;
        let points = scenario.coordinates.as_deref().unwrap_or(&[]);
        let lay = layout(points, scenario.side);
        let positions = run.positions_at(step);
        let robots = robot_points(&lay, &positions);
        let event = run.events.get(step);
        let supports = event.map(|e| e.supports.as_slice()).unwrap_or(&[]);
        StepView { run, lay, positions, robots, event, supports }
    }

    /// The `<svg>` element and its white background, tall enough for the graph with the
    /// supports in words under it, and for the legend.
    fn open(&self, s: &mut String) {
        let supports = self.supports;
        let footer_height = if supports.is_empty() { 0.0 } else { 10.0 + FOOTER_LINE * supports.len() as f64 };
        let legend_height = 40.0 + 22.0 * (self.run.scenario.types.len() as f64 + 8.0);
        let width = self.lay.width + LEGEND_WIDTH;
        let height = (CAPTION_HEIGHT + self.lay.height + footer_height).max(CAPTION_HEIGHT + legend_height);
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="{FONT}">"#,
            w = num(width),
            h = num(height)
        );
        s.push('\n');
        let _ = writeln!(s, r##"<rect x="0" y="0" width="{}" height="{}" fill="#ffffff"/>"##, num(width), num(height));
    }

    /// Two lines: the scenario, algorithm, step and cost so far; then what this step does,
    /// or after the last step how the run ended.
    fn caption(&self, s: &mut String, step: usize) {
        let run = self.run;
        let n_steps = run.events.len();
        let cost_before = run.cost_before(step);
        let _ = writeln!(
            s,
            r##"<text x="16" y="22" font-size="15" font-weight="bold" fill="#222">{} — {} · step {step} / {n_steps} · cost so far {:.3}</text>"##,
            escape(&run.scenario.name),
            escape(&run.summary.algo),
            cost_before
        );
        let detail = match self.event {
            Some(e) => format!(
                "this step: cost +{:.3} (then {:.3}), {} moving, {} links, {} groups, {} support{}",
                e.step_cost,
                e.cost_so_far,
                e.positions.iter().zip(&e.next_positions).filter(|(a, b)| a != b).count(),
                e.links.len(),
                e.groups.len(),
                e.supports.len(),
                if e.supports.len() == 1 { "" } else { "s" }
            ),
            None => format!(
                "final positions: {}, total cost {:.3}, {}/{} robots home",
                end_reason(run),
                run.summary.total_cost,
                run.summary.robots_at_goal,
                run.summary.n_robots
            ),
        };
        let _ = writeln!(s, r##"<text x="16" y="41" font-size="12" fill="#555">{}</text>"##, escape(&detail));
    }

    /// Communication groups: a padded hull around each group of two or more robots.
    fn groups(&self, s: &mut String) {
        let Some(e) = self.event else { return };
        for group in e.groups.iter().filter(|g| g.len() > 1) {
            let members: Vec<(f64, f64)> = group.iter().filter_map(|&r| self.robots.get(r as usize).copied()).collect();
            let hull = convex_hull(&members);
            if hull.is_empty() {
                continue;
            }
            let mut d = String::new();
            for (i, (x, y)) in hull.iter().enumerate() {
                let _ = write!(d, "{}{},{} ", if i == 0 { "M" } else { "L" }, num(*x), num(*y));
            }
            d.push('Z');
            let _ = writeln!(
                s,
                r#"<path d="{d}" fill="{GROUP_COLOUR}" stroke="{GROUP_COLOUR}" stroke-width="{}" stroke-linejoin="round" opacity="0.2"/>"#,
                num(2.0 * ROBOT_RADIUS + 14.0)
            );
        }
    }

    /// The edges the receivers of support cross, broad and pale, under everything else.
    fn supported_edges(&self, s: &mut String) {
        let nodes = &self.lay.nodes;
        for support in self.supports {
            let (a, b) = (nodes[support.edge.0 as usize], nodes[support.edge.1 as usize]);
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{SUPPORT_COLOUR}" stroke-width="10" stroke-linecap="round" opacity="0.45"/>"#,
                num(a.0),
                num(a.1),
                num(b.0),
                num(b.1)
            );
        }
    }

    /// The graph's edges, risky ones dashed.
    fn edges(&self, s: &mut String) {
        let nodes = &self.lay.nodes;
        s.push_str("<g fill=\"none\">\n");
        for edge in &self.run.scenario.edges {
            let (a, b) = (nodes[edge.u], nodes[edge.v]);
            let style = if edge.is_risky() {
                format!(r#"stroke="{RISKY_COLOUR}" stroke-width="2.4" stroke-dasharray="7 4""#)
            } else {
                format!(r#"stroke="{EDGE_COLOUR}" stroke-width="1.5""#)
            };
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" {style}/>"#,
                num(a.0),
                num(a.1),
                num(b.0),
                num(b.1)
            );
        }
        s.push_str("</g>\n");
    }

    /// Radio links between robots in range.
    fn links(&self, s: &mut String) {
        let Some(e) = self.event else { return };
        for &(a, b) in &e.links {
            let (p, q) = (self.robots[a as usize], self.robots[b as usize]);
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{LINK_COLOUR}" stroke-width="1.6" opacity="0.75"/>"#,
                num(p.0),
                num(p.1),
                num(q.0),
                num(q.1)
            );
        }
    }

    /// A dashed line from each supporter to its support node.
    fn supporter_lines(&self, s: &mut String) {
        for support in self.supports {
            let p = self.robots[support.supporter as usize];
            let q = self.lay.nodes[support.support_node as usize];
            let _ = writeln!(
                s,
                r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{SUPPORT_COLOUR}" stroke-width="2.2" stroke-dasharray="3 3"/>"#,
                num(p.0),
                num(p.1),
                num(q.0),
                num(q.1)
            );
        }
    }

    /// A diamond under every node that supports some risky edge.
    fn support_nodes(&self, s: &mut String) {
        let edges = &self.run.scenario.edges;
        let support_nodes: BTreeSet<usize> = edges.iter().flat_map(|e| e.support.iter().copied()).collect();
        for &n in &support_nodes {
            let (x, y) = self.lay.nodes[n];
            let _ = writeln!(
                s,
                r##"<path d="{}" fill="#fff3e6" stroke="{RISKY_COLOUR}" stroke-width="1.6"/>"##,
                diamond(x, y, 9.0)
            );
        }
    }

    /// A small circle at every node.
    fn nodes(&self, s: &mut String) {
        s.push_str("<g fill=\"#ffffff\" stroke=\"#666666\" stroke-width=\"1.2\">\n");
        for &(x, y) in &self.lay.nodes {
            let _ = writeln!(s, r#"<circle cx="{}" cy="{}" r="4.5"/>"#, num(x), num(y));
        }
        s.push_str("</g>\n");
    }

    /// A ring around each support node in use this step (around the robots on it when they
    /// share it).
    fn support_rings(&self, s: &mut String) {
        for support in self.supports {
            let (x, y) = self.lay.nodes[support.support_node as usize];
            let on_node = self.positions.iter().filter(|&&n| n == support.support_node).count();
            let radius = if on_node >= 2 { SHARE_OFFSET + ROBOT_RADIUS + 4.0 } else { 14.0 };
            let _ = writeln!(
                s,
                r#"<circle cx="{}" cy="{}" r="{}" fill="none" stroke="{SUPPORT_COLOUR}" stroke-width="2.5"/>"#,
                num(x),
                num(y),
                num(radius)
            );
        }
    }

    /// Every node's id, below and right of it.
    fn node_ids(&self, s: &mut String) {
        s.push_str("<g font-size=\"10\" fill=\"#8a8a8a\">\n");
        for (i, &(x, y)) in self.lay.nodes.iter().enumerate() {
            let _ = writeln!(s, r#"<text x="{}" y="{}">{i}</text>"#, num(x + 6.0), num(y + 14.0));
        }
        s.push_str("</g>\n");
    }

    /// Goals: a flag in the robot's colour.
    fn goals(&self, s: &mut String) {
        for (r, robot) in self.run.scenario.robots.iter().enumerate() {
            let (x, y) = self.lay.nodes[robot.goal];
            s.push_str(&flag(x, y, type_colour(robot.robot_type), &r.to_string()));
        }
    }

    /// An arrow for each move about to be made.
    fn moves(&self, s: &mut String) {
        let Some(e) = self.event else { return };
        let next = robot_points(&self.lay, &e.next_positions);
        for (r, (from, to)) in self.robots.iter().zip(&next).enumerate() {
            if e.positions[r] == e.next_positions[r] {
                continue;
            }
            s.push_str(&arrow(*from, *to, type_colour(self.run.scenario.robots[r].robot_type)));
        }
    }

    /// The robots: a disc in their type's colour with their id.
    fn robots(&self, s: &mut String) {
        for (r, &(x, y)) in self.robots.iter().enumerate() {
            let colour = type_colour(self.run.scenario.robots[r].robot_type);
            let _ = writeln!(
                s,
                r##"<circle cx="{}" cy="{}" r="{}" fill="{colour}" stroke="#ffffff" stroke-width="2"/>"##,
                num(x),
                num(y),
                num(ROBOT_RADIUS)
            );
            let _ = writeln!(
                s,
                r##"<text x="{}" y="{}" font-size="11" font-weight="bold" fill="#ffffff" text-anchor="middle">{r}</text>"##,
                num(x),
                num(y + 4.0)
            );
        }
    }

    /// The step's supports in words, one line each under the graph.
    fn supports_in_words(&self, s: &mut String) {
        for (i, support) in self.supports.iter().enumerate() {
            let _ = writeln!(
                s,
                r#"<text x="16" y="{}" font-size="12" fill="{SUPPORT_COLOUR}">{}</text>"#,
                num(self.lay.height + 4.0 + FOOTER_LINE * (i as f64 + 0.5)),
                escape(&support_text(support))
            );
        }
    }
}

/// "robot 2 supports robot 5 on edge (3,7) from node 4".
pub fn support_text(support: &world::report::SupportEvent) -> String {
    format!(
        "robot {} supports robot {} on edge ({},{}) from node {}",
        support.supporter, support.receiver, support.edge.0, support.edge.1, support.support_node
    )
}

pub fn end_reason(run: &RunRecord) -> String {
    run.summary.end_reason.name().to_string()
}

fn diamond(x: f64, y: f64, r: f64) -> String {
    format!(
        "M{},{} L{},{} L{},{} L{},{} Z",
        num(x),
        num(y - r),
        num(x + r),
        num(y),
        num(x),
        num(y + r),
        num(x - r),
        num(y)
    )
}

fn flag(x: f64, y: f64, colour: &str, label: &str) -> String {
    format!(
        "<g><line x1=\"{x}\" y1=\"{y}\" x2=\"{x}\" y2=\"{top}\" stroke=\"#333333\" stroke-width=\"1.5\"/>\
         <path d=\"M{x},{top} L{tip},{mid} L{x},{low} Z\" fill=\"{colour}\" stroke=\"{colour}\" stroke-width=\"1\"/>\
         <text x=\"{lx}\" y=\"{ly}\" font-size=\"9\" font-weight=\"bold\" fill=\"{colour}\">{label}</text></g>\n",
        x = num(x),
        y = num(y),
        top = num(y - 22.0),
        tip = num(x + 13.0),
        mid = num(y - 18.0),
        low = num(y - 14.0),
        lx = num(x + 14.0),
        ly = num(y - 21.0),
        label = escape(label),
    )
}

/// A thin arrow from a robot towards the node it moves to, stopping short of both.
fn arrow(from: (f64, f64), to: (f64, f64), colour: &str) -> String {
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let length = (dx * dx + dy * dy).sqrt();
    if length < 2.0 * ROBOT_RADIUS + 6.0 {
        return String::new();
    }
    let (ux, uy) = (dx / length, dy / length);
    let start = (from.0 + ux * (ROBOT_RADIUS + 2.0), from.1 + uy * (ROBOT_RADIUS + 2.0));
    let end = (to.0 - ux * 7.0, to.1 - uy * 7.0);
    let base = (end.0 - ux * 9.0, end.1 - uy * 9.0);
    let (px, py) = (-uy * 4.5, ux * 4.5);
    format!(
        "<g opacity=\"0.8\"><line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{colour}\" stroke-width=\"2\"/>\
         <path d=\"M{},{} L{},{} L{},{} Z\" fill=\"{colour}\"/></g>\n",
        num(start.0),
        num(start.1),
        num(base.0),
        num(base.1),
        num(end.0),
        num(end.1),
        num(base.0 + px),
        num(base.1 + py),
        num(base.0 - px),
        num(base.1 - py)
    )
}

fn legend(s: &mut String, run: &RunRecord, x: f64, y: f64) {
    let _ = writeln!(s, r##"<g transform="translate({},{})" font-size="12" fill="#333333">"##, num(x), num(y));
    let _ = writeln!(s, r#"<text x="0" y="12" font-weight="bold">Legend</text>"#);
    let mut row = 1.0;
    let mut item = |s: &mut String, symbol: String, label: &str| {
        let cy = 12.0 + 22.0 * row;
        let _ = writeln!(s, r#"<g transform="translate(0,{})">{symbol}</g>"#, num(cy - 4.0));
        let _ = writeln!(s, r#"<text x="34" y="{}">{}</text>"#, num(cy), escape(label));
        row += 1.0;
    };
    for (t, ty) in run.scenario.types.iter().enumerate() {
        let colour = type_colour(t);
        item(
            s,
            format!(r##"<circle cx="13" cy="0" r="8" fill="{colour}" stroke="#ffffff" stroke-width="1.5"/>"##),
            &ty.name,
        );
    }
    item(
        s,
        r##"<line x1="10" y1="8" x2="10" y2="-10" stroke="#333333" stroke-width="1.5"/><path d="M10,-10 L22,-6 L10,-2 Z" fill="#555555"/>"##
            .to_string(),
        "goal (robot id)",
    );
    item(s, format!(r#"<line x1="0" y1="0" x2="26" y2="0" stroke="{EDGE_COLOUR}" stroke-width="1.5"/>"#), "edge");
    item(
        s,
        format!(
            r#"<line x1="0" y1="0" x2="26" y2="0" stroke="{RISKY_COLOUR}" stroke-width="2.4" stroke-dasharray="7 4"/>"#
        ),
        "risky edge",
    );
    item(
        s,
        format!(
            r##"<path d="{}" fill="#fff3e6" stroke="{RISKY_COLOUR}" stroke-width="1.6"/>"##,
            diamond(13.0, 0.0, 8.0)
        ),
        "support node",
    );
    item(s, format!(r#"<line x1="0" y1="0" x2="26" y2="0" stroke="{LINK_COLOUR}" stroke-width="1.6"/>"#), "radio link");
    item(
        s,
        format!(r#"<rect x="0" y="-7" width="26" height="14" rx="7" fill="{GROUP_COLOUR}" opacity="0.35"/>"#),
        "communication group",
    );
    item(
        s,
        format!(
            r#"<line x1="0" y1="0" x2="26" y2="0" stroke="{SUPPORT_COLOUR}" stroke-width="8" stroke-linecap="round" opacity="0.45"/><line x1="0" y1="0" x2="26" y2="0" stroke="{SUPPORT_COLOUR}" stroke-width="2" stroke-dasharray="3 3"/>"#
        ),
        "support",
    );
    item(s, arrow((-ROBOT_RADIUS, 0.0), (36.0, 0.0), "#555555"), "move this step");
    s.push_str("</g>\n");
}
