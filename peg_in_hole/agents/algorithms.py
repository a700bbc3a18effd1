"""Stable-Baselines3 algorithms on the project's environments: PPO (the method) and the DDPG, SAC
and TD3 baselines, each from a typed config whose defaults are SB3's own."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from stable_baselines3 import DDPG, PPO, SAC, TD3
from stable_baselines3.common.noise import NormalActionNoise

from peg_in_hole.agents.extractors import ExtractorConfig, policy_for

ALGORITHMS = ("ppo", "sac", "td3", "ddpg")
"""Valid values of ``TrainConfig.algo``."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters; the defaults are SB3's."""

    learning_rate: float = 3e-4
    """Adam step size."""
    n_steps: int = 2048
    """Steps collected per environment between updates (l in paper Eq. 16)."""
    batch_size: int = 64
    """Minibatch size."""
    n_epochs: int = 10
    """Passes over each rollout."""
    gamma: float = 0.99
    """Discount factor (β in paper Eq. 17)."""
    gae_lambda: float = 0.95
    """GAE λ."""
    clip_range: float = 0.2
    """ε of the clipped objective (paper Eq. 19)."""
    ent_coef: float = 0.0
    """Entropy bonus."""
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the actor and of the critic."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian policy (SB3's default 0: σ = 1, half the
    action range, so most early samples are clipped at the bounds)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        _positive("ppo.learning_rate", self.learning_rate)
        _positive("ppo.clip_range", self.clip_range)
        _integer("ppo.n_steps", self.n_steps, 2)  # SB3 needs two steps to normalize advantages
        _integer("ppo.batch_size", self.batch_size, 2)
        _integer("ppo.n_epochs", self.n_epochs, 1)
        _unit("ppo.gamma", self.gamma)
        _unit("ppo.gae_lambda", self.gae_lambda)
        _finite("ppo.ent_coef", self.ent_coef, 0.0)
        _net_arch("ppo.net_arch", self.net_arch)
        if not (_is_number(self.log_std_init) and -5 <= self.log_std_init <= 1):
            raise ValueError(f"ppo.log_std_init must be in [-5, 1], got {self.log_std_init!r}")


@dataclass(frozen=True)
class OffPolicyConfig:
    """DDPG, SAC and TD3 hyperparameters; the defaults are SB3's (SAC's where they differ)."""

    learning_rate: float = 3e-4
    """Adam step size (SB3's DDPG/TD3 default is 1e-3; set it to compare like for like)."""
    buffer_size: int = 1_000_000
    """Replay buffer size."""
    learning_starts: int = 100
    """Steps of random actions before learning."""
    batch_size: int = 256
    """Minibatch size."""
    tau: float = 0.005
    """Polyak coefficient of the target networks."""
    gamma: float = 0.99
    """Discount factor."""
    train_freq: int = 1
    """Environment steps between updates."""
    gradient_steps: int = 1
    """Gradient steps per update."""
    action_noise_std: float = 0.1
    """Std of the Gaussian exploration noise of DDPG and TD3 (RL Zoo's choice; SB3 has none)."""
    net_arch: tuple[int, ...] = (256, 256)
    """Hidden layers of the actor and of the critic."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        _positive("off_policy.learning_rate", self.learning_rate)
        _integer("off_policy.buffer_size", self.buffer_size, 1)
        _integer("off_policy.learning_starts", self.learning_starts, 0)
        _integer("off_policy.batch_size", self.batch_size, 1)
        _integer("off_policy.train_freq", self.train_freq, 1)
        _integer("off_policy.gradient_steps", self.gradient_steps, 1)
        _unit("off_policy.gamma", self.gamma)
        if not (_is_number(self.tau) and 0 < self.tau <= 1):
            raise ValueError(f"off_policy.tau must be in (0, 1], got {self.tau!r}")
        _finite("off_policy.action_noise_std", self.action_noise_std, 0.0)
        _net_arch("off_policy.net_arch", self.net_arch)


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(name: str, value: object) -> None:
    if not (_is_number(value) and value > 0):  # type: ignore[operator]
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _finite(name: str, value: object, least: float) -> None:
    if not (_is_number(value) and value >= least):  # type: ignore[operator]
        raise ValueError(f"{name} must be a finite number >= {least:g}, got {value!r}")


def _unit(name: str, value: object) -> None:
    if not (_is_number(value) and 0 <= value <= 1):  # type: ignore[operator]
        raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")


def _integer(name: str, value: object, least: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < least:
        raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")


def _net_arch(name: str, layers: tuple[int, ...]) -> None:
    if not layers or not all(
        isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 4096 for n in layers
    ):
        raise ValueError(
            f"{name} must be a list of layer widths, integers in [1, 4096], got {list(layers)!r}"
        )


def make_model(
    algo: str,
    env: Any,
    ppo: PPOConfig,
    off_policy: OffPolicyConfig,
    seed: int,
    tensorboard_log: str | None = None,
    extractor: ExtractorConfig | None = None,
) -> Any:
    """A fresh SB3 model of ``algo`` on the vectorized ``env`` (``extractor``: the search
    extractor's sizes; default the shipped ones)."""
    if algo not in ALGORITHMS:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    common: dict[str, Any] = {
        "seed": seed,
        "tensorboard_log": tensorboard_log,
        "device": "cpu",
        "verbose": 0,
    }
    policy, extra = policy_for(env.observation_space, extractor)
    if algo == "ppo":
        return PPO(
            policy,
            env,
            learning_rate=ppo.learning_rate,
            n_steps=ppo.n_steps,
            batch_size=ppo.batch_size,
            n_epochs=ppo.n_epochs,
            gamma=ppo.gamma,
            gae_lambda=ppo.gae_lambda,
            clip_range=ppo.clip_range,
            ent_coef=ppo.ent_coef,
            policy_kwargs={
                "net_arch": list(ppo.net_arch),
                "log_std_init": ppo.log_std_init,
                **extra,
            },
            **common,
        )
    o = off_policy
    kwargs: dict[str, Any] = {
        "learning_rate": o.learning_rate,
        "buffer_size": o.buffer_size,
        "learning_starts": o.learning_starts,
        "batch_size": o.batch_size,
        "tau": o.tau,
        "gamma": o.gamma,
        "train_freq": o.train_freq,
        "gradient_steps": o.gradient_steps,
        "policy_kwargs": {"net_arch": list(o.net_arch), **extra},
    }
    n_actions = int(np.prod(env.action_space.shape))
    if algo in ("ddpg", "td3") and o.action_noise_std > 0:
        kwargs["action_noise"] = NormalActionNoise(
            np.zeros(n_actions), o.action_noise_std * np.ones(n_actions)
        )
    cls = {"sac": SAC, "td3": TD3, "ddpg": DDPG}[algo]
    return cls(policy, env, **kwargs, **common)


def model_class(algo: str) -> Any:
    """The SB3 class of ``algo``."""
    classes: dict[str, Any] = {"ppo": PPO, "sac": SAC, "td3": TD3, "ddpg": DDPG}
    if algo not in classes:
        raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
    return classes[algo]
