"""The insertion skill of phased learning: the insertion MDP on the whole assembly's scene, each
episode starting from a real hand-off (paper §3.4 and §5.2: the insertion is trained from the
states the search actually ends in).

Each reset runs a whole search with a search policy (the *driver*) on
:class:`~peg_in_hole.envs.assembly.AssemblyEnv` until the contact-state recognition hands over:
the peg partly in the chamfered mouth with whatever lateral offset, tilt, tool-float compression
and force history the search left. The learner then acts in the insertion stage only. A search
that ends without a hand-off is drawn again.

The driver is a policy object (``reset()``, ``act(obs)``) on the search stage's observation;
this layer does not load models: :func:`peg_in_hole.agents.environments.make_env` builds it
from ``search_policy``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from peg_in_hole.config import override
from peg_in_hole.envs.assembly import STAGES, AssemblyEnv, AssemblyEnvConfig


@dataclass(frozen=True)
class HandoffInsertionConfig(AssemblyEnvConfig):
    """The assembly's config, plus the search policy that makes the hand-offs."""

    search_policy: str = "bundled"
    """The driver: a search policy name (``bundled``, ``spiral``) or a search model file."""
    search_retries: int = 20
    """Searches drawn per reset before giving up (a search that never hands over)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not isinstance(self.search_retries, int) or self.search_retries < 1:
            raise ValueError(f"search_retries must be an integer >= 1, got {self.search_retries!r}")
        if not self.search_policy:
            raise ValueError("search_policy must name a search policy (bundled, spiral or a .zip)")
        self.assembly().validate()

    def assembly(self) -> AssemblyEnvConfig:
        """The assembly env's part of this config."""
        names = [f.name for f in dataclasses.fields(AssemblyEnvConfig)]
        return AssemblyEnvConfig(**{n: getattr(self, n) for n in names})


class HandoffInsertionEnv(gym.Env[np.ndarray, np.ndarray]):
    """The insertion stage of :class:`~peg_in_hole.envs.assembly.AssemblyEnv`, from hand-offs.

    **Action space.** ``Box(-1, 1, (6,))``: the insertion's pose increment.

    **Observation space.** ``Box(-1, 1, (12,))``: the insertion's Eq. 23 observation, the
    lateral position counted from where the hand-off found the peg (the same observation the
    insertion stage of the assembly gives its policy).

    **Rewards, episode end.** The insertion stage's (Eq. 11-15); success at the success depth
    after a true hand-off.

    **Starting state.** A hand-off: a whole search by ``search_policy`` from the search's
    random start. ``info`` of the reset carries the ``handoff`` record and ``search_retries``.

    **Arguments.** ``config``: a :class:`HandoffInsertionConfig`; ``search_driver``: the search
    policy (required; ``peg_in_hole.agents.environments.make_env`` builds it from the config);
    any further keyword is a dotted config key.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        config: HandoffInsertionConfig | None = None,
        search_driver: Any = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        config = HandoffInsertionConfig() if config is None else config
        if overrides:
            config = override(config, {k.replace("__", "."): v for k, v in overrides.items()})
        config.validate()
        self.assembly = AssemblyEnv(config.assembly(), render_mode)
        self.assembly.render_masks = False
        done = self.assembly.config  # the stages' rewards with their limits filled in
        self.config = replace(config, search=done.search, insertion=done.insertion)
        self.driver = search_driver
        self.render_mode = render_mode
        self.stage_env = self.assembly.insertion
        """The insertion env whose observation this env gives (what built-in policies read)."""
        self.search = self.assembly.search
        self.controller = self.assembly.controller
        self.model, self.data = self.assembly.model, self.assembly.data
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (12,), np.float32)
        self.last_log: Any = None
        self._step_s = config.insertion.control.step_s

    def to_hole(self, world_points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in m → hole-frame coordinates (..., 3) in m."""
        return self.assembly.to_hole(world_points)

    @property
    def drawn(self) -> dict[str, float]:
        """This episode's randomized values (drawn at the search's reset)."""
        return self.assembly.drawn

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if self.driver is None:
            raise ValueError(
                "HandoffInsertionEnv needs the search policy that makes its hand-offs "
                "(search_driver); peg_in_hole.agents.environments.make_env builds it"
            )
        env = self.assembly
        for attempt in range(self.config.search_retries):
            obs, info = env.reset(seed=int(self.np_random.integers(2**31)), options=options)
            self.driver.reset()
            done = False
            while env.stage == STAGES[0] and not done:
                action = np.zeros(6, dtype=np.float32)
                action[:2] = self.driver.act(env.stage_observation(obs))
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            if env.stage == STAGES[1]:
                self.last_log = None
                start = info["handoff"]["offset_mm"][:2]
                return obs["features"][:12].copy(), {
                    "start_offset_mm": (float(start[0]), float(start[1])),
                    "handoff": info["handoff"],
                    "search_retries": attempt,
                }
        raise RuntimeError(
            f"the search policy {self.config.search_policy!r} handed over in none of "
            f"{self.config.search_retries} searches"
        )

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.assembly.step(action)
        self.last_log = self.assembly.last_log
        steps = int(info["insertion_steps"])
        info = {**info, "steps": steps, "time_s": steps * self._step_s}
        return obs["features"][:12].copy(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame from the front camera when ``render_mode == "rgb_array"``."""
        return self.assembly.render()

    def close(self) -> None:
        self.assembly.close()


__all__ = ["HandoffInsertionConfig", "HandoffInsertionEnv"]
