"""peg_in_hole: staged peg-in-hole assembly by feel, learned with PPO and a fuzzy reward.

Importing the package registers the Gymnasium environment of every task of the registry
(:mod:`peg_in_hole.envs.registry`):

- ``PegInHole-Insertion-v0``: :class:`peg_in_hole.envs.InsertionEnv`.
- ``PegInHole-Search-v0``: :class:`peg_in_hole.envs.SearchEnv`.

Each env truncates its episodes at its own ``task.max_steps``.

MuJoCo's warnings go to the ``peg_in_hole.mujoco`` logger (:mod:`peg_in_hole.logs`), not to a
``MUJOCO_LOG.TXT`` in the working folder.

Offscreen rendering defaults to EGL (``MUJOCO_GL=egl``, headless); set ``MUJOCO_GL`` before
the import to choose another backend.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

from peg_in_hole.envs.registry import ENV_IDS, ROBUST_ENV_IDS, TASKS, register_envs
from peg_in_hole.logs import route_mujoco_warnings
from peg_in_hole.rewards import insertion_fuzzy_reward, search_fuzzy_reward

__version__ = "0.1.0"

route_mujoco_warnings()  # MuJoCo's warnings to logging, not MUJOCO_LOG.TXT in the working folder
register_envs()

__all__ = [
    "ENV_IDS",
    "ROBUST_ENV_IDS",
    "TASKS",
    "__version__",
    "insertion_fuzzy_reward",
    "search_fuzzy_reward",
]
