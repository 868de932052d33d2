//! A run stepped from outside (`sim::env`, what the Python package is built on): a caller that
//! takes every driven robot's advice makes the built-in run byte for byte; moves of its own are
//! checked and charged by the world; what a driven robot observes is its agent's map.

use protocol::NodeId;
use scenarios::generate::{generate, GeneratorConfig, GraphFamily};
use scenarios::Scenario;
use sim::env::{Env, EnvError, EnvOptions};
use sim::harness::RunOutput;
use sim::run::{run_scenario, RunOptions};

fn options(algo: &str) -> RunOptions {
    RunOptions { algo: agent::algorithms::spec(algo), ..RunOptions::default() }
}

/// The deterministic part of a summary (everything but `timing`).
fn summary_json(summary: &world::report::Summary) -> String {
    let mut value = serde_json::to_value(summary).unwrap();
    value.as_object_mut().unwrap().remove("timing");
    serde_json::to_string_pretty(&value).unwrap()
}

fn events_json(events: &[world::report::StepEvent]) -> String {
    events.iter().map(|e| serde_json::to_string(e).unwrap()).collect::<Vec<_>>().join("\n")
}

fn scenarios() -> Vec<Scenario> {
    let mut list = vec![scenarios::builtin_default()];
    for seed in 1..4 {
        list.push(generate(&GeneratorConfig { n_nodes: 30, edge_prob: 0.15, seed, ..GeneratorConfig::default() }));
    }
    list.push(generate(&GeneratorConfig {
        n_nodes: 64,
        family: GraphFamily::Grid,
        n_robots: 8,
        seed: 5,
        ..GeneratorConfig::default()
    }));
    list
}

/// Plays a run taking `choose(asked)` for every asked robot, to the end.
fn play(env: &mut Env, mut choose: impl FnMut(&sim::env::Asked) -> Option<NodeId>) -> Vec<world::report::StepEvent> {
    let mut events = Vec::new();
    let mut guard = 0;
    while !env.is_over() {
        let robots: Vec<usize> = env.asked().iter().map(|a| a.robot).collect();
        env.advise(&robots);
        let moves: Vec<(usize, Option<NodeId>)> = env.asked().iter().map(|a| (a.robot, choose(a))).collect();
        let stepped = env.act(&moves).unwrap_or_else(|e| panic!("step {}: {e}", env.step()));
        events.extend(stepped.events);
        guard += 1;
        assert!(guard < 100_000, "the run did not end");
    }
    events
}

#[test]
fn taking_the_advice_is_the_built_in_run_byte_for_byte() {
    for (i, scenario) in scenarios().iter().enumerate() {
        for algo in ["naive", "hpr", "hpr-plus", "eps"] {
            let reference: RunOutput = run_scenario(scenario, &options(algo), |_| {}).unwrap();
            for driven in [vec![true; scenario.robots.len()], (0..scenario.robots.len()).map(|r| r % 2 == 1).collect()]
            {
                let mut env = Env::new(scenario, &options(algo), &driven).unwrap();
                let events = play(&mut env, |asked| asked.advice.unwrap().move_to);
                assert_eq!(
                    summary_json(&env.summary()),
                    summary_json(&reference.summary),
                    "scenario {i}, {algo}, driven {driven:?}: summaries differ"
                );
                assert_eq!(events_json(&events), events_json(&reference.events), "scenario {i}, {algo}: events differ");
            }
        }
    }
}

#[test]
fn moves_of_the_callers_own_are_charged_and_every_robot_gets_home() {
    let scenario = &scenarios()[1];
    let n = scenario.robots.len();
    // Robot 0 walks to its lowest-id option every other step and stays otherwise, the rest
    // follow their advice; the world charges what was done and the run still ends.
    let mut env = Env::new(scenario, &options("hpr"), &vec![true; n]).unwrap();
    let events = play(&mut env, |asked| {
        if asked.robot == 0 && asked.step < 6 {
            (asked.step % 2 == 0).then(|| asked.options[0])
        } else {
            asked.advice.unwrap().move_to
        }
    });
    let first = &events[0];
    assert_eq!(first.actions[0].move_to, Some(env_first_option(scenario).0));
    assert_eq!(first.next_positions[0], env_first_option(scenario).0);
    let summed: f64 = events.iter().map(|e| e.step_cost).sum();
    assert!((summed - env.summary().total_cost).abs() < 1e-6);
    assert_eq!(env.summary().end_reason, world::report::EndReason::AllHome);
}

/// Robot 0's lowest-id neighbour at its start (its first observation senses its node).
fn env_first_option(scenario: &Scenario) -> NodeId {
    let start = scenario.robots[0].start;
    let lowest = scenario
        .edges
        .iter()
        .filter_map(|e| {
            if e.u == start {
                Some(e.v)
            } else if e.v == start {
                Some(e.u)
            } else {
                None
            }
        })
        .min()
        .unwrap();
    NodeId(lowest as u32)
}

#[test]
fn robots_given_no_move_follow_their_built_in_agents() {
    // Nobody asks for advice and nobody gives a move: every driven robot follows its agent, as
    // in the built-in run.
    for algo in ["naive", "hpr", "hpr-plus"] {
        let scenario = &scenarios()[3];
        let reference = run_scenario(scenario, &options(algo), |_| {}).unwrap();
        let mut env = Env::new(scenario, &options(algo), &vec![true; scenario.robots.len()]).unwrap();
        let mut events = Vec::new();
        while !env.is_over() {
            events.extend(env.act(&[]).unwrap().events);
        }
        assert_eq!(summary_json(&env.summary()), summary_json(&reference.summary), "{algo}");
        assert_eq!(events_json(&events), events_json(&reference.events), "{algo}");
    }
}

#[test]
fn bad_moves_are_refused_and_nothing_is_played() {
    let scenario = scenarios::builtin_default();
    let n = scenario.robots.len();
    let mut env = Env::new(&scenario, &options("hpr"), &vec![true; n]).unwrap();
    let asked = env.asked().to_vec();
    assert_eq!(asked.len(), n);
    let step = env.step();
    let not_a_neighbour = (0..scenario.n_nodes as u32).find(|v| !asked[0].options.contains(&NodeId(*v))).unwrap();
    let error = env.act(&[(0, Some(NodeId(not_a_neighbour)))]).unwrap_err();
    assert!(matches!(error, EnvError::NotAnOption { robot: 0, .. }), "{error}");
    assert_eq!(env.act(&[(0, None), (0, None)]).unwrap_err(), EnvError::Twice { robot: 0 });
    assert_eq!(env.act(&[(n + 3, None)]).unwrap_err(), EnvError::NotAsked { robot: n + 3, step });
    // Nothing was played: the same robots are asked the same step.
    assert_eq!(env.step(), step);
    assert_eq!(env.asked(), &asked[..]);
    let events = play(&mut env, |a| a.advice.unwrap().move_to);
    assert!(env.is_over());
    assert!(!events.is_empty());
    assert_eq!(env.act(&[]).unwrap_err(), EnvError::Over);
}

/// An edge read back from an observation: ends by id, cost, risky, supported costs, supports.
type EdgeRow = (u32, u32, i64, bool, Vec<i64>, Vec<u32>);

#[test]
fn an_observation_is_the_robots_own_map() {
    let scenario = &scenarios()[2];
    let n = scenario.robots.len();
    let mut env = Env::new(scenario, &options("hpr"), &vec![true; n]).unwrap();
    for _ in 0..3 {
        for robot in 0..n {
            let Some(obs) = env.observation(robot) else { continue };
            let knowledge = env.knowledge(robot).unwrap();
            let delta = knowledge.map.to_delta();
            let mut ids = obs.node_ids.clone();
            ids.sort_unstable();
            assert_eq!(ids, delta.nodes.iter().map(|n| n.id.0).collect::<Vec<_>>());
            assert_eq!(obs.edge_cost.len(), delta.edges.len());
            let sensed: Vec<u32> =
                obs.node_ids.iter().zip(&obs.node_sensed).filter(|(_, s)| **s == 1).map(|(id, _)| *id).collect();
            let mut sensed = sensed;
            sensed.sort_unstable();
            assert_eq!(sensed, delta.sensed.iter().map(|n| n.0).collect::<Vec<_>>());
            // Every edge, read back from the arrays, is the map's, with this robot's cost.
            let robot_type = scenario.robots[robot].robot_type;
            let n_types = scenario.types.len();
            let mut edges: Vec<EdgeRow> = (0..obs.edge_cost.len())
                .map(|e| {
                    let (a, b) = (obs.edge_ends[2 * e] as usize, obs.edge_ends[2 * e + 1] as usize);
                    let support: Vec<u32> =
                        obs.support.chunks(2).filter(|p| p[0] as usize == e).map(|p| p[1]).collect();
                    let c_hat = obs.edge_c_hat[e * n_types..(e + 1) * n_types].to_vec();
                    (obs.node_ids[a], obs.node_ids[b], obs.edge_cost[e], obs.edge_risky[e] == 1, c_hat, support)
                })
                .collect();
            edges.sort_by_key(|e| (e.0, e.1));
            for (mine, theirs) in edges.iter().zip(&delta.edges) {
                assert_eq!((mine.0, mine.1), (theirs.u.0, theirs.v.0));
                assert_eq!(mine.2, theirs.cost[robot_type]);
                assert_eq!(mine.3, !theirs.support.is_empty());
                assert_eq!(mine.5, theirs.support.iter().map(|s| s.0).collect::<Vec<_>>());
                if mine.3 {
                    assert_eq!(mine.4, theirs.c_hat[robot_type * n_types..(robot_type + 1) * n_types].to_vec());
                } else {
                    assert_eq!(mine.4, vec![mine.2; n_types]);
                }
            }
            // The group is this step's roster and includes the robot; options are its neighbours.
            assert!(obs.group.contains(&(robot as u32)));
            if !env.asked().iter().any(|a| a.robot == robot) {
                // Home: no later step reached its agent; the observation has where it ended.
                assert!(obs.finished && obs.options.is_empty(), "robot {robot}");
                continue;
            }
            assert_eq!(obs.node, knowledge.node.0);
            let mut true_neighbours: Vec<u32> = scenario
                .edges
                .iter()
                .filter_map(|e| {
                    (e.u as u32 == obs.node).then_some(e.v as u32).or((e.v as u32 == obs.node).then_some(e.u as u32))
                })
                .collect();
            true_neighbours.sort_unstable();
            assert_eq!(obs.options, true_neighbours, "its node is sensed, so its options are all its edges");
        }
        // No advice asked for: robots given no move follow their built-in agents.
        env.act(&[]).unwrap();
    }
}

#[test]
fn observations_since_a_cursor_add_up_to_the_whole_map() {
    use sim::env::{MapCursor, Observation};
    let scenario = &scenarios()[4];
    let n = scenario.robots.len();
    let mut env = Env::new(scenario, &options("hpr"), &vec![true; n]).unwrap();
    let robots: Vec<usize> = (0..n).collect();
    let mut held: Vec<Option<Observation>> = vec![None; n];
    let mut unchanged = 0;
    while !env.is_over() {
        let cursors: Vec<Option<MapCursor>> = held.iter().map(|h| h.as_ref().map(|o| o.map_size)).collect();
        let parts = env.observations(&robots, &cursors);
        for robot in 0..n {
            let part = parts[robot].clone().unwrap();
            let whole = env.observation(robot).unwrap();
            let mut mine = match (held[robot].take(), part.map_from) {
                (Some(old), None) => {
                    unchanged += 1;
                    old
                }
                (Some(mut old), Some(from)) => {
                    assert_eq!(from, old.map_size, "the part starts where the caller's map ends");
                    old.node_ids.extend(&part.node_ids);
                    old.node_xy.extend(&part.node_xy);
                    old.node_sensed.extend(&part.node_sensed);
                    for &local in &part.sensed_new {
                        old.node_sensed[local as usize] = 1;
                    }
                    old.edge_ends.extend(&part.edge_ends);
                    old.edge_cost.extend(&part.edge_cost);
                    old.edge_risky.extend(&part.edge_risky);
                    old.edge_c_hat.extend(&part.edge_c_hat);
                    old.support.extend(&part.support);
                    old
                }
                (None, from) => {
                    assert_eq!(from, Some(MapCursor::default()), "a first look gets the whole map");
                    part.clone()
                }
            };
            mine.map_size = part.map_size;
            mine.map_from = whole.map_from;
            // Everything but the map is the observation's own.
            let map_of = |o: &Observation| {
                (
                    o.node_ids.clone(),
                    o.node_xy.clone(),
                    o.node_sensed.clone(),
                    o.edge_ends.clone(),
                    o.edge_cost.clone(),
                    o.edge_risky.clone(),
                    o.edge_c_hat.clone(),
                    o.support.clone(),
                )
            };
            assert_eq!(map_of(&mine), map_of(&whole), "robot {robot} at step {}", env.step());
            assert_eq!(part.group, whole.group);
            held[robot] = Some(mine);
        }
        env.act(&[]).unwrap();
    }
    assert!(unchanged > 0, "some maps did not grow in some step");
}

#[test]
fn without_group_plans_the_exchange_runs_and_nobody_plans() {
    // Every robot driven, nobody asks for advice: leaders skip Alg. 2, maps are still shared.
    let scenario = &scenarios()[1];
    let n = scenario.robots.len();
    let mut planned = Env::new(scenario, &options("hpr"), &vec![true; n]).unwrap();
    let no_plans = EnvOptions { group_plans: false, ..EnvOptions::default() };
    let mut unplanned = Env::with_options(scenario, &options("hpr"), &vec![true; n], no_plans).unwrap();
    for _ in 0..3 {
        let moves: Vec<(usize, Option<NodeId>)> =
            planned.asked().iter().map(|a| (a.robot, a.options.first().copied())).collect();
        let a = planned.act(&moves).unwrap();
        let b = unplanned.act(&moves).unwrap();
        assert_eq!(a.events[0].next_positions, b.events[0].next_positions);
        assert_eq!(a.events[0].costs, b.events[0].costs);
        for robot in 0..n {
            let (x, y) = (planned.observation(robot).unwrap(), unplanned.observation(robot).unwrap());
            assert_eq!(x.node_ids, y.node_ids, "the same maps");
            assert_eq!(x.group, y.group, "the same groups");
        }
    }
    // To the end (robots given no move follow their agents), for the agents' counters.
    for env in [&mut planned, &mut unplanned] {
        while !env.is_over() {
            env.act(&[]).unwrap();
        }
    }
    let replans = |env: &Env| env.summary().robots.iter().map(|r| r.replans_group).sum::<u32>();
    assert!(replans(&planned) > 0);
    assert_eq!(replans(&unplanned), 0);
}

#[test]
fn a_robot_that_stays_on_a_support_node_supports_with_auto_supports() {
    // support-pays: robot 0 walks 0 -> 1 -> 2 (1-2 is risky, supported from node 6), robot 1
    // walks 5 -> 6 and stays there while robot 0 crosses.
    let scenario = scenarios::builtin("support-pays").unwrap();
    let moves = [vec![(0, Some(NodeId(1))), (1, Some(NodeId(6)))], vec![(0, Some(NodeId(2))), (1, None)]];
    let crossing = |auto: bool| {
        let env_options = EnvOptions { auto_supports: auto, ..EnvOptions::default() };
        let mut env = Env::with_options(&scenario, &options("hpr"), &[true, true], env_options).unwrap();
        let mut events = Vec::new();
        for step in &moves {
            events.extend(env.act(step).unwrap().events);
        }
        events.pop().unwrap()
    };
    let alone = crossing(false);
    let supported = crossing(true);
    assert_eq!(alone.next_positions, vec![2, 6]);
    assert_eq!(supported.next_positions, vec![2, 6]);
    assert!(alone.supports.is_empty());
    assert_eq!(supported.supports.len(), 1);
    assert_eq!((supported.supports[0].supporter, supported.supports[0].receiver), (1, 0));
    assert!(supported.costs[0] < alone.costs[0], "{} against {}", supported.costs[0], alone.costs[0]);
    assert_eq!(supported.actions[1].supports, Some(0));
}

/// The same with robot 0 a built-in agent, which gives its action early (in the plan round's
/// outbox, not at `Act`): the driven robot's automatic support still sees its crossing.
#[test]
fn auto_supports_see_a_built_in_robots_action_given_early() {
    let scenario = scenarios::builtin("support-pays").unwrap();
    let env_options = EnvOptions { auto_supports: true, ..EnvOptions::default() };
    let mut env = Env::with_options(&scenario, &options("hpr"), &[false, true], env_options).unwrap();
    let mut crossing = None;
    for step in 0..8 {
        if env.is_over() {
            break;
        }
        let to = if step == 0 { Some(NodeId(6)) } else { None };
        for event in env.act(&[(1, to)]).unwrap().events {
            if event.positions[0] == 1 && event.next_positions[0] == 2 {
                crossing = Some(event);
            }
        }
    }
    let crossing = crossing.expect("robot 0 crosses 1-2");
    assert_eq!(crossing.positions[1], 6, "robot 1 waits on the support node");
    assert_eq!(crossing.supports.len(), 1, "{crossing:?}");
    assert_eq!((crossing.supports[0].supporter, crossing.supports[0].receiver), (1, 0));
}

#[test]
fn robots_released_at_home_let_the_run_play_out() {
    // hpr-plus keeps robots at their goal as supporters, so they are asked every step: released
    // to their agents once home, the run goes on by itself to the built-in run's end.
    let scenario = scenarios::builtin_default();
    let reference = run_scenario(&scenario, &options("hpr-plus"), |_| {}).unwrap();
    let n = scenario.robots.len();
    let mut env = Env::new(&scenario, &options("hpr-plus"), &vec![true; n]).unwrap();
    let mut released = vec![false; n];
    while !env.is_over() {
        let asked: Vec<usize> = env.asked().iter().map(|a| a.robot).filter(|r| !released[*r]).collect();
        if asked.is_empty() {
            break;
        }
        env.advise(&asked);
        let moves: Vec<_> =
            env.asked().iter().filter(|a| !released[a.robot]).map(|a| (a.robot, a.advice.unwrap().move_to)).collect();
        let stepped = env.act(&moves).unwrap();
        let last = stepped.events.last().unwrap();
        let home: Vec<usize> =
            (0..n).filter(|&r| !released[r] && last.next_positions[r] as usize == scenario.robots[r].goal).collect();
        for &r in &home {
            released[r] = true;
            // Where the world put it, though its agent heard of no later step.
            assert_eq!(env.observation(r).map(|o| (o.node, o.finished)), Some((last.next_positions[r], true)));
        }
        env.release(&home);
    }
    assert!(env.is_over(), "the released robots' agents played the run to its end");
    assert_eq!(summary_json(&env.summary()), summary_json(&reference.summary));
}
