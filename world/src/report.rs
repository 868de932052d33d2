//! What a run reports (docs/model.md section 9): the summary and one event per step. Everything here
//! is deterministic for a scenario, algorithm and seed, except [`Timing`], which the driver
//! fills in and which is written apart from the rest.

use serde::{Deserialize, Serialize};

/// Radio counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct MessageCounts {
    /// Radio messages sent by robots.
    pub sent: u64,
    /// Deliveries (one message to one robot).
    pub delivered: u64,
    /// Deliveries lost to the loss probability, plus addressed messages out of range.
    pub dropped: u64,
    /// Encoded bytes of the messages sent.
    pub bytes: u64,
    /// Encoded bytes delivered.
    pub delivered_bytes: u64,
    /// Communication rounds run.
    pub rounds: u64,
    /// Transmissions that did not fit their sender's byte budget of the step and waited for a
    /// later one (each counted once, in the step it was first held back; `sent` and `bytes`
    /// count it when it goes on the air). Left out of the JSON when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub deferred: u64,
    /// Wire bytes of the deferred transmissions.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub deferred_bytes: u64,
}

fn is_zero<T: Default + PartialEq>(value: &T) -> bool {
    *value == T::default()
}

impl MessageCounts {
    pub fn add(&mut self, other: &MessageCounts) {
        self.sent += other.sent;
        self.delivered += other.delivered;
        self.dropped += other.dropped;
        self.bytes += other.bytes;
        self.delivered_bytes += other.delivered_bytes;
        self.rounds += other.rounds;
        self.deferred += other.deferred;
        self.deferred_bytes += other.deferred_bytes;
    }
}

/// One accepted support.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SupportEvent {
    pub step: u32,
    pub receiver: u32,
    pub supporter: u32,
    /// The edge's endpoints.
    pub edge: (u32, u32),
    pub support_node: u32,
}

/// Something an agent did that the rules did not allow; the world stayed in charge.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Violation {
    pub step: u32,
    pub robot: u32,
    pub what: String,
}

/// Per-robot outcome.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotReport {
    pub id: u32,
    #[serde(rename = "type")]
    pub robot_type: u32,
    pub start: u32,
    pub goal: u32,
    pub reached: bool,
    /// The robot's process died or stopped answering; it stayed where it was.
    pub failed: bool,
    pub cost: f64,
    /// Node at every step, from the start.
    pub path: Vec<u32>,
    pub supports_given: u32,
    pub supports_received: u32,
    /// Step at which it reached its goal.
    pub arrival_step: Option<u32>,
    pub replans_individual: u32,
    pub replans_group: u32,
    pub fallbacks: u32,
    /// Messages it rejected (malformed, impossible, or not from whom the handshakes allow).
    /// Mostly a peer's fault, but a lossy radio can make an honest message one of these: a map
    /// push after the Confirm that would have linked the two was lost.
    pub bad_messages: u32,
    /// Control messages of an earlier step it heard and ignored (the radio's budget or delay
    /// held them back). Left out of the JSON when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stale_messages: u32,
    /// Nodes and edges of its partial map at the end.
    pub map_nodes: u32,
    pub map_sensed: u32,
    pub map_edges: u32,
}

/// Why the run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    AllHome,
    StepLimit,
    /// No robot moved for several steps: nothing can change any more.
    Stalled,
    /// Every robot failed: none reached its goal.
    AllFailed,
    /// The run was interrupted (signal) before it finished.
    Interrupted,
    /// The run ended without writing its summary (the world process died or failed, or the
    /// run's processes were killed): the summary was rebuilt from the events written so far
    /// ([`Summary::from_events`]), by the launcher or by `hpr recover`.
    WorldLost,
    /// Every robot reached its goal or failed, some of each: nobody was left to move.
    SomeFailed,
}

impl EndReason {
    /// The name as it appears in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::AllHome => "all_home",
            EndReason::StepLimit => "step_limit",
            EndReason::Stalled => "stalled",
            EndReason::AllFailed => "all_failed",
            EndReason::Interrupted => "interrupted",
            EndReason::WorldLost => "world_lost",
            EndReason::SomeFailed => "some_failed",
        }
    }
}

/// Wall-clock figures: the only part of a summary that may differ between two runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub planning_ms: f64,
    pub wall_ms: f64,
    /// Process start-up (multi-process runs only).
    pub startup_ms: f64,
}

/// The run's summary (summary.json).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub scenario_hash: String,
    pub algo: String,
    pub solver: String,
    pub seed: u64,
    pub total_cost: f64,
    /// The same total in fixed-point micro-units, exact.
    pub total_cost_micro: i64,
    pub robots_at_goal: u32,
    pub n_robots: u32,
    pub success_rate: f64,
    pub steps: u32,
    pub step_limit: u32,
    pub end_reason: EndReason,
    pub supports: u32,
    pub robots: Vec<RobotReport>,
    pub messages: MessageCounts,
    pub violations: Vec<Violation>,
    /// Communication phases that hit the round cap before going quiet.
    pub rounds_capped: u32,
    /// Messages from agents that could not be decoded, and transmissions beyond what they can
    /// mean in this run (`protocol::limits`): dropped.
    pub bad_messages: u32,
    /// Whether the events record what every robot's map gained (`learned`).
    #[serde(default = "recorded")]
    pub maps_recorded: bool,
    /// In an oracle run, what its central plan is worth as a reference. Left out of the JSON
    /// otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleReport>,
    pub timing: Timing,
}

/// The oracle's central plan as a reference (`crate::oracle`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OracleReport {
    /// The solver whose plan the robots replayed: `jsg` or `exact` (optimal), `ces` or `rhoca`.
    pub solver: String,
    /// Whether no plan of the scenario costs less than the oracle's plan.
    pub optimal: bool,
    /// No plan of the scenario costs less: the plan's cost when it is optimal, else the larger
    /// of the relaxation bound and what the exact search proved before its budget ran out.
    pub lower_bound: f64,
    pub lower_bound_micro: i64,
    /// The plan's supports whose two robots the communication range would not have joined at
    /// that step (no chain of robots from one to the other, each within `min(D_n, D_m)` of the
    /// next; every robot relays, as robots at their goals do in `hpr-stay`), and what they
    /// saved. The plan with those crossings paid alone is one a team bound by the range could
    /// walk, knowing the graph: it costs the oracle's cost plus these savings. `None` on a
    /// scenario without coordinates (no range).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub beyond_range: Option<BeyondRange>,
}

/// The oracle plan's supports beyond the communication range ([`OracleReport::beyond_range`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BeyondRange {
    pub supports: u32,
    pub savings: f64,
    pub savings_micro: i64,
}

#[cfg(test)]
mod tests {
    use super::EndReason;

    #[test]
    fn end_reason_names_are_their_json_names() {
        for reason in [
            EndReason::AllHome,
            EndReason::StepLimit,
            EndReason::Stalled,
            EndReason::AllFailed,
            EndReason::Interrupted,
            EndReason::WorldLost,
            EndReason::SomeFailed,
        ] {
            assert_eq!(serde_json::to_value(reason).unwrap(), serde_json::Value::from(reason.name()));
        }
    }
}

fn recorded() -> bool {
    true
}

/// One line of events.jsonl.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepEvent {
    pub step: u32,
    /// Node of every robot before the step.
    pub positions: Vec<u32>,
    /// Node of every robot after the step.
    pub next_positions: Vec<u32>,
    /// Per robot: the node it asked to move to (`null`: stay) and whom it supports.
    pub actions: Vec<ActionEvent>,
    /// Cost charged to every robot in this step (scenario units).
    pub costs: Vec<f64>,
    pub step_cost: f64,
    /// The same step cost in fixed-point micro-units, exact.
    pub step_cost_micro: i64,
    pub cost_so_far: f64,
    pub supports: Vec<SupportEvent>,
    /// Communication groups (connected components of the range graph), by robot id.
    pub groups: Vec<Vec<u32>>,
    /// Links (pairs in range) this step.
    pub links: Vec<(u32, u32)>,
    pub messages: MessageCounts,
    /// Robots taking part this step (not home, not failed).
    pub active: Vec<u32>,
    /// Per robot: what its partial map gained this step (its observation and the map items
    /// delivered to it), as the world saw it reach the robot. Summed over the steps this is
    /// the robot's partial map.
    #[serde(default)]
    pub learned: Vec<Learned>,
}

/// Map items one robot gained in one step, by id.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Learned {
    /// Nodes it now knows (with their coordinates).
    pub nodes: Vec<u32>,
    /// Nodes it has now seen sensed (its own or a peer's sensing).
    pub sensed: Vec<u32>,
    /// Edges `(u, v)`, `u < v`.
    pub edges: Vec<(u32, u32)>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionEvent {
    pub move_to: Option<u32>,
    pub supports: Option<u32>,
}

impl Summary {
    /// What can still be said of a run whose world process was lost (killed, crashed), rebuilt
    /// from the events it wrote, one per completed step: positions, paths, costs, supports,
    /// arrivals, radio counts and, where the events record the maps' gains, the maps' sizes up
    /// to the last completed step, with `end_reason` `world_lost` and `why` as a violation.
    /// What only the world knew (the agents' replanning counts, failures, bad messages) is
    /// zero.
    pub fn from_events(
        scenario: &scenarios::Scenario,
        algo: &str,
        solver: &str,
        seed: u64,
        events: &[StepEvent],
        why: String,
    ) -> Summary {
        let n = scenario.robots.len();
        let mut robots: Vec<RobotReport> = scenario
            .robots
            .iter()
            .enumerate()
            .map(|(idx, spec)| RobotReport {
                id: idx as u32,
                robot_type: spec.robot_type as u32,
                start: spec.start as u32,
                goal: spec.goal as u32,
                path: vec![spec.start as u32],
                ..RobotReport::default()
            })
            .collect();
        let mut messages = MessageCounts::default();
        let mut total_micro = 0i64;
        // Each robot's cost summed in fixed point, as the world sums it, so that the rebuilt
        // costs are the world's to the last bit (each step's cost is exact in micro-units).
        let mut robot_micro = vec![0i64; n];
        let mut steps = 0;
        for event in events {
            steps = steps.max(event.step + 1);
            total_micro += event.step_cost_micro;
            messages.add(&event.messages);
            for (idx, robot) in robots.iter_mut().enumerate() {
                if let Some(&node) = event.next_positions.get(idx) {
                    robot.path.push(node);
                    if node == robot.goal && robot.arrival_step.is_none() {
                        robot.arrival_step = Some(event.step + 1);
                    } else if node != robot.goal {
                        robot.arrival_step = None;
                    }
                }
                robot_micro[idx] += tcgre::cost_from_f64(event.costs.get(idx).copied().unwrap_or(0.0));
            }
            for support in &event.supports {
                if let Some(r) = robots.get_mut(support.supporter as usize) {
                    r.supports_given += 1;
                }
                if let Some(r) = robots.get_mut(support.receiver as usize) {
                    r.supports_received += 1;
                }
            }
        }
        for (robot, &micro) in robots.iter_mut().zip(&robot_micro) {
            robot.reached = robot.arrival_step.is_some();
            robot.cost = tcgre::cost_to_f64(micro);
        }
        // Events that record the maps' gains sum to each robot's map.
        let maps_recorded = !events.is_empty() && events.iter().all(|e| e.learned.len() == n);
        if maps_recorded {
            for event in events {
                for (robot, learned) in robots.iter_mut().zip(&event.learned) {
                    robot.map_nodes += learned.nodes.len() as u32;
                    robot.map_sensed += learned.sensed.len() as u32;
                    robot.map_edges += learned.edges.len() as u32;
                }
            }
        }
        let at_goal = robots.iter().filter(|r| r.reached).count() as u32;
        Summary {
            scenario: scenario.name.clone(),
            scenario_hash: scenario.fingerprint(),
            algo: algo.to_string(),
            solver: solver.to_string(),
            seed,
            total_cost: tcgre::cost_to_f64(total_micro),
            total_cost_micro: total_micro,
            robots_at_goal: at_goal,
            n_robots: n as u32,
            success_rate: at_goal as f64 / n.max(1) as f64,
            steps,
            step_limit: scenario.step_limit(),
            end_reason: EndReason::WorldLost,
            supports: robots.iter().map(|r| r.supports_given).sum(),
            robots,
            messages,
            violations: vec![Violation { step: steps, robot: u32::MAX, what: why }],
            rounds_capped: 0,
            bad_messages: 0,
            maps_recorded,
            oracle: None,
            timing: Timing::default(),
        }
    }
}
