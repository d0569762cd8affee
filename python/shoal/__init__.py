"""shoal from Python: the batched formation environment as a Gymnasium ``VectorEnv``, trained
policies, and the open-loop REMUS simulator, all on the same Rust code as the ``trainer`` CLI.

>>> import shoal
>>> env = shoal.FormationVecEnv(num_envs=4096, seed=0)
>>> obs, info = env.reset()
>>> obs["leader"].shape   # (4096, observation length of the leader)

Every value error from the Rust side (a config key, a policy folder, a schedule) is a
``ValueError`` carrying the one-line message the CLI prints.
"""

from ._shoal import random_actions, version
from .policy import Policy
from .simulate import simulate
from .vec_env import FormationVecEnv, ROLES

__all__ = ["FormationVecEnv", "Policy", "ROLES", "random_actions", "simulate", "version"]
__version__ = version()
