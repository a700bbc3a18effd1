"""peg_in_hole: staged peg-in-hole assembly by feel, learned with PPO and a fuzzy reward."""

from peg_in_hole.rewards import insertion_fuzzy_reward, search_fuzzy_reward

__version__ = "0.1.0"

__all__ = ["__version__", "insertion_fuzzy_reward", "search_fuzzy_reward"]
