#!/usr/bin/env python3
"""A robot that talks: the built-in agent's radio exchange (agent/src/exchange.rs) in Python, so
that it can join a team of built-in `hpr` agents, share their maps and take part in their
leader's joint steps, supports included:

    hpr run SCENARIO --algo hpr --agent-cmd "1,3=python3 examples/agents/python/talking_agent.py"

Each step it does what the built-in agent does, message for message (the flow is in the docs at
the top of protocol/src/lib.rs):

- the handshake: `Hello` (broadcast, with the protocol version from Setup, its robot type and
  the digest of the sensed set it had when the step began), `Reply` to lower ids heard,
  `Confirm` to higher ids that replied; a link is up once both crossed;
- the spanning tree: its parent is the neighbour offering the lowest (root, hops + 1, id),
  announced with `Tree` when it changes;
- `Sensed` lists to its tree neighbours, `Want`s to its children, stars (`MapDelta`) up to its
  parent and down to its children, `Roster` entries both ways;
- in the plan phase, the leader's `JointStep` from its parent, passed on to its children; and
  where the radio holds messages back (Setup's `radio_holds_back`), `Supporting` for the robot
  it supports in the joint step, to that robot or along the tree, passing on others' too.

At `Act` it follows the joint step when it has one for its group; otherwise it runs Alg. 1
(naive_agent.py, imported from this folder). Where the radio holds messages back, a crossing
the joint step supports is made only once the supporter confirmed it; otherwise, once per
crossing, it decides alone (Alg. 1, or a wait where Alg. 1 makes the same crossing).

When it is the lowest id of its group it leads, but not with Alg. 2 (sub-goal combinations and
a TCGRE solver are beyond an example): its joint step is a *simple leader's* (`simple_lead`):
every member takes its own Alg. 1 step on the merged map, and a member standing on a support
node of another's risky edge waits there and supports it when that is cheaper. With
`--no-lead` it sends no joint step instead, and the group falls back to Alg. 1 (every member
counts a fallback), as when a joint step is lost. With a built-in robot of lower id in its
group it is an ordinary member.

Its own moves are always the paper's Alg. 1 (naive_agent.py): with `--algo eps` it does not
draw epsilon-greedy choices, with `--algo hpr-plus` it does not use hpr-plus's candidates.

Nothing a peer sends can crash it: what makes no sense is counted in `bad_messages`.
"""

import os
import sys
from collections import deque

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # leave no __pycache__ beside the examples

import naive_agent as na  # noqa: E402
from naive_agent import BadMessage, as_bool, as_dict, as_list, as_opt_uint, as_uint, want, variant  # noqa: E402

# protocol::codec: the most radio bytes one robot sends in one round, and the largest piece.
ROUND_BUDGET = 2 << 20
MAX_PIECE_BYTES = 256 << 10

# ---------------------------------------------------------------------------------------------
# Radio messages inside this program. Bodies are tuples whose first item is the variant name:
#   ("Hello", version, robot_type, (sensed, hash))   ("Reply",)   ("Confirm",)
#   ("MapDelta", (nodes, sensed, edges))              ("Roster", [member])
#   ("JointStep", leader, members, steps)             ("Tree", root, hops, parent)
#   ("Sensed", relative, ids)                         ("Want", ids)
#   ("Supporting", supporter, receiver)
# member = (robot, robot_type, node, (goal id, x, y), finished)
# step   = (robot, move_to, supports, subgoal)


def read_member(d):
    d = as_dict(d)
    return (
        as_uint(d["robot"]),
        as_uint(d["robot_type"]),
        as_uint(d["node"]),
        na.read_node(d["goal"]),
        as_bool(d["finished"]),
    )


def read_step(d):
    d = as_dict(d)
    return (as_uint(d["robot"]), as_opt_uint(d["move_to"]), as_opt_uint(d["supports"]), as_uint(d["subgoal"]))


def read_radio(message):
    """A `Radio` value as JSON -> a body tuple (BadMessage if it is not one)."""
    name, body = variant(message)
    if name in ("Reply", "Confirm"):
        want(body is None)
        return (name,)
    if name == "Hello":
        body = as_dict(body)
        base = as_dict(body["base"])
        return ("Hello", as_uint(body["version"]), as_uint(body["robot_type"]),
                (as_uint(base["sensed"]), as_uint(base["hash"], na.U64_MASK)))
    if name == "MapDelta":
        return ("MapDelta", na.read_delta(body))
    if name == "Roster":
        return ("Roster", [read_member(m) for m in as_list(body)])
    if name == "JointStep":
        body = as_dict(body)
        return ("JointStep", as_uint(body["leader"]), [as_uint(m) for m in as_list(body["members"])],
                [read_step(s) for s in as_list(body["steps"])])
    if name == "Tree":
        body = as_dict(body)
        return ("Tree", as_uint(body["root"]), as_uint(body["hops"]), as_opt_uint(body["parent"]))
    if name == "Sensed":
        body = as_dict(body)
        return ("Sensed", as_bool(body["relative"]), [as_uint(i) for i in as_list(body["ids"])])
    if name == "Want":
        return ("Want", [as_uint(i) for i in as_list(body)])
    if name == "Supporting":
        body = as_dict(body)
        return ("Supporting", as_uint(body["supporter"]), as_uint(body["receiver"]))
    raise BadMessage(f"unknown radio message {name!r}")


def member_json(m):
    return {"robot": m[0], "robot_type": m[1], "node": m[2], "goal": na.node_json(m[3]), "finished": m[4]}


def step_json(s):
    return {"robot": s[0], "move_to": s[1], "supports": s[2], "subgoal": s[3]}


def radio_json(body):
    name = body[0]
    if name in ("Reply", "Confirm"):
        return name
    if name == "Hello":
        return {"Hello": {"version": body[1], "robot_type": body[2], "base": {"sensed": body[3][0], "hash": body[3][1]}}}
    if name == "MapDelta":
        return {"MapDelta": na.delta_json(*body[1])}
    if name == "Roster":
        return {"Roster": [member_json(m) for m in body[1]]}
    if name == "JointStep":
        return {"JointStep": {"leader": body[1], "members": list(body[2]), "steps": [step_json(s) for s in body[3]]}}
    if name == "Tree":
        return {"Tree": {"root": body[1], "hops": body[2], "parent": body[3]}}
    if name == "Sensed":
        return {"Sensed": {"relative": body[1], "ids": list(body[2])}}
    if name == "Want":
        return {"Want": list(body[1])}
    if name == "Supporting":
        return {"Supporting": {"supporter": body[1], "receiver": body[2]}}
    raise ValueError(name)


# ---------------------------------------------------------------------------------------------
# Encoded sizes (bincode 2, standard configuration: variable-length integers). The built-in
# agent cuts map deltas into pieces and spreads a round's messages by these sizes.

VARIANT = {"Hello": 0, "Reply": 1, "Confirm": 2, "MapDelta": 3, "Roster": 4, "JointStep": 5, "Tree": 6,
           "Sensed": 7, "Want": 8, "Supporting": 9}


def vlen(value):
    """Bytes of an unsigned varint."""
    if value < 251:
        return 1
    if value < 1 << 16:
        return 3
    if value < 1 << 32:
        return 5
    return 9


def slen(value):
    """Bytes of a signed varint (zigzag)."""
    return vlen(value * 2 if value >= 0 else -value * 2 - 1)


def opt_len(value):
    return 1 if value is None else 1 + vlen(value)


def node_len(node):
    return vlen(node[0]) + 16


def edge_len(edge):
    u, v, cost, support, c_hat = edge
    return (vlen(u) + vlen(v) + vlen(len(cost)) + sum(slen(c) for c in cost) + vlen(len(support))
            + sum(vlen(s) for s in support) + vlen(len(c_hat)) + sum(slen(c) for c in c_hat))


def ids_len(ids):
    return vlen(len(ids)) + sum(vlen(i) for i in ids)


def body_len(body):
    name = body[0]
    n = vlen(VARIANT[name])
    if name == "Hello":
        return n + vlen(body[1]) + vlen(body[2]) + vlen(body[3][0]) + vlen(body[3][1])
    if name == "MapDelta":
        nodes, sensed, edges = body[1]
        return (n + vlen(len(nodes)) + sum(node_len(x) for x in nodes) + ids_len(sensed)
                + vlen(len(edges)) + sum(edge_len(e) for e in edges))
    if name == "Roster":
        return n + vlen(len(body[1])) + sum(
            vlen(m[0]) + vlen(m[1]) + vlen(m[2]) + node_len(m[3]) + 1 for m in body[1])
    if name == "JointStep":
        return n + vlen(body[1]) + ids_len(body[2]) + vlen(len(body[3])) + sum(
            vlen(s[0]) + opt_len(s[1]) + opt_len(s[2]) + vlen(s[3]) for s in body[3])
    if name == "Tree":
        return n + vlen(body[1]) + vlen(body[2]) + opt_len(body[3])
    if name == "Sensed":
        return n + 1 + ids_len(body[2])
    if name == "Want":
        return n + ids_len(body[1])
    if name == "Supporting":
        return n + vlen(body[1]) + vlen(body[2])
    return n


def message_len(to, body):
    return ids_len(to) + body_len(body)


def pieces_of(items, item_bytes):
    """A list split into pieces of about MAX_PIECE_BYTES, given the bytes of one item."""
    per_piece = max(MAX_PIECE_BYTES // max(item_bytes, 1), 1)
    if len(items) <= per_piece:
        return [items] if items else []
    return [items[i:i + per_piece] for i in range(0, len(items), per_piece)]


# ---------------------------------------------------------------------------------------------
# The exchange (agent/src/exchange.rs), one step of it.


class PeerModel:
    """What this robot knows one tree neighbour has, in terms of its own map's local indices."""

    def __init__(self):
        self.listed = False  # the peer's sensed list (its first piece) arrived
        self.list = []  # the ids of that list, until the stars this robot lacks were asked for
        self.sensed = set()  # local nodes the peer has sensed
        self.unknown_sensed = set()  # ids the peer sensed that this robot did not know then
        self.known = set()  # local nodes the peer knows beyond the closure of its sensed set
        self.known_below = 0  # ... and every local node below this
        self.scan = 0  # position in this robot's sensed log up to which the peer was considered
        self.offered = None  # this robot's list went to the peer when its log had this length
        self.wanted = set()  # stars (local nodes) the peer asked for, not sent yet
        self.roster = set()  # roster positions the peer has
        self.roster_scan = 0

    def has_sensed(self, graph, local):
        return local in self.sensed or (bool(self.unknown_sensed) and graph.ids[local] in self.unknown_sensed)

    def knows_node(self, graph, local):
        return (local < self.known_below or local in self.known or self.has_sensed(graph, local)
                or any(self.has_sensed(graph, other) for _, other in graph.edges_at(local)))


class PieceBuilder:
    """A map delta being filled, with what it holds."""

    def __init__(self):
        self.delta_nodes, self.delta_sensed, self.delta_edges = [], [], []
        self.nodes, self.edges = set(), set()
        self.bytes = 0

    def add_node(self, graph, local, lacking):
        if local in self.nodes or all(m.knows_node(graph, local) for m in lacking):
            return
        self.nodes.add(local)
        x, y = graph.points[local]
        self.delta_nodes.append((graph.ids[local], x, y))
        self.bytes += 22

    def empty(self):
        return not (self.delta_nodes or self.delta_sensed or self.delta_edges)

    def finish(self):
        """The delta so far, as (nodes, sensed, edges); the builder starts a new one."""
        delta = (self.delta_nodes, self.delta_sensed, self.delta_edges)
        self.__init__()
        return delta


class Exchange:
    """One step's exchange, from this robot's side. Messages out are (to, body) pairs."""

    def __init__(self, me_info, n_robots, graph, step, version):
        self.me = me_info[0]
        self.step = step
        self.robot_type = me_info[1]
        self.n_robots = n_robots
        self.version = version
        # The digest of the sensed set the step began with, that set's log length, and the
        # number of nodes known then.
        self.base = graph.digest()
        self.base_sensed = len(graph.sensed_log)
        self.base_nodes = len(graph.ids)
        self.heard = {}  # robot -> the base digest of its Hello, or None before it came
        self.links = set()
        self.places = {}  # the latest place each neighbour announced: (root, hops, parent)
        self.place = (self.me, 0, None)
        self.announced = None
        self.peers = {}
        self.asked = {}  # stars asked of a child and not received yet: star id -> child
        self.children = []  # sorted
        self.roster = []  # members, in the order they reached this robot
        self.roster_index = {}  # robot -> position in `roster`
        self.joint = None  # (leader, members, steps) of this step's group
        self.joint_sent = set()
        # Two-phase crossings: the supporters that confirmed their support of this robot, whether
        # it confirmed its own, the confirmations (supporter, receiver) seen, and those to pass
        # on, with the neighbour each came from.
        self.supporters = set()
        self.supporting_sent = False
        self.confirmations = set()
        self.relay = []
        self.queue = deque()  # messages that did not fit a round's airtime: (bytes, (to, body))
        self.bad = 0
        self.stale = 0
        self.add_member(me_info)

    def peer(self, robot):
        model = self.peers.get(robot)
        if model is None:
            model = self.peers[robot] = PeerModel()
        return model

    def group(self):
        """The group as this robot sees it: every roster entry that reached it, by id."""
        return sorted(self.roster_index)

    def member(self, robot):
        i = self.roster_index.get(robot)
        return None if i is None else self.roster[i]

    def add_member(self, info):
        if info[0] in self.roster_index:
            return None
        position = len(self.roster)
        self.roster.append(info)
        self.roster_index[info[0]] = position
        return position

    def valid_robot(self, robot):
        return robot < self.n_robots and robot != self.me

    def take_late(self, graph, sent_step, body):
        """A message from an earlier step (the radio held it back): its stars are merged (they
        are facts), its control content is ignored and counted as stale. From a later step it
        makes no sense."""
        if sent_step > self.step:
            self.bad += 1
            return
        if body[0] == "MapDelta":
            _, rejected = graph.merge(body[1])
            self.bad += rejected
        else:
            self.stale += 1

    def read_inbox(self, inbox):
        """The inbox as (from, sent_step, body); what does not parse counts as bad."""
        out = []
        for heard in inbox:
            try:
                heard = as_dict(heard)
                out.append((as_uint(heard["from"]), as_uint(heard["sent_step"]), read_radio(heard["body"])))
            except (BadMessage, KeyError, TypeError, ValueError) as e:
                na.log(f"bad radio message: {e!r}")
                self.bad += 1
        return out

    # The exchange phase.

    def exchange_round(self, graph, round_no, inbox):
        fresh = []
        if round_no == 0:
            fresh.append(([], ("Hello", self.version, self.robot_type, self.base)))
        replies, confirms = self.receive(graph, self.read_inbox(inbox))
        if replies:
            fresh.append((replies, ("Reply",)))
        if confirms:
            fresh.append((confirms, ("Confirm",)))
        self.update_place(fresh)
        self.update_children()
        self.send_sensed_lists(graph, fresh)
        self.send_wants(graph, fresh)
        self.push_stars(graph, fresh)
        self.push_roster(fresh)
        return self.airtime(fresh)

    def receive(self, graph, inbox):
        replies, confirms = [], []
        for sender, sent_step, body in inbox:
            if not self.valid_robot(sender):
                self.bad += 1
                continue
            if sent_step != self.step:
                self.take_late(graph, sent_step, body)
                continue
            kind = body[0]
            if sender not in self.heard:
                self.heard[sender] = None
            if kind == "Hello" and body[1] == self.version:
                self.heard[sender] = body[3]
            linked = sender in self.links
            if kind == "Hello":
                if body[1] != self.version:
                    self.bad += 1
                elif sender < self.me:
                    replies.append(sender)
            elif kind == "Reply" and sender > self.me:
                self.links.add(sender)
                confirms.append(sender)
            elif kind == "Confirm" and sender < self.me:
                self.links.add(sender)
            elif kind == "Tree":
                _, root, hops, parent = body
                sane = (root <= sender and (root == sender) == (hops == 0) and (root == sender) == (parent is None)
                        and (parent is None or (parent < self.n_robots and parent != sender)))
                if sane:
                    self.places[sender] = (root, hops, parent)
                else:
                    self.bad += 1
            elif kind == "Sensed":
                self.take_sensed_list(graph, sender, body[1], body[2])
            elif kind == "Want" and linked:
                peer = self.peer(sender)
                for node_id in body[1]:
                    local = graph.local.get(node_id)
                    if local is not None and local in graph.sensed:
                        peer.wanted.add(local)
                    else:
                        self.bad += 1
            elif kind == "MapDelta" and linked:
                self.take_stars(graph, sender, body[1])
            elif kind == "Roster" and linked:
                for entry in body[1]:
                    # A robot that does not exist, or an entry contradicting one this robot
                    # holds (its own included): a peer's word against what is known.
                    held = self.member(entry[0])
                    if entry[0] >= self.n_robots or (held is not None and held != entry):
                        self.bad += 1
                        continue
                    position = self.add_member(entry)
                    if position is None:
                        position = self.roster_index[entry[0]]
                    self.peer(sender).roster.add(position)
            else:
                self.bad += 1
        replies.sort()
        confirms.sort()
        return replies, confirms

    def take_sensed_list(self, graph, sender, relative, ids):
        shared_base = relative and self.heard.get(sender) == self.base
        peer = self.peer(sender)
        if not peer.listed:
            peer.listed = True
            if shared_base:
                # Equal bases mean equal maps: the peer has everything this robot had.
                peer.sensed.update(graph.sensed_log[:self.base_sensed])
                peer.known_below = max(peer.known_below, self.base_nodes)
                peer.scan = self.base_sensed
        for node_id in ids:
            local = graph.local.get(node_id)
            if local is not None:
                peer.sensed.add(local)
            else:
                peer.unknown_sensed.add(node_id)
        peer.list.extend(ids)

    def take_stars(self, graph, sender, delta):
        _, rejected = graph.merge(delta)
        self.bad += rejected
        peer = self.peer(sender)
        nodes, sensed, _ = delta
        for node in nodes:
            local = graph.local.get(node[0])
            if local is not None:
                peer.known.add(local)
        for node_id in sensed:
            local = graph.local.get(node_id)
            if local is not None:
                peer.sensed.add(local)
            if self.asked.get(node_id) == sender:
                del self.asked[node_id]

    def update_place(self, out):
        """The parent is the neighbour offering the lowest (root, hops + 1, id); a neighbour
        that announced nothing counts as a root of itself, one that counts this robot as its
        parent is skipped. A changed place is announced."""
        best = (self.me, 0, self.me)
        for neighbour in sorted(self.heard):
            place = self.places.get(neighbour)
            root, hops = (place[0], place[1]) if place is not None else (neighbour, 0)
            if place is not None and place[2] == self.me:
                continue
            candidate = (root, (hops + 1) & na.U32_MAX, neighbour)
            if candidate < best:
                best = candidate
        root, hops, via = best
        self.place = (root, hops, via if via != self.me else None)
        if self.announced != self.place:
            self.announced = self.place
            out.append(([], ("Tree",) + self.place))

    def update_children(self):
        children = sorted(r for r, p in self.places.items() if p[2] == self.me)
        # Stars asked of robots that are no longer children will come down the final tree.
        left = set(self.children) - set(children)
        if left:
            self.asked = {star: child for star, child in self.asked.items() if child not in left}
        self.children = children

    def tree_neighbours(self):
        parent = self.place[2]
        return ([parent] if parent is not None else []) + list(self.children)

    def send_sensed_lists(self, graph, out):
        """This robot's sensed list to every tree neighbour that has not had it: only what is
        beyond the base when both Hellos showed the same base digest, all of it otherwise."""
        targets = [q for q in self.tree_neighbours() if q not in self.peers or self.peers[q].offered is None]
        if not targets:
            return
        relative = [q for q in targets if self.heard.get(q) == self.base]
        full = [q for q in targets if self.heard.get(q) != self.base]
        log = graph.sensed_log
        for to, is_relative, start in ((relative, True, self.base_sensed), (full, False, 0)):
            if not to:
                continue
            ids = sorted(graph.ids[l] for l in log[start:])
            # An empty list says something too: the peer learns this robot has nothing new.
            for piece in pieces_of(ids, 3) or [[]]:
                out.append((list(to), ("Sensed", is_relative, piece)))
        for q in targets:
            self.peer(q).offered = len(log)

    def send_wants(self, graph, out):
        """Asks each child that listed its sensed set for the stars this robot lacks, each star
        of the lowest-id child that listed it."""
        for child in [c for c in self.children if c in self.links]:
            peer = self.peers.get(child)
            if peer is None or not peer.listed or not peer.list:
                continue
            listed, peer.list = peer.list, []
            wanted = []
            for node_id in listed:
                if graph.is_sensed(node_id) or node_id in self.asked:
                    continue
                self.asked[node_id] = child
                wanted.append(node_id)
            for piece in pieces_of(sorted(set(wanted)), 3):
                out.append(([child], ("Want", piece)))

    def push_stars(self, graph, out):
        """Stars to the parent (asked for, or gained after this robot's list) and to the
        children (whatever they lack, in one message for all of them)."""
        log = graph.sensed_log
        log_len = len(log)
        parent = self.place[2]
        if parent is not None and parent in self.links:
            peer = self.peers.get(parent)
            if peer is not None and peer.listed:
                stars = sorted(peer.wanted)
                peer.wanted = set()
                start = max(peer.scan, peer.offered if peer.offered is not None else log_len)
                stars.extend(log[min(start, log_len):])
                peer.scan = log_len
                seen = set()
                stars = [s for s in stars if not peer.has_sensed(graph, s) and not (s in seen or seen.add(s))]
                self.send_stars(graph, stars, [parent], out)
        settled = [c for c in self.children if c in self.links and c in self.peers and self.peers[c].listed]
        if not settled:
            return
        start = min(min(self.peers[c].scan for c in settled), log_len)
        stars = []
        to = set()
        for position in range(start, log_len):
            star = log[position]
            needed = False
            for child in settled:
                peer = self.peers[child]
                if position >= peer.scan and not peer.has_sensed(graph, star):
                    to.add(child)
                    needed = True
            if needed:
                stars.append(star)
        for child in settled:
            self.peers[child].scan = log_len
        if to:
            self.send_stars(graph, stars, sorted(to), out)

    def send_stars(self, graph, stars, to, out):
        """The map deltas carrying `stars` to `to` (in pieces), leaving out what every addressee
        has; records that the addressees have them."""
        if not stars:
            return
        models = [self.peers[q] for q in to]
        piece = PieceBuilder()
        deltas = []
        sent_nodes = set()
        for star in stars:
            lacking = [m for m in models if not m.has_sensed(graph, star)]
            if not lacking:
                continue
            if piece.bytes >= MAX_PIECE_BYTES:
                deltas.append(piece.finish())
            piece.add_node(graph, star, lacking)
            piece.delta_sensed.append(graph.ids[star])
            piece.bytes += 3
            for edge, other in graph.edges_at(star):
                if all(m.has_sensed(graph, other) for m in lacking) or edge in piece.edges:
                    continue
                piece.edges.add(edge)
                piece.add_node(graph, other, lacking)
                info = graph.edges[edge]
                piece.bytes += edge_len(info)
                piece.delta_edges.append(info)
            sent_nodes.update(piece.nodes)
        if not piece.empty():
            deltas.append(piece.finish())
        if not deltas:
            return
        for q in to:
            peer = self.peers[q]
            peer.sensed.update(stars)
            peer.known.update(sent_nodes)
        for delta in deltas:
            out.append((list(to), ("MapDelta", delta)))

    def push_roster(self, out):
        """Roster entries to the tree neighbours that lack them: up to the parent alone, down in
        one message for all children."""
        parent = self.place[2]
        down, down_to = [], []
        for q in [q for q in self.tree_neighbours() if q in self.links]:
            peer = self.peer(q)
            missing = [i for i in range(peer.roster_scan, len(self.roster)) if i not in peer.roster]
            peer.roster_scan = len(self.roster)
            peer.roster.update(missing)
            if not missing:
                continue
            if q == parent:
                for piece in pieces_of([self.roster[i] for i in missing], 40):
                    out.append(([q], ("Roster", piece)))
            else:
                down.extend(missing)
                down_to.append(q)
        if down_to:
            for piece in pieces_of([self.roster[i] for i in sorted(set(down))], 40):
                out.append((list(down_to), ("Roster", piece)))

    def airtime(self, fresh):
        """Sends what fits this round's airtime, oldest first; the rest waits a round."""
        for to, body in fresh:
            self.queue.append((message_len(to, body), (to, body)))
        sent = []
        used = 0
        while self.queue:
            size = self.queue[0][0]
            if sent and used + size > ROUND_BUDGET:
                break
            used += size
            sent.append(self.queue.popleft()[1])
        return sent

    # The plan phase.

    def plan_receive(self, graph, inbox):
        """Takes the joint step, only as the handshakes built the tree: from this robot's
        parent, for the root it leads to (the group's leader)."""
        for sender, sent_step, body in self.read_inbox(inbox):
            if not self.valid_robot(sender):
                self.bad += 1
                continue
            if sent_step != self.step:
                self.take_late(graph, sent_step, body)
                continue
            if body[0] == "JointStep" and sender in self.links:
                _, leader, members, steps = body
                from_tree = sender == self.place[2] and leader == self.place[0]
                if not from_tree or not members or members[0] != leader:
                    self.bad += 1
                    continue
                if self.joint is None:
                    self.joint = (leader, members, steps)
                self.joint_sent.add(sender)
            elif body[0] == "Supporting" and sender in self.links:
                # A confirmation for this robot, or one to pass on toward its receiver.
                _, supporter, receiver = body
                if receiver == self.me:
                    self.supporters.add(supporter)
                elif receiver < self.n_robots and (supporter, receiver) not in self.confirmations:
                    self.confirmations.add((supporter, receiver))
                    self.relay.append((supporter, receiver, sender))
            else:
                self.bad += 1

    def group_joint(self):
        """The member steps of the joint step when it is for this robot's group as it sees it
        (the one it follows), else None."""
        group = self.group()
        joint = self.joint
        if len(group) > 1 and joint is not None and joint[0] == group[0] and joint[1] == group:
            return joint[2]
        return None

    def plan_forward(self, confirm):
        """Passes the joint step on to the children that lack it. With `confirm` (the radio
        holds messages back) a robot that supports another in the joint step it follows confirms
        it, once: to the receiver when linked with it, otherwise to its tree neighbours, who pass
        confirmations on the same way."""
        self.queue.clear()  # whatever the exchange left unsent is stale now
        out = []
        if self.joint is not None:
            to = [c for c in self.children if c in self.links and c not in self.joint_sent]
            if to:
                self.joint_sent.update(to)
                leader, members, steps = self.joint
                out.append((to, ("JointStep", leader, members, steps)))
        steps = self.group_joint()
        if confirm and not self.supporting_sent and steps is not None:
            mine = next((s for s in steps if s[0] == self.me), None)
            if mine is not None and mine[2] is not None:
                self.supporting_sent = True
                self.confirmations.add((self.me, mine[2]))
                self.relay.append((self.me, mine[2], self.me))
        relay, self.relay = self.relay, []
        for supporter, receiver, came_from in relay:
            if receiver in self.links:
                to = [receiver]
            else:
                to = [q for q in self.tree_neighbours() if q != came_from and q in self.links]
            if to:
                out.append((to, ("Supporting", supporter, receiver)))
        return out


# ---------------------------------------------------------------------------------------------
# The robot: Alg. 1 from naive_agent.py, plus the exchange and the joint step.


class TalkingRobot(na.NaiveRobot):
    def __init__(self, setup):
        super().__init__(setup)
        self.version = as_uint(setup["version"])
        self.leads = "--no-lead" not in sys.argv[1:]
        self.exchange = Exchange(self.me_info(), self.n_robots, self.map, 0, self.version)
        # The radio may deliver messages late: risky crossings take two phases.
        self.holds_back = bool(setup.get("radio_holds_back", False))
        self.declined = set()  # crossings (from, to) declined for want of a confirmed support

    def me_info(self):
        return (self.me, self.robot_type, self.node, self.goal, self.finished)

    def begin_step(self):
        # The exchange starts from the map as the step began: the base peers compare.
        self.exchange = Exchange(self.me_info(), self.n_robots, self.map, self.step, self.version)

    def round(self, phase, round_no, inbox):
        exchange = self.exchange
        if phase == "Exchange":
            sent = exchange.exchange_round(self.map, round_no, inbox)
        else:
            exchange.plan_receive(self.map, inbox)
            if round_no == 0 and self.leads:
                self.simple_lead()
            sent = exchange.plan_forward(self.holds_back)
        self.stats["bad_messages"] += exchange.bad
        self.stats["stale_messages"] += exchange.stale
        exchange.bad = exchange.stale = 0
        return [{"to": list(to), "body": radio_json(body)} for to, body in sent]

    def simple_lead(self):
        """If this robot leads its group (the lowest id of two or more), decides the group's
        joint step: each moving member's Alg. 1 step from where it is, to its best candidate on
        the merged map; then, receivers in id order, a member standing on a support node of the
        receiver's risky edge, whose support makes the crossing cheaper, waits and supports it
        (one that would stay anyway first, then the lowest id; each robot in one support at
        most). Waiting costs nothing, so every support saves cost."""
        exchange = self.exchange
        group = exchange.group()
        if len(group) < 2 or group[0] != self.me:
            return
        members = [exchange.member(r) for r in group]
        if all(m[4] for m in members):
            return  # everybody is at its goal, kept as a supporter: nothing to decide
        self.stats["replans_group"] += 1
        plan = {}  # robot -> [move_to, supports, subgoal]
        for robot, robot_type, node, goal, finished in members:
            plan[robot] = [None, None, node]
            if finished or robot_type >= self.n_types or not self.map.knows(node):
                continue
            paths = na.ShortestPaths(self.map, node, robot_type)
            found = na.candidates(self.map, paths, goal[0], (goal[1], goal[2]))
            if found:
                path = paths.path_to(found[0][0])
                plan[robot] = [path[1] if len(path) > 1 else None, None, found[0][0]]
        busy = set()
        info = {m[0]: m for m in members}
        for receiver in group:
            move_to = plan[receiver][0]
            if move_to is None or receiver in busy:
                continue
            _, receiver_type, node, _, _ = info[receiver]
            edge = self.map.edge_between(node, move_to)
            if edge is None or not edge[3]:
                continue  # not risky
            choice = None
            for supporter in group:
                if supporter == receiver or supporter in busy or info[supporter][2] not in edge[3]:
                    continue
                supported = edge[4][receiver_type * self.n_types + info[supporter][1]]
                if supported >= edge[2][receiver_type]:
                    continue  # no saving for this pair of types
                key = (plan[supporter][0] is not None, supporter)
                if choice is None or key < choice:
                    choice = key
            if choice is not None:
                supporter = choice[1]
                busy.update((receiver, supporter))
                plan[supporter][0] = None
                plan[supporter][1] = receiver
        steps = [(r, plan[r][0], plan[r][1], plan[r][2]) for r in group]
        exchange.joint = (self.me, group, steps)

    def act(self):
        """The group's joint step when one came for this robot's group; otherwise Alg. 1 (a
        fallback, counted, when the group has other moving members)."""
        group = self.exchange.group()
        unconfirmed = None  # a crossing of the joint step whose support nobody confirmed, declined
        if len(group) > 1:
            steps = self.exchange.group_joint()
            mine = None if steps is None else next((s for s in steps if s[0] == self.me), None)
            if mine is not None:
                _, move_to, supports, subgoal = mine
                if self.finished:
                    return {"move_to": None, "supports": supports}
                # Two-phase crossings: the supporter may not hold this joint step. Unconfirmed,
                # decide as if alone, once per crossing.
                supporter = next((s[0] for s in steps if s[2] == self.me), None)
                crossing = (self.node, move_to)
                if (self.holds_back and supporter is not None and supporter not in self.exchange.supporters
                        and move_to is not None and crossing not in self.declined):
                    self.declined.add(crossing)
                    unconfirmed = move_to
                else:
                    # Afterwards Alg. 1 keeps heading to the leader's sub-goal while the map
                    # does not change.
                    self.commitment = (subgoal, self.map.version)
                    return {"move_to": move_to, "supports": supports}
            others_moving = any(not m[4] and m[0] != self.me for m in self.exchange.roster)
            if unconfirmed is not None or (others_moving and not self.finished):
                self.stats["fallbacks"] += 1
        action = super().act()
        if unconfirmed is not None and action["move_to"] == unconfirmed:
            # Alone it would make the same crossing unsupported: wait for the confirmation.
            return {"move_to": None, "supports": None}
        return action


if __name__ == "__main__":
    na.serve(TalkingRobot)
