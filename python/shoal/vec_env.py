"""``FormationVecEnv``: ``num_envs`` formations of one leader and its followers, stepped together
by the Rust CPU reference, behind the ``gymnasium.vector.VectorEnv`` API.

- Observations and actions are dictionaries keyed by vehicle name: ``leader``, then each
  follower by its side (``left``, ``right``; a second follower on a side is ``left2``, ...). The
  observation space has one ``Box`` per vehicle, with that vehicle's length (``single_observation_space``
  for one formation, ``observation_space`` batched). An action is ``[thrust, rudder]`` in [-1, 1]
  (mapped to 3–13 N and ±20°, see ``contract.json`` of an exported policy).
- ``step`` also accepts one array ``(num_envs, vehicles, 2)`` in vehicle order (no dictionary work).
- Rewards are per vehicle: ``(num_envs, vehicles)``. ``terminations`` and ``truncations`` are kept
  apart (time limit only in truncations).
- Same-step autoreset (``metadata["autoreset_mode"]``): a row that ends is reset in the same call;
  the returned observation is the new episode's first, ``info["final_obs"]`` holds the observation
  of the state it reached (for every row; ``info["_final_obs"]`` marks the rows that ended), and
  ``info["episode"]`` its return per vehicle (``r``) and length (``l``), masked by ``_episode``.
  ``info["events"]`` has the event bits of each row (``EVENTS``).
"""

from __future__ import annotations

import numpy as np
import gymnasium as gym
from gymnasium.vector import AutoresetMode, VectorEnv

from ._shoal import BatchedEnvCore

ROLES = ("leader", "left", "right")

# The event bits of a step (sim::env::event).
EVENTS = {
    "reached": 1,
    "obstacle_collision": 2,
    "auv_collision": 4,
    "left_arena": 8,
    "time_limit": 16,
}


def _vehicle_names(roles):
    names, count = [], {}
    for r in roles:
        base = ROLES[r]
        count[base] = count.get(base, 0) + 1
        names.append(base if count[base] == 1 else f"{base}{count[base]}")
    return names


class FormationVecEnv(VectorEnv):
    """The batched formation environment.

    Args:
        config: a shoal TOML config file (``configs/*.toml``); the embedded default without it.
        num_envs: formations stepped together (default: the config's ``envs``).
        seed: the run seed every random draw is keyed by (default: the config's ``seed``).
        set: ``{"key.path": value}`` or ``["key.path=value", ...]``, as ``trainer --set``.
        threads: worker threads (0 = one per core).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, config=None, num_envs=None, seed=None, set=None, threads=0):
        sets = _sets(set)
        self._core = BatchedEnvCore(
            None if config is None else str(config), num_envs, seed, sets, threads)
        self.num_envs = self._core.num_envs
        self.nveh = self._core.nveh
        self.roles = list(self._core.roles)
        self.vehicles = _vehicle_names(self.roles)
        dims, offs = self._core.obs_dims, self._core.obs_offsets
        self._slices = [slice(o, o + d) for o, d in zip(offs, dims)]
        self.single_observation_space = gym.spaces.Dict({
            name: gym.spaces.Box(-np.inf, np.inf, (d,), np.float32)
            for name, d in zip(self.vehicles, dims)
        })
        self.single_action_space = gym.spaces.Dict({
            name: gym.spaces.Box(-1.0, 1.0, (2,), np.float32) for name in self.vehicles
        })
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(
            self.single_action_space, self.num_envs)
        self.decision_interval = self._core.decision_interval
        self.max_steps = self._core.max_steps
        self._actions = np.zeros((self.num_envs, self.nveh, 2), np.float32)

    @property
    def seed_value(self):
        """The run seed the episodes are keyed by."""
        return self._core.seed

    def config_toml(self):
        """The resolved configuration, as TOML (what ``trainer`` would write to config.toml)."""
        return self._core.config_toml()

    def _split(self, flat):
        return {name: flat[:, s] for name, s in zip(self.vehicles, self._slices)}

    def reset(self, *, seed=None, options=None):
        """Starts every formation afresh; the same ``seed`` gives the same episodes."""
        if isinstance(seed, (list, tuple, np.ndarray)):
            raise ValueError("seed: one run seed for the whole batch (rows are keyed by it)")
        obs = self._core.reset(None if seed is None else int(seed))
        return self._split(obs), {}

    def step(self, actions):
        if isinstance(actions, dict):
            missing = [n for n in self.vehicles if n not in actions]
            if missing:
                raise ValueError(f"actions: no entry for {missing} (keys: {self.vehicles})")
            for v, name in enumerate(self.vehicles):
                self._actions[:, v, :] = actions[name]
            a = self._actions
        else:
            a = np.ascontiguousarray(actions, dtype=np.float32)
        obs, final_obs, reward, term, trunc, events, ep_ret, ep_len = self._core.step(a)
        ended = term | trunc
        info = {
            "final_obs": self._split(final_obs),
            "_final_obs": ended,
            "episode": {"r": ep_ret, "l": ep_len},
            "_episode": ended,
            "events": events,
        }
        return self._split(obs), reward, term, trunc, info

    def close_extras(self, **kwargs):
        self._core = None


def _sets(set_):
    if set_ is None:
        return []
    if isinstance(set_, dict):
        return [f"{k}={_toml_value(v)}" for k, v in set_.items()]
    return [str(s) for s in set_]


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)
