"""A trained PPO actor as plain NumPy: the same deterministic actions without torch's overhead.

SB3's ``predict`` costs about 150 µs per call here, a bare torch forward about 45 µs; the
same two-layer MLP in NumPy runs in about 10 µs (benchmarks/latency.py), which matters for a
200 Hz deployment loop. ``tests/test_agents.py`` checks the actions agree with ``predict``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3 import PPO

from peg_in_hole.agents.checkpoints import load_normalizer
from peg_in_hole.agents.policies import BasePolicy

Array = NDArray[np.float64]

_ACTIVATIONS = {
    "Tanh": np.tanh,
    "ReLU": lambda x: np.maximum(x, 0.0),
    "ELU": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0))),
}


class NumpyPolicy(BasePolicy):
    """Observation normalization + actor MLP + action clipping of an SB3 PPO model."""

    def __init__(self, model: Any, normalizer: Any | None = None) -> None:
        policy = model.policy
        if not hasattr(policy, "mlp_extractor") or not hasattr(policy, "action_net"):
            raise ValueError("NumpyPolicy exports PPO (actor-critic) policies only")
        self.layers: list[tuple[Array, Array, Any]] = []
        modules = list(policy.mlp_extractor.policy_net)
        for k, module in enumerate(modules):
            if isinstance(module, torch.nn.Linear):
                act = None
                if k + 1 < len(modules) and not isinstance(modules[k + 1], torch.nn.Linear):
                    name = type(modules[k + 1]).__name__
                    if name not in _ACTIVATIONS:
                        raise ValueError(
                            f"activation must be one of {tuple(_ACTIVATIONS)}, got {name}"
                        )
                    act = _ACTIVATIONS[name]
                self.layers.append((*_linear(module), act))
        w, b = _linear(policy.action_net)
        self.layers.append((w, b, None))
        self.low = np.asarray(model.action_space.low, dtype=np.float64)
        self.high = np.asarray(model.action_space.high, dtype=np.float64)
        self.normalized = normalizer is not None and bool(getattr(normalizer, "norm_obs", False))
        self.mean = np.zeros(self.layers[0][0].shape[1])
        self.scale = np.ones_like(self.mean)
        self.clip_obs = np.inf
        if normalizer is not None and self.normalized:
            self.mean = np.asarray(normalizer.obs_rms.mean, dtype=np.float64)
            self.scale = 1.0 / np.sqrt(normalizer.obs_rms.var + normalizer.epsilon)
            self.clip_obs = float(normalizer.clip_obs)

    def act(self, obs: NDArray[Any]) -> NDArray[np.float32]:
        """Deterministic action (6,) for one observation (12,)."""
        x = np.asarray(obs, dtype=np.float64)
        if self.normalized:
            x = np.clip((x - self.mean) * self.scale, -self.clip_obs, self.clip_obs)
        for w, b, act in self.layers:
            x = w @ x + b
            if act is not None:
                x = act(x)
        return np.clip(x, self.low, self.high).astype(np.float32)


def _linear(module: Any) -> tuple[Array, Array]:
    return (
        module.weight.detach().cpu().numpy().astype(np.float64),
        module.bias.detach().cpu().numpy().astype(np.float64),
    )


def load_numpy_policy(model_path: str | Path) -> NumpyPolicy:
    """A :class:`NumpyPolicy` from a PPO ``model.zip`` with ``vecnormalize.pkl`` beside it."""
    model = PPO.load(Path(model_path), device="cpu")
    return NumpyPolicy(model, load_normalizer(model_path))
