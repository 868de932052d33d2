use super::*;
use protocol::{RobotId, PROTOCOL_VERSION};

/// A world of the built-in default scenario past its start-up: every robot said Ready.
fn started(algo: AlgoSpec) -> World {
    let scenario = scenarios::builtin_default();
    let mut world = World::new(&scenario, WorldConfig::new(algo, 1), None).unwrap();
    world.start();
    let ready = (0..world.n_robots())
        .map(|r| (r, Answer::Message(ToWorld::Ready { version: PROTOCOL_VERSION, robot: RobotId(r as u32) })))
        .collect();
    assert!(matches!(world.on_replies(ready), Next::Turn(_)));
    world
}

#[test]
fn a_reply_to_another_turn_is_named_with_the_step_and_round_it_claims() {
    let mut world = started(AlgoSpec::talking("hpr"));
    let n = world.n_robots();
    // The step's first exchange round: robot 0 answers as if it were round 5 of step 2,
    // robot 1 with an action, the others as asked.
    let replies = (0..n)
        .map(|r| {
            let reply = match r {
                0 => ToWorld::Outbox { step: 2, round: 5, radio: Vec::new() },
                1 => ToWorld::Action { step: 0, action: protocol::Action::STAY },
                _ => ToWorld::Outbox { step: 0, round: 0, radio: Vec::new() },
            };
            (r, Answer::Message(reply))
        })
        .collect();
    world.on_replies(replies);
    let texts: Vec<(u32, String)> =
        world.summary(Timing::default()).violations.into_iter().map(|v| (v.robot, v.what)).collect();
    assert_eq!(
        texts,
        vec![
            (0, "expected Outbox for step 0 round 0, got Outbox for step 2 round 5".to_string()),
            (1, "expected Outbox for step 0 round 0, got Action for step 0".to_string()),
        ]
    );
}

#[test]
fn a_run_whose_robots_all_failed_ends_all_failed() {
    let mut world = started(AlgoSpec::silent("naive"));
    for robot in 0..world.n_robots() {
        world.mark_failed(robot);
    }
    // The failures are seen when the next step would begin: after this turn's answers.
    assert_eq!(world.on_replies(Vec::new()), Next::Done);
    assert_eq!(world.summary(Timing::default()).end_reason, EndReason::AllFailed);
}

/// A transmission longer than what it can mean in this run (a `Sensed` listing more ids than
/// the map has nodes) is dropped, a bad message and a violation of its sender; the rest of the
/// sender's `Outbox` goes on the air and the run goes on.
#[test]
fn a_radio_message_beyond_what_it_can_mean_is_dropped_and_counted() {
    let mut world = started(AlgoSpec::talking("hpr"));
    let n_nodes = world.bounds().n_nodes as u32;
    let hello = protocol::Radio::Hello { version: PROTOCOL_VERSION, robot_type: 0, base: protocol::Digest::default() };
    let too_long = protocol::Radio::Sensed { relative: false, ids: (0..n_nodes + 1).map(NodeId).collect() };
    let not_a_node = protocol::Radio::Want(vec![NodeId(n_nodes)]);
    let radio =
        [too_long, hello.clone(), not_a_node].into_iter().map(|body| RadioMessage { to: Vec::new(), body }).collect();
    let mut replies = vec![(0, Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio }))];
    replies.extend(
        (1..world.n_robots()).map(|r| (r, Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio: Vec::new() }))),
    );
    let Next::Turn(turn) = world.on_replies(replies) else { panic!("the run goes on") };
    let summary = world.summary(Timing::default());
    assert_eq!(summary.bad_messages, 2);
    let texts: Vec<(u32, String)> = summary.violations.into_iter().map(|v| (v.robot, v.what)).collect();
    assert_eq!(
        texts,
        vec![(
            0,
            format!(
                "radio message dropped: a Sensed of {} ids, more than the map's {n_nodes} nodes \
                 (and 1 more transmission beyond its bounds)",
                n_nodes + 1
            )
        )]
    );
    // What robot 0's neighbours hear of it is its Hello alone.
    let mut heard = Vec::new();
    for (_, frames) in &turn.messages {
        for frame in frames {
            if let ToAgent::Round { inbox, .. } = protocol::decode_frame::<ToAgent>(frame).unwrap() {
                heard.extend(inbox.into_iter().filter(|h| h.from == RobotId(0)).map(|h| h.body));
            }
        }
    }
    assert!(!heard.is_empty() && heard.iter().all(|body| *body == hello), "{heard:?}");
}

/// An `Outbox` of more transmissions than the map can mean keeps only as many as it can.
#[test]
fn an_outbox_of_more_transmissions_than_the_map_can_mean_is_cut() {
    let mut world = started(AlgoSpec::talking("hpr"));
    let most = world.bounds().max_radio_messages();
    let radio = vec![RadioMessage { to: Vec::new(), body: protocol::Radio::Reply }; most + 5];
    world.on_replies(vec![(0, Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio }))]);
    let summary = world.summary(Timing::default());
    assert_eq!(summary.bad_messages, 5);
    assert_eq!(summary.violations.len(), 1);
    assert!(summary.violations[0].what.contains(&format!("more than the {most} this map can mean: 5 dropped")));
}
