#!/usr/bin/env python3
"""A minimal hpr agent: straight to the goal once the map has a path to it, else to the nearest
frontier node (known, never sensed). One JSON message per line in, one answer per line out."""
import heapq, json, sys

PROTOCOL_VERSION = 7  # the version this program speaks; the world refuses another
sensed, cost = set(), {}  # sensed node ids; cost[u][v] = cost of edge u-v for this robot's type
robot_type = goal = here = None


def next_hop():
    """Dijkstra from here; the first node on the cheapest path to the target (None: stay)."""
    dist, prev, heap = {here: 0}, {}, [(0, here)]
    while heap:
        d, u = heapq.heappop(heap)
        for v, c in cost.get(u, {}).items() if d == dist[u] else ():  # skip stale heap entries
            if d + c < dist.get(v, float("inf")):
                dist[v], prev[v] = d + c, u
                heapq.heappush(heap, (d + c, v))
    frontier = sorted((dist[n], n) for n in dist if n not in sensed)
    target = goal if goal in dist else (frontier[0][1] if frontier else None)
    if target is None or target == here:
        return None
    while prev[target] != here:
        target = prev[target]
    return target


for line in sys.stdin:
    message = json.loads(line)
    if message == "Finish":  # the run is over: report (missing counters count as 0) and quit
        print(json.dumps({"Done": {"stats": {}, "map": {}}}), flush=True)
        break
    ((kind, body),) = message.items()
    if kind == "Setup":
        robot_type, goal, here = body["robot_type"], body["goal"]["id"], body["start"]["id"]
        answer = {"Ready": {"version": PROTOCOL_VERSION, "robot": body["robot"]}}
    elif kind == "Observe":  # where the robot is, and what it senses that its map lacks
        here = body["node"]
        sensed.update(body["view"]["sensed"])
        for e in body["view"]["edges"]:
            c = e["cost"][robot_type]  # alone; risky edges cost more (nobody supports us)
            cost.setdefault(e["u"], {})[e["v"]] = cost.setdefault(e["v"], {})[e["u"]] = c
        continue  # Observe wants no answer
    elif kind == "Round":  # radio rounds (talking algorithms only): say nothing
        answer = {"Outbox": {"step": body["step"], "round": body["round"], "radio": []}}
    elif kind == "Act":
        move = None if here == goal else next_hop()
        answer = {"Action": {"step": body["step"], "action": {"move_to": move, "supports": None}}}
    print(json.dumps(answer), flush=True)
