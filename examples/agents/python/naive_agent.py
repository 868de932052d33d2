#!/usr/bin/env python3
"""A robot that plans alone: the paper's Alg. 1, exactly as hpr's built-in agent runs it.

Run every robot with it and the run is byte for byte the one of `--algo naive`:

    hpr run SCENARIO --algo naive --agent-cmd "python3 examples/agents/python/naive_agent.py"

Standard library only (Python 3.11). The world talks to this program over stdin/stdout, one
JSON message per line (docs/agent-protocol.md); whatever the program writes to stderr goes to
the robot's log (`hpr logs RUN --agent I`).

What makes the run identical to the built-in agent is following its rules to the letter; each
rule is marked RULE below:

- the partial map accepts and rejects exactly what the built-in one does (`PartialMap.merge`),
  and its *version* changes exactly when it grows;
- shortest paths are Dijkstra with the same tie-breaks (`ShortestPaths`);
- the candidate list and its order (`candidates`), with distances rounded to fixed point as
  the Rust code rounds them (`cost_from_f64`);
- the commitment rule: keep heading to the chosen sub-goal while the map has not changed
  (`NaiveRobot.individual`);
- the counters and map sizes reported at the end (`NaiveRobot.done`), which the summary
  prints.

`talking_agent.py` imports this module and adds the radio exchange.
"""

import heapq
import json
import math
import sys
import time

# The protocol version this program speaks (answered in `Ready`; the world refuses another).
PROTOCOL_VERSION = 7

# Costs are fixed-point integers: COST_SCALE units per cost unit. Python ints are exact.
COST_SCALE = 1_000_000
I64_MAX = (1 << 63) - 1
I64_MIN = -(1 << 63)
U32_MAX = (1 << 32) - 1
U64_MASK = (1 << 64) - 1


def log(*parts):
    """A line in the robot's log (stderr)."""
    print(*parts, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# Fixed point and digests: ports of tcgre::cost_from_f64 and protocol::rng::stream_seed.


def cost_from_f64(value):
    """RULE: `(value * 10^6).round() as i64` in Rust: round half AWAY from zero (Python's
    round() rounds half to even, and floor(x + 0.5) is wrong just below one half), then a
    saturating cast (NaN gives 0)."""
    x = value * float(COST_SCALE)
    if math.isnan(x):
        return 0
    if math.isinf(x):
        return I64_MAX if x > 0 else I64_MIN
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:  # exact: a - floor(a) loses no bits
        r += 1
    r = r if x >= 0 else -r
    return max(I64_MIN, min(I64_MAX, r))


def distance(a, b):
    """Euclidean distance of two points, as Rust computes it: `(dx.powi(2) + dy.powi(2)).sqrt()`."""
    dx = a[0] - b[0]
    dy = a[1] - b[1]
    return math.sqrt(dx * dx + dy * dy)


def stream_seed(seed, tag, index):
    """protocol::rng::stream_seed (splitmix64 mixing), in 64-bit wrapping arithmetic."""
    x = seed ^ ((tag * 0x9E3779B97F4A7C15) & U64_MASK) ^ ((index * 0xD1B54A32D192ED03) & U64_MASK)
    for _ in range(2):
        x = (x + 0x9E3779B97F4A7C15) & U64_MASK
        z = x
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & U64_MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & U64_MASK
        x = z ^ (z >> 31)
    return x


def digest_term(node_id):
    """What one sensed node adds to a map's digest (protocol::Digest::add)."""
    return stream_seed(node_id, 0x005E75ED, 0)


# ---------------------------------------------------------------------------------------------
# Reading messages. The world's messages are well formed; a peer's (talking_agent.py) may not
# be. Every reader raises BadMessage on anything that is not the Rust type it stands for.


class BadMessage(Exception):
    pass


def want(condition, what="malformed message"):
    if not condition:
        raise BadMessage(what)


def as_uint(value, top=U32_MAX):
    want(type(value) is int and 0 <= value <= top, f"not an unsigned integer: {value!r}")
    return value


def as_int(value):
    want(type(value) is int and I64_MIN <= value <= I64_MAX, f"not an integer: {value!r}")
    return value


def as_float(value):
    # serde_json reads an integer as a float too.
    want(type(value) in (int, float), f"not a number: {value!r}")
    return float(value)


def as_bool(value):
    want(type(value) is bool, f"not a bool: {value!r}")
    return value


def as_list(value):
    want(type(value) is list, f"not a list: {value!r}")
    return value


def as_dict(value):
    want(type(value) is dict, f"not an object: {value!r}")
    return value


def as_opt_uint(value):
    return None if value is None else as_uint(value)


def variant(message):
    """An externally tagged enum value: `"Unit"` or `{"Name": body}`; returns (name, body)."""
    if type(message) is str:
        return message, None
    want(type(message) is dict and len(message) == 1, f"not an enum value: {message!r}")
    ((name, body),) = message.items()
    return name, body


def read_node(d):
    """NodeInfo -> (id, x, y)."""
    d = as_dict(d)
    return (as_uint(d["id"]), as_float(d["x"]), as_float(d["y"]))


def read_edge(d):
    """EdgeInfo -> (u, v, cost, support, c_hat) with tuples."""
    d = as_dict(d)
    return (
        as_uint(d["u"]),
        as_uint(d["v"]),
        tuple(as_int(c) for c in as_list(d["cost"])),
        tuple(as_uint(s) for s in as_list(d["support"])),
        tuple(as_int(c) for c in as_list(d["c_hat"])),
    )


def read_delta(d):
    """MapDelta -> (nodes, sensed, edges)."""
    d = as_dict(d)
    return (
        [read_node(n) for n in as_list(d["nodes"])],
        [as_uint(s) for s in as_list(d["sensed"])],
        [read_edge(e) for e in as_list(d["edges"])],
    )


def node_json(node):
    return {"id": node[0], "x": node[1], "y": node[2]}


def edge_json(edge):
    u, v, cost, support, c_hat = edge
    return {"u": u, "v": v, "cost": list(cost), "support": list(support), "c_hat": list(c_hat)}


def delta_json(nodes, sensed, edges):
    return {"nodes": [node_json(n) for n in nodes], "sensed": list(sensed), "edges": [edge_json(e) for e in edges]}


# ---------------------------------------------------------------------------------------------
# The partial map (agent/src/map.rs).


def edge_is_well_formed(edge, n_types):
    """RULE (EdgeInfo::is_well_formed): endpoints ordered, one cost per type, costs
    non-negative, a support set exactly when there are supported costs, one supported cost per
    pair of types."""
    u, v, cost, support, c_hat = edge
    return (
        u < v
        and len(cost) == n_types
        and all(c >= 0 for c in cost)
        and (len(support) == 0) == (len(c_hat) == 0)
        and (len(c_hat) == 0 or len(c_hat) == n_types * n_types)
        and all(c >= 0 for c in c_hat)
        and all(s < U32_MAX for s in support)
    )


class PartialMap:
    """What one robot knows of the graph. It only grows.

    Every known node has a *local index*: the order in which it became known. The built-in map
    keeps the same indices, and they decide orders the exchange depends on (the sensed log,
    the edges at a node: the latest first). Alg. 1 itself only compares node ids.
    """

    def __init__(self, n_types):
        self.n_types = n_types
        self.ids = []  # local index -> node id
        self.points = []  # local index -> (x, y)
        self.local = {}  # node id -> local index
        self.sensed = set()  # local indices of sensed nodes
        self.sensed_log = []  # local indices, in the order they were sensed
        self.digest_sensed = 0  # the digest of the sensed set: its size ...
        self.digest_hash = 0  # ... and the wrapping sum of digest_term(id)
        self.edges = []  # edge index -> (u, v, cost, support, c_hat), as received
        self.ends = []  # edge index -> (local u, local v)
        self.adjacent = []  # local index -> [(edge index, other local)], in the order added
        self.pairs = {}  # (local u, local v) -> edge index
        self.version = 0

    def merge(self, delta):
        """Merges a delta (nodes, sensed, edges); returns (grew, rejected).

        RULE: nodes first (a node with a coordinate that is not finite is rejected; a known
        node is left as it is), then edges (rejected when an endpoint is unknown or the edge is
        malformed; a known edge is skipped), then sensed nodes (rejected when unknown). The
        version changes exactly when something new was added."""
        nodes, sensed, edges = delta
        grew = False
        rejected = 0
        for node_id, x, y in nodes:
            if not (math.isfinite(x) and math.isfinite(y)):
                rejected += 1
                continue
            if node_id not in self.local:
                self.local[node_id] = len(self.ids)
                self.ids.append(node_id)
                self.points.append((x, y))
                self.adjacent.append([])
                grew = True
        for edge in edges:
            a = self.local.get(edge[0])
            b = self.local.get(edge[1])
            if a is None or b is None or not edge_is_well_formed(edge, self.n_types):
                rejected += 1
                continue
            if (a, b) in self.pairs:
                continue
            index = len(self.edges)
            self.pairs[(a, b)] = index
            self.edges.append(edge)
            self.ends.append((a, b))
            self.adjacent[a].append((index, b))
            self.adjacent[b].append((index, a))
            grew = True
        for node_id in sensed:
            local = self.local.get(node_id)
            if local is None:
                rejected += 1
                continue
            if local not in self.sensed:
                self.sensed.add(local)
                self.sensed_log.append(local)
                self.digest_sensed += 1
                self.digest_hash = (self.digest_hash + digest_term(node_id)) & U64_MASK
                grew = True
        if grew:
            self.version += 1
        return grew, rejected

    def digest(self):
        return (self.digest_sensed, self.digest_hash)

    def knows(self, node_id):
        return node_id in self.local

    def is_sensed(self, node_id):
        local = self.local.get(node_id)
        return local is not None and local in self.sensed

    def point(self, node_id):
        local = self.local.get(node_id)
        return None if local is None else self.points[local]

    def edge_between(self, a_id, b_id):
        """The edge joining two nodes, as (u, v, cost, support, c_hat), or None."""
        a, b = self.local.get(a_id), self.local.get(b_id)
        index = self.pairs.get((a, b), self.pairs.get((b, a)))
        return None if index is None else self.edges[index]

    def edges_at(self, local):
        """(edge index, other local end) of the edges at a local node, the latest first (the
        order of the built-in map's adjacency lists)."""
        return reversed(self.adjacent[local])

    def frontier(self):
        """Known but never sensed: the only sub-goal candidates besides the goal."""
        return [self.ids[l] for l in range(len(self.ids)) if l not in self.sensed]

    def counts(self):
        return {"nodes": len(self.ids), "sensed": len(self.sensed_log), "edges": len(self.edges)}


# ---------------------------------------------------------------------------------------------
# Alg. 1 (agent/src/planner.rs).


class ShortestPaths:
    """Dijkstra from `source` with one robot type's costs (`cost[robot_type]` of each edge).

    RULE: the heap is keyed (cost, node id, local index), so equal costs pop the lower node id
    first; a node's predecessor is replaced on an equal cost only by a lower node id, and
    only while the node is not settled."""

    def __init__(self, graph, source_id, robot_type):
        self.graph = graph
        n = len(graph.ids)
        self.dist = [None] * n
        self.pred = [None] * n
        done = [False] * n
        self.source = graph.local.get(source_id)
        heap = []
        if self.source is not None:
            self.dist[self.source] = 0
            heap.append((0, source_id, self.source))
        ids = graph.ids
        while heap:
            d, node_id, node = heapq.heappop(heap)
            if done[node]:
                continue
            done[node] = True
            for edge, nxt in graph.edges_at(node):
                nd = d + graph.edges[edge][2][robot_type]
                old = self.dist[nxt]
                better = old is None or nd < old or (
                    nd == old and self.pred[nxt] is not None and node_id < ids[self.pred[nxt]]
                )
                if better and not done[nxt]:
                    self.dist[nxt] = nd
                    self.pred[nxt] = node
                    heapq.heappush(heap, (nd, ids[nxt], nxt))

    def cost_to(self, node_id):
        local = self.graph.local.get(node_id)
        return None if local is None else self.dist[local]

    def path_to(self, target_id):
        """The node ids from the source to `target_id`, both included (None: unreachable)."""
        if self.cost_to(target_id) is None or self.source is None:
            return None
        node = self.graph.local[target_id]
        path = [target_id]
        while node != self.source:
            node = self.pred[node]
            if node is None:
                return None
            path.append(self.graph.ids[node])
        path.reverse()
        return path


def candidates(graph, paths, goal_id, goal_point):
    """RULE: `[goal]` if the goal is known and reachable; else every reachable frontier node,
    scored c1 + c2 (c1 the path cost, c2 the straight-line distance to the goal in fixed point),
    sorted by score, then node id. Returns [(node, c1, c2)]."""
    c1 = paths.cost_to(goal_id)
    if c1 is not None and graph.knows(goal_id):
        return [(goal_id, c1, 0)]
    found = []
    for node in graph.frontier():
        c1 = paths.cost_to(node)
        if c1 is None:
            continue
        c2 = cost_from_f64(distance(graph.point(node), goal_point))
        found.append((node, c1, c2))
    found.sort(key=lambda c: (c[1] + c[2], c[0]))
    return found


class NaiveRobot:
    """One robot after `Setup`: its map, where it is, and its commitment."""

    def __init__(self, setup):
        self.setup = setup
        self.me = as_uint(setup["robot"])
        self.robot_type = as_uint(setup["robot_type"])
        self.n_types = as_uint(setup["n_types"])
        self.n_robots = as_uint(setup["n_robots"])
        self.start = read_node(setup["start"])
        self.goal = read_node(setup["goal"])
        self.goal_point = (self.goal[1], self.goal[2])
        self.algo = setup.get("algo")
        self.finished_robots_support = bool(setup.get("finished_robots_support", False))
        self.map = PartialMap(self.n_types)
        self.node = self.start[0]
        self.step = 0
        self.observed = None  # the step whose first Observe came
        self.finished = False
        # (sub-goal, map version it was chosen on): kept while the map does not change.
        self.commitment = None
        self.stats = {
            "replans_individual": 0,
            "replans_group": 0,
            "bad_messages": 0,
            "fallbacks": 0,
            "planning_us": 0,
            "stale_messages": 0,
        }

    # The world's messages.

    def observe(self, step, node, delta):
        """RULE: the first Observe of a step begins it (a large observation comes in pieces);
        a robot on its goal is finished. What the map rejects counts as bad messages."""
        if self.observed != step:
            self.observed = step
            self.step = step
            self.node = node
            self.finished = node == self.goal[0]
            self.begin_step()
        _, rejected = self.map.merge(delta)
        self.stats["bad_messages"] += rejected

    def begin_step(self):
        """A new step began (the talking agent starts its exchange here)."""

    def round(self, phase, round_no, inbox):
        """A communication round: a naive robot says nothing (naive runs have none)."""
        return []

    def act(self):
        """RULE: a robot on its goal stays (it is done); otherwise Alg. 1. (With `--algo
        oracle` the world computed every action with full knowledge: follow the script.)"""
        if self.algo == "oracle":
            script = self.setup.get("script") or []
            return script[self.step] if self.step < len(script) else {"move_to": None, "supports": None}
        if self.finished:
            return {"move_to": None, "supports": None}
        return {"move_to": self.individual(), "supports": None}

    def individual(self):
        """Alg. 1. RULE (the commitment): keep the sub-goal while the map version is the one it
        was chosen on, it is not where the robot stands, and it is reachable; otherwise choose
        the best candidate (each choice counts as a re-plan; no candidate: stay). Returns the
        next node on the shortest path to the sub-goal."""
        paths = ShortestPaths(self.map, self.node, self.robot_type)
        keep = (
            self.commitment is not None
            and self.commitment[1] == self.map.version
            and self.commitment[0] != self.node
            and paths.cost_to(self.commitment[0]) is not None
        )
        if not keep:
            found = candidates(self.map, paths, self.goal[0], self.goal_point)
            if not found:
                self.commitment = None
                return None
            self.commitment = (found[0][0], self.map.version)
            self.stats["replans_individual"] += 1
        path = paths.path_to(self.commitment[0])
        if path is None or len(path) < 2:
            return None
        return path[1]

    def done(self):
        return {"Done": {"stats": dict(self.stats), "map": self.map.counts()}}


# ---------------------------------------------------------------------------------------------
# The conversation with the world.


def empty_done():
    stats = dict.fromkeys(
        ["replans_individual", "replans_group", "bad_messages", "fallbacks", "planning_us", "stale_messages"], 0
    )
    return {"Done": {"stats": stats, "map": {"nodes": 0, "sensed": 0, "edges": 0}}}


class Agent:
    """Turns the world's messages into calls on a robot and its answers into messages. Before
    `Setup` it answers neutrally (an empty outbox, staying, empty counters). Nothing the world
    or a peer says can crash it: what makes no sense is counted as a bad message."""

    def __init__(self, robot_class):
        self.robot_class = robot_class
        self.robot = None
        self.bad_before_setup = 0

    def count_bad(self, why):
        log(f"bad message: {why}")
        if self.robot is not None:
            self.robot.stats["bad_messages"] += 1
        else:
            self.bad_before_setup += 1

    def handle(self, message):
        """One message from the world; returns the answer, or None when it wants none."""
        name, body = variant(message)
        if name == "Setup":
            setup = as_dict(body)
            if setup.get("version") != PROTOCOL_VERSION:
                log(f"the world speaks protocol version {setup.get('version')}, this agent {PROTOCOL_VERSION}")
            self.robot = self.robot_class(setup)
            self.robot.stats["bad_messages"] += self.bad_before_setup
            return {"Ready": {"version": PROTOCOL_VERSION, "robot": self.robot.me}}
        if name == "Observe":
            body = as_dict(body)
            step, node, delta = as_uint(body["step"]), as_uint(body["node"]), read_delta(body["view"])
            if self.robot is not None:
                self.robot.observe(step, node, delta)
            return None
        if name == "Round":
            body = as_dict(body)
            step, round_no = as_uint(body["step"]), as_uint(body["round"])
            answer = {"Outbox": {"step": step, "round": round_no, "radio": []}}
            try:
                phase = body["phase"]
                want(phase in ("Exchange", "Plan"), f"unknown phase {phase!r}")
                inbox = as_list(body["inbox"])
                if self.robot is not None:
                    t0 = time.perf_counter_ns()
                    answer["Outbox"]["radio"] = self.robot.round(phase, round_no, inbox)
                    if phase == "Plan" and round_no == 0:
                        self.robot.stats["planning_us"] += (time.perf_counter_ns() - t0) // 1000
            except (BadMessage, KeyError, TypeError, ValueError) as e:
                self.count_bad(f"round: {e!r}")
            return answer
        if name == "Act":
            step = as_uint(as_dict(body)["step"])
            action = {"move_to": None, "supports": None}
            if self.robot is not None:
                t0 = time.perf_counter_ns()
                action = self.robot.act()
                self.robot.stats["planning_us"] += (time.perf_counter_ns() - t0) // 1000
            return {"Action": {"step": step, "action": action}}
        if name == "Finish":
            return self.robot.done() if self.robot is not None else empty_done()
        raise BadMessage(f"unknown message {name!r}")


def serve(robot_class):
    """Reads one JSON message per line from stdin; writes one JSON line per answer."""
    agent = Agent(robot_class)
    out = sys.stdout
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            answer = agent.handle(json.loads(line))
        except (BadMessage, KeyError, TypeError, ValueError, IndexError) as e:
            # Something the world should never send. Answer what can be answered so that the
            # world is not left waiting.
            agent.count_bad(f"{e!r} in {line[:200]}")
            answer = neutral_answer(line)
        if answer is not None:
            out.write(json.dumps(answer, separators=(",", ":")) + "\n")
            out.flush()
            if "Done" in answer:
                return


def neutral_answer(line):
    """The neutral answer to a message that could not be handled, if it wants one."""
    try:
        name, body = variant(json.loads(line))
        if name == "Round":
            return {"Outbox": {"step": body.get("step", 0), "round": body.get("round", 0), "radio": []}}
        if name == "Act":
            return {"Action": {"step": body.get("step", 0), "action": {"move_to": None, "supports": None}}}
        if name == "Finish":
            return empty_done()
    except Exception:
        pass
    return None


if __name__ == "__main__":
    serve(NaiveRobot)
