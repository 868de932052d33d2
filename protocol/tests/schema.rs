//! `docs/agent-protocol.schema.json` is what the types say. Regenerate it after changing a
//! message with
//!
//! ```sh
//! HPR_BLESS=1 cargo test --release -p protocol --test schema
//! ```

use std::path::PathBuf;

fn committed() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../docs/agent-protocol.schema.json")
}

#[test]
fn the_committed_json_schema_is_current() {
    let generated = protocol::schema::json_schema_text();
    if std::env::var_os("HPR_BLESS").is_some() {
        std::fs::write(committed(), &generated).unwrap();
    }
    let on_disk = std::fs::read_to_string(committed()).unwrap_or_default();
    assert!(
        on_disk == generated,
        "docs/agent-protocol.schema.json is not what the types say: regenerate it with \
         HPR_BLESS=1 cargo test --release -p protocol --test schema"
    );
}

/// The schema names every message a program reads and writes.
#[test]
fn the_schema_covers_every_message() {
    let schema = protocol::schema::json_schema();
    let text = schema.to_string();
    for name in ["Setup", "Observe", "Round", "Act", "Finish", "Ready", "Outbox", "Action", "Done", "Working", "Fault"]
    {
        assert!(text.contains(&format!("\"{name}\"")), "{name} is missing");
    }
    for def in ["ToAgent", "ToWorld", "Radio", "Heard", "MapDelta", "AgentSetup"] {
        assert!(schema["$defs"].get(def).is_some(), "$defs lacks {def}");
    }
}

/// Lines as serde writes them decode back to the same message, so the JSON encoding is the
/// bincode one's twin.
#[test]
fn json_lines_round_trip() {
    use protocol::*;
    let messages = vec![
        ToAgent::Act { step: 3 },
        ToAgent::Finish,
        ToAgent::Round {
            step: 1,
            phase: Phase::Exchange,
            round: 2,
            inbox: vec![Heard { from: RobotId(4), sent_step: 1, body: Radio::Reply }],
        },
    ];
    for m in messages {
        let line = serde_json::to_string(&m).unwrap();
        assert!(!line.contains('\n'));
        assert_eq!(serde_json::from_str::<ToAgent>(&line).unwrap(), m);
    }
    assert_eq!(serde_json::to_string(&ToAgent::Finish).unwrap(), "\"Finish\"");
    let done: ToWorld = serde_json::from_str("{\"Done\":{}}").unwrap();
    assert_eq!(done, ToWorld::Done { stats: AgentStats::default(), map: MapCounts::default() });
}
