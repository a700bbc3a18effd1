"""``PegInHole-Insertion-v0``: the insertion stage of the paper (§3.2.3, §4.3, Eq. 11–15, 23–25)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from peg_in_hole.config import override
from peg_in_hole.control import StepLog
from peg_in_hole.control.feel import FeelSearch, axis_from_chamfer
from peg_in_hole.control.touchoff import tilt_slope
from peg_in_hole.envs.base import MujocoTaskEnv
from peg_in_hole.envs.insertion_config import OBS_NAMES, InsertionEnvConfig, InsertionTaskConfig
from peg_in_hole.rewards import InsertionReward


class InsertionEnv(MujocoTaskEnv):
    """Insert the peg from just above the mouth to the success depth under PI force control.

    **Description.** A UR5e holds the peg through a wrist F/T sensor just above the hole, with a
    lateral offset. Each action is a pose increment that the control layer spreads over 25 ticks
    of 5 ms (8 Hz policy, 200 Hz control) while the PI force law keeps the contact compliant
    (desired wrench (0, 0, 10 N, 0, 0, 0) under ``robust``, (0, 0, 25 N, 0, 0, 0) under ``paper``).

    **Action space.** ``Box(-1, 1, (6,))``: (Δp_x, Δp_y, Δp_z, Δo_x, Δo_y, Δo_z) in the hole's
    frame (z out of the hole), scaled to ±``max_translation_mm`` and ±``max_rotation_deg``
    (Eq. 24). Δp_z < 0 moves into the hole.

    **Observation space.** ``Box(-1, 1, (12,), float32)``, Eq. 23 normalized by Eq. 25 from
    ``obs_low``/``obs_high`` and clipped: tip position relative to the mouth in the hole frame
    (mm), tip rotation vector relative to tool-down (deg), contact force (N) and torque (N·m)
    on the peg, world axes, peg weight tared.

    **Rewards.** ``peg_in_hole.rewards.InsertionReward`` on the post-step state: depth d_z below
    the mouth, progress Δz of the step, the step's peak max(|F_x|, |F_y|, |F_z|) and peak
    max(|M_x|, |M_y|, |M_z|) (Eq. 13–15), step count k. Fuzzy by default
    (``reward.quality="traditional"`` for the §5.2 ablation). The terms go into ``info``.

    **Starting state.** Arm at rest, tip ``start_height_mm`` above the mouth, offset uniform in
    (−``offset_mm``, ``offset_mm``) on x and y of the hole frame, tool down.

    **Episode end.** Terminated on success (depth ≥ ``success_depth_mm``), on the force/torque
    limit (|F| > 150 N or |M| > 3 N·m, ``info["force_limit"]``) or on a diverging simulation
    (``info["sim_unstable"]``). Truncated at ``max_steps`` (30) by the env itself.

    **Arguments.** ``config``: an :class:`InsertionEnvConfig`; ``render_mode``: None or
    "rgb_array"; any further keyword is a dotted config key (``scene.hole.clearance_mm=0.5``).
    ``env.unwrapped.model`` and ``env.unwrapped.data`` are the MuJoCo model and data;
    ``env.unwrapped.last_log`` is the tick-level :class:`~peg_in_hole.control.StepLog` of the
    last step.

    **Versions.** ``PegInHole-Insertion-v0``: the ``paper`` system, the paper's nominal method.
    ``PegInHole-Insertion-v1``: the ``robust`` system (:mod:`peg_in_hole.systems`), the config's
    defaults: the tool float, a tared sensor, 1e-10 m contacts, the walk by feel into the mouth, the hand-off
    origin, 10 N, a law that yields across the axis and runs fast down the bore. Keywords are
    dotted keys on top of either; ``InsertionEnv()`` itself is ``-v1``'s.
    """

    def __init__(
        self,
        config: InsertionEnvConfig | None = None,
        render_mode: str | None = None,
        share: MujocoTaskEnv | None = None,
        **overrides: Any,
    ) -> None:
        config = InsertionEnvConfig() if config is None else config
        if overrides:
            config = override(config, {k.replace("__", "."): v for k, v in overrides.items()})
        config.validate()
        task = config.task
        reward = config.task_reward()
        self.config = replace(config, reward=reward)
        super().__init__(
            config.scene, config.control, render_mode, share, None if share else config.randomize
        )
        self.task = task
        self.reward_fn = InsertionReward(reward)
        self.action_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.observation_space = spaces.Box(-1.0, 1.0, (12,), np.float32)
        self.features = task.feature_map()
        """Eq. 25 (what a deployment's decision process builds the observation with)."""
        self.last_raw = np.zeros(12)
        """The raw observation (mm, deg, N, N·m) behind the last observation returned."""
        t, r = task.max_translation_mm * 1e-3, math.radians(task.max_rotation_deg)
        self._action_scale = np.array([t, t, t, r, r, r])
        reach = config.scene.peg.size_mm / 2 + math.sqrt(2) * task.offset_mm
        rise = tilt_slope(config.randomize.hole_tilt_deg) * (reach + config.scene.hole.clearance_mm)
        self.start_height_mm = task.start_height_mm + rise
        """Start height above the (believed) mouth: the task's, plus the most a hole tilted
        within the randomized range (on both axes) lifts the face under a peg started anywhere
        in the offset range (the tolerance is known, the tilt is not)."""
        self._q_home = self.home(
            self.mouth + self.hole_rot @ np.array([0, 0, self.start_height_mm * 1e-3])
        )
        self._step = 0
        self._recentre_at = 0.0  # the depth that re-counts the lateral origin, until it has
        self._walk_at: int | None = None  # the step after which a peg at the entry walks
        self._bore = False  # the force law runs the bore's axial gain
        self._depth_mm = 0.0
        self._origin_mm = np.zeros(3)  # hole frame: where lateral positions count from
        self.last_log: StepLog | None = None
        if task.touch_off:
            self.make_probe(task.touch, config.scene.hole.clearance_mm, task.hole_tolerance_mm)
        if task.zero_sensor:
            self.zero_sensor_at_start()
        self.feeler: FeelSearch | None = None
        if task.feel_after is not None or task.handoff_feel_after is not None:
            self.feeler = FeelSearch(self.controller, task.feel, self.sensor_lever_m())

    # ------------------------------------------------------------------ helpers
    def normalize(self, raw: np.ndarray) -> np.ndarray:
        """Eq. 25: raw observation (12,) in mm, deg, N, N·m → [−1, 1], float32."""
        return self.features(raw)

    def denormalize(self, obs: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`normalize` (inside the bounds)."""
        return self.features.inverse(obs)

    def _raw_obs(self, tip_world: np.ndarray, rotvec: np.ndarray, wrench: np.ndarray) -> np.ndarray:
        raw = np.empty(12)
        raw[:3] = self.to_hole(tip_world) * 1e3 - self._origin_mm
        raw[3:6] = np.degrees(self.hole_rot.T @ self.tool_rotvec(rotvec))
        raw[6:] = wrench
        self.last_raw = raw
        return raw

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.seed_controller(int(self.np_random.integers(2**31)))
        if options and "offset_mm" in options:
            dx, dy = (float(v) for v in options["offset_mm"])
        else:
            dx, dy = self.np_random.uniform(-self.task.offset_mm, self.task.offset_mm, 2)
        drawn = self.randomize_episode()
        start_hole = np.array([dx, dy, self.start_height_mm]) * 1e-3
        start = self.mouth + self.hole_rot @ start_hole
        q = self.home(start, seed=self._q_home)
        if self.scene.tool.stiffness_n_per_m:  # the tool float at rest, time at zero (a rigid
            mujoco.mj_resetData(self.model, self.data)  # tool's episodes stay as they were)
        self.controller.reset(q, start)
        # measured, the axis needs no margin for the tilt: the task's start height along it
        touch = self.measure_axis(np.array([dx, dy, self.task.start_height_mm]) * 1e-3)
        if touch is not None:
            start = self.controller.tcp_pose()[0]
        self._origin_mm = np.zeros(3)
        feel = None
        if self.feeler is not None and self.task.feel_after is not None:  # into the mouth first
            feel = self.feeler.run(self.mouth, self.hole_rot)
        if feel is not None:
            start = self.controller.tcp_pose()[0]
            if feel.found:  # where the peg entered is the best estimate of the hole's axis
                self._origin_mm = np.array([*(self.to_hole(start)[:2] * 1e3), 0.0])
        self._step = 0
        self._recentre_at = self.task.recentre_depth_mm
        self._walk_at = None
        self.last_log = None
        turned = touch is not None or feel is not None
        rotvec = self.controller.tcp_pose()[1] if turned else np.zeros(3)
        raw = self._raw_obs(start, rotvec, self.controller.wrench)
        self._axial_gain(raw[2], start=True)
        # the first step's progress counts from the start height (in the real hole's frame)
        self._depth_mm = self._true_depth_mm(start)
        info: dict[str, Any] = {"start_offset_mm": (dx, dy), "depth_mm": self._depth_mm}
        if drawn:
            info["randomization"] = drawn
        if touch is not None:
            info.update(self.touch_off_info(touch))
        if feel is not None:
            self.setup_s += feel.time_s
            before = info.get("setup_peak", (0.0, 0.0))
            info["setup_peak"] = (
                max(before[0], feel.max_force_n),
                max(before[1], feel.max_torque_nm),
            )
            info["feel_search"] = feel.record()
        return self.normalize(raw), info

    def _axial_gain(self, height_mm: float, start: bool = False) -> None:
        """Once the tip's measured height (mm, the mouth's plane at 0) is ``task.bore_depth_mm``
        below the mouth, the force law along z runs with ``task.bore_axial`` for the rest of the
        episode; until then (and from the ``start`` of an episode on) with the config's gains."""
        depth = self.task.bore_depth_mm
        deep = (self._bore and not start) or (bool(depth) and height_mm <= -depth)
        if start or deep != self._bore:
            ki, step = self.task.bore_axial if deep else (None, None)
            self.controller.force.set_axis_gain(2, ki, step)
            self._bore = deep

    def _true_depth_mm(self, tip_world: np.ndarray) -> float:
        """The tip's depth below the mouth along this episode's real hole axis, mm (the
        observation's, the nominal frame's, when nothing is randomized)."""
        return float(-self.to_true_hole(tip_world)[2] * 1e3)

    def take_over(self, before: MujocoTaskEnv) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode from where the stage ``before`` (sharing this env's arm) left the
        peg, with no reset: the physics state goes on, this stage's controller takes over
        (:meth:`~peg_in_hole.control.ComplianceController.take_over`). The lateral position
        counts from where the tip is now (after a search, the best estimate of the hole's
        axis), or from the axis the chamfer's push points to (``task.handoff_axis_n``); the
        height, as always, from the mouth's plane. A peg still at the entry after
        ``task.handoff_feel_after`` steps walks by feel (:meth:`step`). Returns ``reset``'s
        pair."""
        self.controller.take_over(before.controller)
        self.follow_randomization()
        self.adopt_frame(before.hole_rot, before.aligned_quat)  # what the first stage measured
        pos, rotvec = self.controller.tcp_pose()
        tip = self.to_hole(pos) * 1e3
        self._origin_mm = np.array([tip[0], tip[1], 0.0])
        if self.task.handoff_axis_n:
            hole, force = self.config.scene.hole, self.hole_rot.T @ self.controller.wrench[:3]
            self._origin_mm[:2] += axis_from_chamfer(
                force, tip[2], hole.clearance_mm, hole.chamfer_mm, self.task.handoff_axis_n
            )
        self._step = 0
        self._recentre_at = self.task.recentre_depth_mm
        self._walk_at = self.task.handoff_feel_after
        self.setup_s = 0.0
        self.last_log = None
        raw = self._raw_obs(pos, rotvec, self.controller.wrench)
        self._axial_gain(raw[2], start=True)
        self._depth_mm = self._true_depth_mm(pos)
        return self.normalize(raw), {"start_offset_mm": (0.0, 0.0), "depth_mm": self._depth_mm}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        delta = self.check_action(action) * self._action_scale
        delta[:3] = self.hole_rot @ delta[:3]
        delta[3:] = self.hole_rot @ delta[3:]
        self.disturb()
        log = self.controller.step(delta)
        self.last_log = log
        self._step += 1
        tip = log.final_pos
        raw = self._raw_obs(tip, log.final_rotvec, log.wrench[-1])
        self._axial_gain(raw[2])
        felt = None
        if self._step == self._walk_at and not (self._bore or log.unstable):
            # still at the entry: walk by feel from where the peg is till it drops in
            assert self.feeler is not None
            felt = self.feeler.run(self.mouth, self.hole_rot, recentre=False)
            self.setup_s += felt.time_s
            tip, rotvec = self.controller.tcp_pose()
            raw = self._raw_obs(tip, rotvec, self.controller.wrench)
            if felt.found:  # where the peg entered is the best estimate of the hole's axis
                self._origin_mm[:2] += raw[:2]
                raw[:2] = 0.0
            self._axial_gain(raw[2])
        if self._recentre_at and raw[2] <= -self._recentre_at:  # in the bore: count from here
            self._origin_mm[:2] += raw[:2]
            raw[:2] = 0.0
            self._recentre_at = 0.0
        unstable = bool(log.unstable or not np.isfinite(raw).all())
        depth = self._true_depth_mm(tip) if not unstable else 0.0
        dz = depth - self._depth_mm
        self._depth_mm = depth
        peak = np.abs(log.wrench).max(axis=0) if not unstable else np.zeros(6)
        max_force, max_torque = float(peak[:3].max()), float(peak[3:].max())
        if felt is not None:
            max_force, max_torque = (
                max(max_force, felt.max_force_n),
                max(max_torque, felt.max_torque_nm),
            )
        success = depth >= self.task.success_depth_mm and not unstable
        terms = self.reward_fn(depth, dz, max_force, max_torque, self._step, success=success)
        force_limit = log.safety_tripped and self.task.end_on_force_limit
        terminated = bool(success or force_limit or unstable)
        truncated = not terminated and self._step >= self.task.max_steps
        info: dict[str, Any] = {
            **terms.as_info(),
            "depth_mm": depth,
            "dz_mm": dz,
            "max_force_n": max_force,
            "max_torque_nm": max_torque,
            "lateral_offset_mm": (float(raw[0]), float(raw[1])),
            "is_success": bool(success),
            "force_limit": bool(log.safety_tripped),
            "sim_unstable": unstable,
            "steps": self._step,
            "time_s": self.setup_s
            + self._step * self.controller.config.ticks_per_step * self.controller.config.tick_s,
        }
        if felt is not None:
            info["feel_search"] = felt.record()
        reward = float(terms.total) if not unstable else 0.0
        return self.normalize(raw), reward, terminated, truncated, info


__all__ = ["OBS_NAMES", "InsertionEnv", "InsertionEnvConfig", "InsertionTaskConfig"]
