//! The simulator in one process: determinism, the invariants of docs/model.md sections 2-5 checked from
//! outside (from the events and the traffic, with independent code), support paying off, and
//! completeness of every algorithm on connected graphs.

use proptest::prelude::*;
use protocol::{Radio, ToAgent};
use sim::harness::{run_tapped, RunOutput, Traffic};
use sim::run::{prepare, run_scenario, RunOptions};

/// An algorithm, by its registry name.
type Algo = &'static str;

/// The built-in algorithms, in the registry's order.
fn all() -> Vec<Algo> {
    agent::algorithms::BUILTIN.iter().map(|e| e.name).collect()
}

fn spec(algo: Algo) -> protocol::AlgoSpec {
    agent::algorithms::spec(algo)
}
use scenarios::generate::{generate, GeneratorConfig};
use scenarios::Scenario;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

fn shipped(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").join("scenarios").join(name);
    scenarios::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(scenario: &Scenario, algo: Algo) -> RunOutput {
    let options = RunOptions { algo: spec(algo), ..RunOptions::default() };
    run_scenario(scenario, &options, |_| {}).unwrap_or_else(|e| panic!("{}: {e}", algo))
}

/// The deterministic part of a run: summary without timing, and the events.
fn fingerprint(output: &RunOutput) -> (String, String) {
    let mut summary = serde_json::to_value(&output.summary).unwrap();
    summary.as_object_mut().unwrap().remove("timing");
    let events: Vec<String> = output.events.iter().map(|e| serde_json::to_string(e).unwrap()).collect();
    (serde_json::to_string_pretty(&summary).unwrap(), events.join("\n"))
}

fn generated(nodes: usize, robots: usize, types: usize, seed: u64) -> Scenario {
    let config =
        GeneratorConfig { n_nodes: nodes, n_robots: robots, n_types: types, seed, ..GeneratorConfig::default() };
    generate(&config)
}

#[test]
fn same_scenario_and_seed_give_identical_bytes() {
    let scenario = scenarios::builtin_default();
    for algo in all() {
        let a = fingerprint(&run(&scenario, algo));
        let b = fingerprint(&run(&scenario, algo));
        assert_eq!(a, b, "{} is not deterministic", algo);
    }
}

#[test]
fn eps_with_another_seed_may_differ_but_is_reproducible() {
    let scenario = scenarios::builtin_default();
    let options = RunOptions { algo: spec("eps"), seed: Some(99), ..RunOptions::default() };
    let a = fingerprint(&run_scenario(&scenario, &options, |_| {}).unwrap());
    let b = fingerprint(&run_scenario(&scenario, &options, |_| {}).unwrap());
    assert_eq!(a, b);
}

#[test]
fn support_pays_off_where_it_must() {
    let scenario = shipped("support-pays.toml");
    let hpr = run(&scenario, "hpr");
    let naive = run(&scenario, "naive");
    assert_eq!(hpr.summary.robots_at_goal, hpr.summary.n_robots);
    assert_eq!(naive.summary.robots_at_goal, naive.summary.n_robots);
    assert!(hpr.summary.supports >= 1, "no support happened: {:#?}", hpr.summary);
    assert!(
        hpr.summary.total_cost_micro < naive.summary.total_cost_micro,
        "hpr {} is not cheaper than naive {}",
        hpr.summary.total_cost,
        naive.summary.total_cost
    );
}

#[test]
fn every_algorithm_brings_every_robot_home_on_connected_graphs() {
    for seed in 0..12u64 {
        let mut scenario = generated(20, 7, 1 + (seed as usize % 3), 1000 + seed);
        scenario.params.step_limit = Some(2000);
        for algo in all() {
            let output = run(&scenario, algo);
            let s = &output.summary;
            assert_eq!(
                s.robots_at_goal, s.n_robots,
                "seed {seed}, {}: {} of {} home, end {:?}",
                algo, s.robots_at_goal, s.n_robots, s.end_reason
            );
            assert!(s.violations.is_empty(), "seed {seed}, {}: {:?}", algo, s.violations);
        }
    }
}

#[test]
fn every_algorithm_brings_every_robot_home_on_sparse_graphs_with_short_sight() {
    // Sparse graphs with small sensing and radio ranges are where greedy sub-goals meet dead
    // ends: a frontier node that looked close to the goal and leads nowhere.
    for seed in 0..10u64 {
        let config = GeneratorConfig {
            n_nodes: 30,
            edge_prob: 0.1,
            n_robots: 7,
            n_types: 3,
            seed: 7000 + seed,
            ..GeneratorConfig::default()
        };
        let mut scenario = generate(&config);
        scenario.params.sensing_factor = 0.1;
        scenario.params.comm_factor = 0.3;
        scenario.params.step_limit = Some(3000);
        for algo in all() {
            let s = run(&scenario, algo).summary;
            assert_eq!(s.robots_at_goal, s.n_robots, "seed {seed}, {}: end {:?}", algo, s.end_reason);
            assert!(s.violations.is_empty(), "seed {seed}, {}: {:?}", algo, s.violations);
        }
    }
}

/// Nodes, sensed nodes and edges `(u, v)` of a map, by id.
type MapItems = (BTreeSet<u32>, BTreeSet<u32>, BTreeSet<(u32, u32)>);

/// What a tap collects to check the invariants afterwards.
#[derive(Default)]
struct Recorded {
    /// (step, recipient, sender, step it was sent) of every delivered radio message.
    deliveries: Vec<(u32, usize, usize, u32)>,
    /// Per robot: every node, sensed node and edge it was shown or told.
    shown: BTreeMap<usize, MapItems>,
    /// Per robot: its final map.
    final_maps: BTreeMap<usize, protocol::MapDelta>,
    step: u32,
    /// The longest frame the world sent, and per (step, robot) the map-delta bytes delivered.
    longest_frame: usize,
    delta_bytes: BTreeMap<(u32, usize), usize>,
}

fn run_recorded(scenario: &Scenario, algo: Algo) -> (RunOutput, Recorded) {
    let options = RunOptions { algo: spec(algo), ..RunOptions::default() };
    let prepared = prepare(scenario, &options).unwrap();
    let mut recorded = Recorded::default();
    let (output, agents) = run_tapped(
        prepared.world,
        prepared.planning,
        |_| {},
        |robot, traffic| {
            let Traffic::ToAgent(frame) = traffic else { return };
            recorded.longest_frame = recorded.longest_frame.max(frame.len());
            let message: ToAgent = protocol::decode_frame(frame).expect("the world's messages decode");
            let shown = recorded.shown.entry(robot).or_default();
            let mut absorb = |delta: &protocol::MapDelta| {
                shown.0.extend(delta.nodes.iter().map(|n| n.id.0));
                shown.1.extend(delta.sensed.iter().map(|n| n.0));
                shown.2.extend(delta.edges.iter().map(|e| (e.u.0, e.v.0)));
            };
            match &message {
                ToAgent::Observe { step, view: sensed, .. } => {
                    recorded.step = *step;
                    absorb(sensed);
                }
                ToAgent::Round { step, inbox, .. } => {
                    for message in inbox {
                        recorded.deliveries.push((*step, robot, message.from.0 as usize, message.sent_step));
                        if let Radio::MapDelta(delta) = &message.body {
                            absorb(delta);
                            *recorded.delta_bytes.entry((*step, robot)).or_default() +=
                                protocol::encoded_len(delta).expect("a delta encodes");
                        }
                    }
                }
                _ => {}
            }
        },
    )
    .unwrap();
    for (robot, agent) in agents.iter().enumerate() {
        recorded.final_maps.insert(robot, agent.map_delta());
    }
    (output, recorded)
}

fn distance(scenario: &Scenario, a: u32, b: u32) -> f64 {
    let points = scenario.coordinates.as_ref().unwrap();
    points[a as usize].distance(points[b as usize])
}

fn in_range(scenario: &Scenario, positions: &[u32], a: usize, b: usize) -> bool {
    let types = (scenario.robots[a].robot_type, scenario.robots[b].robot_type);
    let range = scenario.comm_distance(types.0).min(scenario.comm_distance(types.1));
    distance(scenario, positions[a], positions[b]) <= range
}

/// Connected components by breadth-first search, written apart from the world's union-find.
fn components_bfs(scenario: &Scenario, positions: &[u32], members: &[u32]) -> Vec<Vec<u32>> {
    let mut seen = BTreeSet::new();
    let mut groups = Vec::new();
    for &start in members {
        if !seen.insert(start) {
            continue;
        }
        let mut group = vec![start];
        let mut frontier = vec![start];
        while let Some(a) = frontier.pop() {
            for &b in members {
                if !seen.contains(&b) && in_range(scenario, positions, a as usize, b as usize) {
                    seen.insert(b);
                    group.push(b);
                    frontier.push(b);
                }
            }
        }
        group.sort_unstable();
        groups.push(group);
    }
    groups.sort();
    groups
}

fn check_invariants(
    scenario: &Scenario,
    algo: Algo,
    output: &RunOutput,
    recorded: &Recorded,
) -> Result<(), TestCaseError> {
    let summary = &output.summary;
    // Costs add up, in exact fixed point.
    let from_events: i64 = output.events.iter().map(|e| e.step_cost_micro).sum();
    prop_assert_eq!(from_events, summary.total_cost_micro);
    let from_robots: f64 = summary.robots.iter().map(|r| r.cost).sum();
    prop_assert!((from_robots - summary.total_cost).abs() < 1e-6);
    for event in &output.events {
        // Positions of step t are those the world moved robots to at step t - 1.
        let positions = &event.positions;
        // At most one support per robot per step.
        let mut in_support = BTreeSet::new();
        for s in &event.supports {
            prop_assert!(in_support.insert(s.receiver), "robot {} in two supports", s.receiver);
            prop_assert!(in_support.insert(s.supporter), "robot {} in two supports", s.supporter);
        }
        // Groups are the connected components of the range graph among active robots.
        if spec(algo).exchanges() {
            let expected = components_bfs(scenario, positions, &event.active);
            let mut got = event.groups.clone();
            got.sort();
            prop_assert_eq!(got, expected, "step {}", event.step);
        }
    }
    // No message was delivered out of range: of the positions of the step it went on the air,
    // which is the step it was delivered in, minus the delay; it went on the air in the step it
    // was sent in, or later when a budget held it back.
    let (budget, delay) = (scenario.params.radio_budget_bytes, scenario.params.radio_delay_steps);
    for &(step, recipient, sender, sent_step) in &recorded.deliveries {
        prop_assert!(step >= delay, "step {}: a delivery before the delay could pass", step);
        let on_air = step - delay;
        prop_assert!(sent_step <= on_air, "step {}: sent in step {}", step, sent_step);
        prop_assert!(budget > 0 || sent_step == on_air, "step {}: held back without a budget", step);
        let positions = &output.events[on_air as usize].positions;
        prop_assert!(
            in_range(scenario, positions, recipient, sender),
            "step {}: {} heard {} out of range",
            step,
            recipient,
            sender
        );
        prop_assert!((algo != "naive"), "a naive robot received a message");
    }
    let held_back = summary.messages.deferred > 0 || delay > 0;
    prop_assert!(budget > 0 || summary.messages.deferred == 0);
    // A map holds only what its robot was shown or told, and all of it is true.
    let problem = scenario.to_problem();
    let true_edges: BTreeMap<(u32, u32), &tcgre::Edge> =
        problem.graph.edges.iter().map(|e| ((e.u.min(e.v), e.u.max(e.v)), e)).collect();
    for (robot, map) in &recorded.final_maps {
        let shown = &recorded.shown[robot];
        for node in &map.nodes {
            prop_assert!(shown.0.contains(&node.id.0), "robot {} knows node {} it was never shown", robot, node.id.0);
            let truth = scenario.coordinates.as_ref().unwrap()[node.id.0 as usize];
            prop_assert_eq!((node.x, node.y), (truth.x, truth.y));
        }
        for node in &map.sensed {
            prop_assert!(shown.1.contains(&node.0));
        }
        for edge in &map.edges {
            prop_assert!(shown.2.contains(&(edge.u.0, edge.v.0)));
            let truth = true_edges.get(&(edge.u.0, edge.v.0));
            prop_assert!(truth.is_some_and(|t| t.cost == edge.cost && t.c_hat == edge.c_hat));
        }
        // The maps the events record (for the replay) are exactly the agents' own.
        let mut nodes = BTreeSet::new();
        let mut sensed = BTreeSet::new();
        let mut edges = BTreeSet::new();
        for event in &output.events {
            let learned = &event.learned[*robot];
            for &n in &learned.nodes {
                prop_assert!(nodes.insert(n), "robot {} learned node {} twice", robot, n);
            }
            for &n in &learned.sensed {
                prop_assert!(sensed.insert(n), "robot {} learned sensed {} twice", robot, n);
            }
            for &e in &learned.edges {
                prop_assert!(edges.insert(e), "robot {} learned edge {:?} twice", robot, e);
            }
        }
        let agent_nodes: BTreeSet<u32> = map.nodes.iter().map(|n| n.id.0).collect();
        let agent_sensed: BTreeSet<u32> = map.sensed.iter().map(|n| n.0).collect();
        let agent_edges: BTreeSet<(u32, u32)> = map.edges.iter().map(|e| (e.u.0, e.v.0)).collect();
        prop_assert_eq!(&nodes, &agent_nodes, "robot {} nodes", robot);
        prop_assert_eq!(&sensed, &agent_sensed, "robot {} sensed", robot);
        prop_assert_eq!(&edges, &agent_edges, "robot {} edges", robot);
    }
    if scenario.params.loss_probability == 0.0 && summary.rounds_capped == 0 && !held_back {
        groups_end_each_exchange_with_one_map(algo, output)?;
    }
    Ok(())
}

/// The paper's semantics of the exchange: at the end of a step's exchange every member of a
/// group holds the same map (the group's merged map), from the maps the events record.
fn groups_end_each_exchange_with_one_map(algo: Algo, output: &RunOutput) -> Result<(), TestCaseError> {
    if !spec(algo).exchanges() {
        return Ok(());
    }
    let n = output.summary.n_robots as usize;
    let mut maps: Vec<MapItems> = vec![Default::default(); n];
    for event in &output.events {
        for (robot, learned) in event.learned.iter().enumerate() {
            maps[robot].0.extend(&learned.nodes);
            maps[robot].1.extend(&learned.sensed);
            maps[robot].2.extend(&learned.edges);
        }
        for group in &event.groups {
            let first = &maps[group[0] as usize];
            for &member in &group[1..] {
                prop_assert!(
                    &maps[member as usize] == first,
                    "step {}: robots {} and {} of group {:?} hold different maps",
                    event.step,
                    group[0],
                    member,
                    group
                );
            }
        }
    }
    Ok(())
}

#[test]
fn sixty_four_robots_on_four_hundred_nodes_get_home_sharing_maps_at_the_cost_of_what_is_new() {
    // The scale ladder's second rung (`hpr bench scale`), asserting results, not time.
    let config = GeneratorConfig {
        n_nodes: 400,
        edge_prob: 0.02,
        n_robots: 64,
        n_types: 3,
        seed: 3,
        ..GeneratorConfig::default()
    };
    let scenario = generate(&config);
    let (output, recorded) = run_recorded(&scenario, "hpr");
    let summary = &output.summary;
    assert_eq!(summary.robots_at_goal, 64, "end {:?}", summary.end_reason);
    assert!(summary.violations.is_empty(), "{:?}", summary.violations);
    assert_eq!((summary.rounds_capped, summary.bad_messages), (0, 0));
    check_invariants(&scenario, "hpr", &output, &recorded).unwrap();
    // Radio bytes follow what is new: 10.6 bytes per robot per map item here; the pairwise
    // exchange this replaced sent 1248.
    let items = (scenario.n_nodes + scenario.edges.len()) as f64;
    let per_robot_per_item = summary.messages.bytes as f64 / (64.0 * items);
    assert!(per_robot_per_item < 50.0, "{per_robot_per_item} bytes per robot per map item");
}

#[test]
fn maps_bigger_than_a_round_travel_in_pieces_and_arrive_whole() {
    // Three robots in range of each other on a dense graph, each sensing a third of it: each
    // lacks megabytes of the others' maps, more than a round may carry.
    let config = GeneratorConfig {
        n_nodes: 1100,
        edge_prob: 0.5,
        risky_fraction: 0.0,
        n_robots: 3,
        n_types: 1,
        seed: 11,
        ..GeneratorConfig::default()
    };
    let mut scenario = generate(&config);
    scenario.params.sensing_factor = 0.3;
    scenario.params.comm_factor = 3.0;
    scenario.params.step_limit = Some(2);
    let (output, recorded) = run_recorded(&scenario, "hpr");
    check_invariants(&scenario, "hpr", &output, &recorded).unwrap();
    let most = recorded.delta_bytes.values().copied().max().unwrap_or(0);
    assert!(most > protocol::codec::ROUND_BUDGET, "a robot received only {most} bytes of stars in a step");
    // No frame is much longer than a round's budget: big deltas went in pieces over rounds.
    let limit = protocol::codec::ROUND_BUDGET + 2 * protocol::codec::MAX_PIECE_BYTES;
    assert!(recorded.longest_frame <= limit, "a frame of {} bytes", recorded.longest_frame);
    assert_eq!(output.summary.rounds_capped, 0);
    assert_eq!(output.summary.bad_messages, 0);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

    #[test]
    fn invariants_hold_on_generated_scenarios(
        seed in 0u64..10_000,
        nodes in 8usize..16,
        robots in 2usize..6,
        types in 1usize..4,
        comm in prop_oneof![Just(0.3), Just(0.5), Just(0.9)],
        loss in prop_oneof![Just(0.0), Just(0.0), Just(0.2)],
        algo_idx in 0usize..5,
    ) {
        let mut scenario = generated(nodes, robots.min(nodes), types, seed);
        scenario.params.comm_factor = comm;
        scenario.params.loss_probability = loss;
        let algo = all()[algo_idx];
        let (output, recorded) = run_recorded(&scenario, algo);
        check_invariants(&scenario, algo, &output, &recorded)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 10, .. ProptestConfig::default() })]

    /// The radio options beyond the paper: the same invariants, and the world's record of every
    /// map still equals the agent's own (late stars merged on both sides, late control
    /// messages ignored).
    #[test]
    fn invariants_hold_with_a_budget_a_delay_and_distance_loss(
        seed in 0u64..10_000,
        nodes in 8usize..16,
        robots in 2usize..6,
        budget in prop_oneof![Just(0u64), Just(60u64), Just(400u64), Just(3000u64)],
        delay in prop_oneof![Just(0u32), Just(1u32), Just(3u32)],
        distance in any::<bool>(),
        loss in prop_oneof![Just(0.0), Just(0.5)],
        algo in prop_oneof![Just("hpr"), Just("hpr"), Just("no-c3"), Just("eps"), Just("naive")],
    ) {
        let mut scenario = generated(nodes, robots.min(nodes), 2, seed);
        scenario.params.comm_factor = 0.6;
        scenario.params.radio_budget_bytes = budget;
        scenario.params.radio_delay_steps = delay;
        scenario.params.loss_probability = loss;
        scenario.params.loss_model = if distance { scenarios::LossModel::Distance } else { scenarios::LossModel::Uniform };
        let (output, recorded) = run_recorded(&scenario, algo);
        check_invariants(&scenario, algo, &output, &recorded)?;
        prop_assert_eq!(output.summary.bad_messages, 0);
        // Late messages are stale, never bad. (A lossy radio can make an honest message one
        // its receiver rejects: a push after the Confirm that would have linked them was lost.)
        if loss == 0.0 {
            prop_assert!(output.summary.robots.iter().all(|r| r.bad_messages == 0), "late messages are not bad");
        }
        prop_assert!(output.summary.violations.is_empty(), "{:?}", output.summary.violations);
    }
}

/// A scenario with every radio option on.
fn with_radio_options(mut scenario: Scenario, budget: u64, delay: u32) -> Scenario {
    scenario.params.radio_budget_bytes = budget;
    scenario.params.radio_delay_steps = delay;
    scenario.params.loss_model = scenarios::LossModel::Distance;
    scenario.params.loss_probability = 0.4;
    scenario
}

#[test]
fn radio_options_are_deterministic_and_held_back_messages_are_counted() {
    let scenario = with_radio_options(scenarios::builtin_default(), 16, 1);
    for algo in ["hpr", "eps", "naive"] {
        let a = run(&scenario, algo);
        assert_eq!(fingerprint(&a), fingerprint(&run(&scenario, algo)), "{} is not deterministic", algo);
        if algo != "naive" {
            assert!(a.summary.messages.deferred > 0 && a.summary.messages.deferred_bytes > 0);
            assert!(a.summary.robots.iter().map(|r| r.stale_messages).sum::<u32>() > 0, "a delay makes stale messages");
        }
    }
    // The counts reach the JSON only when the options are used.
    let text = serde_json::to_string(&run(&scenarios::builtin_default(), "hpr").summary).unwrap();
    assert!(!text.contains("deferred") && !text.contains("stale_messages"));
    let text = serde_json::to_string(&run(&scenario, "hpr").summary).unwrap();
    assert!(text.contains("\"deferred\"") && text.contains("\"stale_messages\""));
}

#[test]
fn a_budget_alone_delays_map_sharing_but_stars_still_arrive_late() {
    // Without a delay the handshake still forms links; a small budget makes stars wait for the
    // next step, where they are merged as late messages.
    let scenario = with_radio_options(scenarios::builtin_default(), 120, 0);
    let (output, recorded) = run_recorded(&scenario, "hpr");
    let late_stars = recorded.deliveries.iter().filter(|d| d.3 < d.0).count();
    assert!(late_stars > 0, "nothing arrived late");
    assert!(output.summary.messages.deferred > 0);
    check_invariants(&scenario, "hpr", &output, &recorded).unwrap();
}

#[test]
fn radio_options_still_bring_everyone_home() {
    for seed in 0..3u64 {
        for (budget, delay) in [(80, 0), (0, 2), (200, 1)] {
            let mut scenario = with_radio_options(generated(16, 6, 2, 700 + seed), budget, delay);
            scenario.params.step_limit = Some(2000);
            let output = run(&scenario, "hpr");
            let what = format!("seed {seed}, budget {budget}, delay {delay}");
            assert_eq!(output.summary.robots_at_goal, output.summary.n_robots, "{what}");
        }
    }
}

/// A preset's graph `params.seed` as `hpr experiment` makes it: Erdős-Rényi with `n_nodes` and
/// `edge_prob`, 20% risky edges, 7 robots of 2 types.
fn preset_graph(n_nodes: usize, edge_prob: f64, params: scenarios::RunParams) -> Scenario {
    let seed = params.seed;
    let config = GeneratorConfig {
        n_nodes,
        edge_prob,
        risky_fraction: 0.2,
        n_robots: 7,
        n_types: 2,
        seed,
        params,
        ..Default::default()
    };
    generate(&config)
}

/// `experiments/gap/dense50.toml`'s graph 15 at sensing 0.15 and communication 0.3. There the
/// finished robot 4, staying at its goal 18, led robot 5 from 20 to 25 to cross 25-45 with its
/// support; at 25 robot 5 was out of range, decided alone to go back to 20, and there the same
/// plan was made again: 246 steps between 20 and 25, until the step limit, for hpr-stay and
/// hpr-plus alike. A group back where its plan started on the same map now decides alone once.
#[test]
fn finished_robots_that_stay_do_not_lead_a_teammate_around_in_a_cycle() {
    let params = scenarios::RunParams { seed: 15, sensing_factor: 0.15, comm_factor: 0.3, ..Default::default() };
    let scenario = preset_graph(50, 0.5, params);
    assert_eq!((scenario.robots[5].start, scenario.robots[5].goal), (25, 45));
    for algo in ["hpr-stay", "hpr-plus"] {
        let output = run(&scenario, algo);
        let summary = &output.summary;
        assert_eq!(summary.robots_at_goal, summary.n_robots, "{algo}: {} steps", summary.steps);
        assert!(summary.steps < 20, "{algo}: {} steps", summary.steps);
    }
}

/// The radio preset's graph 15 (`experiments/radio.toml`) at 500 bytes per robot and step. There
/// hpr-plus's robot 0, at 8, led a joint step in which robot 4, at its goal 22, supported its
/// crossing of the risky edge 8-28; robot 4 never got that joint step (it waited in robot 0's
/// backlog), and robot 0 paid the crossing alone. With two-phase crossings a robot whose radio
/// holds messages back counts on a support only once its supporter said so (`Supporting`) in that
/// step; without a budget nobody says it.
#[test]
fn a_crossing_planned_as_supported_is_not_paid_alone_for_a_joint_step_that_did_not_arrive() {
    let generated = |budget| {
        let params = scenarios::RunParams { seed: 15, radio_budget_bytes: budget, ..scenarios::RunParams::default() };
        preset_graph(30, 0.15, params)
    };
    let risky = |scenario: &Scenario, a: u32, b: u32| {
        let (a, b) = (a.min(b) as usize, a.max(b) as usize);
        scenario.edges.iter().any(|e| (e.u.min(e.v), e.u.max(e.v)) == (a, b) && !e.support.is_empty())
    };
    for budget in [500, 0] {
        let scenario = generated(budget);
        assert_eq!((scenario.robots[0].start, scenario.robots[0].goal), (22, 28));
        assert!(risky(&scenario, 8, 28));
        let options = RunOptions { algo: spec("hpr-plus"), ..RunOptions::default() };
        let prepared = prepare(&scenario, &options).unwrap();
        // Per (step, receiver): where the joint step moved a receiver some member supports.
        let mut planned = BTreeMap::new();
        let mut confirmations = 0;
        let (output, _) = run_tapped(
            prepared.world,
            prepared.planning,
            |_| {},
            |_, traffic| {
                let Traffic::ToWorld(protocol::ToWorld::Outbox { step, radio, .. }) = traffic else { return };
                for message in radio {
                    match &message.body {
                        Radio::JointStep { steps, .. } => {
                            for receiver in steps.iter().filter_map(|s| s.supports) {
                                let to = steps.iter().find(|s| s.robot == receiver).and_then(|s| s.move_to);
                                if let Some(to) = to {
                                    planned.insert((*step, receiver.0 as usize), to.0);
                                }
                            }
                        }
                        Radio::Supporting { .. } => confirmations += 1,
                        _ => {}
                    }
                }
            },
        )
        .unwrap();
        let mut paid_alone = Vec::new();
        for event in &output.events {
            for (&(step, receiver), &to) in planned.range((event.step, 0)..(event.step + 1, 0)) {
                let (from, reached) = (event.positions[receiver], event.next_positions[receiver]);
                let supported = event.supports.iter().any(|s| s.receiver as usize == receiver);
                if reached == to && from != to && risky(&scenario, from, to) && !supported {
                    paid_alone.push((step, receiver, from, to));
                }
            }
        }
        assert!(paid_alone.is_empty(), "budget {budget}: (step, robot, from, to) paid alone: {paid_alone:?}");
        if budget == 0 {
            assert_eq!(confirmations, 0, "nothing beyond the paper's exchange without a budget");
        }
    }
}

#[test]
fn lossy_radio_still_brings_everyone_home() {
    for seed in 0..4u64 {
        let mut scenario = generated(16, 6, 2, 500 + seed);
        scenario.params.loss_probability = 0.3;
        scenario.params.step_limit = Some(2000);
        let output = run(&scenario, "hpr");
        assert_eq!(output.summary.robots_at_goal, output.summary.n_robots, "seed {seed}");
        assert!(output.summary.messages.dropped > 0);
    }
}

/// A built-in agent that cannot be built (a solver it does not have, through the library) refuses
/// its `Setup` with a `Fault`, which reaches the world although `Setup` shares its turn with step
/// 0's messages: every robot fails with the reason, and no step is played.
#[test]
fn a_refused_setup_fails_its_robot_in_one_process() {
    let scenario = scenarios::builtin_default();
    let options = sim::RunOptions { solver: "no-such-solver".into(), ..sim::RunOptions::default() };
    let output = sim::run_scenario(&scenario, &options, |_| {}).unwrap();
    let summary = output.summary;
    assert_eq!(summary.steps, 0);
    assert!(summary.robots.iter().all(|r| r.failed), "{:?}", summary.robots);
    assert_eq!(summary.violations.len(), scenario.robots.len());
    assert!(summary.violations.iter().all(|v| v.what.contains("unknown solver")), "{:?}", summary.violations);
}
