"""Training across conditions: one env that meets another part and material each episode.

A policy that holds across conditions is trained on a mixture of them, not one specialist per
part. Domain randomization (``randomize.*``) varies what one MuJoCo model can vary in place:
the fit, the hole's position and tilt, friction, the sensor. The peg's cross-section and the
pair's material are built into the model, so :class:`ConditionMixture` holds one env per
(shape, material) and draws which one runs at each reset; each inner env still randomizes its
own episode within its ranges.

The draw comes from the reset's seed, so a seeded reset is the same condition and the same
episode every time (model selection's fixed seeds spread over the conditions as they fall).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from peg_in_hole.config import override
from peg_in_hole.sim.materials import MATERIALS
from peg_in_hole.sim.shapes import SHAPES


@dataclass(frozen=True)
class TrainingConditions:
    """The parts and materials a training run meets, one drawn per episode (empty: the env
    config's own)."""

    shapes: tuple[str, ...] = ()
    """Peg cross-sections (``scene.peg.shape`` values); empty keeps the env config's."""
    materials: tuple[str, ...] = ()
    """Material presets (``scene.contact.material`` values); empty keeps the env config's."""

    @property
    def mixed(self) -> bool:
        """Whether an episode's part or material is drawn (otherwise the env is the config's)."""
        return bool(self.shapes or self.materials)

    def validate(self) -> None:
        """One clear ``ValueError`` naming the first entry out of its valid values."""
        for name, values, valid in (
            ("conditions.shapes", self.shapes, tuple(SHAPES)),
            ("conditions.materials", self.materials, tuple(MATERIALS)),
        ):
            for value in values:
                if value not in valid:
                    raise ValueError(f"{name} entries must be among {valid}, got {value!r}")
            if len(set(values)) != len(values):
                raise ValueError(f"{name} lists an entry twice: {list(values)}")

    def configs(self, config: Any) -> list[Any]:
        """``config`` under each condition, shapes outer and materials inner."""
        shapes = self.shapes or (config.scene.peg.shape,)
        materials = self.materials or (config.scene.contact.material,)
        return [
            override(config, {"scene.peg.shape": s, "scene.contact.material": m})
            for s in shapes
            for m in materials
        ]


class ConditionMixture(gym.Env):
    """One env per condition, built when first drawn; each reset draws one from its seed.

    ``build`` makes the env of one config (the training layer's ``make_env``). Every condition
    has the same spaces (the part changes the world, not what the policy sees or does); a
    mixture whose conditions differ there is refused when the odd one is built.
    """

    def __init__(self, configs: list[Any], build: Callable[[Any], Any]) -> None:
        if not configs:
            raise ValueError("a condition mixture needs at least one condition")
        self.configs = list(configs)
        self._build = build
        self._envs: dict[int, Any] = {0: build(self.configs[0])}
        self.current = self._envs[0]
        self.observation_space = self.current.observation_space
        self.action_space = self.current.action_space
        self._rng = np.random.default_rng()
        self.condition = 0
        """Index into :attr:`configs` of the condition the current episode runs."""

    def __getattr__(self, name: str) -> Any:
        # the protocol and model selection read the running env's state (its controller, its
        # last tick log, the hole frame) through the mixture, as on a bare env
        if name.startswith("_") or name in ("configs", "current"):
            raise AttributeError(name)
        return getattr(self.current, name)

    def _env(self, index: int) -> Any:
        if index not in self._envs:
            env = self._build(self.configs[index])
            for space in ("observation_space", "action_space"):
                if getattr(env, space) != getattr(self, space):
                    env.close()
                    raise ValueError(
                        f"condition {index} of the mixture has another {space} than the first: "
                        "a mixture's conditions must share the policy's spaces"
                    )
            self._envs[index] = env
        return self._envs[index]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.condition = int(self._rng.integers(len(self.configs)))
        episode_seed = int(self._rng.integers(2**31 - 1))
        self.current = self._env(self.condition)
        obs, info = self.current.reset(seed=episode_seed, options=options)
        return obs, {**info, "condition": self.condition}

    def step(self, action: Any) -> Any:
        return self.current.step(action)

    def render(self) -> Any:
        return self.current.render()

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


__all__ = ["ConditionMixture", "TrainingConditions"]
