//! The encoding of every message variant, pinned byte for byte in `golden.txt`. The rule is
//! "variants only appended, and any change of the bytes bumps `PROTOCOL_VERSION`": a change of
//! the bytes with the same version fails here, and so does a new version whose bytes were not
//! re-pinned. Re-pin (after bumping the version) with
//!
//! ```sh
//! HPR_BLESS=1 cargo test --release -p protocol --test golden
//! ```
//!
//! The `match`es below have no wildcard: a new variant does not compile until it is pinned.

use protocol::*;
use std::path::PathBuf;

fn node(id: u32) -> NodeInfo {
    NodeInfo { id: NodeId(id), x: 0.25 * id as f64, y: -1.5 }
}

fn delta() -> MapDelta {
    MapDelta {
        nodes: vec![node(3), node(300)],
        sensed: vec![NodeId(3)],
        edges: vec![EdgeInfo {
            u: NodeId(3),
            v: NodeId(300),
            cost: vec![1_500_000, 70_000],
            support: vec![NodeId(9)],
            c_hat: vec![1, 2, 3, 4],
        }]
        .into(),
    }
}

fn radio_name(radio: &Radio) -> &'static str {
    match radio {
        Radio::Hello { .. } => "Radio::Hello",
        Radio::Reply => "Radio::Reply",
        Radio::Confirm => "Radio::Confirm",
        Radio::MapDelta(_) => "Radio::MapDelta",
        Radio::Roster(_) => "Radio::Roster",
        Radio::JointStep { .. } => "Radio::JointStep",
        Radio::Tree { .. } => "Radio::Tree",
        Radio::Sensed { .. } => "Radio::Sensed",
        Radio::Want(_) => "Radio::Want",
        Radio::Supporting { .. } => "Radio::Supporting",
    }
}

fn to_agent_name(message: &ToAgent) -> &'static str {
    match message {
        ToAgent::Setup(_) => "ToAgent::Setup",
        ToAgent::Observe { .. } => "ToAgent::Observe",
        ToAgent::Round { .. } => "ToAgent::Round",
        ToAgent::Act { .. } => "ToAgent::Act",
        ToAgent::Finish => "ToAgent::Finish",
    }
}

fn to_world_name(message: &ToWorld) -> &'static str {
    match message {
        ToWorld::Ready { .. } => "ToWorld::Ready",
        ToWorld::Outbox { .. } => "ToWorld::Outbox",
        ToWorld::Action { .. } => "ToWorld::Action",
        ToWorld::Done { .. } => "ToWorld::Done",
        ToWorld::Working { .. } => "ToWorld::Working",
        ToWorld::Fault { .. } => "ToWorld::Fault",
    }
}

fn radios() -> Vec<Radio> {
    let member = MemberInfo { robot: RobotId(2), robot_type: 1, node: NodeId(7), goal: node(11), finished: true };
    let step =
        MemberStep { robot: RobotId(2), move_to: Some(NodeId(8)), supports: Some(RobotId(4)), subgoal: NodeId(11) };
    vec![
        Radio::Hello {
            version: PROTOCOL_VERSION,
            robot_type: 1,
            base: Digest { sensed: 5, hash: 0x0123_4567_89ab_cdef },
        },
        Radio::Reply,
        Radio::Confirm,
        Radio::MapDelta(delta()),
        Radio::Roster(vec![member]),
        Radio::JointStep { leader: RobotId(0), members: vec![RobotId(0), RobotId(2)], steps: vec![step] },
        Radio::Tree { root: RobotId(0), hops: 2, parent: Some(RobotId(1)) },
        Radio::Sensed { relative: true, ids: vec![NodeId(1), NodeId(70_000)] },
        Radio::Want(vec![NodeId(4)]),
        Radio::Supporting { supporter: RobotId(2), receiver: RobotId(4) },
    ]
}

/// Every variant once, with its name.
fn pinned() -> Vec<(&'static str, Vec<u8>)> {
    let setup = AgentSetup {
        version: PROTOCOL_VERSION,
        robot: RobotId(1),
        robot_type: 1,
        n_types: 2,
        n_robots: 7,
        start: node(0),
        goal: node(19),
        algo: "hpr".into(),
        solver: "rhoca".into(),
        alpha: 0.5,
        candidate_cap: 8,
        epsilon: 0.1,
        horizon: 4,
        seed: 42,
        finished_robots_support: true,
        radio_holds_back: true,
        script: vec![Action { move_to: Some(NodeId(3)), supports: Some(RobotId(2)) }, Action::STAY],
    };
    let mut out = Vec::new();
    for radio in radios() {
        // A radio message travels inside a round (as heard) and an outbox (as sent).
        let name = radio_name(&radio);
        let heard = ToAgent::Round {
            step: 1,
            phase: Phase::Exchange,
            round: 2,
            inbox: vec![Heard { from: RobotId(3), sent_step: 0, body: radio.clone() }],
        };
        out.push((name, encode(&heard).unwrap()));
        let sent = ToWorld::Outbox {
            step: 1,
            round: 2,
            radio: vec![RadioMessage { to: vec![RobotId(0), RobotId(5)], body: radio }],
            action: None,
            tally: None,
        };
        out.push((name, encode(&sent).unwrap()));
    }
    let to_agent = vec![
        ToAgent::Setup(setup),
        ToAgent::Observe { step: 3, node: NodeId(3), view: delta() },
        ToAgent::Round { step: 3, phase: Phase::Plan, round: 0, inbox: Vec::new() },
        ToAgent::Act { step: 3 },
        ToAgent::Finish,
    ];
    for message in &to_agent {
        out.push((to_agent_name(message), encode(message).unwrap()));
    }
    let to_world = vec![
        ToWorld::Ready { version: PROTOCOL_VERSION, robot: RobotId(1) },
        ToWorld::Outbox { step: 3, round: 1, radio: Vec::new(), action: None, tally: None },
        ToWorld::Outbox {
            step: 3,
            round: 2,
            radio: Vec::new(),
            action: Some(Action { move_to: Some(NodeId(4)), supports: None }),
            tally: Some(Tally {
                stats: AgentStats { replans_individual: 1, ..AgentStats::default() },
                map: MapCounts { nodes: 3, sensed: 2, edges: 4 },
            }),
        },
        ToWorld::Action { step: 3, action: Action { move_to: None, supports: Some(RobotId(6)) }, tally: None },
        ToWorld::Action { step: 4, action: Action::STAY, tally: Some(Tally::default()) },
        ToWorld::Done {
            stats: AgentStats {
                replans_individual: 1,
                replans_group: 2,
                bad_messages: 3,
                fallbacks: 4,
                planning_us: 5,
                stale_messages: 9,
            },
            map: MapCounts { nodes: 6, sensed: 7, edges: 8 },
        },
        ToWorld::Working { step: 3 },
        ToWorld::Fault { reason: "exited".into() },
    ];
    for message in &to_world {
        out.push((to_world_name(message), encode(message).unwrap()));
    }
    out
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn render() -> String {
    let mut text = format!("version {PROTOCOL_VERSION}\n");
    for (name, bytes) in pinned() {
        text.push_str(&format!("{name} {}\n", hex(&bytes)));
    }
    text
}

#[test]
fn every_message_variant_encodes_as_pinned() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests").join("golden.txt");
    let now = render();
    if std::env::var_os("HPR_BLESS").is_some() {
        std::fs::write(&path, &now).unwrap();
        return;
    }
    let pinned = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let version_of = |text: &str| text.lines().next().unwrap_or_default().to_string();
    let bytes_of = |text: &str| text.lines().skip(1).map(str::to_string).collect::<Vec<_>>();
    let (old, new) = (bytes_of(&pinned), bytes_of(&now));
    let changed: Vec<String> = new
        .iter()
        .zip(old.iter().chain(std::iter::repeat(&String::new())))
        .filter(|(n, o)| n != o)
        .map(|(n, _)| n.split(' ').next().unwrap().to_string())
        .collect();
    if version_of(&pinned) == version_of(&now) {
        assert!(
            changed.is_empty() && old.len() == new.len(),
            "the encoding of {changed:?} changed but PROTOCOL_VERSION is still {PROTOCOL_VERSION}: \
             append variants only, or bump the version and re-pin (HPR_BLESS=1)"
        );
    } else {
        panic!(
            "PROTOCOL_VERSION is {PROTOCOL_VERSION} but golden.txt pins {}: re-pin with HPR_BLESS=1 \
             (changed: {changed:?})",
            version_of(&pinned)
        );
    }
}

#[test]
fn the_pinned_bytes_decode_to_the_messages() {
    for (name, bytes) in pinned() {
        if name.starts_with("ToAgent") {
            assert_eq!(encode(&decode::<ToAgent>(&bytes).unwrap()).unwrap(), bytes, "{name}");
        } else if name.starts_with("ToWorld") {
            assert_eq!(encode(&decode::<ToWorld>(&bytes).unwrap()).unwrap(), bytes, "{name}");
        } else {
            // Radio variants were pinned inside a round and an outbox.
            assert!(decode::<ToAgent>(&bytes).is_ok() || decode::<ToWorld>(&bytes).is_ok(), "{name}");
        }
    }
}
