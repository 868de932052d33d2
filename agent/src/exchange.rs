//! One step's radio exchange, from one robot's side (the message flow is in `protocol`'s module
//! docs).
//!
//! The handshake (Hello, Reply, Confirm) runs with every robot in range, as the paper has it.
//! Everything else travels along a spanning tree of the group, so that a star or a roster entry
//! crosses each tree edge at most once per direction and a robot hears each of them about once,
//! whatever the number of links:
//!
//! - **Tree.** A robot's parent is the neighbour offering the lowest `(root, hops + 1, id)`,
//!   where a neighbour that has not announced a place yet counts as a root of itself. The tree
//!   settles as the breadth-first tree rooted at the group's lowest id, its leader.
//! - **Sensed lists.** A robot sends each tree neighbour its sensed set: only what it has beyond
//!   the step's base when both `Hello`s showed the same base digest (equal bases mean equal
//!   maps), all of it otherwise. These lists start the peer models ([`PeerModel`]).
//! - **Stars.** A parent asks each child (`Want`) for the stars it lacks that the child listed,
//!   each star of the lowest-id child that listed it, so that siblings never send it twice. A
//!   child answers only its current parent and pushes up what it gained after its list. A parent
//!   pushes down what its children lack, in one message for all of them.
//! - **Roster.** Pushed along tree edges like stars.
//!
//! Pushes read the map's append-only sensed log from a per-peer cursor, so a round costs what is
//! new. Once a round goes quiet every tree edge joins two robots with the same map and roster:
//! every member holds the group's merged map, as the paper requires.

use crate::map::PartialMap;
use protocol::bits::BitSet;
use protocol::codec::{MAX_PIECE_BYTES, ROUND_BUDGET};
use protocol::rules;
use protocol::{
    encoded_len, Digest, Heard, MapDelta, MemberInfo, MemberStep, NodeId, NodeInfo, Phase, Radio, RadioMessage,
    RobotId, PROTOCOL_VERSION,
};
use std::collections::{BTreeMap, BTreeSet, VecDeque};

/// A robot's place in the tree, as `Tree` messages carry it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Place {
    pub root: RobotId,
    pub hops: u32,
    pub parent: Option<RobotId>,
}

/// What this robot knows one neighbour has, in terms of its own map.
#[derive(Clone, Debug, Default)]
struct PeerModel {
    /// The peer's sensed list (its first piece) arrived.
    listed: bool,
    /// The ids of the peer's list, until the stars this robot lacks were asked for.
    list: Vec<NodeId>,
    /// Local nodes the peer has sensed.
    sensed: BitSet,
    /// Sensed ids of the peer that were unknown to this robot when it heard of them.
    unknown_sensed: BTreeSet<NodeId>,
    /// Local nodes the peer knows beyond the closure of what it sensed.
    known: BitSet,
    /// Position in this robot's sensed log up to which the peer was considered.
    scan: usize,
    /// This robot's sensed list went to the peer, when its log had this length.
    offered: Option<usize>,
    /// Stars the peer asked this robot for (local nodes), not sent yet.
    wanted: BTreeSet<u32>,
    /// Roster positions the peer has.
    roster: BitSet,
    roster_scan: usize,
}

impl PeerModel {
    fn has_sensed(&self, map: &PartialMap, local: u32) -> bool {
        self.sensed.contains(local as usize)
            || (!self.unknown_sensed.is_empty() && self.unknown_sensed.contains(&map.id(local)))
    }

    fn knows_node(&self, map: &PartialMap, local: u32) -> bool {
        self.known.contains(local as usize)
            || self.has_sensed(map, local)
            || map.edges_at(local).any(|(_, other)| self.has_sensed(map, other))
    }
}

/// The exchange state of one step.
#[derive(Clone, Debug)]
pub struct Exchange {
    me: RobotId,
    /// The step this exchange belongs to; a message sent in an earlier one is late.
    step: u32,
    robot_type: u32,
    n_robots: u32,
    /// The digest of the sensed set the step began with, that set's log length, and the number
    /// of nodes known then.
    base: Digest,
    base_sensed: usize,
    base_nodes: usize,
    /// Robots heard from this step, with the base digest of their `Hello` if it came.
    heard: BTreeMap<RobotId, Option<Digest>>,
    links: BTreeSet<RobotId>,
    /// The latest place each neighbour announced.
    places: BTreeMap<RobotId, Place>,
    place: Place,
    announced: Option<Place>,
    peers: BTreeMap<RobotId, PeerModel>,
    /// Stars asked of a child and not received yet: star id to child.
    asked: BTreeMap<NodeId, RobotId>,
    children: BTreeSet<RobotId>,
    roster: Vec<MemberInfo>,
    /// Where each member's entry is in `roster` (lookups only; [`Exchange::group`] sorts).
    roster_index: crate::map::IdMap<RobotId, usize>,
    /// The joint step of this step's group, and the peers that have it.
    joint: Option<(RobotId, Vec<RobotId>, Vec<MemberStep>)>,
    joint_sent: BTreeSet<RobotId>,
    /// Two-phase crossings: the supporters that confirmed their support of this robot, whether
    /// this robot confirmed its own, the confirmations (supporter, receiver) it has seen, and
    /// those it has to pass on, with the neighbour each came from.
    supporters: BTreeSet<RobotId>,
    supporting_sent: bool,
    confirmations: BTreeSet<(RobotId, RobotId)>,
    relay: Vec<(RobotId, RobotId, RobotId)>,
    /// Messages that did not fit a round's airtime, in order.
    queue: VecDeque<(usize, RadioMessage)>,
    /// Messages that made no sense (counted into the agent's `bad_messages`).
    bad: u32,
    /// Late control messages, ignored (counted into the agent's `stale_messages`).
    stale: u32,
}

impl Exchange {
    /// Step `step` begins: `map` is the robot's map before this step's observation.
    pub fn begin(me: MemberInfo, n_robots: u32, map: &PartialMap, step: u32) -> Exchange {
        let mut exchange = Exchange {
            me: me.robot,
            step,
            robot_type: me.robot_type,
            n_robots,
            base: map.digest(),
            base_sensed: map.sensed_log().len(),
            base_nodes: map.n_nodes(),
            heard: BTreeMap::new(),
            links: BTreeSet::new(),
            places: BTreeMap::new(),
            place: Place { root: me.robot, hops: 0, parent: None },
            announced: None,
            peers: BTreeMap::new(),
            asked: BTreeMap::new(),
            children: BTreeSet::new(),
            roster: Vec::new(),
            roster_index: crate::map::IdMap::default(),
            joint: None,
            joint_sent: BTreeSet::new(),
            supporters: BTreeSet::new(),
            supporting_sent: false,
            confirmations: BTreeSet::new(),
            relay: Vec::new(),
            queue: VecDeque::new(),
            bad: 0,
            stale: 0,
        };
        exchange.add_member(me);
        exchange
    }

    /// Messages that made no sense since the last call.
    pub fn take_bad(&mut self) -> u32 {
        std::mem::take(&mut self.bad)
    }

    /// Late control messages ignored since the last call.
    pub fn take_stale(&mut self) -> u32 {
        std::mem::take(&mut self.stale)
    }

    /// A message sent in another step than this one (the radio held it back: a byte budget,
    /// a delay). Its stars are facts about the graph, merged as any stars are (whoever sent
    /// them: the link they travelled over belonged to a step that is over); its control
    /// content (handshake, tree, lists, wants, roster, joint step) was about that step, and is
    /// ignored. A message from a later step makes no sense.
    fn take_late(&mut self, map: &mut PartialMap, message: Heard) {
        if message.sent_step > self.step {
            self.bad += 1;
            return;
        }
        match message.body {
            Radio::MapDelta(delta) if rules::merges_map_items(self.step, Phase::Plan, message.sent_step, false) => {
                let outcome = map.merge(&delta);
                self.bad += outcome.rejected;
            }
            _ => self.stale += 1,
        }
    }

    /// The group as this robot sees it: every roster entry that reached it, by id.
    pub fn group(&self) -> Vec<RobotId> {
        let mut group: Vec<RobotId> = self.roster.iter().map(|m| m.robot).collect();
        group.sort_unstable();
        group
    }

    /// The robots heard from this step (their `Hello` or any other message reached this robot),
    /// by id.
    pub fn heard(&self) -> impl Iterator<Item = RobotId> + '_ {
        self.heard.keys().copied()
    }

    /// The robots this one has a link with this step (the handshake completed both ways), by id.
    pub fn links(&self) -> impl Iterator<Item = RobotId> + '_ {
        self.links.iter().copied()
    }

    pub fn member(&self, robot: RobotId) -> Option<&MemberInfo> {
        self.roster_index.get(&robot).map(|&i| &self.roster[i])
    }

    /// Every roster entry, in the order they reached this robot.
    pub fn members(&self) -> impl Iterator<Item = &MemberInfo> {
        self.roster.iter()
    }

    pub fn joint(&self) -> Option<&(RobotId, Vec<RobotId>, Vec<MemberStep>)> {
        self.joint.as_ref()
    }

    /// The joint step for the group as this robot sees it (the leader is the group's lowest id
    /// and the members are its roster), if it has one: the one it follows.
    pub fn group_joint(&self) -> Option<&[MemberStep]> {
        self.joint_for(&self.group())
    }

    /// [`Exchange::group_joint`] for the group `group` (this robot's, as [`Exchange::group`]
    /// gives it).
    pub fn joint_for(&self, group: &[RobotId]) -> Option<&[MemberStep]> {
        let (leader, members, steps) = self.joint.as_ref()?;
        (group.len() > 1 && *leader == group[0] && members[..] == *group).then_some(steps.as_slice())
    }

    /// Whether `robot` confirmed this step that it supports this robot in the joint step.
    pub fn confirmed_by(&self, robot: RobotId) -> bool {
        self.supporters.contains(&robot)
    }

    /// The leader stores its decision for flooding.
    pub fn set_joint(&mut self, joint: (RobotId, Vec<RobotId>, Vec<MemberStep>)) {
        self.joint = Some(joint);
    }

    pub fn place(&self) -> Place {
        self.place
    }

    fn add_member(&mut self, info: MemberInfo) -> Option<usize> {
        if self.roster_index.contains_key(&info.robot) {
            return None;
        }
        Some(self.push_member(info))
    }

    /// Adds the entry of a robot the roster does not hold yet; returns its position.
    fn push_member(&mut self, info: MemberInfo) -> usize {
        let position = self.roster.len();
        self.roster.push(info);
        self.roster_index.insert(info.robot, position);
        position
    }

    fn valid_robot(&self, robot: RobotId) -> bool {
        robot.0 < self.n_robots && robot != self.me
    }

    /// One round of the exchange phase: reads the inbox and returns what to transmit.
    pub fn exchange_round(
        &mut self,
        map: &mut PartialMap,
        round: u32,
        inbox: impl IntoIterator<Item = Heard>,
    ) -> Vec<RadioMessage> {
        let mut fresh = Vec::new();
        if round == 0 {
            fresh.push(RadioMessage {
                to: Vec::new(),
                body: Radio::Hello { version: PROTOCOL_VERSION, robot_type: self.robot_type, base: self.base },
            });
        }
        let (replies, confirms) = self.receive(map, inbox);
        if !replies.is_empty() {
            fresh.push(RadioMessage { to: replies, body: Radio::Reply });
        }
        if !confirms.is_empty() {
            fresh.push(RadioMessage { to: confirms, body: Radio::Confirm });
        }
        self.update_place(&mut fresh);
        self.update_children();
        self.send_sensed_lists(map, &mut fresh);
        self.send_wants(map, &mut fresh);
        self.push_stars(map, &mut fresh);
        self.push_roster(&mut fresh);
        self.airtime(fresh)
    }

    /// A round of the plan phase: takes the joint step and passes it on to the children.
    pub fn plan_receive(&mut self, map: &mut PartialMap, inbox: impl IntoIterator<Item = Heard>) {
        for message in inbox {
            let from = message.from;
            if !self.valid_robot(from) {
                self.bad += 1;
                continue;
            }
            if message.sent_step != self.step {
                self.take_late(map, message);
                continue;
            }
            match message.body {
                Radio::JointStep { leader, members, steps } if self.links.contains(&from) => {
                    // Only as the handshakes built the tree: from this robot's parent, for the
                    // root it leads to, which is the group's leader (the lowest id). Another
                    // peer claiming to relay the leader is not believed.
                    let from_tree = Some(from) == self.place.parent && leader == self.place.root;
                    if !from_tree || members.first() != Some(&leader) {
                        self.bad += 1;
                        continue;
                    }
                    if self.joint.is_none() {
                        self.joint = Some((leader, members, steps));
                    }
                    self.joint_sent.insert(from);
                }
                // A confirmation for this robot, or one to pass on toward its receiver.
                Radio::Supporting { supporter, receiver } if self.links.contains(&from) => {
                    if receiver == self.me {
                        self.supporters.insert(supporter);
                    } else if receiver.0 < self.n_robots && self.confirmations.insert((supporter, receiver)) {
                        self.relay.push((supporter, receiver, from));
                    }
                }
                _ => self.bad += 1,
            }
        }
    }

    /// Passes the joint step on to the children. With `confirm` (the radio holds messages back)
    /// a robot that supports another in the joint step it follows also confirms it, once
    /// (`Supporting`): to the receiver when linked with it, otherwise to its tree neighbours,
    /// who pass confirmations on the same way.
    pub fn plan_forward(&mut self, confirm: bool) -> Vec<RadioMessage> {
        // Whatever the exchange left unsent is stale now.
        self.queue.clear();
        let mut out = Vec::new();
        if let Some((leader, members, steps)) = &self.joint {
            let to: Vec<RobotId> = self
                .children
                .iter()
                .copied()
                .filter(|c| self.links.contains(c) && !self.joint_sent.contains(c))
                .collect();
            if !to.is_empty() {
                self.joint_sent.extend(to.iter().copied());
                out.push(RadioMessage {
                    to,
                    body: Radio::JointStep { leader: *leader, members: members.clone(), steps: steps.clone() },
                });
            }
        }
        if confirm && !self.supporting_sent {
            let me = self.me;
            if let Some(receiver) = self.group_joint().and_then(|s| s.iter().find(|s| s.robot == me)?.supports) {
                self.supporting_sent = true;
                self.confirmations.insert((me, receiver));
                self.relay.push((me, receiver, me));
            }
        }
        for (supporter, receiver, came_from) in std::mem::take(&mut self.relay) {
            let to: Vec<RobotId> = if self.links.contains(&receiver) {
                vec![receiver]
            } else {
                self.tree_neighbours().filter(|&q| q != came_from && self.links.contains(&q)).collect()
            };
            if !to.is_empty() {
                out.push(RadioMessage { to, body: Radio::Supporting { supporter, receiver } });
            }
        }
        out
    }

    fn receive(
        &mut self,
        map: &mut PartialMap,
        inbox: impl IntoIterator<Item = Heard>,
    ) -> (Vec<RobotId>, Vec<RobotId>) {
        let (mut replies, mut confirms) = (Vec::new(), Vec::new());
        for message in inbox {
            let from = message.from;
            if !self.valid_robot(from) {
                self.bad += 1;
                continue;
            }
            if message.sent_step != self.step {
                self.take_late(map, message);
                continue;
            }
            // Anything that arrives was sent in range.
            let digest = match &message.body {
                Radio::Hello { version, base, .. } if *version == PROTOCOL_VERSION => Some(*base),
                _ => None,
            };
            let heard = self.heard.entry(from).or_insert(None);
            if digest.is_some() {
                *heard = digest;
            }
            let linked = self.links.contains(&from);
            match message.body {
                Radio::Hello { version, .. } => {
                    if version != PROTOCOL_VERSION {
                        self.bad += 1;
                    } else if from < self.me {
                        replies.push(from);
                    }
                }
                Radio::Reply if rules::completes_link(self.me, from, &message.body) => {
                    self.links.insert(from);
                    confirms.push(from);
                }
                Radio::Confirm if rules::completes_link(self.me, from, &message.body) => {
                    self.links.insert(from);
                }
                Radio::Tree { root, hops, parent } => {
                    let sane = root <= from
                        && (root == from) == (hops == 0)
                        && (root == from) == parent.is_none()
                        && parent.is_none_or(|p| p.0 < self.n_robots && p != from);
                    if sane {
                        self.places.insert(from, Place { root, hops, parent });
                    } else {
                        self.bad += 1;
                    }
                }
                Radio::Sensed { relative, ids } => self.take_sensed_list(map, from, relative, ids),
                Radio::Want(ids) if linked => {
                    let peer = self.peers.entry(from).or_default();
                    for id in ids {
                        match map.local(id) {
                            Some(local) if map.sensed_local(local) => {
                                peer.wanted.insert(local);
                            }
                            _ => self.bad += 1,
                        }
                    }
                }
                Radio::MapDelta(delta)
                    if rules::merges_map_items(self.step, Phase::Exchange, message.sent_step, linked) =>
                {
                    self.take_stars(map, from, &delta)
                }
                Radio::Roster(entries) if linked => {
                    let mut positions = Vec::with_capacity(entries.len());
                    for entry in entries {
                        // A robot that does not exist, or an entry contradicting one this robot
                        // holds (its own included): a peer's word against what is known.
                        let held = self.roster_index.get(&entry.robot).copied();
                        if entry.robot.0 >= self.n_robots || held.is_some_and(|i| self.roster[i] != entry) {
                            self.bad += 1;
                            continue;
                        }
                        positions.push(held.unwrap_or_else(|| self.push_member(entry)));
                    }
                    if !positions.is_empty() {
                        let peer = self.peers.entry(from).or_default();
                        for position in positions {
                            peer.roster.insert(position);
                        }
                    }
                }
                _ => self.bad += 1,
            }
        }
        replies.sort_unstable();
        confirms.sort_unstable();
        (replies, confirms)
    }

    fn take_sensed_list(&mut self, map: &PartialMap, from: RobotId, relative: bool, ids: Vec<NodeId>) {
        let shared_base = relative && self.heard.get(&from).copied().flatten() == Some(self.base);
        let peer = self.peers.entry(from).or_default();
        if !peer.listed {
            peer.listed = true;
            if shared_base {
                for &local in &map.sensed_log()[..self.base_sensed] {
                    peer.sensed.insert(local as usize);
                }
                peer.known.insert_below(self.base_nodes);
                peer.scan = self.base_sensed;
            }
        }
        for &id in &ids {
            match map.local(id) {
                Some(local) => {
                    peer.sensed.insert(local as usize);
                }
                None => {
                    peer.unknown_sensed.insert(id);
                }
            }
        }
        peer.list.extend(ids);
    }

    fn take_stars(&mut self, map: &mut PartialMap, from: RobotId, delta: &MapDelta) {
        let outcome = map.merge(delta);
        self.bad += outcome.rejected;
        let peer = self.peers.entry(from).or_default();
        for node in &delta.nodes {
            if let Some(local) = map.local(node.id) {
                peer.known.insert(local as usize);
            }
        }
        for &id in &delta.sensed {
            if let Some(local) = map.local(id) {
                peer.sensed.insert(local as usize);
            }
            if self.asked.get(&id) == Some(&from) {
                self.asked.remove(&id);
            }
        }
    }

    /// Chooses the parent and announces the place when it changed.
    fn update_place(&mut self, out: &mut Vec<RadioMessage>) {
        let mut best = (self.me, 0u32, self.me);
        for &neighbour in self.heard.keys() {
            let place = self.places.get(&neighbour);
            // A neighbour that counts this robot as its parent cannot be its way to the root.
            if place.is_some_and(|p| p.parent == Some(self.me)) {
                continue;
            }
            let (root, hops) = match place {
                Some(place) => (place.root, place.hops),
                None => (neighbour, 0),
            };
            let candidate = (root, hops + 1, neighbour);
            if candidate < best {
                best = candidate;
            }
        }
        let (root, hops, via) = best;
        self.place = Place { root, hops, parent: (via != self.me).then_some(via) };
        if self.announced != Some(self.place) {
            self.announced = Some(self.place);
            let Place { root, hops, parent } = self.place;
            out.push(RadioMessage { to: Vec::new(), body: Radio::Tree { root, hops, parent } });
        }
    }

    fn update_children(&mut self) {
        let children: BTreeSet<RobotId> =
            self.places.iter().filter(|(_, p)| p.parent == Some(self.me)).map(|(&r, _)| r).collect();
        // Stars asked of robots that are no longer children will come down the final tree instead.
        let left: Vec<RobotId> = self.children.difference(&children).copied().collect();
        if !left.is_empty() {
            self.asked.retain(|_, child| !left.contains(child));
        }
        self.children = children;
    }

    fn tree_neighbours(&self) -> impl Iterator<Item = RobotId> + '_ {
        self.place.parent.into_iter().chain(self.children.iter().copied())
    }

    /// Sends this robot's sensed list to every tree neighbour that has not had it.
    fn send_sensed_lists(&mut self, map: &PartialMap, out: &mut Vec<RadioMessage>) {
        let targets: Vec<RobotId> =
            self.tree_neighbours().filter(|q| self.peers.get(q).is_none_or(|p| p.offered.is_none())).collect();
        if targets.is_empty() {
            return;
        }
        let shares_base = |q: &RobotId| self.heard.get(q).copied().flatten() == Some(self.base);
        let (relative, full): (Vec<RobotId>, Vec<RobotId>) = targets.iter().partition(|q| shares_base(q));
        let log = map.sensed_log();
        for (to, relative, from) in [(relative, true, self.base_sensed), (full, false, 0)] {
            if to.is_empty() {
                continue;
            }
            let mut ids: Vec<NodeId> = log[from..].iter().map(|&l| map.id(l)).collect();
            ids.sort_unstable();
            // An empty list says something too: the peer learns this robot has nothing new.
            let mut pieces = pieces_of(ids, 3);
            if pieces.is_empty() {
                pieces.push(Vec::new());
            }
            for piece in pieces {
                out.push(RadioMessage { to: to.clone(), body: Radio::Sensed { relative, ids: piece } });
            }
        }
        for q in targets {
            self.peers.entry(q).or_default().offered = Some(log.len());
        }
    }

    /// Asks each child that listed its sensed set for the stars this robot lacks, each star of
    /// the lowest-id child that listed it.
    fn send_wants(&mut self, map: &PartialMap, out: &mut Vec<RadioMessage>) {
        let children: Vec<RobotId> = self.children.iter().copied().filter(|c| self.links.contains(c)).collect();
        for child in children {
            let Some(peer) = self.peers.get_mut(&child) else { continue };
            if !peer.listed || peer.list.is_empty() {
                continue;
            }
            let list = std::mem::take(&mut peer.list);
            let mut want = Vec::new();
            for id in list {
                if map.is_sensed(id) || self.asked.contains_key(&id) {
                    continue;
                }
                self.asked.insert(id, child);
                want.push(id);
            }
            want.sort_unstable();
            want.dedup();
            for piece in pieces_of(want, 3) {
                out.push(RadioMessage { to: vec![child], body: Radio::Want(piece) });
            }
        }
    }

    /// Stars to the parent (asked for, or gained after this robot's list) and to the children
    /// (whatever they lack).
    fn push_stars(&mut self, map: &PartialMap, out: &mut Vec<RadioMessage>) {
        let log_len = map.sensed_log().len();
        if let Some(parent) = self.place.parent.filter(|p| self.links.contains(p)) {
            if let Some(peer) = self.peers.get_mut(&parent).filter(|p| p.listed) {
                let mut stars: Vec<u32> = std::mem::take(&mut peer.wanted).into_iter().collect();
                let from = peer.scan.max(peer.offered.unwrap_or(log_len));
                stars.extend(map.sensed_log()[from.min(log_len)..].iter().copied());
                peer.scan = log_len;
                let peer = &self.peers[&parent];
                stars.retain(|&s| !peer.has_sensed(map, s));
                dedup_keep_order(&mut stars);
                self.send_stars(map, &stars, vec![parent], out);
            }
        }
        // Every child that is linked and listed: one message for all of them. (Waiting for a
        // settling tree would be wrong: a round in which nobody sends ends the exchange.)
        let settled: Vec<RobotId> = self
            .children
            .iter()
            .copied()
            .filter(|c| self.links.contains(c) && self.peers.get(c).is_some_and(|p| p.listed))
            .collect();
        if settled.is_empty() {
            return;
        }
        // One pass over the log from the earliest cursor: a star goes down if a child lacks it.
        let from = settled.iter().map(|c| self.peers[c].scan).min().unwrap_or(log_len).min(log_len);
        let mut stars = Vec::new();
        let mut to = BTreeSet::new();
        for (position, &star) in map.sensed_log().iter().enumerate().skip(from) {
            let mut needed = false;
            for child in &settled {
                let peer = &self.peers[child];
                if position >= peer.scan && !peer.has_sensed(map, star) {
                    to.insert(*child);
                    needed = true;
                }
            }
            if needed {
                stars.push(star);
            }
        }
        for child in &settled {
            self.peers.get_mut(child).expect("listed").scan = log_len;
        }
        if !to.is_empty() {
            self.send_stars(map, &stars, to.into_iter().collect(), out);
        }
    }

    /// Builds the map deltas carrying `stars` to `to` (in pieces), leaving out what every
    /// addressee has, and records that the addressees have them.
    fn send_stars(&mut self, map: &PartialMap, stars: &[u32], to: Vec<RobotId>, out: &mut Vec<RadioMessage>) {
        if stars.is_empty() {
            return;
        }
        let models: Vec<&PeerModel> = to.iter().map(|q| &self.peers[q]).collect();
        let edges = map.reader();
        let mut piece = PieceBuilder::default();
        let mut deltas = Vec::new();
        let mut sent_nodes = BTreeSet::new();
        for &star in stars {
            let lacking: Vec<&PeerModel> = models.iter().copied().filter(|m| !m.has_sensed(map, star)).collect();
            if lacking.is_empty() {
                continue;
            }
            if piece.bytes >= MAX_PIECE_BYTES {
                sent_nodes.extend(piece.nodes.iter().copied());
                deltas.push(piece.finish());
            }
            piece.add_node(map, star, &lacking);
            piece.delta.sensed.push(map.id(star));
            piece.bytes += 3;
            for (edge, other) in map.edges_at(star) {
                if lacking.iter().all(|m| m.has_sensed(map, other)) || !piece.edges.insert(edge) {
                    continue;
                }
                piece.add_node(map, other, &lacking);
                edges.push_edge(edge, &mut piece.delta.edges);
                piece.bytes += piece.delta.edges.last().map_or(64, |info| encoded_len(&info).unwrap_or(64));
            }
        }
        // The nodes of every piece (each piece's once: adding them after every star made this
        // quadratic in a piece's stars).
        sent_nodes.extend(piece.nodes.iter().copied());
        if !piece.delta.is_empty() {
            deltas.push(piece.finish());
        }
        drop(edges);
        if deltas.is_empty() {
            return;
        }
        for q in &to {
            let peer = self.peers.get_mut(q).expect("a model");
            for &star in stars {
                peer.sensed.insert(star as usize);
            }
            for &node in &sent_nodes {
                peer.known.insert(node as usize);
            }
        }
        for delta in deltas {
            out.push(RadioMessage { to: to.clone(), body: Radio::MapDelta(delta) });
        }
    }

    /// Roster entries to the tree neighbours that lack them.
    fn push_roster(&mut self, out: &mut Vec<RadioMessage>) {
        let linked: Vec<RobotId> = self.tree_neighbours().filter(|q| self.links.contains(q)).collect();
        let parent = self.place.parent;
        let mut down: Vec<usize> = Vec::new();
        let mut down_to = Vec::new();
        for q in linked {
            let peer = self.peers.entry(q).or_default();
            let missing: Vec<usize> =
                (peer.roster_scan..self.roster.len()).filter(|&i| !peer.roster.contains(i)).collect();
            peer.roster_scan = self.roster.len();
            for &i in &missing {
                peer.roster.insert(i);
            }
            if missing.is_empty() {
                continue;
            }
            if Some(q) == parent {
                let entries: Vec<MemberInfo> = missing.iter().map(|&i| self.roster[i]).collect();
                for piece in pieces_of(entries, 40) {
                    out.push(RadioMessage { to: vec![q], body: Radio::Roster(piece) });
                }
            } else {
                down.extend(missing);
                down_to.push(q);
            }
        }
        if !down_to.is_empty() {
            down.sort_unstable();
            down.dedup();
            let entries: Vec<MemberInfo> = down.iter().map(|&i| self.roster[i]).collect();
            for piece in pieces_of(entries, 40) {
                out.push(RadioMessage { to: down_to.clone(), body: Radio::Roster(piece) });
            }
        }
    }

    /// Sends what fits this round's airtime, oldest first; the rest waits for the next round.
    fn airtime(&mut self, fresh: Vec<RadioMessage>) -> Vec<RadioMessage> {
        for message in fresh {
            let bytes = encoded_len(&message).unwrap_or(MAX_PIECE_BYTES);
            self.queue.push_back((bytes, message));
        }
        let mut out = Vec::new();
        let mut used = 0;
        while let Some((bytes, _)) = self.queue.front() {
            if !out.is_empty() && used + bytes > ROUND_BUDGET {
                break;
            }
            used += bytes;
            out.push(self.queue.pop_front().expect("front exists").1);
        }
        out
    }
}

/// A map delta being filled, with what it holds.
#[derive(Default)]
struct PieceBuilder {
    delta: MapDelta,
    nodes: BTreeSet<u32>,
    edges: BTreeSet<u32>,
    bytes: usize,
}

impl PieceBuilder {
    fn add_node(&mut self, map: &PartialMap, local: u32, lacking: &[&PeerModel]) {
        if self.nodes.contains(&local) || lacking.iter().all(|m| m.knows_node(map, local)) {
            return;
        }
        self.nodes.insert(local);
        let (x, y) = map.point_of(local);
        self.delta.nodes.push(NodeInfo { id: map.id(local), x, y });
        self.bytes += 22;
    }

    fn finish(&mut self) -> MapDelta {
        self.nodes.clear();
        self.edges.clear();
        self.bytes = 0;
        // A piece waits in the queue until airtime: no room beyond its values.
        self.delta.edges.shrink_to_fit();
        std::mem::take(&mut self.delta)
    }
}

/// Splits a list into pieces of about [`MAX_PIECE_BYTES`], given the bytes of one element.
fn pieces_of<T>(items: Vec<T>, item_bytes: usize) -> Vec<Vec<T>> {
    let per_piece = (MAX_PIECE_BYTES / item_bytes.max(1)).max(1);
    if items.len() <= per_piece {
        return if items.is_empty() { Vec::new() } else { vec![items] };
    }
    let mut pieces = Vec::new();
    let mut items = items.into_iter().peekable();
    while items.peek().is_some() {
        pieces.push(items.by_ref().take(per_piece).collect());
    }
    pieces
}

fn dedup_keep_order(items: &mut Vec<u32>) {
    let mut seen = BTreeSet::new();
    items.retain(|x| seen.insert(*x));
}

#[cfg(test)]
mod tests;
