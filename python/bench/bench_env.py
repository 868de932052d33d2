#!/usr/bin/env python3
"""Environment steps per second: hpr_sim against POGEMA on comparable grids.

One environment step moves every agent once; a step is timed with its policy (choosing the
actions from the observations, then `env.step`). Both simulators run on a 64x64 4-neighbour
grid without obstacles (hpr: `generate={"family": "grid", "n_nodes": 4096}`;
POGEMA: `GridConfig(size=64, density=0.0)`), with 64 and 256 agents, and robots that see about
as far: POGEMA's `obs_radius=5` is a window 5 cells each way, hpr's sensing radius is
`sensing_factor x sigma x side` (a ground robot's sigma is 1, an aerial's 1.5), so
`--sensing 0.08` is 5 cells for a ground robot (the default scenario's 0.25 senses 16 cells
around a ground robot, 24 around an aerial one: a quarter of the grid); the radio reaches
`--comm 0.16`, 10 cells (the default 0.5 is 32). Two policies each: random valid moves
(numpy), and each simulator's own planner (POGEMA's `BatchAStarAgent`; hpr's built-in agent,
the observation's `advice`, which is Alg. 1 for `naive` and the group's joint step of Alg. 2
for `hpr`). hpr's figures are given
for its configurations: robots alone (`naive`: sensing, maps and the referee), robots that
talk (`hpr`: the radio, the handshake, the map exchange and Alg. 2 for the groups), with and
without the built-in agent's advice in every observation, and K runs stepped in one call.

    python bench_env.py --sim hpr [--robots 64,256] [--steps 100] [--repeat 3]
    python bench_env.py --sim pogema [--robots 64,256] [--steps 100] [--repeat 3]

scripts/python-bench.sh runs both, each in its own virtual environment (POGEMA pins versions
of gymnasium and numpy that hpr_sim's tests do not use). A benchmark, not a test: the figures
depend on the machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # numpy's BLAS threads would only spin here

import numpy as np  # noqa: E402


def advice_actions(observations, agents):
    return {agent: int(observations[agent]["advice"]) for agent in agents}


def random_actions(rng, observations, agents):
    """A random valid move for every agent, in one batch (stays only where there is no move)."""
    if not agents:
        return {}
    masks = np.stack([observations[a]["action_mask"] for a in agents]).astype(bool)
    masks[:, 0] &= ~masks[:, 1:].any(axis=1)
    scores = np.where(masks, rng.random(masks.shape), -1.0)
    return dict(zip(agents, scores.argmax(axis=1).tolist()))


def bench_hpr(robots, steps, algo, policy, envs, sensing, comm, view) -> tuple[float, int]:
    import hpr_sim

    params = {"sensing_factor": sensing, "comm_factor": comm}
    generate = {"n_nodes": 4096, "family": "grid", "n_robots": robots, "seed": 1, "params": params}
    advice = policy == "advice"
    rng = np.random.default_rng(0)

    def choose(observations, agents):
        if advice:
            return advice_actions(observations, agents)
        return random_actions(rng, observations, agents)

    if envs == 1:
        env = hpr_sim.parallel_env(
            generate=generate, algo_for_others=algo, advice=advice, map_view=view, max_cycles=10 * steps
        )
        observations, _ = env.reset(seed=1)
        done = 0
        t0 = time.perf_counter()
        while done < steps:
            if not env.agents:
                observations, _ = env.reset()
            observations, *_ = env.step(choose(observations, env.agents))
            done += 1
        return done / (time.perf_counter() - t0), done
    vec = hpr_sim.HprVecEnv(envs, generate=generate, algo_for_others=algo, advice=advice, map_view=view, seed=1)
    observations, _ = vec.reset(seed=1)
    done = 0
    t0 = time.perf_counter()
    while done < steps * envs:
        observations, *_ = vec.step([choose(o, a) for o, a in zip(observations, vec.agents)])
        done += envs
    return done / (time.perf_counter() - t0), done


def bench_pogema(robots: int, steps: int, policy: str) -> tuple[float, int]:
    from pogema import BatchAStarAgent, GridConfig, pogema_v0

    config = GridConfig(
        num_agents=robots,
        size=64,
        density=0.0,
        seed=1,
        max_episode_steps=10 * steps,
        obs_radius=5,
        observation_type="POMAPF",
    )
    env = pogema_v0(grid_config=config)
    observations, _ = env.reset()
    rng = np.random.default_rng(0)
    agent = BatchAStarAgent() if policy == "astar" else None
    done = 0
    t0 = time.perf_counter()
    while done < steps:
        if agent is None:
            actions = rng.integers(0, 5, size=robots).tolist()
        else:
            actions = agent.act(observations)
        observations, _, terminated, truncated, _ = env.step(actions)
        done += 1
        if all(terminated) or all(truncated):
            observations, _ = env.reset()
            if agent is not None:
                agent = BatchAStarAgent()
    return done / (time.perf_counter() - t0), done


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim", choices=["hpr", "pogema"], required=True)
    parser.add_argument("--robots", default="64,256")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each case: the median is printed")
    parser.add_argument("--sensing", type=float, default=0.08, help="hpr's sensing factor (0.08: 5 cells)")
    parser.add_argument("--comm", type=float, default=0.16, help="hpr's communication factor (0.16: 10 cells)")
    args = parser.parse_args()
    print(f"# {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    for robots in [int(r) for r in args.robots.split(",")]:
        if args.sim == "pogema":
            import pogema

            for policy in ["random", "astar"]:
                steps = args.steps if policy == "random" else max(10, args.steps // 4)
                rate, n = median_of(args.repeat, lambda: bench_pogema(robots, steps, policy))
                label = f"pogema {pogema.__version__} grid 64x64, {robots} agents, obs_radius 5, policy {policy}"
                print(f"{label}: {rate:9.1f} env steps/s ({n} steps, median of {args.repeat})")
            continue
        cases = [
            ("naive", "random", 1, "full"),
            ("naive", "random", 1, "delta"),
            ("naive", "random", 4, "delta"),
            ("naive", "advice", 1, "full"),
            ("hpr", "random", 1, "full"),
            ("hpr", "advice", 1, "full"),
        ]
        for algo, policy, envs, view in cases:
            steps = args.steps if algo == "naive" else max(10, args.steps // 5)
            rate, n = median_of(
                args.repeat, lambda: bench_hpr(robots, steps, algo, policy, envs, args.sensing, args.comm, view)
            )
            label = (
                f"hpr_sim grid 64x64, {robots} robots, sensing {args.sensing}, comm {args.comm}, "
                f"algo_for_others={algo}, policy {policy}, map_view={view}, {envs} env{'s' if envs > 1 else ''}"
            )
            print(f"{label}: {rate:9.1f} env steps/s ({n} steps, median of {args.repeat})")


def median_of(repeat: int, case) -> tuple[float, int]:
    results = sorted(case() for _ in range(max(1, repeat)))
    return results[len(results) // 2]


if __name__ == "__main__":
    main()
