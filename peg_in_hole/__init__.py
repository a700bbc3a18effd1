"""peg_in_hole: staged peg-in-hole assembly by feel, learned with PPO and a fuzzy reward.

Importing the package registers its Gymnasium environments:

- ``PegInHole-Insertion-v0``: :class:`peg_in_hole.envs.InsertionEnv`.
"""

import gymnasium

from peg_in_hole.rewards import insertion_fuzzy_reward, search_fuzzy_reward

__version__ = "0.1.0"

ENV_IDS = ("PegInHole-Insertion-v0",)
"""The registered environment ids."""

if "PegInHole-Insertion-v0" not in gymnasium.registry:
    gymnasium.register(
        id="PegInHole-Insertion-v0",
        entry_point="peg_in_hole.envs.insertion:InsertionEnv",
        max_episode_steps=30,
    )

__all__ = ["ENV_IDS", "__version__", "insertion_fuzzy_reward", "search_fuzzy_reward"]
