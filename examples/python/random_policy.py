#!/usr/bin/env python3
"""A random policy: every robot the policy drives moves to a random neighbour its map knows each
step (the action mask says which; it stays only where it has none), its teammates are built-in
hpr agents. Shows the
PettingZoo loop, the action mask and what a run reports.

    python examples/python/random_policy.py [SCENARIO.toml] [--seed 0] [--robots 0,1]
"""

from __future__ import annotations

import argparse

import numpy as np

import hpr_sim


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", help="a scenario file (default: the built-in one)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--robots", default="0,1", help="the robots the policy drives")
    parser.add_argument("--max-cycles", type=int, default=200)
    args = parser.parse_args()
    robots = [int(r) for r in args.robots.split(",")]
    env = hpr_sim.parallel_env(
        scenario=args.scenario, policy_robots=robots, algo_for_others="hpr", max_cycles=args.max_cycles
    )
    rng = np.random.default_rng(args.seed)
    observations, _ = env.reset(seed=args.seed)
    returns = {agent: 0.0 for agent in env.agents}
    while env.agents:
        actions = {}
        for agent in env.agents:
            valid = np.flatnonzero(observations[agent]["action_mask"])
            moves = valid[valid != 0]  # action 0 stays
            actions[agent] = int(rng.choice(moves)) if len(moves) else 0
        observations, rewards, terminated, truncated, infos = env.step(actions)
        for agent, reward in rewards.items():
            returns[agent] += reward
    summary = env.finish()
    for agent, total in returns.items():
        print(f"{agent}: return {total:.3f}")
    print(f"team: total cost {summary['total_cost']:.3f} in {summary['steps']} steps, {summary['end_reason']}")


if __name__ == "__main__":
    main()
