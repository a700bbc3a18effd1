"""One policy interface for every controller and model: ``reset()`` at an episode's start,
``act(obs)`` each step (a policy is also callable: ``policy(obs)`` is ``policy.act(obs)``).

- :class:`ZeroPolicy`: force control alone, the action is always zero.
- :class:`ScriptedInsertion`: a hand-written insertion on the learned policy's observation.
- :class:`ImpedancePolicy`: adaptive impedance insertion (:mod:`peg_in_hole.control.impedance`).
- :class:`SpiralPolicy`: the Archimedes-spiral search (:mod:`peg_in_hole.control.spiral`).
- :class:`ModelPolicy`: a trained Stable-Baselines3 model with its frozen normalizer.
- :class:`peg_in_hole.agents.export.NumpyPolicy`: a PPO actor exported to NumPy.

The classical controllers are control laws in ``control/``; the adapters here turn the env's
observation into their inputs and their outputs into the env's action. :func:`make_policy`
builds a policy by name for a task of the registry.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from peg_in_hole.agents.algorithms import ALGORITHMS, model_class
from peg_in_hole.agents.checkpoints import load_normalizer
from peg_in_hole.control.impedance import AdaptiveImpedance, ImpedanceConfig
from peg_in_hole.control.spiral import ArchimedesSpiral, SpiralConfig
from peg_in_hole.envs.registry import TaskSpec, shipped_policy, task


@runtime_checkable
class Policy(Protocol):
    """What the evaluation protocol, model selection and deployment run."""

    def reset(self) -> None:
        """Start an episode (a stateful policy forgets the last one)."""

    def act(self, obs: Any) -> np.ndarray:
        """The action for one observation, float32 in the env's action space."""


class BasePolicy(ABC):
    """A stateless policy's ``reset`` and the call form ``policy(obs)``; subclasses give ``act``."""

    def reset(self) -> None:  # noqa: B027 (stateless by default; stateful policies override it)
        """Nothing to forget."""

    @abstractmethod
    def act(self, obs: Any) -> np.ndarray:
        """The action for one observation, float32 in the env's action space."""

    def __call__(self, obs: Any) -> np.ndarray:
        return self.act(obs)


class ZeroPolicy(BasePolicy):
    """Force control alone: the action is always zero, the PI law does all the moving."""

    def __init__(self, env: Any, config: None = None) -> None:
        self._action = np.zeros(env.action_space.shape, dtype=np.float32)

    def act(self, obs: Any) -> np.ndarray:
        return self._action.copy()


class ScriptedInsertion(BasePolicy):
    """A hand-written insertion on the same observation a learned policy sees.

    Laterally it steers the tip toward the hole axis with a proportional law on the observed
    offset (``gain`` × offset, clipped to one action). Along the axis it holds back
    (Δz = +``hold`` of the limit, slowing the force law's descent) while the tip is above the
    mouth and more than a quarter of the radial clearance off the axis, and otherwise lets
    the force law drive it in at full speed (Δz = −1). It never turns the peg.
    """

    def __init__(self, env: Any, config: None = None, gain: float = 1.0, hold: float = 0.6) -> None:
        self.env, self.gain, self.hold = env, gain, hold
        self._limit_mm = env.task.max_translation_mm
        self._tolerance_mm = env.config.scene.hole.clearance_mm / 8  # a quarter of the radial

    def act(self, obs: Any) -> np.ndarray:
        raw = self.env.denormalize(obs)
        lateral = raw[:2]
        action = np.zeros(6, dtype=np.float32)
        action[:2] = np.clip(-self.gain * lateral / self._limit_mm, -1.0, 1.0)
        outside = raw[2] > -0.2 and float(np.hypot(*lateral)) > self._tolerance_mm
        action[2] = self.hold if outside else -1.0
        return action


class ImpedancePolicy(BasePolicy):
    """Adaptive impedance insertion as a policy; it tracks the env's desired axial force."""

    def __init__(self, env: Any, config: ImpedanceConfig | None = None) -> None:
        self.env = env
        desired = float(env.config.control.force.desired_wrench[2])
        self.controller = AdaptiveImpedance(config, desired)
        self._t = env.task.max_translation_mm
        self._r = env.task.max_rotation_deg

    def reset(self) -> None:
        """Back to nominal stiffness and an unshifted reference."""
        self.controller.reset()

    def act(self, obs: Any) -> np.ndarray:
        raw = self.env.denormalize(obs)
        dp, do = self.controller.step(raw[:3], raw[6:])
        action = np.concatenate((dp / self._t, do / self._r))
        out: np.ndarray = np.clip(action, -1.0, 1.0).astype(np.float32)
        return out


class SpiralPolicy(BasePolicy):
    """The Archimedes spiral as a policy on the search env's position features."""

    def __init__(self, env: Any, config: SpiralConfig | None = None) -> None:
        if env.task.observation not in ("force-position", "position", "tri-modal"):
            raise ValueError("the spiral needs the position features (task.observation)")
        self.env = env
        self.spiral = ArchimedesSpiral(config)
        self._low = np.array(env.task.obs_low[:2])
        self._span = np.array(env.task.obs_high[:2]) - self._low

    def reset(self) -> None:
        """Start a new spiral at the current position."""
        self.spiral.reset()

    def act(self, obs: Any) -> np.ndarray:
        features = obs["features"] if isinstance(obs, dict) else obs
        here = self._low + (np.asarray(features[:2], dtype=np.float64) + 1.0) * 0.5 * self._span
        target = self.spiral.next()
        action = (target - here) / self.env.task.max_translation_mm
        out: np.ndarray = np.clip(action, -1.0, 1.0).astype(np.float32)
        return out


class ModelPolicy(BasePolicy):
    """A trained Stable-Baselines3 model, deterministic actions, behind its frozen normalizer
    (``None``: the model was trained without one)."""

    def __init__(self, model: Any, normalizer: Any | None = None) -> None:
        self.model, self.normalizer = model, normalizer

    @classmethod
    def load(cls, path: str | Path, algo: str = "ppo", unnormalized: bool = False) -> ModelPolicy:
        """The model in ``path`` and the ``vecnormalize.pkl`` beside it.

        Every training run saves the normalizer beside each checkpoint, so a missing one is an
        error (the model would see other inputs than it was trained on) unless
        ``unnormalized`` says to run the model on raw observations on purpose.
        """
        if algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {algo!r}")
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"policy {path} is not a model file")
        normalizer = None if unnormalized else load_normalizer(path)
        if normalizer is None and not unnormalized:
            raise ValueError(
                f"{path.with_name('vecnormalize.pkl')} is missing: the model's observation "
                "normalizer; restore it, or pass --unnormalized to run the model on raw "
                "observations on purpose"
            )
        try:
            model = model_class(algo).load(path, device="cpu")
        except Exception as err:  # SB3 and zipfile raise many kinds
            raise ValueError(
                f"{path} is not a readable {algo} model ({type(err).__name__}); "
                f"is it a Stable-Baselines3 {algo.upper()} model.zip? (--algo names the algorithm)"
            ) from None
        return cls(model, normalizer)

    def check_spaces(self, env: Any, where: str) -> None:
        """Refuse a model made for other observations or actions than ``env``'s."""
        for name in ("observation_space", "action_space"):
            mine, theirs = getattr(self.model, name), getattr(env, name)
            if mine != theirs:
                raise ValueError(
                    f"{where} was trained on another {name.replace('_', ' ')} ({mine}) than "
                    f"this env's ({theirs}): a model of another task or observation mode"
                )

    def act(self, obs: Any) -> np.ndarray:
        x = self.normalizer.normalize_obs(obs) if self.normalizer is not None else obs
        action, _ = self.model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)


class StagedPolicy(BasePolicy):
    """One policy per stage of the assembly, switched by the observation's stage feature:
    the search policy on the search's observation (its action padded to the assembly's six),
    then the insertion policy on the insertion's (phased learning's two skills, or the
    classical spiral then impedance)."""

    def __init__(self, search: BasePolicy, insertion: BasePolicy) -> None:
        self.search, self.insertion = search, insertion

    def reset(self) -> None:
        """Both stages start over."""
        self.search.reset()
        self.insertion.reset()

    def act(self, obs: Any) -> np.ndarray:
        features = obs["features"]
        if features[-1] < 0:  # the search stage
            out = np.zeros(6, dtype=np.float32)
            out[:2] = self.search.act({"masks": obs["masks"], "features": features[:-1]})
            return out
        return np.asarray(self.insertion.act(features[:-1]), dtype=np.float32)


BUILDERS: dict[str, Callable[[Any, Any], BasePolicy]] = {
    "zero": ZeroPolicy,
    "scripted": ScriptedInsertion,
    "impedance": ImpedancePolicy,
    "spiral": SpiralPolicy,
}
"""The policies that need no file, by name; a task offers those its registry entry names."""


def make_policy(
    spec: TaskSpec,
    name: str,
    env: Any,
    algo: str = "ppo",
    configs: Mapping[str, Any] | None = None,
    unnormalized: bool = False,
) -> BasePolicy:
    """The policy ``name`` of the task ``spec`` on ``env``: one of the task's built-in names
    (``bundled``: its shipped model) or a model file; ``configs`` holds a built-in's config by
    name (``{"spiral": SpiralConfig(...)}``; missing: its defaults); ``unnormalized`` runs a
    model without its normalizer on purpose (:meth:`ModelPolicy.load`).

    A staged task (``spec.stages``) takes ``A+B``: A on its first stage's env, B on its second's
    (``bundled`` alone: each stage's shipped policy); a single model file is one policy on the
    whole task (the unphased ablation)."""
    config = getattr(env, "config", None)
    if spec.stages and (name == "bundled" or "+" in name):
        parts = ("bundled", "bundled") if name == "bundled" else tuple(name.split("+", 1))
        # ``bundled``: what the assembly's system ships for each stage
        parts = tuple(
            shipped_policy(task(stage), config) if part == "bundled" and config else part
            for stage, part in zip(spec.stages, parts, strict=True)
        )
        stage_envs = (env.search, env.insertion)
        policies = [
            make_policy(task(stage), part, stage_env, algo, configs, unnormalized)
            for stage, part, stage_env in zip(spec.stages, parts, stage_envs, strict=True)
        ]
        return StagedPolicy(*policies)
    if name == "bundled" and type(config) is spec.config_class:
        name = shipped_policy(spec, config)  # the one the env's system ships for this task
    if name in spec.aliases:
        other, alias = spec.aliases[name]
        return make_policy(task(other), alias, env, algo, configs, unnormalized)
    if name == "bundled" or name in spec.shipped:
        model = spec.shipped_model(name)
        if not model.is_file():
            raise ValueError(
                f"no {spec.name} policy {name!r} ships with this install ({model} is missing)"
            )
        policy = ModelPolicy.load(model, "ppo", unnormalized)
        policy.check_spaces(env, str(model))
        return policy
    if name in spec.policies and name in BUILDERS:
        # An env that shows another env's observation names it (``stage_env``).
        return BUILDERS[name](getattr(env, "stage_env", env), (configs or {}).get(name))
    if not Path(name).is_file():
        raise ValueError(
            f"policy must be one of {spec.policies} or a model file for the {spec.name} task, "
            f"got {name!r}"
        )
    policy = ModelPolicy.load(name, algo, unnormalized)
    policy.check_spaces(env, name)
    return policy


__all__ = [
    "BUILDERS",
    "BasePolicy",
    "ImpedancePolicy",
    "ModelPolicy",
    "Policy",
    "ScriptedInsertion",
    "SpiralPolicy",
    "StagedPolicy",
    "ZeroPolicy",
    "make_policy",
]
