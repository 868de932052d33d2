#!/usr/bin/env python3
"""A greedy policy in numpy: every robot the policy drives heads alone to its goal, or, while its
map holds no path there, to the known node it has not sensed (a frontier node) with the least
path cost plus straight-line distance to the goal. It keeps that sub-goal while its map has not
grown. This is the paper's Alg. 1 with the built-in agent's tie-breaks, so a team of them with
``algo_for_others="naive"`` makes exactly the run of ``hpr run --algo naive`` (the package's
tests check it); in an ``hpr`` team it is a robot that listens (its map grows with its
group's) but does not follow the group's plan.

    python examples/python/greedy_policy.py [SCENARIO.toml] [--algo-for-others naive]

It reads only the observation: no ground truth.
"""

from __future__ import annotations

import argparse
import heapq
import math

import numpy as np

import hpr_sim

COST_SCALE = 1_000_000


def micro(value: float) -> int:
    """A cost in fixed point as the robots hold it (exact: costs are multiples of 10^-6)."""
    return round(value * COST_SCALE)


def rust_round(x: float) -> int:
    """``f64::round``: halves away from zero (Python's round() goes to even)."""
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:  # exact: a - floor(a) loses no bits
        r += 1
    return r if x >= 0 else -r


def shortest_paths(obs: dict):
    """Dijkstra from the robot's node on its map, in fixed point; ties go to the lower
    predecessor id (the built-in agent's rule). Returns (distance, predecessor) by map position."""
    ids = obs["map_nodes"]
    n = len(ids)
    ends = obs["edge_ends"]
    costs = [micro(c) for c in obs["edge_cost"]]
    adjacency: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for (a, b), c in zip(ends.tolist(), costs):
        adjacency[a].append((b, c))
        adjacency[b].append((a, c))
    where = {int(node): i for i, node in enumerate(ids.tolist())}
    source = where[int(obs["node"])]
    dist: list[int | None] = [None] * n
    pred: list[int | None] = [None] * n
    done = [False] * n
    dist[source] = 0
    heap = [(0, int(ids[source]), source)]
    while heap:
        d, node_id, node = heapq.heappop(heap)
        if done[node]:
            continue
        done[node] = True
        for nxt, c in adjacency[node]:
            nd = d + c
            old = dist[nxt]
            better = old is None or nd < old or (nd == old and pred[nxt] is not None and node_id < ids[pred[nxt]])
            if better and not done[nxt]:
                dist[nxt] = nd
                pred[nxt] = node
                heapq.heappush(heap, (nd, int(ids[nxt]), nxt))
    return where, dist, pred


def choose_subgoal(obs: dict, where, dist) -> int | None:
    """The goal if the map reaches it, else the best frontier node; None: nowhere to go."""
    goal = int(obs["goal"])
    if goal in where and dist[where[goal]] is not None:
        return goal
    gx, gy = obs["goal_position"]
    best = None
    for i in np.flatnonzero(obs["map_sensed"] == 0).tolist():
        if dist[i] is None:
            continue
        x, y = obs["map_xy"][i]
        dx, dy = x - gx, y - gy
        score = dist[i] + rust_round(math.sqrt(dx * dx + dy * dy) * COST_SCALE)
        key = (score, int(obs["map_nodes"][i]))
        if best is None or key < best:
            best = key
    return None if best is None else best[1]


class Greedy:
    """The policy: its state is each robot's sub-goal and the map version it was chosen on."""

    def __init__(self):
        self.commitment: dict[str, tuple[int, int]] = {}

    def act(self, agent: str, obs: dict) -> int:
        where, dist, pred = shortest_paths(obs)
        node, version = int(obs["node"]), int(obs["map_version"])
        held = self.commitment.get(agent)
        keep = (
            held is not None
            and held[1] == version
            and held[0] != node
            and held[0] in where
            and dist[where[held[0]]] is not None
        )
        if not keep:
            subgoal = choose_subgoal(obs, where, dist)
            if subgoal is None:
                self.commitment.pop(agent, None)
                return 0
            self.commitment[agent] = (subgoal, version)
        subgoal = self.commitment[agent][0]
        # The first node on the path: walk the predecessors back from the sub-goal.
        at = where[subgoal]
        source = where[node]
        if at == source:
            return 0
        while pred[at] != source:
            at = pred[at]
        first = int(obs["map_nodes"][at])
        options = obs["options"].tolist()
        return options.index(first) + 1

    def __call__(self, observations: dict[str, dict]) -> dict[str, int]:
        return {agent: self.act(agent, obs) for agent, obs in observations.items()}


def play(env, policy) -> float:
    """One episode; returns the team's total cost."""
    observations, _ = env.reset()
    while env.agents:
        observations, *_ = env.step(policy({a: observations[a] for a in env.agents}))
    return env.finish()["total_cost"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", help="a scenario file (default: the built-in one)")
    parser.add_argument("--algo-for-others", default="naive")
    args = parser.parse_args()
    env = hpr_sim.parallel_env(scenario=args.scenario, algo_for_others=args.algo_for_others)
    cost = play(env, Greedy())
    builtin = hpr_sim.run(env.scenario, algo="naive")["total_cost"]
    print(f"greedy policy: total cost {cost:.6f}; built-in naive: {builtin:.6f}")


if __name__ == "__main__":
    main()
