use super::*;
use protocol::{RobotId, PROTOCOL_VERSION};

/// A world of the built-in default scenario at its first turn: every robot was sent its setup
/// with step 0's messages.
fn started(algo: AlgoSpec) -> World {
    let scenario = scenarios::builtin_default();
    let mut world = World::new(&scenario, WorldConfig::new(algo, 1), None).unwrap();
    let turn = world.start();
    assert_eq!(turn.messages.len(), world.n_robots());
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
                0 => ToWorld::Outbox { step: 2, round: 5, radio: Vec::new(), action: None, tally: None },
                1 => ToWorld::Action { step: 0, action: protocol::Action::STAY, tally: None },
                _ => ToWorld::Outbox { step: 0, round: 0, radio: Vec::new(), action: None, tally: None },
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
    let mut replies =
        vec![(0, Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio, action: None, tally: None }))];
    replies.extend((1..world.n_robots()).map(|r| {
        (r, Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio: Vec::new(), action: None, tally: None }))
    }));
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
    world.on_replies(vec![(
        0,
        Answer::Message(ToWorld::Outbox { step: 0, round: 0, radio, action: None, tally: None }),
    )]);
    let summary = world.summary(Timing::default());
    assert_eq!(summary.bad_messages, 5);
    assert_eq!(summary.violations.len(), 1);
    assert!(summary.violations[0].what.contains(&format!("more than the {most} this map can mean: 5 dropped")));
}

/// Each robot's frames of a turn, decoded.
fn decoded(turn: &Turn) -> Vec<(usize, Vec<ToAgent>)> {
    turn.messages
        .iter()
        .map(|(r, frames)| (*r, frames.iter().map(|f| protocol::decode_frame::<ToAgent>(f).unwrap()).collect()))
        .collect()
}

/// Every robot answers the turn with an empty outbox of the world's current round, giving
/// `action(r)` in it.
fn outboxes(world: &World, turn: &Turn, action: impl Fn(usize) -> Option<Action>) -> Vec<(usize, Answer)> {
    let step = world.step();
    turn.robots()
        .map(|r| {
            let round = match decoded(turn).into_iter().find(|(x, _)| *x == r).unwrap().1.last() {
                Some(ToAgent::Round { round, .. }) => *round,
                other => panic!("robot {r} was sent {other:?}, not a round"),
            };
            (r, Answer::Message(ToWorld::Outbox { step, round, radio: Vec::new(), action: action(r), tally: None }))
        })
        .collect()
}

#[test]
fn setup_comes_in_one_turn_with_the_first_steps_messages() {
    for algo in [AlgoSpec::talking("hpr"), AlgoSpec::silent("naive")] {
        let scenario = scenarios::builtin_default();
        let mut world = World::new(&scenario, WorldConfig::new(algo.clone(), 1), None).unwrap();
        let turn = world.start();
        assert_eq!(turn.messages.len(), scenario.robots.len());
        for (r, messages) in decoded(&turn) {
            assert!(matches!(&messages[0], ToAgent::Setup(s) if s.robot == RobotId(r as u32)), "{messages:?}");
            assert!(matches!(messages[1], ToAgent::Observe { step: 0, .. }));
            let last = messages.last().unwrap();
            match algo.exchanges() {
                true => assert!(matches!(last, ToAgent::Round { step: 0, phase: Phase::Exchange, round: 0, .. })),
                false => assert_eq!(*last, ToAgent::Act { step: 0 }),
            }
        }
    }
}

/// A robot that refuses its `Setup` (a `Fault`) takes no part in step 0, exactly as one failed
/// before the run began: the same groups, links, participants and messages in step 0.
#[test]
fn a_robot_refusing_its_setup_takes_no_part_in_the_first_step() {
    let play_step = |refuse: bool| {
        let scenario = scenarios::builtin_default();
        let mut world = World::new(&scenario, WorldConfig::new(AlgoSpec::talking("hpr"), 1), None).unwrap();
        if !refuse {
            world.mark_failed_because(0, "refused".into());
        }
        let mut turn = world.start();
        let mut first = refuse;
        while world.step() == 0 {
            let mut replies = outboxes(&world, &turn, |_| Some(Action::STAY));
            if std::mem::take(&mut first) {
                replies[0].1 = Answer::Message(ToWorld::Fault { reason: "refused".into() });
            }
            turn = match world.on_replies(replies) {
                Next::Turn(turn) => turn,
                Next::Done => break,
            };
        }
        let mut events = world.take_events();
        assert!(world.is_failed(0));
        events.truncate(1);
        events
    };
    let (refused, failed_before) = (play_step(true), play_step(false));
    assert!(!refused[0].active.contains(&0) && refused[0].learned[0] == report::Learned::default(), "{:?}", refused[0]);
    assert_eq!(refused, failed_before);
}

/// An agent of another protocol version answers `Setup` with its `Ready`: the world refuses it.
#[test]
fn a_ready_naming_another_version_is_refused() {
    let mut world = started(AlgoSpec::talking("hpr"));
    world.on_replies(vec![(2, Answer::Message(ToWorld::Ready { version: 3, robot: RobotId(2) }))]);
    assert_eq!(world.refused_agents(), &[(2, 3)]);
    assert!(world.is_failed(2));
}

/// The actions given in the outboxes of the plan round that ends the phase are the step's: a
/// robot that gave one is not sent `Act`, and a step whose every robot gave one has no `Act`
/// turn. An action in an exchange round is a violation, ignored.
#[test]
fn actions_given_in_the_last_plan_round_need_no_act() {
    let scenario = scenarios::builtin_default();
    let mut world = World::new(&scenario, WorldConfig::new(AlgoSpec::talking("hpr"), 1), None).unwrap();
    let mut turn = world.start();
    let n = world.n_robots();
    let mut events = Vec::new();
    for step in 0..2u32 {
        // A quiet exchange round (robot 1 puts an action in it), then a quiet plan round 0 in
        // which every robot but 3 (step 0) or every robot (step 1) gives an action.
        let replies = outboxes(&world, &turn, |r| (r == 1).then_some(Action::STAY));
        let Next::Turn(plan) = world.on_replies(replies) else { panic!() };
        let given = |r: usize| (step == 1 || r != 3).then_some(Action { move_to: None, supports: None });
        let next = world.on_replies(outboxes(&world, &plan, given));
        let Next::Turn(next) = next else { panic!("the run goes on") };
        if step == 0 {
            assert_eq!(decoded(&next), vec![(3, vec![ToAgent::Act { step: 0 }])]);
            let action = Action { move_to: None, supports: Some(RobotId(5)) };
            let Next::Turn(after) =
                world.on_replies(vec![(3, Answer::Message(ToWorld::Action { step: 0, action, tally: None }))])
            else {
                panic!()
            };
            turn = after;
        } else {
            assert!(decoded(&next).iter().all(|(_, m)| matches!(m[0], ToAgent::Observe { step: 2, .. })));
        }
        events.extend(world.take_events());
    }
    assert_eq!(events.len(), 2);
    assert_eq!(events[0].actions[3].supports, Some(5));
    assert!(events.iter().all(|e| e.actions.len() == n));
    let texts: Vec<String> = world.violations().iter().map(|v| v.what.clone()).collect();
    assert!(
        texts.iter().filter(|t| t.contains("an action in the Outbox of exchange round 0")).count() == 2,
        "{texts:?}"
    );
}

/// `Finish` is told to every robot, but only a robot whose last action carried no tally must
/// answer it: the others' counters and map sizes in the summary are their last tallies.
#[test]
fn finish_waits_only_for_robots_whose_last_action_carried_no_tally() {
    use protocol::{AgentStats, MapCounts, Tally};
    let scenario = scenarios::builtin_default();
    let mut world = World::new(&scenario, WorldConfig::new(AlgoSpec::silent("naive"), 1), None).unwrap();
    let n = world.n_robots();
    let tally = |r: usize, step: u32| Tally {
        stats: AgentStats { replans_individual: 10 * r as u32 + step, ..AgentStats::default() },
        map: MapCounts { nodes: r as u32 + 1, sensed: 1, edges: 2 },
    };
    // Every robot stays until the run ends as stalled; robot 2 never gives a tally.
    let mut turn = world.start();
    while !turn.finishing {
        let step = world.step();
        let replies = turn
            .robots()
            .map(|r| {
                let tally = (r != 2).then(|| tally(r, step));
                (r, Answer::Message(ToWorld::Action { step, action: Action::STAY, tally }))
            })
            .collect();
        let Next::Turn(next) = world.on_replies(replies) else { panic!("the Finish round comes first") };
        turn = next;
    }
    let last = world.step() - 1;
    assert_eq!(turn.robots().collect::<Vec<_>>(), vec![2]);
    assert_eq!(turn.told.iter().map(|(r, _)| *r).collect::<Vec<_>>(), (0..n).filter(|&r| r != 2).collect::<Vec<_>>());
    let done = ToWorld::Done {
        stats: AgentStats { replans_individual: 99, ..AgentStats::default() },
        map: MapCounts { nodes: 7, sensed: 0, edges: 0 },
    };
    assert_eq!(world.on_replies(vec![(2, Answer::Message(done))]), Next::Done);
    let summary = world.summary(Timing::default());
    for (r, robot) in summary.robots.iter().enumerate() {
        let (replans, nodes) = if r == 2 { (99, 7) } else { (10 * r as u32 + last, r as u32 + 1) };
        assert_eq!((robot.replans_individual, robot.map_nodes), (replans, nodes), "robot {r}");
    }
}

/// Every robot refusing its `Setup` ends the run before step 0, as when the setup was a turn
/// of its own: no step is played.
#[test]
fn a_run_whose_every_robot_refuses_its_setup_plays_no_step() {
    let scenario = scenarios::builtin_default();
    let mut world = World::new(&scenario, WorldConfig::new(AlgoSpec::talking("hpr"), 1), None).unwrap();
    let turn = world.start();
    let refusals =
        turn.robots().map(|r| (r, Answer::Message(ToWorld::Fault { reason: "no such solver".into() }))).collect();
    assert_eq!(world.on_replies(refusals), Next::Done);
    assert_eq!(world.step(), 0);
    assert!(world.take_events().is_empty());
    let summary = world.summary(Timing::default());
    assert_eq!((summary.steps, summary.end_reason), (0, EndReason::AllFailed));
    assert_eq!(summary.messages.rounds, 0);
}
