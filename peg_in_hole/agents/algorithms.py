"""Stable-Baselines3 algorithms on the project's environments: PPO (the method) and the DDPG, SAC
and TD3 baselines, each from a typed config whose defaults are SB3's own."""

from __future__ import annotations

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
