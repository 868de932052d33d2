//! Step 7 of an import and the robots: risky edges from the `risky` and `support` attributes
//! (supports drawn where a risky edge has none) or, without such attributes, drawn as the
//! generator draws them; then the robots, drawn or placed from a MovingAI `.scen`. One random
//! stream, from the seed, serves the draws in that order.

use std::collections::{HashMap, HashSet};

use rand_chacha::ChaCha8Rng;

use super::{plural, wrong_type, Import, ImportOptions, Placements};
use crate::error::{InvalidKind, ScenarioError};
use crate::generate::{draw_risky_edges, draw_robots, draw_support, neighbourhoods};
use crate::interchange::{attr, element_error, EdgeData};
use crate::model::{EdgeSpec, RobotSpec};

impl Import<'_> {
    /// Refuses a robot count of 0 or above the number of nodes kept.
    pub(super) fn check_robot_count(&self, n_nodes: usize) -> Result<(), ScenarioError> {
        if self.options.n_robots == 0 || self.options.n_robots > n_nodes {
            return Err(self.top(
                "robots",
                InvalidKind::OutOfRange {
                    value: self.options.n_robots.to_string(),
                    range: "from 1 to the number of nodes kept",
                },
            ));
        }
        Ok(())
    }

    /// Step 7: marks `edges` risky from the attributes of their `sources` where any has
    /// `risky` or `support`, else draws them; says which.
    pub(super) fn risky_edges(
        &mut self,
        rng: &mut ChaCha8Rng,
        edges: &mut [EdgeSpec],
        sources: &[&EdgeData],
        new_index: &[usize],
        n_nodes: usize,
    ) -> Result<(), ScenarioError> {
        let from_attributes =
            sources.iter().any(|e| attr(&e.attrs, "risky").is_some() || attr(&e.attrs, "support").is_some());
        if from_attributes {
            return self.risky_from_attributes(rng, edges, sources, new_index, n_nodes);
        }
        draw_risky_edges(rng, edges, n_nodes, self.options.risky_fraction);
        let n_risky = edges.iter().filter(|e| e.is_risky()).count();
        self.notes.push(format!(
            "risky edges: {n_risky} of {} drawn with seed {} (fraction {}, docs/model.md section 7)",
            edges.len(),
            self.options.seed,
            self.options.risky_fraction
        ));
        Ok(())
    }

    /// Risky edges and their supports from the attributes; a risky edge without a support
    /// node (in the component) gets one drawn.
    fn risky_from_attributes(
        &mut self,
        rng: &mut ChaCha8Rng,
        edges: &mut [EdgeSpec],
        sources: &[&EdgeData],
        new_index: &[usize],
        n_nodes: usize,
    ) -> Result<(), ScenarioError> {
        let id_index = self.id_index();
        let (mut dropped_supports, mut drawn_supports) = (0usize, 0usize);
        let mut lacking = Vec::new();
        for (edge_idx, source) in sources.iter().enumerate() {
            let (risky, support) = self.edge_risk(source, &id_index, new_index, &mut dropped_supports)?;
            if risky {
                if support.is_empty() {
                    lacking.push(edge_idx);
                }
                edges[edge_idx].support = support;
            } else {
                edges[edge_idx].support = Vec::new();
                edges[edge_idx].c_hat = None;
            }
        }
        let neighbours = neighbourhoods(n_nodes, edges);
        for edge_idx in lacking {
            let (u, v) = (edges[edge_idx].u, edges[edge_idx].v);
            edges[edge_idx].support = vec![draw_support(rng, &neighbours, u, v)];
            drawn_supports += 1;
        }
        let n_risky = edges.iter().filter(|e| e.is_risky()).count();
        let mut note = format!("risky edges: {n_risky} from the risky/support attributes");
        if drawn_supports > 0 {
            let seed = self.options.seed;
            note += &format!("; {drawn_supports} support node{} drawn with seed {seed}", plural(drawn_supports));
        }
        if dropped_supports > 0 {
            note +=
                &format!("; {dropped_supports} support node{} outside the component dropped", plural(dropped_supports));
        }
        self.notes.push(note);
        Ok(())
    }

    /// Whether one edge is risky (its `risky` attribute, else whether it names supports) and
    /// its support nodes in the component (each once), counting in `dropped` those outside.
    fn edge_risk(
        &self,
        source: &EdgeData,
        id_index: &HashMap<&str, usize>,
        new_index: &[usize],
        dropped: &mut usize,
    ) -> Result<(bool, Vec<usize>), ScenarioError> {
        let origin = self.origin;
        let risky_attr = match attr(&source.attrs, "risky") {
            Some(value) => Some(
                value.as_bool().ok_or_else(|| wrong_type(origin, &source.place, "risky", "true or false", value))?,
            ),
            None => None,
        };
        let mut support = Vec::new();
        if let Some(value) = attr(&source.attrs, "support") {
            let ids =
                value.as_node_refs().ok_or_else(|| wrong_type(origin, &source.place, "support", "node ids", value))?;
            for id in ids {
                let file_index = *id_index.get(id.as_str()).ok_or_else(|| {
                    element_error(origin, &source.place, "support", InvalidKind::UnknownNodeId { id: id.clone() })
                })?;
                match new_index[file_index] {
                    usize::MAX => *dropped += 1,
                    node if !support.contains(&node) => support.push(node),
                    _ => {}
                }
            }
        }
        Ok((risky_attr.unwrap_or(!support.is_empty()), support))
    }

    /// Each file node's index by its id in the file.
    fn id_index(&self) -> HashMap<&str, usize> {
        self.data.nodes.iter().enumerate().map(|(i, n)| (n.id.as_str(), i)).collect()
    }

    /// The robots: placed from the `.scen` pairs when there are some, else drawn (after the
    /// risky edges, from the same stream); says which.
    pub(super) fn robots(
        &mut self,
        rng: &mut ChaCha8Rng,
        new_index: &[usize],
        n_nodes: usize,
    ) -> Result<Vec<RobotSpec>, ScenarioError> {
        let options = self.options;
        if let Some(placements) = &options.placements {
            let (robots, note) = place_robots(placements, &self.id_index(), new_index, options)?;
            self.notes.push(note);
            return Ok(robots);
        }
        self.notes.push(format!(
            "robots: {} of {} type{}, starts and goals drawn with seed {}",
            options.n_robots,
            options.n_types,
            plural(options.n_types),
            options.seed
        ));
        Ok(draw_robots(rng, n_nodes, options.n_robots, options.n_types))
    }
}

/// The robots of `placements` (robot `i` of type `i mod n_types`) and the note saying which
/// pairs they took.
fn place_robots(
    placements: &Placements,
    id_index: &HashMap<&str, usize>,
    new_index: &[usize],
    options: &ImportOptions,
) -> Result<(Vec<RobotSpec>, String), ScenarioError> {
    let kept = |id: &str| id_index.get(id).map(|&file| new_index[file]).filter(|&node| node != usize::MAX);
    let (mut starts, mut goals) = (HashSet::new(), HashSet::new());
    let mut robots = Vec::with_capacity(options.n_robots);
    let (mut outside, mut shared, mut at_goal, mut last_line) = (0usize, 0usize, 0usize, 0usize);
    for (line, start, goal) in &placements.pairs {
        if robots.len() == options.n_robots {
            break;
        }
        last_line = *line;
        let (Some(start), Some(goal)) = (kept(start), kept(goal)) else {
            outside += 1;
            continue;
        };
        if start == goal {
            at_goal += 1;
        } else if starts.contains(&start) || goals.contains(&goal) {
            shared += 1;
        } else {
            starts.insert(start);
            goals.insert(goal);
            robots.push(RobotSpec { robot_type: robots.len() % options.n_types, start, goal });
        }
    }
    let skipped = outside + shared + at_goal;
    let reasons: Vec<String> = [
        (shared, "sharing a start or goal with an earlier robot"),
        (at_goal, "starting at the goal"),
        (outside, "outside the kept component"),
    ]
    .iter()
    .filter(|(count, _)| *count > 0)
    .map(|(count, why)| format!("{count} {why}"))
    .collect();
    if robots.len() < options.n_robots {
        return Err(too_few_pairs(placements, options, !reasons.is_empty()));
    }
    let mut note = format!(
        "robots: {} of {} type{}, starts and goals from {} (its lines up to {last_line}",
        options.n_robots,
        options.n_types,
        plural(options.n_types),
        placements.origin,
    );
    if skipped > 0 {
        note += &format!("; {skipped} line{} skipped: {}", plural(skipped), reasons.join(", "));
    }
    note.push(')');
    Ok((robots, note))
}

/// The error of a `.scen` with fewer usable pairs than robots asked for (`skipped`: some of its
/// lines were skipped).
fn too_few_pairs(placements: &Placements, options: &ImportOptions, skipped: bool) -> ScenarioError {
    ScenarioError::Invalid {
        origin: placements.origin.clone(),
        line: None,
        field: "robots".to_string(),
        kind: InvalidKind::OutOfRange {
            value: options.n_robots.to_string(),
            range: if skipped {
                "at most the number of usable lines of the scenario file (lines sharing a start or goal with an earlier one, starting at the goal or outside the kept component are skipped)"
            } else {
                "at most the number of lines of the scenario file"
            },
        },
    }
}
