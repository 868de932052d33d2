"""hpr from Python: heterogeneous robot teams on graphs with risky edges (HPR-TCGRE).

- :func:`parallel_env`: a PettingZoo ``ParallelEnv`` whose agents are the robots a policy
  drives, the others built-in agents (``algo_for_others``);
- :func:`single_agent_env`: a Gymnasium ``Env`` for one robot;
- :class:`HprVecEnv`: K runs stepped in one call, across the cores, without the GIL;
- :class:`Scenario` and :func:`run`: scenarios and whole runs of built-in agents
  (``hpr run --in-process``).

docs/python.md in the repository is the tutorial and lists every observation field.
"""

from __future__ import annotations

import json

from . import _core
from ._core import PROTOCOL_VERSION, Scenario
from .env import HprParallelEnv
from .gym import HprSingleAgentEnv
from .vector import HprVecEnv

__all__ = [
    "PROTOCOL_VERSION",
    "HprParallelEnv",
    "HprSingleAgentEnv",
    "HprVecEnv",
    "Scenario",
    "algorithms",
    "parallel_env",
    "run",
    "single_agent_env",
]


def parallel_env(**kwargs) -> HprParallelEnv:
    """A PettingZoo parallel environment of one hpr run.

    scenario: a scenario file (``.toml``, TCGRE ``.json``) or a :class:`Scenario`; or
    generate: the generator's settings (``{"n_nodes": 64, "family": "grid", "n_robots": 8}``;
        each seed is a new graph);
    neither: the built-in default scenario (the paper's 20 nodes and 7 robots).
    algo_for_others: the built-in algorithm of the robots the policy does not drive, and the
        exchange every robot speaks (default ``hpr``);
    policy_robots: the robot ids the policy drives (default: all);
    solver, seed, max_cycles, max_degree (the action space's neighbours; default the
        scenario's largest degree);
    advice: whether observations carry ``advice``, the action the robot's built-in agent would
        take (default True; computing it is most of a step's work);
    map_view: ``"full"`` (default: each observation holds the robot's whole map) or ``"delta"``
        (only what the map gained since the robot's previous observation, for a policy that
        keeps its own map: a step then costs what is new, not the map's size);
    supports: ``"advice"`` (default: a driven robot supports when its action is its advice's)
        or ``"auto"`` (a driven robot that stays also supports, where it can, a teammate of its
        group crossing a risky edge from one of whose support nodes it stands);
    record: keep every step's events, so that ``env.save(folder)`` writes a run folder that
        ``hpr render`` replays (default False).
    """
    return HprParallelEnv(**kwargs)


def single_agent_env(robot: int = 0, **kwargs) -> HprSingleAgentEnv:
    """A Gymnasium environment in which the policy drives robot ``robot`` and its teammates are
    built-in agents (arguments as :func:`parallel_env`; ``max_episode_steps`` for a cap)."""
    return HprSingleAgentEnv(robot=robot, **kwargs)


def run(scenario=None, algo: str = "hpr", solver: str = "rhoca", seed: int | None = None) -> dict:
    """A whole run of built-in agents in this process, as ``hpr run --in-process`` makes it: its
    summary (``summary.json``)."""
    if scenario is None:
        scenario = Scenario.builtin("default")
    elif not isinstance(scenario, Scenario):
        scenario = Scenario.load(str(scenario))
    return json.loads(_core.run(scenario, algo, solver, seed))


def algorithms() -> list[tuple[str, str]]:
    """The built-in algorithms: ``(name, one line)``."""
    return list(_core.algorithms())
