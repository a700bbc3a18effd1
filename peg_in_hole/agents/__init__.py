"""Agents: Stable-Baselines3 algorithms, the training loop, exported policies."""

from peg_in_hole.agents.algorithms import ALGORITHMS, OffPolicyConfig, PPOConfig, make_model
from peg_in_hole.agents.training import TrainConfig, load_train_config, train

__all__ = [
    "ALGORITHMS",
    "OffPolicyConfig",
    "PPOConfig",
    "TrainConfig",
    "load_train_config",
    "make_model",
    "train",
]
