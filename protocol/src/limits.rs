//! What a robot's message can mean, given the run: the bounds the world holds every agent's
//! answer to, so that no agent can make the run hold more than its messages could mean.
//!
//! A message is bounded by the scenario it is about: a `Sensed` or a `Want` lists at most the
//! map's nodes (a set needs no duplicates), each id a node of the map; a `MapDelta` carries at
//! most the map's nodes, sensed nodes and edges, each edge at most one cost per type, one
//! supported cost per pair of types and the map's nodes as supports; a `Roster` or a joint step
//! at most the team; addressees at most the team. An `Outbox` holds at most
//! [`Bounds::max_radio_messages`] transmissions, and a whole message (a bincode frame, an
//! external agent's JSON line) at most [`Bounds::message_bytes`] bytes, a generous estimate of
//! the largest meaningful answer with a floor of [`MESSAGE_FLOOR_BYTES`]. Nothing here is a
//! message: changing a bound changes no byte on the wire, only what the world refuses.

use crate::{Radio, RadioMessage};

/// The least [`Bounds::message_bytes`] of any run: far above every answer of a small run (a
/// built-in agent sends at most [`crate::codec::ROUND_BUDGET`] radio bytes a round), and small
/// next to the codec's own limit, [`crate::codec::MAX_MESSAGE_BYTES`].
pub const MESSAGE_FLOOR_BYTES: usize = 4 << 20;

/// The least [`Bounds::max_radio_messages`] of any run.
pub const RADIO_MESSAGES_FLOOR: usize = 1024;

/// Upper bounds, in bytes, of one item of a message in JSON, which are also above its bincode
/// width: a node with its coordinates (`{"id":4294967295,"x":-1.2345678901234567e-308,...}`), an
/// id in a list, a number of a cost list, an edge without its lists, a roster entry or a joint
/// step's member, and a transmission's envelope.
const NODE_BYTES: usize = 80;
const ID_BYTES: usize = 11;
const COST_BYTES: usize = 21;
const EDGE_BYTES: usize = 64;
const MEMBER_BYTES: usize = 160;
const ENVELOPE_BYTES: usize = 64;

/// The sizes of a run that bound what its messages can mean.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Bounds {
    pub n_nodes: usize,
    pub n_edges: usize,
    pub n_robots: usize,
    pub n_types: usize,
    /// Support nodes over all edges (an edge's support set counted once per edge).
    pub support_entries: usize,
}

impl Bounds {
    /// The most transmissions one `Outbox` can mean: a few per robot of the team and two per
    /// node and edge of the map (each piece of a list or a delta carries at least one of them),
    /// at least [`RADIO_MESSAGES_FLOOR`].
    pub fn max_radio_messages(&self) -> usize {
        let items = self.n_nodes.saturating_add(self.n_edges).saturating_mul(2);
        self.n_robots.saturating_mul(4).saturating_add(items).saturating_add(16).max(RADIO_MESSAGES_FLOOR)
    }

    /// The most bytes one answer of a robot can mean, in JSON or in bincode: four copies of the
    /// whole map (sensed lists, wants, stars up and down the tree) and of the team's lists, an
    /// envelope per transmission, and [`MESSAGE_FLOOR_BYTES`]; at most the codec's limit.
    pub fn message_bytes(&self) -> usize {
        let per_edge = EDGE_BYTES + COST_BYTES * (self.n_types + self.n_types.saturating_mul(self.n_types));
        let map = self
            .n_nodes
            .saturating_mul(NODE_BYTES + ID_BYTES)
            .saturating_add(self.n_edges.saturating_mul(per_edge))
            .saturating_add(self.support_entries.saturating_mul(ID_BYTES));
        let team = self.n_robots.saturating_mul(MEMBER_BYTES);
        let envelopes = self.max_radio_messages().saturating_mul(ENVELOPE_BYTES);
        map.saturating_add(team)
            .saturating_mul(4)
            .saturating_add(envelopes)
            .saturating_add(MESSAGE_FLOOR_BYTES)
            .min(crate::codec::MAX_MESSAGE_BYTES)
    }

    /// Whether one transmission is within what it can mean; if not, what it holds beyond that,
    /// in words (for the sender's violation).
    pub fn check(&self, message: &RadioMessage) -> Result<(), String> {
        if message.to.len() > self.n_robots {
            return Err(format!(
                "{} addressed to {} robots, more than the team's {}",
                kind(&message.body),
                message.to.len(),
                self.n_robots
            ));
        }
        match &message.body {
            Radio::Hello { .. } | Radio::Reply | Radio::Confirm | Radio::Tree { .. } | Radio::Supporting { .. } => {
                Ok(())
            }
            Radio::Sensed { ids, .. } | Radio::Want(ids) => self.node_list(kind(&message.body), "ids", ids),
            Radio::MapDelta(delta) => {
                self.node_list("MapDelta", "sensed nodes", &delta.sensed)?;
                self.count("MapDelta", "nodes", delta.nodes.len(), self.n_nodes, "nodes")?;
                if let Some(node) = delta.nodes.iter().find(|n| n.id.0 as usize >= self.n_nodes) {
                    return Err(self.not_a_node("MapDelta", "node", node.id.0));
                }
                self.count("MapDelta", "edges", delta.edges.len(), self.n_edges, "edges")?;
                for edge in &delta.edges {
                    if let Some(id) = [edge.u.0, edge.v.0].into_iter().find(|&id| id as usize >= self.n_nodes) {
                        return Err(self.not_a_node("MapDelta", "edge end", id));
                    }
                    if edge.cost.len() > self.n_types || edge.c_hat.len() > self.n_types.saturating_mul(self.n_types) {
                        return Err(format!(
                            "a MapDelta edge ({}, {}) with {} costs and {} supported costs, more than the run's {} types \
                             can mean",
                            edge.u,
                            edge.v,
                            edge.cost.len(),
                            edge.c_hat.len(),
                            self.n_types
                        ));
                    }
                    self.node_list("MapDelta edge", "support nodes", edge.support)?;
                }
                Ok(())
            }
            Radio::Roster(entries) => self.count("Roster", "entries", entries.len(), self.n_robots, "robots"),
            Radio::JointStep { members, steps, .. } => {
                self.count("JointStep", "members", members.len(), self.n_robots, "robots")?;
                self.count("JointStep", "steps", steps.len(), self.n_robots, "robots")
            }
        }
    }

    /// A list of node ids: at most the map's nodes, each one of them.
    fn node_list(&self, what: &str, items: &str, ids: &[crate::NodeId]) -> Result<(), String> {
        self.count(what, items, ids.len(), self.n_nodes, "nodes")?;
        match ids.iter().find(|id| id.0 as usize >= self.n_nodes) {
            Some(id) => Err(self.not_a_node(what, "id", id.0)),
            None => Ok(()),
        }
    }

    /// `found` items of a list against `most`, named as "nodes" (the map's) or "robots" (the
    /// team's).
    fn count(&self, what: &str, items: &str, found: usize, most: usize, of: &str) -> Result<(), String> {
        if found > most {
            let whose = if of == "robots" { "team's" } else { "map's" };
            return Err(format!("a {what} of {found} {items}, more than the {whose} {most} {of}"));
        }
        Ok(())
    }

    fn not_a_node(&self, what: &str, item: &str, id: u32) -> String {
        format!("a {what} naming {item} {id}, which is not a node (the map has {} nodes)", self.n_nodes)
    }
}

/// The variant's name, for texts.
fn kind(body: &Radio) -> &'static str {
    match body {
        Radio::Hello { .. } => "Hello",
        Radio::Reply => "Reply",
        Radio::Confirm => "Confirm",
        Radio::MapDelta(_) => "MapDelta",
        Radio::Roster(_) => "Roster",
        Radio::JointStep { .. } => "JointStep",
        Radio::Tree { .. } => "Tree",
        Radio::Sensed { .. } => "Sensed",
        Radio::Want(_) => "Want",
        Radio::Supporting { .. } => "Supporting",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EdgeInfo, MapDelta, NodeId, RobotId};

    fn bounds() -> Bounds {
        Bounds { n_nodes: 10, n_edges: 12, n_robots: 3, n_types: 2, support_entries: 4 }
    }

    fn message(body: Radio) -> RadioMessage {
        RadioMessage { to: Vec::new(), body }
    }

    #[test]
    fn a_sensed_list_longer_than_the_map_or_naming_no_node_is_refused() {
        let b = bounds();
        let ids = |n: u32| (0..n).map(NodeId).collect::<Vec<_>>();
        assert!(b.check(&message(Radio::Sensed { relative: false, ids: ids(10) })).is_ok());
        let err = b.check(&message(Radio::Sensed { relative: false, ids: ids(11) })).unwrap_err();
        assert_eq!(err, "a Sensed of 11 ids, more than the map's 10 nodes");
        let err = b.check(&message(Radio::Want(vec![NodeId(3), NodeId(10)]))).unwrap_err();
        assert_eq!(err, "a Want naming id 10, which is not a node (the map has 10 nodes)");
        // Duplicates within the bound are not this check's business (a set needs none, but
        // the count bound already holds).
        assert!(b.check(&message(Radio::Sensed { relative: true, ids: vec![NodeId(1); 10] })).is_ok());
    }

    #[test]
    fn deltas_rosters_joint_steps_and_addressees_are_bounded_by_the_map_and_the_team() {
        let b = bounds();
        let edge = |u: u32, v: u32| EdgeInfo {
            u: NodeId(u),
            v: NodeId(v),
            cost: vec![1, 2],
            support: vec![NodeId(0)],
            c_hat: vec![1; 4],
        };
        let delta =
            |edges: Vec<EdgeInfo>| message(Radio::MapDelta(MapDelta { edges: edges.into(), ..MapDelta::default() }));
        assert!(b.check(&delta(vec![edge(0, 9); 12])).is_ok());
        assert!(b.check(&delta(vec![edge(0, 9); 13])).unwrap_err().contains("13 edges, more than the map's 12"));
        assert!(b.check(&delta(vec![edge(0, 10)])).unwrap_err().contains("edge end 10"));
        let mut long = edge(0, 1);
        long.c_hat = vec![0; 5];
        assert!(b.check(&delta(vec![long])).unwrap_err().contains("5 supported costs"));
        let mut supports = edge(0, 1);
        supports.support = vec![NodeId(0); 11];
        assert!(b.check(&delta(vec![supports])).unwrap_err().contains("11 support nodes"));
        let member = crate::MemberStep { robot: RobotId(0), move_to: None, supports: None, subgoal: NodeId(0) };
        let joint = Radio::JointStep { leader: RobotId(0), members: vec![RobotId(0); 4], steps: vec![member] };
        assert!(b.check(&message(joint)).unwrap_err().contains("4 members, more than the team's 3 robots"));
        let addressed = RadioMessage { to: vec![RobotId(1); 4], body: Radio::Reply };
        assert_eq!(b.check(&addressed).unwrap_err(), "Reply addressed to 4 robots, more than the team's 3");
    }

    #[test]
    fn the_message_limit_has_a_floor_and_grows_with_the_map() {
        let small = bounds();
        assert!(small.message_bytes() >= MESSAGE_FLOOR_BYTES);
        assert!(small.message_bytes() < MESSAGE_FLOOR_BYTES + (1 << 20));
        let big = Bounds { n_nodes: 100_000, n_edges: 300_000, ..small };
        assert!(big.message_bytes() > 4 * 100_000 * NODE_BYTES);
        let huge = Bounds { n_nodes: usize::MAX, ..small };
        assert_eq!(huge.message_bytes(), crate::codec::MAX_MESSAGE_BYTES);
        assert_eq!(small.max_radio_messages(), RADIO_MESSAGES_FLOOR);
    }
}
