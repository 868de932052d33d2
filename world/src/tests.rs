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
