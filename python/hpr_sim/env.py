"""The PettingZoo environment: one hpr run, some robots moved by a policy, the rest built in.

Everything the world does in ``hpr run`` it does here: sensing, the radio (communication groups,
the handshake and the map exchange, which every robot's built-in agent speaks on its behalf),
Alg. 2 for the groups (led by their lowest id, whoever drives the members), the referee and the
costs. A policy only chooses each step's move of the robots it drives.
"""

from __future__ import annotations

import json
import operator
import os
from typing import Any

from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _core, _obs

STAY = 0


def checked_seed(seed) -> int:
    """A seed as the core takes it: an integer from 0 to 2**64 - 1."""
    try:
        value = operator.index(seed)
    except TypeError:
        raise ValueError(f"a seed is an integer, not {seed!r}") from None
    if not 0 <= value < 2**64:
        raise ValueError(f"a seed is from 0 to 2**64 - 1, not {value}")
    return value


def agent_name(robot: int) -> str:
    return f"robot_{robot}"


class _Source:
    """Where a run's scenario comes from: a file, a Scenario, or the generator (a new graph for
    every seed)."""

    def __init__(self, scenario, generate: dict | None):
        if scenario is not None and generate is not None:
            raise ValueError("give scenario= or generate=, not both")
        self.generate = dict(generate) if generate is not None else None
        if self.generate is not None:
            self._fixed = None
        elif isinstance(scenario, _core.Scenario):
            self._fixed = scenario
        elif scenario is None:
            self._fixed = _core.Scenario.builtin("default")
        elif isinstance(scenario, (str, os.PathLike)):
            self._fixed = _core.Scenario.load(os.fspath(scenario))
        else:
            raise TypeError(f"scenario must be a path or an hpr_sim.Scenario, not {type(scenario).__name__}")

    def make(self, seed: int | None) -> _core.Scenario:
        """The scenario of an episode seeded with ``seed`` (also the run's seed)."""
        if self.generate is None:
            return self._fixed
        config = dict(self.generate)
        if seed is not None:
            config["seed"] = int(seed)
        return _core.Scenario.generate(json.dumps(config))

    def default_max_degree(self, first: _core.Scenario) -> int:
        if self.generate is None:
            return max(1, first.max_degree)
        if self.generate.get("family") == "grid":
            return 4
        return max(1, first.n_nodes - 1)

    def edge_bound(self, first: _core.Scenario) -> int:
        if self.generate is None:
            return first.n_edges
        return max(1, first.n_nodes * (first.n_nodes - 1) // 2)


class _Run:
    """One run of a batch (slot ``k``), seen as a PettingZoo parallel environment."""

    def __init__(
        self,
        batch,
        k: int,
        source: _Source,
        policy_robots,
        seed: int | None,
        max_degree: int | None,
        max_cycles: int | None,
        advice: bool = True,
        map_view: str = "full",
        supports: str = "advice",
        record: bool = False,
    ):
        self.batch, self.k, self.source = batch, k, source
        self.record = bool(record)
        self.advice = bool(advice)
        if supports not in ("advice", "auto"):
            raise ValueError(f'supports must be "advice" or "auto", not {supports!r}')
        self.auto_supports = supports == "auto"
        if map_view not in ("full", "delta"):
            raise ValueError(f'map_view must be "full" or "delta", not {map_view!r}')
        self.delta = map_view == "delta"
        self.first_seed = None if seed is None else checked_seed(seed)
        self.stride = 1
        first = source.make(seed)
        self.shape = (first.n_nodes, first.n_robots, first.n_types)
        n_nodes, n_robots, n_types = self.shape
        if policy_robots is None:
            policy_robots = range(n_robots)
        self.policy = sorted({int(r) for r in policy_robots})
        for r in self.policy:
            if not 0 <= r < n_robots:
                raise ValueError(f"policy_robots: there is no robot {r} (the scenario has {n_robots})")
        self.max_degree = int(max_degree) if max_degree is not None else source.default_max_degree(first)
        self.max_cycles = max_cycles
        self.possible_agents = [agent_name(r) for r in self.policy]
        self.robot_of = {agent_name(r): r for r in self.policy}
        self.observation_space = _obs.observation_space(
            n_nodes, source.edge_bound(first), n_robots, n_types, self.max_degree, self.advice, self.delta
        )
        self.action_space = spaces.Discrete(self.max_degree + 1)
        self.agents: list[str] = []
        self.scenario = None
        self.seed = None
        self.cycles = 0
        self.maps: dict[int, dict] = {}
        self.held: dict[int, tuple] = {}
        self.history: list[dict] = []
        self.invalid: set[str] = set()

    # Reset -------------------------------------------------------------------------------------

    def next_seed(self, seed) -> int | None:
        if seed is not None:
            return checked_seed(seed)
        if self.seed is None and self.first_seed is not None:
            return self.first_seed
        if self.source.generate is None:
            # A fixed scenario: the same run again (the scenario's own seed, or the last one).
            return self.seed
        # Generated: the next graph (run k of a batch of K takes every K-th seed from its own).
        if self.seed is None:
            return (checked_seed(self.source.generate.get("seed", 0)) + self.k) % 2**64
        return (self.seed + self.stride) % 2**64

    def plan_reset(self, seed):
        """What ``Batch.reset`` needs for this run's next episode; ``finish_reset`` commits it."""
        next_seed = self.next_seed(seed)
        scenario = self.source.make(next_seed)
        shape = (scenario.n_nodes, scenario.n_robots, scenario.n_types)
        if shape != self.shape:
            raise ValueError(
                f"seed {self.seed} gives {shape[0]} nodes, {shape[1]} robots, {shape[2]} types; "
                f"the environment's spaces are for {self.shape}"
            )
        self.pending = (next_seed, scenario)
        driven = [False] * scenario.n_robots
        for r in self.policy:
            driven[r] = True
        # A group's joint step serves a built-in robot or an advice; with neither, no leader
        # plans (the exchange still runs).
        group_plans = self.advice or not all(driven)
        return (self.k, scenario, driven, next_seed, group_plans, self.auto_supports, self.record)

    def finish_reset(self):
        self.seed, self.scenario = self.pending
        self.goals = [goal for (_, _, goal) in self.scenario.robots()]
        self.cycles = 0
        self.maps.clear()
        self.held.clear()
        self.history = []
        asked = {robot for (robot, *_rest) in self.batch.asked(self.k)}
        self.agents = [agent_name(r) for r in self.policy if r in asked]
        return self.observe(self.agents), {a: {} for a in self.agents}

    # Step ----------------------------------------------------------------------------------------

    def moves(self, actions: dict[str, Any]) -> list[tuple[int, int]]:
        """The core's moves for these actions: the node each robot moves to, -1 to stay."""
        if not self.agents:
            raise RuntimeError("the episode is over: reset() first")
        live = set(self.agents)
        asked = {robot: options for (robot, _node, options, _advice) in self.batch.asked(self.k)}
        moves = []
        self.invalid = set()
        for agent, action in actions.items():
            if agent not in self.robot_of:
                raise KeyError(f"no agent {agent!r} (the agents are {self.possible_agents})")
            if agent not in live:
                continue
            robot = self.robot_of[agent]
            index = int(action)
            if not 0 <= index <= self.max_degree:
                raise ValueError(f"{agent}: action {action!r} is not in the action space (0..{self.max_degree})")
            options = asked.get(robot)
            if options is None:
                continue
            if 1 <= index <= len(options):
                moves.append((robot, options[index - 1]))
            else:
                # Stay; an index past the robot's options (masked out) stays too, and the
                # step's info says so (`invalid_action`).
                moves.append((robot, -1))
                if index != STAY:
                    self.invalid.add(agent)
        # A live agent without an action stays; robots no policy drives any more (home,
        # kept as supporters) follow their built-in agent.
        given = {robot for robot, _ in moves}
        for agent in self.agents:
            robot = self.robot_of[agent]
            if robot in asked and robot not in given and agent not in actions:
                moves.append((robot, -1))
        return moves

    def finish_step(self, result: dict, actions: dict[str, Any]):
        acting = list(self.agents)
        self.cycles += 1
        over = result["over"]
        costs = result["costs"]
        positions = result["positions"]
        violations: dict[int, list[str]] = {}
        for step, robot, what in result["violations"]:
            violations.setdefault(robot, []).append(f"step {step}: {what}")
        step_played = result["steps"][0] if result["steps"] else None
        rewards, terminated, truncated, infos = {}, {}, {}, {}
        for agent in acting:
            robot = self.robot_of[agent]
            failed = self.batch.is_failed(self.k, robot)
            home = bool(positions) and positions[robot] == self.goals[robot]
            rewards[agent] = -float(costs[robot])
            terminated[agent] = home or failed
            truncated[agent] = not terminated[agent] and (
                over or (self.max_cycles is not None and self.cycles >= self.max_cycles)
            )
            infos[agent] = {
                "step": step_played,
                "cost": float(costs[robot]),
                "supports_given": int(result["supports_given"][robot]),
                "supports_received": int(result["supports_received"][robot]),
                "violations": violations.get(robot, []),
                "failed": failed,
                "invalid_action": agent in self.invalid,
            }
            self.history.append(
                {
                    "step": step_played,
                    "agent": agent,
                    "robot": robot,
                    "action": int(actions.get(agent, STAY)),
                    "node": int(positions[robot]) if positions else None,
                    "cost": float(costs[robot]),
                    "supports_given": infos[agent]["supports_given"],
                    "supports_received": infos[agent]["supports_received"],
                    "home": home,
                }
            )
        observations = self.observe(acting)
        for agent in acting:
            infos[agent]["action_mask"] = observations[agent]["action_mask"]
        self.agents = [a for a in acting if not (terminated[a] or truncated[a])]
        # A robot home (or failed) goes back to its built-in agent, which keeps it supporting
        # where its team keeps finished robots; once no agent is left, the core plays the rest.
        done = [self.robot_of[a] for a in acting if terminated[a]]
        if done:
            self.batch.release(self.k, done)
        return observations, rewards, terminated, truncated, infos

    # Observations --------------------------------------------------------------------------------

    def observe(self, agents: list[str]) -> dict[str, dict]:
        robots = [self.robot_of[a] for a in agents]
        raws = self.batch.observations(self.k, robots, [self.held.get(r) for r in robots], self.advice)
        out = {}
        for agent, robot, raw in zip(agents, robots, raws):
            obs, the_map = _obs.read(raw, self.maps.get(robot), self.max_degree, self.advice, self.delta)
            self.maps[robot] = the_map
            self.held[robot] = tuple(raw["map_size"])
            out[agent] = obs
        return out

    def summary(self) -> dict:
        return json.loads(self.batch.summary_json(self.k))

    def save(self, folder) -> None:
        if not self.record:
            raise ValueError("this environment does not record its runs: make it with record=True")
        self.batch.write_run(self.k, os.fspath(folder))


class HprParallelEnv(ParallelEnv):
    """One hpr run as a PettingZoo ``ParallelEnv``; make it with :func:`hpr_sim.parallel_env`.

    Agents are ``robot_<id>`` for the robots the policy drives. An action is ``0`` (stay) or
    ``i`` (move to ``obs["options"][i - 1]``, a neighbour of the robot's node in its map);
    ``obs["action_mask"]`` marks the valid ones, ``obs["advice"]`` (with ``advice=True``) is
    the action the built-in agent would take; a masked-out action stays (``info["invalid_action"]``). The reward is minus the cost the world charged the robot for the step. An
    agent terminates when its robot is home (or failed) and is truncated when the run ends
    otherwise (stalled, the step limit, ``max_cycles``).
    """

    metadata = {"name": "hpr_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        scenario=None,
        generate: dict | None = None,
        algo_for_others: str = "hpr",
        policy_robots=None,
        solver: str = "rhoca",
        seed: int | None = None,
        max_cycles: int | None = None,
        max_degree: int | None = None,
        advice: bool = True,
        map_view: str = "full",
        supports: str = "advice",
        record: bool = False,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("hpr_sim renders no frames: render_mode must be None (hpr render draws a run)")
        self.render_mode = None
        self._batch = _core.Batch(1, algo_for_others, solver)
        source = _Source(scenario, generate)
        self._run = _Run(
            self._batch, 0, source, policy_robots, seed, max_degree, max_cycles, advice, map_view, supports, record
        )
        self.algo_for_others = algo_for_others
        self.possible_agents = list(self._run.possible_agents)
        self.agents = []

    @property
    def max_cycles(self):
        return self._run.max_cycles

    @max_cycles.setter
    def max_cycles(self, value):
        self._run.max_cycles = value

    def observation_space(self, agent):
        # The same object every time (PettingZoo's tests check it; seeding works on it).
        return self._run.observation_space

    def action_space(self, agent):
        return self._run.action_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        self._batch.reset([self._run.plan_reset(seed)])
        observations, infos = self._run.finish_reset()
        self.agents = list(self._run.agents)
        return observations, infos

    def step(self, actions: dict[str, Any]):
        moves = self._run.moves(actions)
        (result,) = self._batch.step([(0, moves)])
        out = self._run.finish_step(result, actions)
        self.agents = list(self._run.agents)
        return out

    # What a run gives beyond PettingZoo's API ---------------------------------------------------

    @property
    def scenario(self) -> _core.Scenario:
        """The scenario of the current episode."""
        return self._run.scenario

    @property
    def seed(self) -> int | None:
        """The seed of the current episode (``None``: the scenario's own)."""
        return self._run.seed

    @property
    def is_over(self) -> bool:
        """Whether the run itself is over (built-in robots included)."""
        return self._batch.is_over(0)

    def summary(self) -> dict:
        """The run's summary so far, as ``hpr run`` writes it in ``summary.json``."""
        return self._run.summary()

    def save(self, folder) -> None:
        """Writes the run so far as a run folder (``scenario.toml``, ``summary.json``,
        ``events.jsonl``, the robots' maps included) that ``hpr render FOLDER`` replays. Needs
        ``record=True``; a folder that holds a run is refused."""
        self._run.save(folder)

    def history(self) -> list[dict]:
        """One row per step and agent (step, agent, robot, action, node after, cost, supports,
        home): ``pandas.DataFrame(env.history())``."""
        return list(self._run.history)

    def finish(self, policy=None) -> dict:
        """Plays the run to its end and returns its summary: the policy's robots still on their
        way follow ``policy(observations) -> actions``, or without one their built-in agents
        (``algo_for_others``)."""
        if policy is not None:
            observations = self._run.observe(self.agents)
            while self.agents:
                observations, *_ = self.step(policy({a: observations[a] for a in self.agents}))
        while not self.is_over:
            # Robots given no move follow their built-in agents (robots home and kept as
            # supporters too), to the end of the run.
            self._batch.step([(0, [])])
        self.agents = []
        self._run.agents = []
        return self.summary()

    def close(self):
        pass
