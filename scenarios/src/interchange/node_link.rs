//! networkx's node-link JSON: `{"directed", "multigraph", "graph", "nodes": [{"id", ...}],
//! "edges"|"links": [{"source", "target", ["key"], ...}]}`.
//!
//! networkx 3.6 and later write and read the edge list as `edges`; earlier versions as `links`
//! (3.4 and 3.5 warn that the default is changing). Both are read; [`write_node_link`] writes
//! both, so that `networkx.node_link_graph(json.load(f))` loads the file in every version.
//! Nodes without an `id` get their index, as networkx does.

use std::collections::HashMap;

use serde_json::{Map, Value};

use super::{element_error, Attr, Attrs, EdgeData, GraphData, NodeData, Place};
use crate::error::{InvalidKind, ScenarioError};

fn to_attr(value: &Value) -> Attr {
    match value {
        Value::Bool(b) => Attr::Bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => Attr::Int(i),
            None => Attr::Float(n.as_f64().unwrap_or(f64::NAN)),
        },
        Value::String(s) => Attr::Text(s.clone()),
        Value::Array(items) => Attr::List(items.iter().map(to_attr).collect()),
        Value::Object(_) => Attr::Other("an object".to_string()),
        Value::Null => Attr::Other("null".to_string()),
    }
}

fn from_attr(attr: &Attr) -> Value {
    match attr {
        Attr::Bool(b) => Value::from(*b),
        Attr::Int(i) => Value::from(*i),
        Attr::Float(f) => Value::from(*f),
        Attr::Text(s) => Value::from(s.as_str()),
        Attr::List(items) => Value::Array(items.iter().map(from_attr).collect()),
        Attr::Other(_) => Value::Null,
    }
}

/// A node id as text: a string as it is, anything else as its JSON.
fn id_text(value: &Value) -> String {
    match value {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn syntax(origin: &str, message: String) -> ScenarioError {
    ScenarioError::Syntax { origin: origin.to_string(), line: None, column: None, message }
}

fn top_error(origin: &str, field: &str, kind: InvalidKind) -> ScenarioError {
    ScenarioError::Invalid { origin: origin.to_string(), line: None, field: field.to_string(), kind }
}

/// Reads node-link JSON.
pub fn parse_node_link(text: &str, origin: &str) -> Result<GraphData, ScenarioError> {
    let root = parse_root(text, origin)?;
    let directed = flag(&root, "directed", origin)?;
    let multigraph = flag(&root, "multigraph", origin)?;
    let graph: Attrs = match root.get("graph") {
        Some(Value::Object(map)) => map.iter().map(|(k, v)| (k.clone(), to_attr(v))).collect(),
        _ => Vec::new(),
    };
    let (nodes, index_of) = read_nodes(&root, origin)?;
    let edges = read_edges(&root, &index_of, origin)?;
    Ok(GraphData { directed, multigraph, graph, nodes, edges })
}

/// The JSON text as an object; refuses anything else, and a TCGRE instance, by name.
fn parse_root(text: &str, origin: &str) -> Result<Map<String, Value>, ScenarioError> {
    let root: Value = serde_json::from_str(text).map_err(|error| {
        let message = error.to_string();
        let suffix = format!(" at line {} column {}", error.line(), error.column());
        ScenarioError::Syntax {
            origin: origin.to_string(),
            line: Some(error.line()),
            column: Some(error.column()),
            message: format!("JSON syntax error: {}", message.strip_suffix(&suffix).unwrap_or(&message)),
        }
    })?;
    let Value::Object(root) = root else {
        return Err(syntax(origin, "expected a node-link object ({\"nodes\": [...], \"edges\": [...]})".into()));
    };
    if root.contains_key("num_nodes") && !root.contains_key("nodes") {
        return Err(syntax(
            origin,
            "a TCGRE instance (num_nodes), not a node-link graph: run or solve it directly".to_string(),
        ));
    }
    Ok(root)
}

/// The boolean `key` of the root (`directed`, `multigraph`); false when it is absent.
fn flag(root: &Map<String, Value>, key: &str, origin: &str) -> Result<bool, ScenarioError> {
    match root.get(key) {
        None => Ok(false),
        Some(Value::Bool(b)) => Ok(*b),
        Some(other) => Err(top_error(
            origin,
            key,
            InvalidKind::WrongType { expected: "true or false", found: to_attr(other).describe() },
        )),
    }
}

/// The `nodes` list in order (a node without `id` gets its index), and each node's index by
/// id; ids are unique.
fn read_nodes(
    root: &Map<String, Value>,
    origin: &str,
) -> Result<(Vec<NodeData>, HashMap<String, usize>), ScenarioError> {
    let nodes_value = root.get("nodes").ok_or_else(|| {
        top_error(origin, "nodes", InvalidKind::Missing { hint: " (a node-link graph lists its nodes)".into() })
    })?;
    let Value::Array(node_values) = nodes_value else {
        return Err(top_error(
            origin,
            "nodes",
            InvalidKind::WrongType { expected: "a list", found: to_attr(nodes_value).describe() },
        ));
    };
    let mut nodes = Vec::with_capacity(node_values.len());
    let mut index_of: HashMap<String, usize> = HashMap::with_capacity(node_values.len());
    for (i, value) in node_values.iter().enumerate() {
        let Value::Object(map) = value else {
            return Err(top_error(
                origin,
                &format!("nodes[{i}]"),
                InvalidKind::WrongType { expected: "an object", found: to_attr(value).describe() },
            ));
        };
        let id = map.get("id").map_or_else(|| i.to_string(), id_text);
        let place = Place { line: None, what: format!("nodes[{i}] (id {id})") };
        if let Some(&first) = index_of.get(&id) {
            return Err(element_error(
                origin,
                &place,
                "id",
                InvalidKind::DuplicateNodeId { id, first: format!("nodes[{first}]") },
            ));
        }
        index_of.insert(id.clone(), i);
        let attrs = map.iter().filter(|(k, _)| k.as_str() != "id").map(|(k, v)| (k.clone(), to_attr(v))).collect();
        nodes.push(NodeData { id, attrs, place });
    }
    Ok((nodes, index_of))
}

/// The edge list, `edges` or else `links`, in order.
fn read_edges(
    root: &Map<String, Value>,
    index_of: &HashMap<String, usize>,
    origin: &str,
) -> Result<Vec<EdgeData>, ScenarioError> {
    let (edges_key, edge_values) = match (root.get("edges"), root.get("links")) {
        (Some(edges), _) => ("edges", edges),
        (None, Some(links)) => ("links", links),
        (None, None) => {
            return Err(top_error(
                origin,
                "edges",
                InvalidKind::Missing { hint: " (a node-link graph lists its edges as \"edges\" or \"links\")".into() },
            ))
        }
    };
    let Value::Array(edge_values) = edge_values else {
        return Err(top_error(
            origin,
            edges_key,
            InvalidKind::WrongType { expected: "a list", found: to_attr(edge_values).describe() },
        ));
    };
    let mut edges = Vec::with_capacity(edge_values.len());
    for (i, value) in edge_values.iter().enumerate() {
        edges.push(read_edge(edges_key, i, value, index_of, origin)?);
    }
    Ok(edges)
}

/// Edge `i` of the list `edges_key`: an object whose `source` and `target` are known node ids
/// (`key` is a multigraph's key; every other member an attribute).
fn read_edge(
    edges_key: &str,
    i: usize,
    value: &Value,
    index_of: &HashMap<String, usize>,
    origin: &str,
) -> Result<EdgeData, ScenarioError> {
    let Value::Object(map) = value else {
        return Err(top_error(
            origin,
            &format!("{edges_key}[{i}]"),
            InvalidKind::WrongType { expected: "an object", found: to_attr(value).describe() },
        ));
    };
    let end = |key: &str| map.get(key).map(id_text);
    let (source, target) = (end("source"), end("target"));
    let what = format!("{edges_key}[{i}] ({}-{})", source.as_deref().unwrap_or("?"), target.as_deref().unwrap_or("?"));
    let place = Place { line: None, what };
    let mut ends = [0usize; 2];
    for (slot, (key, id)) in [("source", source), ("target", target)].into_iter().enumerate() {
        let Some(id) = id else {
            return Err(element_error(origin, &place, key, InvalidKind::Missing { hint: String::new() }));
        };
        ends[slot] = *index_of
            .get(&id)
            .ok_or_else(|| element_error(origin, &place, key, InvalidKind::UnknownNodeId { id: id.clone() }))?;
    }
    let key = map.get("key").map(id_text);
    let attrs = map
        .iter()
        .filter(|(k, _)| !matches!(k.as_str(), "source" | "target" | "key"))
        .map(|(k, v)| (k.clone(), to_attr(v)))
        .collect();
    Ok(EdgeData { source: ends[0], target: ends[1], key, attrs, place })
}

/// Writes node-link JSON with the edge list under both `edges` and `links` (see the module
/// docs). Node ids that are decimal integers are written as JSON integers.
pub fn write_node_link(data: &GraphData) -> String {
    let id_value = |id: &str| match id.parse::<i64>() {
        Ok(i) if i.to_string() == id => Value::from(i),
        _ => Value::from(id),
    };
    let object = |pairs: Vec<(String, Value)>| Value::Object(pairs.into_iter().collect());
    let nodes: Vec<Value> = data
        .nodes
        .iter()
        .map(|node| {
            let mut pairs = vec![("id".to_string(), id_value(&node.id))];
            pairs.extend(node.attrs.iter().map(|(k, v)| (k.clone(), from_attr(v))));
            object(pairs)
        })
        .collect();
    let edges: Vec<Value> = data
        .edges
        .iter()
        .map(|edge| {
            let mut pairs = vec![
                ("source".to_string(), id_value(&data.nodes[edge.source].id)),
                ("target".to_string(), id_value(&data.nodes[edge.target].id)),
            ];
            if let Some(key) = &edge.key {
                pairs.push(("key".to_string(), id_value(key)));
            }
            pairs.extend(edge.attrs.iter().map(|(k, v)| (k.clone(), from_attr(v))));
            object(pairs)
        })
        .collect();
    let graph = object(data.graph.iter().map(|(k, v)| (k.clone(), from_attr(v))).collect());
    let root = object(vec![
        ("directed".to_string(), Value::from(data.directed)),
        ("multigraph".to_string(), Value::from(data.multigraph)),
        ("graph".to_string(), graph),
        ("nodes".to_string(), Value::Array(nodes)),
        ("edges".to_string(), Value::Array(edges.clone())),
        ("links".to_string(), Value::Array(edges)),
    ]);
    let mut text = serde_json::to_string(&root).unwrap_or_default();
    text.push('\n');
    text
}
