"""Each algorithm's search space for the tuning studies, and its standard configuration.

A space maps an Optuna trial to dotted ``TrainConfig`` keys; :data:`LIBRARY_DEFAULTS` holds each
algorithm's standard configuration in its space's terms (a study tries it once, beside the
sampled ones).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import optuna

Space = Callable[[optuna.trial.BaseTrial], dict[str, Any]]


def _ppo_space(trial: optuna.trial.BaseTrial) -> dict[str, Any]:
    return {
        "ppo.learning_rate": trial.suggest_float("learning_rate", 1e-5, 1e-3, log=True),
        "ppo.n_steps": trial.suggest_categorical("n_steps", [256, 512, 1024, 2048]),
        "ppo.batch_size": trial.suggest_categorical("batch_size", [32, 64, 128, 256]),
        "ppo.gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
        "ppo.gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98]),
        "ppo.ent_coef": trial.suggest_float("ent_coef", 1e-8, 1e-2, log=True),
        "ppo.net_arch": _arch(trial),
        "ppo.log_std_init": trial.suggest_float("log_std_init", -2.0, 0.0),
        "normalize_reward": trial.suggest_categorical("normalize_reward", [True, False]),
    }


def _off_policy_space(noise: bool) -> Space:
    def space(trial: optuna.trial.BaseTrial) -> dict[str, Any]:
        out = {
            "off_policy.learning_rate": trial.suggest_float("learning_rate", 1e-5, 3e-3, log=True),
            "off_policy.batch_size": trial.suggest_categorical("batch_size", [64, 128, 256]),
            "off_policy.gamma": trial.suggest_categorical("gamma", [0.95, 0.98, 0.99]),
            "off_policy.tau": trial.suggest_categorical("tau", [0.005, 0.01, 0.02]),
            "off_policy.learning_starts": trial.suggest_categorical(
                "learning_starts", [100, 1000, 5000]
            ),
            "off_policy.train_freq": trial.suggest_categorical("train_freq", [1, 4]),
            "off_policy.net_arch": _arch(trial),
            "normalize_reward": trial.suggest_categorical("normalize_reward", [True, False]),
        }
        if noise:
            out["off_policy.action_noise_std"] = trial.suggest_float("action_noise_std", 0.05, 0.5)
        return out

    return space


def _arch(trial: optuna.trial.BaseTrial) -> tuple[int, ...]:
    name = trial.suggest_categorical("net_arch", ["64x64", "256x256"])
    return tuple(int(n) for n in str(name).split("x"))


LIBRARY_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "learning_rate": 3e-4,
        "n_steps": 2048,
        "batch_size": 64,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "ent_coef": 1e-8,  # the space's floor: SB3's 0 has no logarithm
        "net_arch": "64x64",
        "log_std_init": 0.0,
        "normalize_reward": True,
    },
    "sac": {
        "learning_rate": 3e-4,
        "batch_size": 256,
        "gamma": 0.99,
        "tau": 0.005,
        "learning_starts": 5000,
        "train_freq": 1,
        "net_arch": "256x256",
        "normalize_reward": False,
    },
    "td3": {
        "learning_rate": 1e-3,
        "batch_size": 256,
        "gamma": 0.99,
        "tau": 0.005,
        "learning_starts": 5000,
        "train_freq": 1,
        "net_arch": "256x256",  # SB3's (400, 300) is not in the space; the nearer of its two
        "normalize_reward": False,
        "action_noise_std": 0.1,
    },
}
LIBRARY_DEFAULTS["ddpg"] = dict(LIBRARY_DEFAULTS["td3"])
"""Each algorithm's standard configuration in its search space's terms: Stable-Baselines3's
defaults, with what the RL Zoo changes for continuous control: the reward normalized for PPO
and not for the off-policy agents, which start from random steps (the Zoo's 10,000 for its
MuJoCo tasks; 5,000, the most the space holds) and, for TD3 and DDPG, Gaussian action noise of
0.1. Every study runs it as one trial beyond its ``trials`` sampled ones."""

SPACES: dict[str, Space] = {
    "ppo": _ppo_space,
    "sac": _off_policy_space(noise=False),
    "td3": _off_policy_space(noise=True),
    "ddpg": _off_policy_space(noise=True),
}
"""The search space of each algorithm: Optuna trial → dotted ``TrainConfig`` keys."""


__all__ = ["LIBRARY_DEFAULTS", "SPACES", "Space"]
