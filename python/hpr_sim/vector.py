"""K hpr runs stepped in one call: every run's step on the machine's cores, with the GIL
released (the core's ``Batch``), for batched policies and training loops."""

from __future__ import annotations

from typing import Any

from . import _core
from .env import _Run, _Source


class HprVecEnv:
    """``num_envs`` parallel environments (one run each) behind one call per step.

    ``reset(seed)`` resets all (run ``i`` gets ``seed + i``, or the next seeds of each run) and
    returns a list of per-run observation dicts; ``step(actions)`` takes a list of per-run
    action dicts (as ``HprParallelEnv.step``) and returns lists ``(observations, rewards,
    terminations, truncations, infos)``. With ``autoreset`` (default) a run whose policy agents
    are all done is reset within the same call: its observations are those of the new episode's
    start, ``infos[i]["final_observation"]`` the finished one's last, and
    ``infos[i]["episode"]`` its summary (the whole run once its robots are home; the run so
    far, ``interrupted``, when ``max_cycles`` cut it). Runs take every ``num_envs``-th seed: run
    ``i`` starts at ``seed + i``.
    """

    def __init__(
        self,
        num_envs: int,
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
        autoreset: bool = True,
    ):
        if num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        self.num_envs = num_envs
        self.autoreset = autoreset
        self._batch = _core.Batch(num_envs, algo_for_others, solver)
        source = _Source(scenario, generate)
        self._runs = [
            _Run(
                self._batch,
                k,
                source,
                policy_robots,
                None if seed is None else seed + k,
                max_degree,
                max_cycles,
                advice,
                map_view,
                supports,
                record,
            )
            for k in range(num_envs)
        ]
        for k, run in enumerate(self._runs):
            run.stride = num_envs
            if run.first_seed is None and source.generate is None:
                # A fixed scenario: run 0 is the scenario's own run, run k the same with seed + k.
                run.first_seed = (source.make(None).seed + k) % 2**64
        first = self._runs[0]
        self.possible_agents = list(first.possible_agents)
        self.observation_space = first.observation_space
        self.action_space = first.action_space

    @property
    def agents(self) -> list[list[str]]:
        return [list(run.agents) for run in self._runs]

    def reset(self, seed: int | None = None):
        seeds = [None if seed is None else seed + k for k in range(self.num_envs)]
        self._batch.reset([run.plan_reset(s) for run, s in zip(self._runs, seeds)])
        observations, infos = zip(*(run.finish_reset() for run in self._runs))
        return list(observations), list(infos)

    def step(self, actions: list[dict[str, Any]]):
        if len(actions) != self.num_envs:
            raise ValueError(f"{len(actions)} action dicts for {self.num_envs} environments")
        moves = []
        for k, (run, acts) in enumerate(zip(self._runs, actions)):
            if run.agents:
                moves.append((k, run.moves(acts)))
        results = iter(self._batch.step(moves))
        out = ([], [], [], [], [])
        to_reset = []
        for k, (run, acts) in enumerate(zip(self._runs, actions)):
            if not run.agents:
                step = ({}, {}, {}, {}, {})
            else:
                step = run.finish_step(next(results), acts)
            for column, value in zip(out, step):
                column.append(value)
            if self.autoreset and not run.agents:
                to_reset.append(k)
        if to_reset:
            finished = {k: self._runs[k].summary() for k in to_reset}
            self._batch.reset([self._runs[k].plan_reset(None) for k in to_reset])
            for k in to_reset:
                observations, _ = self._runs[k].finish_reset()
                final = out[0][k]
                out[0][k] = observations
                out[4][k] = {**out[4][k], "episode": finished[k], "final_observation": final}
        return out

    def summary(self, k: int) -> dict:
        return self._runs[k].summary()

    def save(self, k: int, folder) -> None:
        """Run k so far as a run folder for ``hpr render`` (needs ``record=True``)."""
        self._runs[k].save(folder)
