"""peg_in_hole: staged peg-in-hole assembly by feel, learned with PPO and a fuzzy reward.

Importing the package registers the Gymnasium environment of every task of the registry
(:mod:`peg_in_hole.envs.registry`):

- ``PegInHole-Insertion-v1``, ``-Search-v1``, ``-Assembly-v1``: the ``robust`` system's
  insertion, search and whole assembly (:class:`peg_in_hole.envs.InsertionEnv`,
  :class:`~peg_in_hole.envs.SearchEnv`, :class:`~peg_in_hole.envs.assembly.AssemblyEnv`);
- ``PegInHole-Insertion-v0``, ``-Search-v0``, ``-Assembly-v0``: the same tasks under the
  ``paper`` system, which the paper's tables run (Gymnasium calls them out of date because a
  ``-v1`` exists; they are kept on purpose).

Each env truncates its episodes at its own ``task.max_steps`` (docs/tasks.md).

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
