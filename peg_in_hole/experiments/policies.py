"""Policies the evaluation can run: force control alone, a scripted insertion, a trained model."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from peg_in_hole.control.impedance import AdaptiveImpedance, ImpedanceConfig
from peg_in_hole.envs.insertion import InsertionEnv

Policy = Callable[[np.ndarray], np.ndarray]
"""Observation (12,) float32 in [−1, 1] → action (6,) in [−1, 1]."""

BUILTIN_POLICIES = ("bundled", "zero", "scripted", "impedance")
"""Policies that need no file; anything else is a path to a trained model."""

BUNDLED = Path(__file__).resolve().parent.parent / "policies" / "insertion_ppo" / "model.zip"
"""The shipped insertion policy (see its manifest.json)."""
ALGORITHMS = ("ppo", "sac", "td3", "ddpg")
"""Stable-Baselines3 algorithms a model file may come from."""


def zero_policy(env: InsertionEnv) -> Policy:
    """Force control alone: the action is always zero, the PI law does all the moving."""

    def act(obs: np.ndarray) -> np.ndarray:
        return np.zeros(6, dtype=np.float32)

    return act


def scripted_policy(env: InsertionEnv, gain: float = 1.0, hold: float = 0.6) -> Policy:
    """A hand-written insertion on the same observation a learned policy sees.

    Laterally it steers the tip toward the hole axis with a proportional law on the observed
    offset (``gain`` × offset, clipped to one action). Along the axis it holds back
    (Δz = +``hold`` of the limit, slowing the force law's descent) while the tip is above the
    mouth and more than a quarter of the radial clearance off the axis, and otherwise lets
    the force law drive it in at full speed (Δz = −1). It never turns the peg.
    """
    limit_mm = env.task.max_translation_mm
    tolerance_mm = env.config.scene.hole.clearance_mm / 8  # a quarter of the radial clearance

    def act(obs: np.ndarray) -> np.ndarray:
        raw = env.denormalize(obs)
        lateral = raw[:2]
        action = np.zeros(6, dtype=np.float32)
        action[:2] = np.clip(-gain * lateral / limit_mm, -1.0, 1.0)
        outside = raw[2] > -0.2 and float(np.hypot(*lateral)) > tolerance_mm
        action[2] = hold if outside else -1.0
        return action

    return act


class ImpedancePolicy:
    """Adaptive impedance insertion (:mod:`peg_in_hole.control.impedance`) as a policy.

    Stateful across the steps of an episode: the evaluation calls :meth:`reset` after every
    ``env.reset``.
    """

    def __init__(self, env: InsertionEnv, config: ImpedanceConfig | None = None) -> None:
        self.env = env
        self.controller = AdaptiveImpedance(config)
        self._t = env.task.max_translation_mm
        self._r = env.task.max_rotation_deg

    def reset(self) -> None:
        """Start a new episode."""
        self.controller.reset()

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        raw = self.env.denormalize(obs)
        dp, do = self.controller.step(raw[:3], raw[6:])
        action = np.concatenate((dp / self._t, do / self._r))
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def model_policy(path: str | Path, algo: str = "ppo") -> Policy:
    """A trained Stable-Baselines3 model (``.zip``), deterministic actions.

    Observation normalization statistics saved beside the model (``vecnormalize.pkl``) are
    loaded frozen and applied first.
    """
    from peg_in_hole.agents.algorithms import model_class
    from peg_in_hole.agents.training import load_normalizer

    cls = model_class(algo)
    path = Path(path)
    if not path.is_file():
        raise ValueError(
            f"policy must be one of {BUILTIN_POLICIES} or a model file; {path} is not a file"
        )
    model = cls.load(path, device="cpu")
    normalizer = load_normalizer(path)

    def act(obs: np.ndarray) -> np.ndarray:
        x = normalizer.normalize_obs(obs) if normalizer is not None else obs
        action, _ = model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    return act


def make_policy(name: str, env: InsertionEnv, algo: str = "ppo") -> Policy:
    """``bundled``, ``zero``, ``scripted``, ``impedance`` or a path to a trained model."""
    if name == "zero":
        return zero_policy(env)
    if name == "scripted":
        return scripted_policy(env)
    if name == "impedance":
        return ImpedancePolicy(env)
    if name == "bundled":
        if not BUNDLED.is_file():
            raise ValueError(f"the bundled policy is missing from this install ({BUNDLED})")
        return model_policy(BUNDLED, "ppo")
    return model_policy(name, algo)
