//! The one error type of this crate: every message names the file, the line where known, and
//! the field, like `scenarios/bad.toml:12: edges[3].v: node 42 does not exist (the scenario
//! has 20 nodes)`.

use std::fmt;

/// Why a scenario could not be read, parsed, validated or simulated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{origin}: cannot read the file: {message}")]
    Io { origin: String, message: String },

    /// `load` was given a path that is neither `.toml` nor `.json`.
    #[error("{origin}: unknown scenario file extension: expected .toml (scenario) or .json (TCGRE instance); a graph (.graphml, node-link .json) becomes a scenario with `hpr import`")]
    UnsupportedExtension { origin: String },

    /// A graph file (networkx node-link JSON, GraphML) where a scenario was expected.
    #[error("{origin}: a {format} graph, not a scenario: make a scenario of it with `hpr import {origin} --robots N`")]
    GraphFile { origin: String, format: &'static str },

    /// The text is not TOML or JSON at all, or (JSON) a value has the wrong type.
    #[error("{}: {message}", Place::new(.origin, .line, .column, ""))]
    Syntax { origin: String, line: Option<usize>, column: Option<usize>, message: String },

    /// The text parsed but a field is wrong: `field` is its path, like `edges[3].v`.
    #[error("{}: {kind}", Place::new(.origin, .line, &None, .field))]
    Invalid { origin: String, line: Option<usize>, field: String, kind: InvalidKind },

    /// The scenario is fine for the full-knowledge solvers but has no coordinates, so nothing
    /// can be sensed or transmitted.
    #[error("scenario {name:?} has no coordinates: it can be solved but not simulated")]
    NotSimulatable { name: String },
}

impl ScenarioError {
    /// The line the error points at, if any (1-based).
    pub fn line(&self) -> Option<usize> {
        match self {
            ScenarioError::Syntax { line, .. } | ScenarioError::Invalid { line, .. } => *line,
            _ => None,
        }
    }

    /// The field path the error names (`edges[3].v`), if any.
    pub fn field(&self) -> Option<&str> {
        match self {
            ScenarioError::Invalid { field, .. } => Some(field),
            _ => None,
        }
    }

    /// What is wrong, for `Invalid` errors.
    pub fn kind(&self) -> Option<&InvalidKind> {
        match self {
            ScenarioError::Invalid { kind, .. } => Some(kind),
            _ => None,
        }
    }
}

/// What is wrong with one field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InvalidKind {
    #[error("unknown field (expected one of: {expected})")]
    UnknownField { expected: String },
    #[error("missing field{hint}")]
    Missing { hint: String },
    #[error("unknown value {found:?} (expected one of: {expected})")]
    UnknownName { found: String, expected: String },
    #[error("expected {expected}, found {found}")]
    WrongType { expected: &'static str, found: String },
    #[error("unsupported format version {found} (this build reads version {supported})")]
    UnsupportedFormat { found: i64, supported: i64 },
    #[error("node {node} does not exist (the scenario has {n_nodes} nodes)")]
    UnknownNode { node: usize, n_nodes: usize },
    #[error("n_nodes = {n_nodes} but {n_coordinates} nodes are listed")]
    NodeCountMismatch { n_nodes: usize, n_coordinates: usize },
    #[error("the scenario has no nodes")]
    NoNodes,
    #[error("{n_nodes} nodes is more than the limit of {limit}")]
    TooManyNodes { n_nodes: usize, limit: usize },
    #[error("self-loop: both ends are node {node}")]
    SelfLoop { node: usize },
    #[error("duplicate edge {u}-{v}: edges[{first}] already joins these nodes")]
    DuplicateEdge { u: usize, v: usize, first: usize },
    #[error("support node {node} is listed twice")]
    DuplicateSupport { node: usize },
    #[error("{value} is negative")]
    Negative { value: f64 },
    #[error("{value} is not finite")]
    NonFinite { value: f64 },
    #[error("{value} is out of range: it must be {range}")]
    OutOfRange { value: String, range: &'static str },
    #[error("{value} is too large (the limit is {limit})")]
    TooLarge { value: f64, limit: f64 },
    #[error("type {robot_type} does not exist (the scenario has {n_types} types)")]
    UnknownType { robot_type: usize, n_types: usize },
    #[error("{found} entries, expected {expected} ({what})")]
    WrongLength { found: usize, expected: usize, what: &'static str },
    #[error("the scenario has no robot types")]
    NoTypes,
    #[error("the scenario has no robots")]
    NoRobots,
    #[error("c_hat is given but the edge is not risky (it has no support nodes)")]
    CHatWithoutSupport,
    #[error("missing field: without coordinates every edge needs explicit costs")]
    CostNeedsCoordinates,
    #[error("derived cost {value} of type {robot_type} is not a finite number up to {limit}")]
    DerivedCostTooLarge { robot_type: usize, value: f64, limit: f64 },
    #[error("goal {goal} is unreachable from start {start} in the full graph")]
    Unreachable { start: usize, goal: usize },
    #[error("{found} values for {expected} nodes")]
    CoordinateCount { found: usize, expected: usize },
    #[error("{found} goals for {expected} starts")]
    GoalCount { found: usize, expected: usize },
    #[error("x and y must be given together")]
    HalfCoordinates,
    #[error("no connected graph in {draws} draws: raise edge_prob or lower n_nodes")]
    NeverConnected { draws: usize },
    #[error("missing field: c_hat_rule is \"explicit\", so every risky edge needs c_hat")]
    MissingExplicitCHat,
    #[error("only used by family {used_by:?} (this configuration's family is {family:?})")]
    NotForFamily { used_by: &'static str, family: String },
    #[error("n_nodes = {n_nodes} but a {rows} x {cols} grid has {} nodes", *rows as u128 * *cols as u128)]
    GridSize { n_nodes: usize, rows: usize, cols: usize },
    #[error("no node has id {id:?}")]
    UnknownNodeId { id: String },
    #[error("node id {id:?} is used twice (first by {first})")]
    DuplicateNodeId { id: String, first: String },
    #[error("no coordinates: expected a `pos` attribute [x, y], or `x` and `y` attributes")]
    NoCoordinates,
    #[error("no <key> declares id {key:?}")]
    UndeclaredKey { key: String },
    #[error("{what} is not supported")]
    Unsupported { what: String },
    #[error("the graph has no edges")]
    NoEdges,
}

/// `origin:line:column: field`, leaving out whatever is unknown.
struct Place<'a> {
    origin: &'a str,
    line: Option<usize>,
    column: Option<usize>,
    field: &'a str,
}

impl<'a> Place<'a> {
    fn new(origin: &'a str, line: &Option<usize>, column: &Option<usize>, field: &'a str) -> Self {
        Place { origin, line: *line, column: *column, field }
    }
}

impl fmt::Display for Place<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.origin)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        if !self.field.is_empty() {
            write!(f, ": {}", self.field)?;
        }
        Ok(())
    }
}

/// Byte offset to 1-based line and column (column counted in characters).
#[derive(Clone, Debug)]
pub(crate) struct LineIndex {
    line_starts: Vec<usize>,
}

impl LineIndex {
    pub(crate) fn new(text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(offset, _)| offset + 1));
        LineIndex { line_starts }
    }

    /// The 1-based line holding byte `offset` (offsets past the end count as the last line).
    pub(crate) fn line(&self, offset: usize) -> usize {
        self.line_starts.partition_point(|&start| start <= offset).max(1)
    }

    /// The 1-based line and column of byte `offset` of `text`.
    pub(crate) fn line_column(&self, text: &str, offset: usize) -> (usize, usize) {
        let line = self.line(offset);
        let line_start = self.line_starts[line - 1];
        let mut end = offset.min(text.len());
        while end > line_start && !text.is_char_boundary(end) {
            end -= 1;
        }
        let column = text.get(line_start..end).map_or(0, |s| s.chars().count()) + 1;
        (line, column)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_index_counts_lines_from_one() {
        let text = "a = 1\nb = 2\n\nc = é3";
        let index = LineIndex::new(text);
        assert_eq!(index.line(0), 1);
        assert_eq!(index.line(5), 1);
        assert_eq!(index.line(6), 2);
        assert_eq!(index.line(12), 3);
        assert_eq!(index.line(13), 4);
        assert_eq!(index.line(1000), 4);
        assert_eq!(index.line_column(text, 6 + 4), (2, 5));
        // Column in characters, not bytes: "c = é" is 5 characters, 6 bytes.
        assert_eq!(index.line_column(text, 13 + 6), (4, 6));
    }

    #[test]
    fn display_names_file_line_and_field() {
        let error = ScenarioError::Invalid {
            origin: "scenarios/bad.toml".into(),
            line: Some(12),
            field: "edges[3].v".into(),
            kind: InvalidKind::UnknownNode { node: 42, n_nodes: 20 },
        };
        assert_eq!(
            error.to_string(),
            "scenarios/bad.toml:12: edges[3].v: node 42 does not exist (the scenario has 20 nodes)"
        );
        let no_line = ScenarioError::Invalid {
            origin: "x.json".into(),
            line: None,
            field: "starts".into(),
            kind: InvalidKind::NoRobots,
        };
        assert_eq!(no_line.to_string(), "x.json: starts: the scenario has no robots");
    }
}
