"""hpr_sim's environments: PettingZoo's API and seed tests, Gymnasium's checker, observations in
their space and equal to what the robot knows, and runs through the environment equal to the
built-in runs of ``hpr run --in-process`` (the binary's, when ``HPR_BIN`` names it).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import hpr_sim

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "examples" / "python"))
from greedy_policy import Greedy  # noqa: E402

SCENARIOS = {
    "default": dict(scenario=None),
    "sparse": dict(generate={"n_nodes": 30, "edge_prob": 0.15, "n_robots": 7, "seed": 3}),
    "grid": dict(generate={"n_nodes": 64, "family": "grid", "n_robots": 8, "seed": 5}),
    "grid-short-sight": dict(
        generate={"n_nodes": 100, "family": "grid", "n_robots": 6, "seed": 9, "params": {"sensing_factor": 0.12}}
    ),
    "geometric": dict(generate={"n_nodes": 60, "family": "geometric", "n_robots": 6, "n_types": 3, "seed": 2}),
}


def scenario_of(name: str) -> hpr_sim.Scenario:
    spec = SCENARIOS[name]
    if "generate" in spec:
        return hpr_sim.Scenario.generate(json.dumps(spec["generate"]))
    return hpr_sim.Scenario.builtin("default")


def cli_summary(scenario: hpr_sim.Scenario, algo: str) -> dict:
    """The summary of ``hpr run --in-process`` (the binary named by HPR_BIN), or of the same
    library function the binary calls when it is not given."""
    binary = os.environ.get("HPR_BIN")
    if not binary:
        return hpr_sim.run(scenario, algo=algo)
    with tempfile.TemporaryDirectory(prefix="hpr-sim-test-") as folder:
        path = Path(folder) / "scenario.toml"
        path.write_text(scenario.to_toml())
        out = Path(folder) / "run"
        subprocess.run(
            [binary, "run", str(path), "--in-process", "--algo", algo, "--out", str(out), "-q"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        return json.loads((out / "summary.json").read_text())


def play(env, policy, seed=None):
    observations, _ = env.reset(seed=seed)
    while env.agents:
        observations, *_ = env.step(policy({a: observations[a] for a in env.agents}))
    return env.finish()


def advice(observations):
    return {agent: int(obs["advice"]) for agent, obs in observations.items()}


# PettingZoo and Gymnasium's own tests -----------------------------------------------------------


@pytest.mark.parametrize("algo", ["hpr", "hpr-plus", "naive"])
@pytest.mark.parametrize("name", ["default", "grid"])
def test_parallel_api(name, algo):
    env = hpr_sim.parallel_env(**SCENARIOS[name], algo_for_others=algo)
    parallel_api_test(env, num_cycles=300)


def test_parallel_api_with_some_robots_built_in():
    env = hpr_sim.parallel_env(policy_robots=[1, 4], algo_for_others="hpr")
    assert env.possible_agents == ["robot_1", "robot_4"]
    parallel_api_test(env, num_cycles=300)


@pytest.mark.parametrize("name", ["default", "sparse"])
def test_parallel_seed(name):
    parallel_seed_test(lambda: hpr_sim.parallel_env(**SCENARIOS[name], algo_for_others="eps"), num_cycles=200)


@pytest.mark.parametrize("algo", ["hpr", "naive"])
def test_single_agent_env_passes_gymnasium_checker(algo):
    # naive: a robot alone, whose 1-element arrays must not be shared between observations.
    env = hpr_sim.single_agent_env(robot=2, algo_for_others=algo, max_episode_steps=200)
    check_env(env, skip_render_check=True)


# Observations ------------------------------------------------------------------------------------


def test_observations_are_in_their_space_and_grow_only():
    env = hpr_sim.parallel_env(**SCENARIOS["grid"], algo_for_others="hpr", max_degree=4)
    rng = np.random.default_rng(1)
    observations, _ = env.reset(seed=7)
    seen = {}
    steps = 0
    while env.agents and steps < 60:
        for agent, obs in observations.items():
            space = env.observation_space(agent)
            assert space.contains(obs), f"{agent}: observation outside its space"
            known = set(obs["map_nodes"].tolist())
            assert seen.get(agent, set()) <= known, "a map only grows"
            seen[agent] = known
            assert obs["node"] in known
            if agent in env.agents:
                # A robot still on its way has sensed its node: its options are all its edges.
                assert obs["map_sensed"][list(obs["map_nodes"]).index(obs["node"])] == 1
                assert obs["options"][: int(obs["action_mask"].sum()) - 1].min() >= 0
            assert int(agent.split("_")[1]) in obs["group"].tolist()
        actions = {}
        for agent in env.agents:
            valid = np.flatnonzero(observations[agent]["action_mask"])
            actions[agent] = int(rng.choice(valid))
        observations, rewards, terminated, truncated, infos = env.step(actions)
        for agent, reward in rewards.items():
            assert reward <= 0.0 and reward == -infos[agent]["cost"]
        steps += 1


def test_a_robot_alone_knows_only_what_it_sensed():
    # naive robots never talk: a robot's map is its own observations, so at the start it is
    # its start's neighbourhood, and it hears nobody.
    env = hpr_sim.parallel_env(algo_for_others="naive")
    observations, _ = env.reset()
    for agent, obs in observations.items():
        assert len(obs["heard"]) == 0 and len(obs["links"]) == 0
        assert obs["group"].tolist() == [int(agent.split("_")[1])]
        assert obs["map_sensed"].sum() >= 1
        # Every known edge touches a sensed node.
        sensed = obs["map_sensed"] == 1
        ends = obs["edge_ends"]
        assert np.all(sensed[ends[:, 0]] | sensed[ends[:, 1]])


# The same runs as the command line ---------------------------------------------------------------


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("algo", ["hpr", "hpr-plus", "naive"])
def test_taking_the_advice_is_the_cli_run(name, algo):
    scenario = scenario_of(name)
    env = hpr_sim.parallel_env(scenario=scenario, algo_for_others=algo)
    summary = play(env, advice)
    reference = cli_summary(scenario, algo)
    assert summary["total_cost_micro"] == reference["total_cost_micro"]
    assert summary["steps"] == reference["steps"]
    assert summary["end_reason"] == reference["end_reason"]


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_the_numpy_greedy_policy_is_naive(name):
    # examples/python/greedy_policy.py is Alg. 1 from the observation alone: a team of it is the
    # built-in naive run, step for step and to the micro-unit.
    scenario = scenario_of(name)
    env = hpr_sim.parallel_env(scenario=scenario, algo_for_others="naive")
    summary = play(env, Greedy())
    reference = cli_summary(scenario, "naive")
    assert summary["total_cost_micro"] == reference["total_cost_micro"]
    assert [r["path"] for r in summary["robots"]] == [r["path"] for r in reference["robots"]]


def test_policy_robots_among_built_in_ones():
    # Two greedy robots in an hpr team: the team still gets home, the built-in robots' costs
    # are charged as the world charges them, and the rewards add up to the policy robots' costs.
    env = hpr_sim.parallel_env(**SCENARIOS["sparse"], policy_robots=[0, 3], algo_for_others="hpr")
    observations, _ = env.reset()
    returns = {a: 0.0 for a in env.agents}
    policy = Greedy()
    while env.agents:
        observations, rewards, *_ = env.step(policy({a: observations[a] for a in env.agents}))
        for agent, reward in rewards.items():
            returns[agent] += reward
    summary = env.finish()
    assert summary["end_reason"] == "all_home"
    for agent, total in returns.items():
        robot = int(agent.split("_")[1])
        assert abs(-total - summary["robots"][robot]["cost"]) < 1e-6


def test_same_seed_same_trajectories():
    def trajectory(seed):
        env = hpr_sim.parallel_env(generate={"n_nodes": 40, "edge_prob": 0.12, "n_robots": 6}, algo_for_others="eps")
        rng = np.random.default_rng(seed)
        observations, _ = env.reset(seed=seed)
        while env.agents:
            actions = {a: int(rng.choice(np.flatnonzero(observations[a]["action_mask"]))) for a in env.agents}
            observations, *_ = env.step(actions)
        return env.history(), env.summary()["total_cost_micro"], env.scenario.to_toml()

    a, b, c = trajectory(11), trajectory(11), trajectory(12)
    assert a == b
    assert a[2] != c[2], "another seed generates another graph"


# The vectorized form --------------------------------------------------------------------------


def test_vector_env_steps_like_separate_envs():
    spec = {"generate": {"n_nodes": 30, "edge_prob": 0.15, "n_robots": 5}}
    vec = hpr_sim.HprVecEnv(3, **spec, algo_for_others="hpr", seed=20, autoreset=False)
    singles = [hpr_sim.parallel_env(**spec, algo_for_others="hpr") for _ in range(3)]
    vec_obs, _ = vec.reset(seed=20)
    single_obs = [env.reset(seed=20 + k)[0] for k, env in enumerate(singles)]
    for _ in range(200):
        if not any(vec.agents):
            break
        actions = [advice(o) for o in vec_obs]
        vec_obs, vec_rewards, *_ = vec.step(actions)
        for k, env in enumerate(singles):
            if env.agents:
                single_obs[k], rewards, *_ = env.step(actions[k])
                assert rewards == vec_rewards[k]
    assert not any(vec.agents)
    for k, env in enumerate(singles):
        assert vec.summary(k)["total_cost_micro"] == env.summary()["total_cost_micro"]


def test_vector_env_resets_finished_runs():
    vec = hpr_sim.HprVecEnv(2, algo_for_others="hpr-plus", seed=0)
    observations, _ = vec.reset(seed=0)
    reference = hpr_sim.run(algo="hpr-plus", seed=0)
    episodes = 0
    for _ in range(100):
        observations, rewards, terminated, truncated, infos = vec.step([advice(o) for o in observations])
        for info in infos:
            if "episode" in info:
                episodes += 1
                assert info["episode"]["end_reason"] == "all_home", "the finished run was played out"
                assert set(info["final_observation"]) <= set(vec.possible_agents)
        assert all(len(o) > 0 for o in observations), "a finished run is reset in the same call"
    assert episodes >= 2
    assert vec.summary(0)["n_robots"] == reference["n_robots"]


# Bad input ---------------------------------------------------------------------------------------


def test_a_masked_out_action_stays():
    env = hpr_sim.parallel_env()
    observations, _ = env.reset()
    node = int(observations["robot_0"]["node"])
    masked = int(observations["robot_0"]["action_mask"].sum())  # the first index past the options
    actions = advice(observations)
    actions["robot_0"] = masked
    observations, rewards, terminated, truncated, infos = env.step(actions)
    assert infos["robot_0"]["invalid_action"] and not infos["robot_1"]["invalid_action"]
    assert int(observations["robot_0"]["node"]) == node and rewards["robot_0"] == 0.0


def test_bad_input_is_a_clear_error():
    env = hpr_sim.parallel_env()
    observations, _ = env.reset()
    with pytest.raises(ValueError, match="not in the action space"):
        env.step({"robot_0": 1000})
    with pytest.raises(KeyError, match="robot_99"):
        env.step({"robot_99": 0})
    # Nothing was played: the episode goes on from where it was.
    assert env.step(advice(observations))[0]
    with pytest.raises(ValueError, match="nowhere.toml"):
        hpr_sim.parallel_env(scenario="nowhere.toml")
    with pytest.raises(ValueError, match="n_nodez"):
        hpr_sim.parallel_env(generate={"n_nodez": 10})
    with pytest.raises(ValueError, match="sensing_factr"):
        hpr_sim.parallel_env(generate={"n_nodes": 20, "params": {"sensing_factr": 0.1}})
    with pytest.raises(ValueError, match="unknown algorithm"):
        hpr_sim.parallel_env(algo_for_others="best")
    with pytest.raises(ValueError, match="no robot 9"):
        hpr_sim.parallel_env(policy_robots=[9])
    with pytest.raises(IndexError, match="no robot 999"):
        env._batch.is_failed(0, 999)


def test_an_environment_is_freed():
    import gc
    import weakref

    env = hpr_sim.parallel_env()
    env.observation_space("robot_0"), env.action_space("robot_0")
    gone = weakref.ref(env)
    del env
    gc.collect()
    assert gone() is None


def test_a_bad_scenario_file_names_its_line(tmp_path):
    path = tmp_path / "broken.toml"
    text = hpr_sim.Scenario.builtin("default").to_toml()
    assert "side = 1.0" in text
    path.write_text(text.replace("side = 1.0", "side = -1.0"))
    with pytest.raises(ValueError, match=r"broken\.toml.*side"):
        hpr_sim.parallel_env(scenario=str(path))


def test_delta_observations_add_up_to_the_full_ones():
    spec = dict(generate={"n_nodes": 100, "family": "grid", "n_robots": 5, "seed": 4}, algo_for_others="hpr")
    full = hpr_sim.parallel_env(**spec)
    delta = hpr_sim.parallel_env(**spec, map_view="delta")
    f_obs, _ = full.reset(seed=3)
    d_obs, _ = delta.reset(seed=3)
    built = {a: {k: o[k] for k in ("map_nodes", "map_xy", "map_sensed", "edge_ends", "edge_cost")} for a, o in d_obs.items()}
    for agent in built:
        assert delta.observation_space(agent).contains(d_obs[agent])
    while full.agents:
        for agent, obs in f_obs.items():
            mine = built[agent]
            for key in mine:
                assert np.array_equal(mine[key], obs[key]), (agent, key)
        actions = advice(f_obs)
        f_obs, f_rewards, *_ = full.step(actions)
        d_obs, d_rewards, *_ = delta.step(actions)
        assert f_rewards == d_rewards
        for agent, obs in d_obs.items():
            mine = built[agent]
            for key in mine:
                mine[key] = np.concatenate([mine[key], obs[key]])
            mine["map_sensed"] = np.array(mine["map_sensed"])
            mine["map_sensed"][obs["map_sensed_new"]] = 1
    assert delta.finish()["total_cost_micro"] == full.finish()["total_cost_micro"]


def test_auto_supports_make_a_stay_on_a_support_node_a_support():
    # support-pays: robot 0 walks 0 -> 1 -> 2 across the risky edge 1-2, robot 1 walks 5 -> 6
    # (the support node) and stays there.
    def crossing(supports):
        env = hpr_sim.parallel_env(scenario=hpr_sim.Scenario.builtin("support-pays"), supports=supports, advice=False)
        observations, _ = env.reset()
        assert observations["robot_0"]["options"][0] == 1 and observations["robot_1"]["options"][0] == 6
        observations, *_ = env.step({"robot_0": 1, "robot_1": 1})
        to_2 = int(np.flatnonzero(observations["robot_0"]["options"] == 2)[0]) + 1
        _, rewards, _, _, infos = env.step({"robot_0": to_2, "robot_1": 0})
        return rewards, infos

    alone, alone_infos = crossing("advice")
    supported, infos = crossing("auto")
    assert alone_infos["robot_1"]["supports_given"] == 0
    assert infos["robot_1"]["supports_given"] == 1 and infos["robot_0"]["supports_received"] == 1
    assert supported["robot_0"] > alone["robot_0"], "a supported crossing costs less"


def test_a_recorded_run_is_a_run_folder_hpr_renders(tmp_path):
    env = hpr_sim.parallel_env(**SCENARIOS["sparse"], policy_robots=[0, 2], record=True)
    env.reset()
    policy = Greedy()
    observations = env._run.observe(env.agents)
    while env.agents:
        observations, *_ = env.step(policy({a: observations[a] for a in env.agents}))
    summary = env.finish()
    folder = tmp_path / "run"
    env.save(folder)
    saved = json.loads((folder / "summary.json").read_text())
    assert saved["total_cost_micro"] == summary["total_cost_micro"]
    events = (folder / "events.jsonl").read_text().splitlines()
    assert len(events) == summary["steps"]
    assert sum(json.loads(line)["step_cost_micro"] for line in events) == summary["total_cost_micro"]
    with pytest.raises(ValueError, match="holds a run"):
        env.save(folder)
    with pytest.raises(ValueError, match="record=True"):
        hpr_sim.parallel_env().save(tmp_path / "other")
    binary = os.environ.get("HPR_BIN")
    if binary:
        done = subprocess.run([binary, "render", str(folder)], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert (folder / "replay.html").stat().st_size > 0


def test_the_last_observation_of_a_finished_agent_is_where_it_ended():
    env = hpr_sim.parallel_env()
    observations, _ = env.reset(seed=0)
    seen = {}
    while env.agents:
        observations, _, terminated, truncated, _ = env.step(advice(observations))
        for agent, done in terminated.items():
            if done:
                seen[agent] = observations[agent]
    summary = env.finish()
    for robot in summary["robots"]:
        obs = seen[f"robot_{robot['id']}"]
        assert int(obs["node"]) == robot["goal"] == robot["path"][-1]
        assert int(obs["finished"]) == 1


@pytest.mark.parametrize("algo", ["hpr", "hpr-plus"])
def test_one_robot_home_and_the_run_played_out(algo):
    # The Gymnasium robot gets home; its teammates finish the run (hpr-plus keeps it supporting).
    scenario = hpr_sim.Scenario.builtin("default")
    reference = hpr_sim.run(scenario, algo=algo)
    for robot in range(scenario.n_robots):
        env = hpr_sim.single_agent_env(robot=robot, scenario=scenario, algo_for_others=algo)
        obs, _ = env.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(int(obs["advice"]))
            done = terminated or truncated
        summary = env.summary()
        assert (summary["end_reason"], summary["steps"]) == (reference["end_reason"], reference["steps"])
        assert summary["total_cost_micro"] == reference["total_cost_micro"]


def test_seeds_unseeded_resets_and_bad_seeds():
    gen = {"n_nodes": 30, "edge_prob": 0.2, "n_robots": 4, "seed": 5}
    env = hpr_sim.parallel_env(generate=gen)
    env.reset()
    first = (env.seed, env.scenario.to_toml())
    env.reset()
    assert env.seed == 6 and env.scenario.to_toml() != first[1], "an unseeded reset draws the next graph"
    vec = hpr_sim.HprVecEnv(3, generate=gen)
    vec.reset()
    assert [run.seed for run in vec._runs] == [5, 6, 7]
    for bad in (-1, 2**64, 1.5, "3"):
        with pytest.raises(ValueError, match="seed"):
            env.reset(seed=bad)
    # A refused seed changed nothing: the episode goes on, and an unseeded reset still works.
    assert env.seed == 6
    env.reset()
    assert env.seed == 7
