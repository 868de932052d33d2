"""Observations: the space of one robot's observation and the reader of what the core sends.

The core (``hpr_sim._core``) sends each observation as a dict of scalars and little-endian
``bytes``; :func:`read` turns it into numpy arrays of fixed dtypes, keeping a robot's map arrays
from its previous observation while its map has not grown (``map_version``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

# The map's arrays: sent only when the robot's map grew since the caller's copy.
MAP_KEYS = (
    "map_nodes",
    "map_xy",
    "map_sensed",
    "edge_ends",
    "edge_cost",
    "edge_risky",
    "edge_c_hat",
    "support",
)

_I64 = np.dtype("<i8")
_F64 = np.dtype("<f8")
_I8 = np.dtype("i1")


def observation_space(
    n_nodes: int, n_edges: int, n_robots: int, n_types: int, max_degree: int, advice: bool, delta: bool = False
) -> spaces.Dict:
    """The space of one robot's observation (docs/python.md lists every field); ``advice``
    only with ``advice``, ``map_sensed_new`` only with ``delta``."""
    big = np.iinfo(np.int64).max

    def seq(space):
        return spaces.Sequence(space, stack=True)

    flag = spaces.Box(0, 1, shape=(), dtype=np.int8)
    fields = {
        "node": spaces.Discrete(n_nodes),
        "goal": spaces.Discrete(n_nodes),
        "type": spaces.Discrete(n_types),
        "step": spaces.Box(0, big, shape=(), dtype=np.int64),
        "position": spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64),
        "goal_position": spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64),
        "finished": spaces.Discrete(2),
        "options": spaces.Box(-1, n_nodes - 1, shape=(max_degree,), dtype=np.int64),
        "action_mask": spaces.Box(0, 1, shape=(max_degree + 1,), dtype=np.int8),
        "advice": spaces.Discrete(max_degree + 1),
        "map_version": spaces.Box(0, big, shape=(), dtype=np.int64),
        "map_nodes": seq(spaces.Discrete(n_nodes)),
        "map_xy": seq(spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)),
        "map_sensed": seq(flag),
        "edge_ends": seq(spaces.Box(0, n_nodes - 1, shape=(2,), dtype=np.int64)),
        "edge_cost": seq(spaces.Box(0, np.inf, shape=(), dtype=np.float64)),
        "edge_risky": seq(flag),
        "edge_c_hat": seq(spaces.Box(0, np.inf, shape=(n_types,), dtype=np.float64)),
        "support": seq(spaces.Box(0, max(n_nodes, n_edges) - 1, shape=(2,), dtype=np.int64)),
        "heard": seq(spaces.Discrete(n_robots)),
        "links": seq(spaces.Discrete(n_robots)),
        "group": seq(spaces.Discrete(n_robots)),
        "group_type": seq(spaces.Discrete(n_types)),
        "group_node": seq(spaces.Discrete(n_nodes)),
        "group_goal": seq(spaces.Discrete(n_nodes)),
        "group_finished": seq(flag),
    }
    if not advice:
        del fields["advice"]
    if delta:
        fields["map_sensed_new"] = seq(spaces.Discrete(n_nodes))
    return spaces.Dict(fields)


def _ids(raw: bytes) -> np.ndarray:
    return np.frombuffer(raw, dtype=_I64)


def _flags(raw: bytes) -> np.ndarray:
    # CPython keeps one object for each 1-byte `bytes`: an array over it would be shared by
    # every observation that holds that byte.
    array = np.frombuffer(raw, dtype=_I8)
    return array.copy() if len(raw) == 1 else array


def _empty_map(n_types: int) -> dict:
    return {
        "map_nodes": np.zeros(0, dtype=_I64),
        "map_xy": np.zeros((0, 2), dtype=_F64),
        "map_sensed": np.zeros(0, dtype=_I8),
        "edge_ends": np.zeros((0, 2), dtype=_I64),
        "edge_cost": np.zeros(0, dtype=_F64),
        "edge_risky": np.zeros(0, dtype=_I8),
        "edge_c_hat": np.zeros((0, n_types), dtype=_F64),
        "support": np.zeros((0, 2), dtype=_I64),
    }


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def read_map(raw: dict, n_types: int) -> dict:
    """The map's arrays of a raw observation that carries them."""
    return {
        "map_nodes": _ids(raw["map_nodes"]),
        "map_xy": np.frombuffer(raw["map_xy"], dtype=_F64).reshape(-1, 2),
        "map_sensed": _flags(raw["map_sensed"]),
        "edge_ends": _ids(raw["edge_ends"]).reshape(-1, 2),
        "edge_cost": np.frombuffer(raw["edge_cost"], dtype=_F64),
        "edge_risky": _flags(raw["edge_risky"]),
        "edge_c_hat": np.frombuffer(raw["edge_c_hat"], dtype=_F64).reshape(-1, n_types),
        "support": _ids(raw["support"]).reshape(-1, 2),
    }


def read(
    raw: dict, held_map: dict | None, max_degree: int, advice: bool, delta: bool = False
) -> tuple[dict, dict | None]:
    """One observation from the core's dict, and the map arrays it holds. The core sends only
    what the map gained since ``held_map`` (``map_from``), nothing when it did not grow: the
    arrays are ``held_map``'s with that appended. ``advice`` when the environment gives it.
    Every observation holds arrays of its own, which a caller may keep; the map's are read-only
    (the environment builds the next ones from them: ``np.array(a)`` is a copy to change).

    With ``delta`` the map's arrays hold only what it gained since the previous observation
    (``map_sensed_new``: the positions of the nodes sensed since, old ones among them), and
    nothing is held."""
    base = raw["map_from"]
    if delta:
        if base is None:
            arrays = _empty_map(raw["n_types"])
            sensed_new = np.zeros(0, dtype=np.int64)
        else:
            arrays = read_map(raw, raw["n_types"])
            sensed_new = _ids(raw["sensed_new"])
        the_map = None
        arrays = {**arrays, "map_sensed_new": sensed_new}
    elif base is None:
        if held_map is None:
            raise RuntimeError("the core left a map out that the environment does not hold")
        the_map = held_map
        arrays = {key: _frozen(value.copy()) for key, value in held_map.items()}
    elif tuple(base) == (0, 0, 0):
        the_map = arrays = {key: _frozen(value) for key, value in read_map(raw, raw["n_types"]).items()}
    else:
        if held_map is None:
            raise RuntimeError("the core sent part of a map that the environment does not hold")
        gained = read_map(raw, raw["n_types"])
        the_map = {key: np.concatenate([held_map[key], gained[key]]) for key in MAP_KEYS}
        the_map["map_sensed"][_ids(raw["sensed_new"])] = 1
        for value in the_map.values():
            _frozen(value)
        arrays = the_map
    options = _ids(raw["options"])
    if len(options) > max_degree:
        raise ValueError(
            f"robot {raw['robot']} at node {raw['node']} has {len(options)} neighbours, more than the "
            f"action space's max_degree={max_degree}: make the environment with a larger max_degree"
        )
    padded = np.full(max_degree, -1, dtype=np.int64)
    padded[: len(options)] = options
    mask = np.zeros(max_degree + 1, dtype=np.int8)
    mask[: len(options) + 1] = 1
    obs = {
        "node": np.int64(raw["node"]),
        "goal": np.int64(raw["goal"]),
        "type": np.int64(raw["type"]),
        "step": np.asarray(raw["step"], dtype=np.int64),
        "position": np.asarray(raw["position"], dtype=np.float64),
        "goal_position": np.asarray(raw["goal_position"], dtype=np.float64),
        "finished": np.int64(1 if raw["finished"] else 0),
        "options": padded,
        "action_mask": mask,
        "map_version": np.asarray(raw["map_version"], dtype=np.int64),
        **arrays,
        "heard": _ids(raw["heard"]),
        "links": _ids(raw["links"]),
        "group": _ids(raw["group"]),
        "group_type": _ids(raw["group_type"]),
        "group_node": _ids(raw["group_node"]),
        "group_goal": _ids(raw["group_goal"]),
        "group_finished": _flags(raw["group_finished"]),
    }
    if advice:
        # A robot not asked to act (home, or the run over) is advised to stay.
        obs["advice"] = np.int64(raw.get("advice", 0))
    return obs, the_map
