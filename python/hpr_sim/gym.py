"""A Gymnasium environment for one robot: the policy drives it, its teammates are built-in
agents of ``algo_for_others`` (and speak for it on the radio, as in every hpr run)."""

from __future__ import annotations

from typing import Any

import gymnasium

from . import _core
from .env import _Run, _Source, agent_name


class HprSingleAgentEnv(gymnasium.Env):
    """One robot of an hpr run as a ``gymnasium.Env``; make it with :func:`hpr_sim.single_agent_env`.

    Observation, action and reward are those of the robot's agent in the parallel environment.
    The episode terminates when the robot is home; it is truncated when the run ends otherwise
    or after ``max_episode_steps``. Once the robot is home the rest of the run (its teammates
    still on their way) is played out by the core, so :meth:`summary` is the whole run's.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        robot: int = 0,
        scenario=None,
        generate: dict | None = None,
        algo_for_others: str = "hpr",
        solver: str = "rhoca",
        seed: int | None = None,
        max_episode_steps: int | None = None,
        max_degree: int | None = None,
        advice: bool = True,
        map_view: str = "full",
        supports: str = "advice",
        record: bool = False,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError("hpr_sim renders no frames: render_mode must be None")
        self._batch = _core.Batch(1, algo_for_others, solver)
        self._run = _Run(
            self._batch, 0, _Source(scenario, generate), [robot], seed, max_degree, max_episode_steps, advice, map_view, supports, record
        )
        self.agent = agent_name(robot)
        self.observation_space = self._run.observation_space
        self.action_space = self._run.action_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._batch.reset([self._run.plan_reset(seed)])
        observations, infos = self._run.finish_reset()
        if self.agent not in observations:
            # The robot starts at its goal (or failed at once): an episode of no steps.
            observations = self._run.observe([self.agent])
        return observations[self.agent], infos.get(self.agent, {})

    def step(self, action: Any):
        if not self._run.agents:
            raise RuntimeError("the episode is over: reset() first")
        actions = {self.agent: action}
        (result,) = self._batch.step([(0, self._run.moves(actions))])
        obs, rewards, terminated, truncated, infos = self._run.finish_step(result, actions)
        a = self.agent
        return obs[a], rewards[a], terminated[a], truncated[a], infos[a]

    def summary(self) -> dict:
        """The run's summary so far (``summary.json`` of ``hpr run``)."""
        return self._run.summary()

    def save(self, folder) -> None:
        """The run so far as a run folder for ``hpr render`` (needs ``record=True``)."""
        self._run.save(folder)

    def history(self) -> list[dict]:
        return list(self._run.history)
