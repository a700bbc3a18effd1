"""peg_in_hole: staged peg-in-hole assembly by feel, learned with PPO and a fuzzy reward.

Importing the package registers its Gymnasium environments:

- ``PegInHole-Search-v0``: :class:`peg_in_hole.envs.SearchEnv`.
- ``PegInHole-Insertion-v0``: :class:`peg_in_hole.envs.InsertionEnv`.

Offscreen rendering defaults to EGL (``MUJOCO_GL=egl``, headless); set ``MUJOCO_GL`` before
the import to choose another backend.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco

import gymnasium

from peg_in_hole.rewards import insertion_fuzzy_reward, search_fuzzy_reward

__version__ = "0.1.0"

ENV_IDS = ("PegInHole-Search-v0", "PegInHole-Insertion-v0")
"""The registered environment ids."""

if "PegInHole-Search-v0" not in gymnasium.registry:
    gymnasium.register(
        id="PegInHole-Search-v0",
        entry_point="peg_in_hole.envs.search:SearchEnv",
        max_episode_steps=20,
    )
if "PegInHole-Insertion-v0" not in gymnasium.registry:
    gymnasium.register(
        id="PegInHole-Insertion-v0",
        entry_point="peg_in_hole.envs.insertion:InsertionEnv",
        max_episode_steps=30,
    )

__all__ = ["ENV_IDS", "__version__", "insertion_fuzzy_reward", "search_fuzzy_reward"]
