use super::*;
use protocol::NodeInfo;

fn info(robot: u32, node: u32) -> MemberInfo {
    MemberInfo {
        robot: RobotId(robot),
        robot_type: 0,
        node: NodeId(node),
        goal: NodeInfo { id: NodeId(9), x: 0.0, y: 0.0 },
        finished: false,
    }
}

/// Robot 1 between the leader 0 (its parent) and robot 2, all linked.
fn middle_robot() -> Exchange {
    let map = PartialMap::new(1);
    let mut exchange = Exchange::begin(info(1, 1), 3, &map, 0);
    exchange.links.extend([RobotId(0), RobotId(2)]);
    exchange.place = Place { root: RobotId(0), hops: 1, parent: Some(RobotId(0)) };
    for r in [0, 1, 2] {
        exchange.add_member(info(r, r));
    }
    exchange
}

fn joint(leader: u32, move_to: u32) -> Radio {
    let members = vec![RobotId(0), RobotId(1), RobotId(2)];
    let steps = members
        .iter()
        .map(|&robot| MemberStep { robot, move_to: Some(NodeId(move_to)), supports: None, subgoal: NodeId(move_to) })
        .collect();
    Radio::JointStep { leader: RobotId(leader), members, steps }
}

#[test]
fn a_joint_step_is_taken_only_from_the_parent_for_the_real_leader() {
    // Robot 2 poses as a relay of leader 0: not this robot's parent, not believed.
    let mut exchange = middle_robot();
    let mut map = PartialMap::new(1);
    exchange.plan_receive(&mut map, vec![Heard { from: RobotId(2), sent_step: 0, body: joint(0, 7) }]);
    assert!(exchange.joint().is_none());
    assert_eq!(exchange.take_bad(), 1);
    // The parent claiming another leader is not believed either.
    exchange.plan_receive(&mut map, vec![Heard { from: RobotId(0), sent_step: 0, body: joint(2, 7) }]);
    assert!(exchange.joint().is_none());
    assert_eq!(exchange.take_bad(), 1);
    // The real one, from the parent.
    exchange.plan_receive(&mut map, vec![Heard { from: RobotId(0), sent_step: 0, body: joint(0, 5) }]);
    assert_eq!(exchange.joint().unwrap().2[1].move_to, Some(NodeId(5)));
    assert_eq!(exchange.take_bad(), 0);
}

#[test]
fn roster_entries_that_contradict_what_is_known_are_rejected() {
    let mut exchange = middle_robot();
    let mut map = PartialMap::new(1);
    exchange.heard.insert(RobotId(2), None);
    // Robot 2 says robot 1 (this one) is elsewhere, and names a robot that does not exist.
    let lies = Radio::Roster(vec![info(1, 8), info(7, 0)]);
    exchange.receive(&mut map, vec![Heard { from: RobotId(2), sent_step: 0, body: lies }]);
    assert_eq!(exchange.member(RobotId(1)).unwrap().node, NodeId(1));
    assert!(exchange.member(RobotId(7)).is_none());
    assert_eq!(exchange.take_bad(), 2);
    // Repeating what is known is fine.
    exchange.receive(&mut map, vec![Heard { from: RobotId(2), sent_step: 0, body: Radio::Roster(vec![info(0, 0)]) }]);
    assert_eq!(exchange.take_bad(), 0);
}

#[test]
fn late_stars_are_merged_and_late_control_messages_ignored_as_stale() {
    // Robot 1 in step 5, linked to nobody yet.
    let map = PartialMap::new(1);
    let mut exchange = Exchange::begin(info(1, 1), 3, &map, 5);
    let mut map = PartialMap::new(1);
    let star = MapDelta {
        nodes: vec![NodeInfo { id: NodeId(4), x: 0.1, y: 0.2 }, NodeInfo { id: NodeId(6), x: 0.3, y: 0.2 }],
        sensed: vec![NodeId(4)],
        edges: vec![protocol::EdgeInfo {
            u: NodeId(4),
            v: NodeId(6),
            cost: vec![5],
            support: Vec::new(),
            c_hat: Vec::new(),
        }]
        .into(),
    };
    let late = |from: u32, body: Radio| Heard { from: RobotId(from), sent_step: 4, body };
    let hello = Radio::Hello { version: PROTOCOL_VERSION, robot_type: 0, base: Digest::default() };
    let tree = Radio::Tree { root: RobotId(0), hops: 0, parent: None };
    let inbox = vec![
        late(0, hello.clone()),
        late(0, Radio::Confirm),
        late(2, Radio::Reply),
        late(0, tree),
        late(2, Radio::Want(vec![NodeId(4)])),
        late(2, Radio::Roster(vec![info(2, 2)])),
        late(2, Radio::MapDelta(star.clone())),
    ];
    let (replies, confirms) = exchange.receive(&mut map, inbox);
    assert!(replies.is_empty() && confirms.is_empty(), "no handshake from a step that is over");
    assert!(exchange.links.is_empty() && exchange.heard.is_empty() && exchange.places.is_empty());
    assert_eq!(exchange.group(), vec![RobotId(1)]);
    assert!(map.is_sensed(NodeId(4)), "a late star is merged without a link");
    assert_eq!((exchange.take_stale(), exchange.take_bad()), (6, 0));
    // In the plan phase too: a late joint step is stale, a late star merged.
    let mut other = PartialMap::new(1);
    exchange.plan_receive(&mut other, vec![late(0, joint(0, 7)), late(2, Radio::MapDelta(star))]);
    assert!(exchange.joint().is_none() && other.is_sensed(NodeId(4)));
    assert_eq!((exchange.take_stale(), exchange.take_bad()), (1, 0));
    // The same messages of this step are taken as they always were; one of a later step is bad.
    let (replies, _) = exchange.receive(&mut map, vec![Heard { from: RobotId(0), sent_step: 5, body: hello }]);
    assert_eq!(replies, vec![RobotId(0)]);
    exchange.receive(&mut map, vec![Heard { from: RobotId(2), sent_step: 6, body: Radio::Reply }]);
    assert_eq!((exchange.take_stale(), exchange.take_bad()), (0, 1));
}

#[test]
fn a_supporter_confirms_its_support_once_and_only_where_the_radio_holds_messages_back() {
    // Robot 1 supports robot 2 in the joint step its parent, the leader 0, passes on.
    let mut exchange = middle_robot();
    let mut map = PartialMap::new(1);
    let steps = vec![
        MemberStep { robot: RobotId(0), move_to: None, supports: None, subgoal: NodeId(0) },
        MemberStep { robot: RobotId(1), move_to: None, supports: Some(RobotId(2)), subgoal: NodeId(1) },
        MemberStep { robot: RobotId(2), move_to: Some(NodeId(5)), supports: None, subgoal: NodeId(5) },
    ];
    let members = vec![RobotId(0), RobotId(1), RobotId(2)];
    let body = Radio::JointStep { leader: RobotId(0), members, steps };
    exchange.plan_receive(&mut map, vec![Heard { from: RobotId(0), sent_step: 0, body }]);
    assert!(exchange.group_joint().is_some());
    // Where the radio delivers everything in time nothing is added to the paper's exchange.
    assert!(exchange.plan_forward(false).is_empty());
    let confirm =
        RadioMessage { to: vec![RobotId(2)], body: Radio::Supporting { supporter: RobotId(1), receiver: RobotId(2) } };
    assert_eq!(exchange.plan_forward(true), vec![confirm]);
    assert!(exchange.plan_forward(true).is_empty(), "once");
}

#[test]
fn a_receiver_counts_only_this_steps_confirmations() {
    // Robot 1 in step 5: robot 0 confirms in time, robot 2's confirmation of step 4 is late.
    let map = PartialMap::new(1);
    let mut exchange = Exchange::begin(info(1, 1), 3, &map, 5);
    let mut map = PartialMap::new(1);
    let heard = |from: u32, sent_step: u32| Heard {
        from: RobotId(from),
        sent_step,
        body: Radio::Supporting { supporter: RobotId(from), receiver: RobotId(1) },
    };
    exchange.links.extend([RobotId(0), RobotId(2)]);
    exchange.plan_receive(&mut map, vec![heard(0, 5), heard(2, 4)]);
    assert!(exchange.confirmed_by(RobotId(0)) && !exchange.confirmed_by(RobotId(2)));
    assert_eq!((exchange.take_stale(), exchange.take_bad()), (1, 0));
}

#[test]
fn confirmations_travel_along_the_tree_to_a_receiver_out_of_reach() {
    // Robot 1 of five: its parent is 0, its child 2, and it is linked with both.
    let map = PartialMap::new(1);
    let mut exchange = Exchange::begin(info(1, 1), 5, &map, 0);
    exchange.links.extend([RobotId(0), RobotId(2)]);
    exchange.place = Place { root: RobotId(0), hops: 1, parent: Some(RobotId(0)) };
    exchange.children.insert(RobotId(2));
    let mut map = PartialMap::new(1);
    let supporting = |supporter: u32, receiver: u32| Radio::Supporting {
        supporter: RobotId(supporter),
        receiver: RobotId(receiver),
    };
    let from_parent = |body: Radio| vec![Heard { from: RobotId(0), sent_step: 0, body }];
    // For a linked receiver: to it alone. For another: on to the tree neighbours but the one it
    // came from, once.
    exchange.plan_receive(&mut map, from_parent(supporting(0, 2)));
    exchange.plan_receive(&mut map, from_parent(supporting(4, 3)));
    exchange.plan_receive(&mut map, from_parent(supporting(4, 3)));
    let passed = exchange.plan_forward(true);
    let to = |robot: u32, body: Radio| RadioMessage { to: vec![RobotId(robot)], body };
    assert_eq!(passed, vec![to(2, supporting(0, 2)), to(2, supporting(4, 3))]);
    assert!(exchange.plan_forward(true).is_empty());
    // From a robot that is not linked, it is not believed.
    exchange.plan_receive(&mut map, vec![Heard { from: RobotId(3), sent_step: 0, body: supporting(3, 1) }]);
    assert!(!exchange.confirmed_by(RobotId(3)));
    assert_eq!(exchange.take_bad(), 1);
}
