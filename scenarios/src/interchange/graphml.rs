//! GraphML (graphml.graphdrawing.org), as networkx and osmnx write it: `<key>` declarations
//! with `attr.name` and `attr.type` (`boolean`, `int`, `long`, `float`, `double`, `string`;
//! a `<default>` applies where an element has no `<data>` for the key), one `<graph>` with
//! `edgedefault`, its `<node>`s and `<edge>`s (an edge's `id` is a multigraph's key) and
//! their `<data key=...>`. Keys without `attr.name` (yEd's graphics) are skipped; nested graphs
//! and hyperedges are refused, as networkx refuses them.

use std::collections::HashMap;
use std::fmt::Write as _;

use super::{element_error, Attr, Attrs, EdgeData, GraphData, NodeData, Place};
use crate::error::{InvalidKind, LineIndex, ScenarioError};

#[derive(Clone, Copy, Debug, PartialEq)]
enum KeyType {
    Boolean,
    Int,
    Double,
    Text,
}

struct Key {
    name: String,
    domain: String,
    kind: KeyType,
    default: Option<Attr>,
}

/// The line of an element (roxmltree's own `text_pos_at` scans from the start of the text, which
/// would make reading a big file quadratic).
fn line_of(lines: &LineIndex, node: roxmltree::Node<'_, '_>) -> usize {
    lines.line(node.range().start)
}

fn convert(kind: KeyType, text: &str) -> Result<Attr, &'static str> {
    let trimmed = text.trim();
    match kind {
        KeyType::Text => Ok(Attr::Text(text.to_string())),
        KeyType::Boolean => match trimmed.to_ascii_lowercase().as_str() {
            "true" | "1" => Ok(Attr::Bool(true)),
            "false" | "0" => Ok(Attr::Bool(false)),
            _ => Err("true or false (attr.type boolean)"),
        },
        KeyType::Int => trimmed.parse::<i64>().map(Attr::Int).map_err(|_| "an integer (attr.type int)"),
        KeyType::Double => trimmed.parse::<f64>().map(Attr::Float).map_err(|_| "a number (attr.type double)"),
    }
}

/// The deepest element nesting a GraphML file may have. GraphML itself needs five levels
/// (`graphml`, `graph`, `node`, `data`, and what a `data` holds); the XML parser recurses per
/// level, and twenty thousand levels overflowed the stack.
pub const MAX_DEPTH: usize = 256;

/// The byte offset of the first element deeper than `limit`, if any: a scan of the tags that
/// skips comments, processing instructions, CDATA, the DTD and quoted attribute values. It only
/// counts; the parser checks the syntax.
fn too_deep(text: &str, limit: usize) -> Option<usize> {
    let bytes = text.as_bytes();
    let find = |from: usize, needle: &[u8]| {
        bytes[from.min(bytes.len())..].windows(needle.len()).position(|w| w == needle).map(|p| from + p + needle.len())
    };
    let mut depth = 0usize;
    let mut at = 0;
    while let Some(offset) = bytes[at..].iter().position(|&b| b == b'<') {
        let start = at + offset;
        let rest = &bytes[start..];
        at = if rest.starts_with(b"<!--") {
            find(start, b"-->")?
        } else if rest.starts_with(b"<![CDATA[") {
            find(start, b"]]>")?
        } else if rest.starts_with(b"<?") {
            find(start, b"?>")?
        } else if rest.starts_with(b"<!") {
            // A DTD: its internal subset, if any, ends with "]>".
            let close = find(start, b">")?;
            if bytes[start..close].contains(&b'[') {
                find(start, b"]>").unwrap_or(close)
            } else {
                close
            }
        } else {
            // A tag: its end is the first '>' outside quotes.
            let mut i = start + 1;
            let mut quote = None;
            while i < bytes.len() {
                match (quote, bytes[i]) {
                    (None, b'"' | b'\'') => quote = Some(bytes[i]),
                    (Some(q), b) if b == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            if rest.starts_with(b"</") {
                depth = depth.saturating_sub(1);
            } else if bytes.get(i.saturating_sub(1)) != Some(&b'/') {
                depth += 1;
                if depth > limit {
                    return Some(start);
                }
            }
            i + 1
        };
        if at >= bytes.len() {
            break;
        }
    }
    None
}

/// Reads GraphML.
pub fn parse_graphml(text: &str, origin: &str) -> Result<GraphData, ScenarioError> {
    if let Some(offset) = too_deep(text, MAX_DEPTH) {
        let line = LineIndex::new(text).line(offset);
        return Err(ScenarioError::Syntax {
            origin: origin.to_string(),
            line: Some(line),
            column: None,
            message: format!("elements nested more than {MAX_DEPTH} deep; GraphML needs a handful of levels"),
        });
    }
    let options = roxmltree::ParsingOptions { allow_dtd: true, ..Default::default() };
    let doc = roxmltree::Document::parse_with_options(text, options).map_err(|error| {
        let position = error.pos();
        ScenarioError::Syntax {
            origin: origin.to_string(),
            line: Some(position.row as usize),
            column: Some(position.col as usize),
            message: format!("XML syntax error: {error}"),
        }
    })?;
    let mut reader = Reader { origin, lines: LineIndex::new(text), root: doc.root_element(), keys: HashMap::new() };
    reader.check_root()?;
    reader.read_keys()?;
    let graph = reader.graph()?;
    let directed = graph.attribute("edgedefault") == Some("directed");
    let graph_attrs = reader.read_data(graph, &reader.at(graph, "<graph>".into()), "graph")?;
    let (nodes, index_of) = reader.read_nodes(graph)?;
    let (edges, multigraph) = reader.read_edges(graph, &index_of, directed)?;
    Ok(GraphData { directed, multigraph, graph: graph_attrs, nodes, edges })
}

/// A GraphML document being read: where it came from, its lines, its root element and the
/// keys declared so far.
struct Reader<'a, 'input> {
    origin: &'a str,
    lines: LineIndex,
    root: roxmltree::Node<'a, 'input>,
    /// The `<key>`s with an `attr.name`, by id.
    keys: HashMap<String, Key>,
}

impl<'a, 'input> Reader<'a, 'input> {
    /// Where `node` is, named `what`.
    fn at(&self, node: roxmltree::Node<'_, '_>, what: String) -> Place {
        Place { line: Some(line_of(&self.lines, node)), what }
    }

    /// Refuses a root element other than `<graphml>`.
    fn check_root(&self) -> Result<(), ScenarioError> {
        let root = self.root;
        if root.tag_name().name() != "graphml" {
            let place = self.at(root, format!("<{}>", root.tag_name().name()));
            return Err(element_error(
                self.origin,
                &place,
                "",
                InvalidKind::Unsupported { what: "a root element other than <graphml>".into() },
            ));
        }
        Ok(())
    }

    /// Reads the `<key>` declarations (those without `attr.name` are skipped).
    fn read_keys(&mut self) -> Result<(), ScenarioError> {
        for key in self.root.children().filter(|n| n.tag_name().name() == "key") {
            let place = self.at(key, "<key>".into());
            let Some(id) = key.attribute("id") else {
                return Err(element_error(self.origin, &place, "id", InvalidKind::Missing { hint: String::new() }));
            };
            let Some(name) = key.attribute("attr.name") else { continue };
            let kind = self.key_type(key, id, &place)?;
            let default = self.key_default(key, id, kind)?;
            let domain = key.attribute("for").unwrap_or("all").to_string();
            self.keys.insert(id.to_string(), Key { name: name.to_string(), domain, kind, default });
        }
        Ok(())
    }

    /// The type of key `id` (its `attr.type`, `string` when it has none).
    fn key_type(&self, key: roxmltree::Node<'_, '_>, id: &str, place: &Place) -> Result<KeyType, ScenarioError> {
        match key.attribute("attr.type").unwrap_or("string") {
            "boolean" => Ok(KeyType::Boolean),
            "int" | "long" | "integer" => Ok(KeyType::Int),
            "float" | "double" => Ok(KeyType::Double),
            "string" => Ok(KeyType::Text),
            other => Err(element_error(
                self.origin,
                &Place { line: place.line, what: format!("<key id={id:?}>") },
                "attr.type",
                InvalidKind::UnknownName {
                    found: other.to_string(),
                    expected: "boolean, int, long, float, double, string".into(),
                },
            )),
        }
    }

    /// The value of key `id`'s `<default>`, if it has one.
    fn key_default(
        &self,
        key: roxmltree::Node<'_, '_>,
        id: &str,
        kind: KeyType,
    ) -> Result<Option<Attr>, ScenarioError> {
        let Some(default) = key.children().find(|n| n.tag_name().name() == "default") else {
            return Ok(None);
        };
        let text = default.text().unwrap_or("");
        let value = convert(kind, text).map_err(|expected| {
            element_error(
                self.origin,
                &self.at(default, format!("<key id={id:?}>")),
                "default",
                InvalidKind::WrongType { expected, found: format!("{text:?}") },
            )
        })?;
        Ok(Some(value))
    }

    /// The (first) `<graph>` element.
    fn graph(&self) -> Result<roxmltree::Node<'a, 'input>, ScenarioError> {
        let Some(graph) = self.root.children().find(|n| n.tag_name().name() == "graph") else {
            let place = self.at(self.root, "<graphml>".into());
            return Err(element_error(
                self.origin,
                &place,
                "",
                InvalidKind::Missing { hint: ": no <graph> element".into() },
            ));
        };
        Ok(graph)
    }

    /// The attributes of `element` (at `place`, of key domain `domain`): its `<data>` in order,
    /// then the defaults of the keys it has no `<data>` for, by key id.
    fn read_data(&self, element: roxmltree::Node<'_, '_>, place: &Place, domain: &str) -> Result<Attrs, ScenarioError> {
        let mut attrs: Attrs = Vec::new();
        for data in element.children().filter(|n| n.tag_name().name() == "data") {
            let data_place = Place { line: Some(line_of(&self.lines, data)), what: place.what.clone() };
            if let Some(value) = self.data_value(data, &data_place)? {
                attrs.push(value);
            }
        }
        let mut defaults: Vec<(&String, &Key)> = self
            .keys
            .iter()
            .filter(|(_, k)| k.default.is_some() && (k.domain == domain || k.domain == "all"))
            .collect();
        defaults.sort_by(|a, b| a.0.cmp(b.0));
        for (_, key) in defaults {
            if !attrs.iter().any(|(name, _)| name == &key.name) {
                attrs.push((key.name.clone(), key.default.clone().unwrap_or(Attr::Text(String::new()))));
            }
        }
        Ok(attrs)
    }

    /// One `<data>` as a named value; `None` for the data of a key without `attr.name`.
    fn data_value(
        &self,
        data: roxmltree::Node<'_, '_>,
        place: &Place,
    ) -> Result<Option<(String, Attr)>, ScenarioError> {
        let origin = self.origin;
        let Some(key_id) = data.attribute("key") else {
            return Err(element_error(origin, place, "<data>", InvalidKind::Missing { hint: ": key".into() }));
        };
        let Some(key) = self.keys.get(key_id) else {
            if self.root.children().any(|n| n.tag_name().name() == "key" && n.attribute("id") == Some(key_id)) {
                return Ok(None); // a key without attr.name, like yEd's graphics
            }
            return Err(element_error(
                origin,
                place,
                &format!("<data key={key_id:?}>"),
                InvalidKind::UndeclaredKey { key: key_id.to_string() },
            ));
        };
        let text: String = data.children().filter_map(|c| c.text()).collect();
        let value = convert(key.kind, &text).map_err(|expected| {
            element_error(origin, place, &key.name, InvalidKind::WrongType { expected, found: format!("{text:?}") })
        })?;
        Ok(Some((key.name.clone(), value)))
    }

    /// The `<node>`s of `graph` in order, and each one's index by id; refuses hyperedges.
    fn read_nodes(
        &self,
        graph: roxmltree::Node<'_, '_>,
    ) -> Result<(Vec<NodeData>, HashMap<String, usize>), ScenarioError> {
        let mut nodes = Vec::new();
        let mut index_of: HashMap<String, usize> = HashMap::new();
        for element in graph.children().filter(|n| n.is_element()) {
            match element.tag_name().name() {
                "node" => {
                    let node = self.read_node(element, &nodes, &index_of)?;
                    index_of.insert(node.id.clone(), nodes.len());
                    nodes.push(node);
                }
                "hyperedge" => {
                    let place = self.at(element, "<hyperedge>".into());
                    return Err(element_error(
                        self.origin,
                        &place,
                        "",
                        InvalidKind::Unsupported { what: "a hyperedge".into() },
                    ));
                }
                _ => {}
            }
        }
        Ok((nodes, index_of))
    }

    /// One `<node>`: it has an id not used before (`nodes`, `index_of`) and no nested graph.
    fn read_node(
        &self,
        element: roxmltree::Node<'_, '_>,
        nodes: &[NodeData],
        index_of: &HashMap<String, usize>,
    ) -> Result<NodeData, ScenarioError> {
        let origin = self.origin;
        let Some(id) = element.attribute("id") else {
            let place = self.at(element, "<node>".into());
            return Err(element_error(origin, &place, "id", InvalidKind::Missing { hint: String::new() }));
        };
        let place = self.at(element, format!("node {id:?}"));
        if element.children().any(|n| n.tag_name().name() == "graph") {
            return Err(element_error(origin, &place, "", InvalidKind::Unsupported { what: "a nested graph".into() }));
        }
        if let Some(&first) = index_of.get(id) {
            let first_line = nodes.get(first).and_then(|n: &NodeData| n.place.line).unwrap_or(0);
            return Err(element_error(
                origin,
                &place,
                "id",
                InvalidKind::DuplicateNodeId { id: id.to_string(), first: format!("line {first_line}") },
            ));
        }
        let attrs = self.read_data(element, &place, "node")?;
        Ok(NodeData { id: id.to_string(), attrs, place })
    }

    /// The `<edge>`s of `graph` in order, and whether it is a multigraph (a node pair with more
    /// edges than one, or than two when `directed`).
    fn read_edges(
        &self,
        graph: roxmltree::Node<'_, '_>,
        index_of: &HashMap<String, usize>,
        directed: bool,
    ) -> Result<(Vec<EdgeData>, bool), ScenarioError> {
        let mut edges = Vec::new();
        let mut multigraph = false;
        let mut seen_pairs: HashMap<(usize, usize), usize> = HashMap::new();
        for element in graph.children().filter(|n| n.tag_name().name() == "edge") {
            let edge = self.read_edge(element, index_of)?;
            let pair = (edge.source.min(edge.target), edge.source.max(edge.target));
            *seen_pairs.entry(pair).or_default() += 1;
            multigraph |= seen_pairs[&pair] > 1 + usize::from(directed);
            edges.push(edge);
        }
        Ok((edges, multigraph))
    }

    /// One `<edge>`: its ends are known nodes; its `id` is a multigraph's key.
    fn read_edge(
        &self,
        element: roxmltree::Node<'_, '_>,
        index_of: &HashMap<String, usize>,
    ) -> Result<EdgeData, ScenarioError> {
        let (source, target) = (element.attribute("source"), element.attribute("target"));
        let what = format!("edge {}-{}", source.unwrap_or("?"), target.unwrap_or("?"));
        let place = self.at(element, what);
        let mut ends = [0usize; 2];
        for (slot, (name, id)) in [("source", source), ("target", target)].into_iter().enumerate() {
            let Some(id) = id else {
                return Err(element_error(self.origin, &place, name, InvalidKind::Missing { hint: String::new() }));
            };
            ends[slot] = *index_of.get(id).ok_or_else(|| {
                element_error(self.origin, &place, name, InvalidKind::UnknownNodeId { id: id.to_string() })
            })?;
        }
        let key = element.attribute("id").map(str::to_string);
        let attrs = self.read_data(element, &place, "edge")?;
        Ok(EdgeData { source: ends[0], target: ends[1], key, attrs, place })
    }
}

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

fn type_name(value: &Attr) -> &'static str {
    match value {
        Attr::Bool(_) => "boolean",
        Attr::Int(_) => "int",
        Attr::Float(_) => "double",
        Attr::Text(_) | Attr::List(_) | Attr::Other(_) => "string",
    }
}

fn value_text(value: &Attr) -> String {
    match value {
        Attr::Bool(b) => b.to_string(),
        Attr::Int(i) => i.to_string(),
        // Debug is Rust's shortest round-trip form with a decimal point or exponent.
        Attr::Float(f) => format!("{f:?}"),
        Attr::Text(s) => s.clone(),
        Attr::List(items) => items.iter().map(value_text).collect::<Vec<_>>().join(" "),
        Attr::Other(_) => String::new(),
    }
}

/// Writes GraphML: one typed `<key>` per attribute name and domain (typed by its first value;
/// lists are written as space-separated strings).
pub fn write_graphml(data: &GraphData) -> String {
    let mut keys: Vec<(&'static str, String, &'static str)> = Vec::new();
    let mut key_id: HashMap<(&'static str, String), String> = HashMap::new();
    let mut declare = |domain: &'static str, attrs: &Attrs| {
        for (name, value) in attrs {
            key_id.entry((domain, name.clone())).or_insert_with(|| {
                keys.push((domain, name.clone(), type_name(value)));
                format!("d{}", keys.len() - 1)
            });
        }
    };
    declare("graph", &data.graph);
    for node in &data.nodes {
        declare("node", &node.attrs);
    }
    for edge in &data.edges {
        declare("edge", &edge.attrs);
    }
    let mut out = String::new();
    let _ = writeln!(out, "<?xml version='1.0' encoding='utf-8'?>");
    let _ = writeln!(
        out,
        "<graphml xmlns=\"http://graphml.graphdrawing.org/xmlns\" \
         xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" \
         xsi:schemaLocation=\"http://graphml.graphdrawing.org/xmlns http://graphml.graphdrawing.org/xmlns/1.0/graphml.xsd\">"
    );
    for (i, (domain, name, kind)) in keys.iter().enumerate() {
        let _ =
            writeln!(out, "  <key id=\"d{i}\" for=\"{domain}\" attr.name=\"{}\" attr.type=\"{kind}\"/>", escape(name));
    }
    let edgedefault = if data.directed { "directed" } else { "undirected" };
    let _ = writeln!(out, "  <graph edgedefault=\"{edgedefault}\">");
    let write_data = |out: &mut String, domain: &'static str, attrs: &Attrs, indent: &str| {
        for (name, value) in attrs {
            let id = &key_id[&(domain, name.clone())];
            let _ = writeln!(out, "{indent}<data key=\"{id}\">{}</data>", escape(&value_text(value)));
        }
    };
    write_data(&mut out, "graph", &data.graph, "    ");
    for node in &data.nodes {
        let _ = writeln!(out, "    <node id=\"{}\">", escape(&node.id));
        write_data(&mut out, "node", &node.attrs, "      ");
        let _ = writeln!(out, "    </node>");
    }
    for edge in &data.edges {
        let (source, target) = (escape(&data.nodes[edge.source].id), escape(&data.nodes[edge.target].id));
        match &edge.key {
            Some(key) => {
                let _ = writeln!(out, "    <edge source=\"{source}\" target=\"{target}\" id=\"{}\">", escape(key));
            }
            None => {
                let _ = writeln!(out, "    <edge source=\"{source}\" target=\"{target}\">");
            }
        }
        write_data(&mut out, "edge", &edge.attrs, "      ");
        let _ = writeln!(out, "    </edge>");
    }
    let _ = writeln!(out, "  </graph>");
    let _ = writeln!(out, "</graphml>");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nesting_is_counted_past_comments_quotes_and_the_dtd() {
        let ordinary = r#"<?xml version="1.0"?><!DOCTYPE g [ <!ENTITY a "<b><c>"> ]><!-- <x><y><z> -->
            <graphml a="<q>" b='>'><graph><node id="1"><data key="d"><![CDATA[<p><p><p>]]></data></node><node id="2"/></graph></graphml>"#;
        assert_eq!(too_deep(ordinary, 4), None);
        assert!(too_deep(ordinary, 3).is_some(), "four levels counted as fewer");
        let deep = format!("<graphml>{}{}</graphml>", "<a>".repeat(300), "</a>".repeat(300));
        assert_eq!(too_deep(&deep, MAX_DEPTH), Some("<graphml>".len() + 3 * (MAX_DEPTH - 1)));
    }

    /// Twenty thousand nested elements used to overflow the parser's stack (an abort).
    #[test]
    fn a_deeply_nested_file_is_a_syntax_error_naming_the_line() {
        let text = format!("<graphml>\n<graph>\n{}{}</graph></graphml>", "<a>".repeat(20_000), "</a>".repeat(20_000));
        let error = parse_graphml(&text, "deep.graphml").unwrap_err();
        assert!(matches!(error, ScenarioError::Syntax { line: Some(3), .. }), "{error}");
        assert!(error.to_string().contains("nested more than 256 deep"), "{error}");
    }
}
