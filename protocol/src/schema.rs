//! The agent protocol as JSON: what an external agent (a program of the user's, in any
//! language) reads and writes, one message per line. Lines are the serde JSON encoding of
//! [`ToAgent`] (to the program) and [`ToWorld`] (from it), the same types the bus carries as
//! bincode. [`json_schema`] describes both; `docs/agent-protocol.schema.json` is its output,
//! checked to be current by a test.

use crate::{ToAgent, ToWorld, PROTOCOL_VERSION};

/// The JSON Schema (draft 2020-12) of a line: a `ToAgent` or a `ToWorld`, with every type they
/// use under `$defs`.
pub fn json_schema() -> serde_json::Value {
    let mut generator = schemars::SchemaGenerator::default();
    let to_agent = generator.subschema_for::<ToAgent>();
    let to_world = generator.subschema_for::<ToWorld>();
    let defs: serde_json::Map<String, serde_json::Value> = generator.take_definitions(true).into_iter().collect();
    serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": format!("hpr agent protocol, version {PROTOCOL_VERSION}"),
        "description": "One line of an external agent's stdin (ToAgent) or stdout (ToWorld). See docs/agent-protocol.md.",
        "anyOf": [to_agent, to_world],
        "$defs": defs,
    })
}

/// [`json_schema`] as the committed file holds it: pretty-printed, with a final newline.
pub fn json_schema_text() -> String {
    let mut text = serde_json::to_string_pretty(&json_schema()).expect("a schema serialises");
    text.push('\n');
    text
}
