"""``PegInHole-Assembly-v0``: the whole staged assembly in one scene and one episode (paper §3.4,
§5.2, Table 6): the search until the contact state says the peg has dropped into the mouth, then,
from that very physics state, the insertion to depth.

The two stages are the task envs of :mod:`~peg_in_hole.envs.search` and
:mod:`~peg_in_hole.envs.insertion` on one MuJoCo model and one arm (the insertion env is built
with ``share=``): the hardware is the search's (its chamfered hole, its tool float, its
cameras); at the hand-off only the control configuration switches (the insertion's 6-axis PI
law, its safety limits), and the insertion controller takes over the commanded joints and pose
(:meth:`~peg_in_hole.envs.insertion.InsertionEnv.take_over`). Nothing is reset.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from peg_in_hole.config import override
from peg_in_hole.control import ControlConfig
from peg_in_hole.control.contact_state import ContactStateConfig
from peg_in_hole.envs.features import FeatureMap
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig, InsertionTaskConfig
from peg_in_hole.envs.insertion_config import handoff_task, insertion_control
from peg_in_hole.envs.search import (
    SearchEnv,
    SearchEnvConfig,
    SearchTaskConfig,
    search_control,
    search_scene,
)
from peg_in_hole.rewards import InsertionRewardConfig, SearchRewardConfig
from peg_in_hole.sim import SceneConfig, names
from peg_in_hole.sim.randomize import PhysicsRandomizationConfig

STAGES = ("search", "insertion")
"""The stages, in order; the observation's last feature is −1 in the search, +1 after."""
STAGE_FLAGS = {STAGES[0]: np.float32(-1.0), STAGES[1]: np.float32(1.0)}
"""The stage entry that ends the assembly's features (and a deployed decision process's)."""


@dataclass(frozen=True)
class SearchStageConfig:
    """The search stage on the assembly's scene."""

    control: ControlConfig = field(default_factory=search_control)
    """Position in the plane, the force law along the tool axis, the averaged safety monitor."""
    reward: SearchRewardConfig = field(default_factory=SearchRewardConfig)
    """Eq. 4-10."""
    task: SearchTaskConfig = field(default_factory=SearchTaskConfig)
    """Start offsets, search range, step limit (20), observation and mask source."""
    detector: ContactStateConfig = field(default_factory=ContactStateConfig)
    """The contact-state recognition whose decision is the hand-off."""


@dataclass(frozen=True)
class InsertionStageConfig:
    """The insertion stage, from the hand-off on (its start offsets are not used)."""

    control: ControlConfig = field(default_factory=insertion_control)
    """The 6-axis PI force law and the raw safety limits (150 N, 3 N·m)."""
    reward: InsertionRewardConfig = field(default_factory=InsertionRewardConfig)
    """Eq. 11-15."""
    task: InsertionTaskConfig = field(default_factory=handoff_task)
    """Success depth, step limit (30), action scale, observation bounds."""


@dataclass(frozen=True)
class AssemblyEnvConfig:
    """Everything ``PegInHole-Assembly-v0`` is built from: one scene, two stages."""

    scene: SceneConfig = field(default_factory=search_scene)
    """The one physical scene of both stages: chamfered hole, tool float, cameras."""
    search: SearchStageConfig = field(default_factory=SearchStageConfig)
    """The search stage."""
    insertion: InsertionStageConfig = field(default_factory=InsertionStageConfig)
    """The insertion stage."""
    randomize: PhysicsRandomizationConfig = field(default_factory=PhysicsRandomizationConfig)
    """Per-episode physics and sensing of the one scene, drawn at the search's reset (domain
    randomization; all off by default)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range (each stage's
        fields under its own prefix)."""
        search, insertion = self.stage_configs()
        for prefix, stage in (("search", search), ("insertion", insertion)):
            try:
                stage.validate()
            except ValueError as err:
                text = str(err)
                for part in ("task.", "reward.", "control.", "detector."):
                    text = text.replace(part, f"{prefix}.{part}")
                raise ValueError(text) from None
        if search.task.observation != "tri-modal":
            raise ValueError(
                "search.task.observation must be 'tri-modal' for the assembly (its observation "
                f"carries the cameras' masks), got {search.task.observation!r}"
            )

    def stage_configs(self) -> tuple[SearchEnvConfig, InsertionEnvConfig]:
        """The two stage envs' configs on the shared scene."""
        s, i = self.search, self.insertion
        return (
            SearchEnvConfig(self.scene, s.control, s.reward, s.task, s.detector, self.randomize),
            InsertionEnvConfig(self.scene, i.control, i.reward, i.task),
        )

    def feature_maps(self) -> dict[str, FeatureMap]:
        """Each stage's map from its raw observation to its features (what the stage envs
        build, and a deployment's decision process with them)."""
        return {
            STAGES[0]: self.search.task.feature_map(),
            STAGES[1]: self.insertion.task.feature_map(),
        }


class AssemblyEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    """Search, hand-off and insertion in one episode.

    **Action space.** ``Box(-1, 1, (6,))``. In the search stage the first two entries are the
    search's (Δp_x, Δp_y) (the rest is ignored); in the insertion stage all six are the
    insertion's pose increment.

    **Observation space.** ``Dict(masks=Box(0, 2, (2, H, W), uint8), features=Box(-1, 1,
    (13,)))``: the two cameras' per-pixel classes, and the active stage's 12 features (the
    search's Eq. 22 features in the search; in the insertion the Eq. 23 observation with the
    lateral position counted from where the hand-off found the peg) followed by the stage
    (−1 search, +1 insertion).

    **Rewards.** The active stage's: Eq. 4-10 in the search (its success bonus paid at the
    hand-off), Eq. 11-15 in the insertion.

    **Starting state.** The search's: pressed onto the top face at an offset from the hole.

    **Episode end.** Terminated when the insertion reaches the success depth, on either
    stage's failure (search out of range or force limit; the insertion's force limit) or a
    diverging simulation; truncated at the search's step limit while searching, and at the
    insertion's step limit after the hand-off. ``is_success`` needs a true hand-off: the
    detector firing with the peg not in the mouth (``false_handoff``) fails the assembly.

    **Info.** ``stage`` (the stage the step ran in), ``ticks`` (control ticks the step ran),
    ``steps`` and ``time_s`` (the whole episode, including the search's settle steps),
    ``search_steps``, ``insertion_steps``, ``max_force_n``/``max_torque_nm`` (the step's
    peaks), ``force_limit``, ``sim_unstable``, ``in_mouth`` (ground truth, search steps),
    ``handoff`` (once fired: its step, tick, time and the state handed over), ``false_handoff``,
    ``is_success``, and the active stage's reward terms.

    **Arguments.** ``config``: an :class:`AssemblyEnvConfig`; ``render_mode``: None or
    "rgb_array"; any further keyword is a dotted config key (``search.task.masks="unet"``).

    **Versions.** ``PegInHole-Assembly-v0``: the ``paper`` system, the paper's nominal method.
    ``PegInHole-Assembly-v1``: the ``robust`` system (:mod:`peg_in_hole.systems`), the config's
    defaults: the search's skills of ``PegInHole-Search-v1`` and the
    insertion's of ``PegInHole-Insertion-v1``. Keywords are dotted keys on top of either.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        config: AssemblyEnvConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        config = AssemblyEnvConfig() if config is None else config
        if overrides:
            config = override(config, {k.replace("__", "."): v for k, v in overrides.items()})
        config.validate()
        search_cfg, insertion_cfg = config.stage_configs()
        self.search = SearchEnv(search_cfg, render_mode)
        self.insertion = InsertionEnv(insertion_cfg, share=self.search)
        self.config = replace(
            config,
            search=replace(config.search, reward=self.search.config.reward),
            insertion=replace(config.insertion, reward=self.insertion.config.reward),
        )
        self.render_mode = render_mode
        self.model, self.data = self.search.model, self.search.data
        self.controller = self.search.controller  # its loop_steps count both stages' steps
        self.mouth, self.hole_rot = self.search.mouth, self.search.hole_rot
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        masks = self.search.observation_space["masks"]  # type: ignore[index]
        self.observation_space: spaces.Space[Any] = spaces.Dict(
            {"masks": masks, "features": spaces.Box(-1.0, 1.0, (13,), np.float32)}
        )
        self.render_masks = True
        """Render the masks in the insertion stage too (the phased insertion skill, which sees
        only the features, turns it off)."""
        self._float = _float_joint(self.model)
        self._settle_s = search_cfg.task.settle_steps * search_cfg.control.step_s
        self.stage = STAGES[0]
        self.last_log: Any = None
        self._search_steps = 0
        self._insertion_steps = 0
        self._handoff: dict[str, Any] | None = None
        self._ticks = 0
        self._time_s = 0.0

    # ------------------------------------------------------------------ helpers
    def to_hole(self, world_points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in m → hole-frame coordinates (..., 3) in m."""
        return self.search.to_hole(world_points)

    @property
    def drawn(self) -> dict[str, float]:
        """This episode's randomized values (the scene's, drawn at the search's reset)."""
        return self.search.drawn

    @property
    def last_raw(self) -> np.ndarray:
        """The raw observation (12,: mm, deg, N, N·m) behind the features of the last
        observation, the active stage's (its :class:`~peg_in_hole.envs.features.FeatureMap`,
        ``feature_maps[stage]``, and the stage flag make the features again)."""
        return (self.search if self.stage == STAGES[0] else self.insertion).last_raw

    @property
    def feature_maps(self) -> dict[str, FeatureMap]:
        """Each stage's map from its raw observation to its features."""
        return {STAGES[0]: self.search.features, STAGES[1]: self.insertion.features}

    def _observe(self, stage_obs: Any, stage: str) -> dict[str, np.ndarray]:
        flag = STAGE_FLAGS[stage]
        if stage == STAGES[0]:
            return {"masks": stage_obs["masks"], "features": np.append(stage_obs["features"], flag)}
        if self.render_masks:
            masks = self.search.masks()
        else:
            masks = np.zeros(self.observation_space["masks"].shape, np.uint8)  # type: ignore[index]
        return {"masks": masks, "features": np.append(stage_obs, flag).astype(np.float32)}

    def stage_observation(self, obs: dict[str, np.ndarray]) -> Any:
        """What the active stage's own env would have observed: the search's Dict, or the
        insertion's 12 features (a phased policy of either stage runs on it)."""
        if self.stage == STAGES[0]:
            return {"masks": obs["masks"], "features": obs["features"][:12]}
        return obs["features"][:12]

    def _handoff_state(self, search_info: dict[str, Any]) -> dict[str, Any]:
        pos, rotvec = self.search.controller.tcp_pose()
        offset = self.search.to_true_hole(pos) * 1e3
        wrench = self.search.controller.wrench
        compression = 0.0 if self._float is None else float(-self.data.qpos[self._float]) * 1e3
        return {
            "step": self._search_steps,
            "tick": self._ticks,
            "time_s": self._time_s,
            "in_mouth": bool(search_info["in_mouth"]),
            "offset_mm": [float(v) for v in offset],
            "lateral_mm": float(np.hypot(offset[0], offset[1])),
            "tilt_deg": float(np.degrees(np.linalg.norm(self.search.tool_rotvec(rotvec)))),
            "float_compression_mm": compression,
            "wrench": [float(v) for v in wrench],
        }

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        obs, info = self.search.reset(seed=int(self.np_random.integers(2**31)), options=options)
        self.stage = STAGES[0]
        self.last_log = None
        self._search_steps = 0
        self._insertion_steps = 0
        self._handoff = None
        self._ticks = 0
        self._time_s = self._settle_s + self.search.setup_s  # a touch-off's time counts
        return self._observe(obs, self.stage), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        ran = self.stage
        stage_env: Any = self.search if ran == STAGES[0] else self.insertion
        obs, reward, terminated, truncated, info = stage_env.step(a[:2] if ran == "search" else a)
        log = stage_env.last_log
        self.last_log = log
        ticks = 0 if log is None else log.ticks
        if "feel_search" in info:  # the search went on by feel after the policy's move
            ticks += round(info["feel_search"]["time_s"] / stage_env.controller.config.tick_s)
        self._ticks += ticks
        self._time_s += ticks * stage_env.controller.config.tick_s
        out: dict[str, Any] = {
            k: v for k, v in info.items() if k not in ("steps", "time_s", "is_success")
        }
        if ran == STAGES[0]:
            self._search_steps += 1
            if info["is_success"]:  # the hand-off, from the contact-state recognition
                self._handoff = self._handoff_state(info)
                obs, _ = self.insertion.take_over(self.search)
                self.stage = STAGES[1]
                terminated = truncated = False
            success = False
        else:
            self._insertion_steps += 1
            success = bool(info["is_success"]) and bool(self._handoff and self._handoff["in_mouth"])
        out.update(
            stage=ran,
            ticks=ticks,
            steps=self._search_steps + self._insertion_steps,
            search_steps=self._search_steps,
            insertion_steps=self._insertion_steps,
            time_s=self._time_s,
            in_mouth=bool(info["in_mouth"]) if ran == STAGES[0] else info["depth_mm"] > 0,
            handoff=copy.deepcopy(self._handoff),  # each info its own (users keep them)
            false_handoff=bool(self._handoff is not None and not self._handoff["in_mouth"]),
            is_success=success,
        )
        return self._observe(obs, self.stage), float(reward), terminated, truncated, out

    def render(self) -> np.ndarray | None:
        """An RGB frame from the front camera when ``render_mode == "rgb_array"``."""
        return self.search.render()

    def close(self) -> None:
        self.insertion.close()
        self.search.close()


def _float_joint(model: Any) -> int | None:
    """qpos address of the tool float's slide joint, None on a rigid tool."""
    try:
        return int(model.jnt_qposadr[model.joint(names.TOOL_FLOAT_JOINT).id])
    except KeyError:
        return None


__all__ = [
    "STAGES",
    "STAGE_FLAGS",
    "AssemblyEnv",
    "AssemblyEnvConfig",
    "InsertionStageConfig",
    "SearchStageConfig",
]
