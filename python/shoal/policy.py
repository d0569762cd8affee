"""Trained policies: ``Policy.load(dir)`` reads a shipped policy folder (``policies/approach1``),
a run directory (its best checkpoint on validation, else its latest) or one checkpoint, and
``act(role, obs)`` gives the deterministic actions, as ``trainer eval`` computes them.
"""

from __future__ import annotations

import numpy as np

from ._shoal import PolicyCore

_ROLES = {"leader": 0, "left": 1, "right": 2}


class Policy:
    """A trained three-role policy (leader, left followers, right followers)."""

    def __init__(self, core):
        self._core = core

    @classmethod
    def load(cls, path):
        return cls(PolicyCore(str(path)))

    @property
    def role_dims(self):
        """Observation length of each role: leader, left, right."""
        return dict(zip(_ROLES, self._core.role_dims))

    @property
    def steps(self):
        """Batched steps it trained for."""
        return self._core.steps

    def config_toml(self):
        """The configuration it was trained with (TOML); build its environment with it."""
        return self._core.config_toml()

    def act(self, role, obs):
        """Actions ``(rows, 2)`` in [-1, 1] for ``obs`` ``(rows, dim)`` (or one ``(dim,)`` row) of
        ``role``: ``"leader"``, ``"left"``, ``"right"`` or a vehicle name such as ``"left2"``."""
        name = role.rstrip("0123456789") if isinstance(role, str) else role
        if isinstance(name, str):
            if name not in _ROLES:
                raise ValueError(f"role: expected one of {list(_ROLES)} (got {role!r})")
            r = _ROLES[name]
        else:
            r = int(name)
        x = np.ascontiguousarray(obs, dtype=np.float32)
        one = x.ndim == 1
        y = self._core.act(r, x[None, :] if one else x)
        return y[0] if one else y

    def act_all(self, env, obs):
        """The actions of every vehicle of ``env`` (a ``FormationVecEnv``) for its observation
        dictionary, as one ``(num_envs, vehicles, 2)`` array for ``env.step``."""
        out = np.empty((env.num_envs, env.nveh, 2), np.float32)
        for v, (name, r) in enumerate(zip(env.vehicles, env.roles)):
            out[:, v, :] = self._core.act(r, np.ascontiguousarray(obs[name]))
        return out
