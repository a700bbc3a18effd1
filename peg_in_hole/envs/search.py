"""``PegInHole-Search-v0``: the search stage of the paper (§3.2.2, §4.1, Eq. 4–10, 22)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import mujoco
import numpy as np
from gymnasium import spaces

from peg_in_hole.config import override
from peg_in_hole.control import StepLog
from peg_in_hole.control.contact_state import DropDetector
from peg_in_hole.control.feel import FeelSearch
from peg_in_hole.control.safety import SafetyMonitor
from peg_in_hole.control.touchoff import tilt_slope
from peg_in_hole.envs.base import MujocoTaskEnv
from peg_in_hole.envs.search_config import (
    _MODE_FEATURES,
    FEATURE_NAMES,
    MASK_SOURCES,
    OBS_MODES,
    SearchEnvConfig,
    SearchTaskConfig,
    search_control,
    search_scene,
)
from peg_in_hole.envs.search_views import SearchViews
from peg_in_hole.rewards import SearchReward


class SearchEnv(MujocoTaskEnv):
    """Find the hole: slide the peg, pressed onto the top face, until it drops into the mouth.

    **Description.** The hole's position is known only roughly: the arm has brought the peg to
    the estimated hole position, which is off by (d_x, d_y) from the true one (Table 1's domains,
    |d_x| ≤ 20 mm, |d_y| ≤ 5 mm). The PI force law presses the peg onto the top face with the
    desired force (0, 0, 15 N under ``robust``, 25 N under ``paper``); each action moves it in the
    plane, spread over 25 ticks of 5 ms.
    Two cameras, front and side, 90° apart in the xoy plane, watch the mouth.

    **Action space.** ``Box(-1, 1, (2,))``: (Δp_x, Δp_y) in the hole frame, scaled to
    ±``max_translation_mm``. The force law keeps the contact along z and in rotation.

    **Observation space.** By ``task.observation``:

    - ``tri-modal`` (default): ``Dict(masks=Box(0, 2, (2, H, W), uint8), features=Box(-1, 1,
      (12,), float32))``: the per-pixel class (0 background, 1 peg, 2 hole) of each camera,
      from the segmentation render (``masks="ground-truth"``) or from the U-Net on the RGB
      frames (``masks="unet"``), and the 12 features of Eq. 22.
    - ``force-position``: the 12 features alone, ``Box(-1, 1, (12,))``.
    - ``position``: the pose features (p, o), ``Box(-1, 1, (6,))``.
    - ``force``: the F/T features (F, M), ``Box(-1, 1, (6,))``.

    The features, normalized by Eq. 25: the tip's displacement from where the search started
    (x, y; the estimated hole position) and its height above the top face's plane (z; the
    estimated hole pose gives the plane), mm, hole frame; its rotation from tool-down, deg;
    contact force, N, and torque, N·m, tared. The position features say where the peg has gone, not where the hole is:
    only the images see the hole.

    **Rewards.** ``peg_in_hole.rewards.SearchReward`` (Eq. 4–10) on the post-step state: step
    count, the fuzzy quality of the true offset (d_x, d_y) (Table 1 and 2; training signal
    only, never observed), +1 on success, −2 on failure (out of range or the force limit). The
    terms go into ``info``.

    **Starting state.** Tip ``start_gap_mm`` above the top face at the offset, tool down, then
    ``settle_steps`` steps of the force law pressing it on through the tool float (a passive
    spring along the tool axis, ``scene.tool``); the search starts where the tip then is.

    **Episode end.** Terminated on success, decided by the drop detector from the sensor signals
    (:class:`~peg_in_hole.control.contact_state.DropDetector`: during the step the normal force
    fell below ``detector.force_fraction`` of the desired force, and the tip ended it
    ``detector.drop_mm`` below the face plane; the motion halts once the normal force has
    read below that threshold ``detector.halt_samples`` times running, or once below
    ``detector.halt_at_once_fraction`` of the desired force, so the peg is not dragged across
    the mouth; it also stops when the force across the tool axis passes
    ``control.guard.lateral_n``); on leaving the search range (|d_x| > ``range_x_mm`` or
    |d_y| > ``range_y_mm``, a failure); on the force/torque limit (the paper's
    150 N and 3 N·m on the wrench averaged over 15 ms, ``control.guard``, a failure);
    on a diverging simulation (``info["sim_unstable"]``). Truncated at ``max_steps`` (20).
    With ``task.feel_after`` K (None: never), step K of a search that has not ended goes on by
    feel (:class:`~peg_in_hole.control.feel.FeelSearch`, from where the peg is) and ends the
    episode: a success if the peg dropped in, else a failure; ``info["feel_search"]`` holds its
    outcome and its time counts in ``time_s``.

    **Info.** Every reward term; ``offset_mm`` (true d_x, d_y, d_z of the tip from the mouth:
    ground truth for scoring the detector), ``in_mouth`` (ground truth: tip ``in_mouth_mm``
    below the mouth plane), ``is_success`` (the detector), ``out_of_range``, ``max_force_n``,
    ``max_torque_nm``, ``force_limit``, ``sim_unstable``, ``steps``, ``time_s``.

    **Arguments.** ``config``: a :class:`SearchEnvConfig`; ``render_mode``: None or
    "rgb_array"; any further keyword is a dotted config key (``task.observation="force"``).

    **Versions.** ``PegInHole-Search-v0``: the ``paper`` system, the paper's nominal method.
    ``PegInHole-Search-v1``: the ``robust`` system (:mod:`peg_in_hole.systems`), the config's
    defaults: the sensor tared at each reset, the face touched off and both
    views rectified onto it, a 15 N press with a guarded move at 20 N, each move kept to the box
    that holds the hole, the walk by feel after 4 steps, and contacts solved to 1e-10 m.
    Keywords are dotted keys on top of either.
    """

    def __init__(
        self,
        config: SearchEnvConfig | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ) -> None:
        config = SearchEnvConfig() if config is None else config
        if overrides:
            config = override(config, {k.replace("__", "."): v for k, v in overrides.items()})
        config.validate()
        task = config.task
        reward = config.task_reward()
        self.config = replace(config, reward=reward)
        super().__init__(config.scene, config.control, render_mode, randomize=config.randomize)
        self.task = task
        self.reward_fn = SearchReward(reward)
        self.detector = DropDetector(config.detector, config.control.force.desired_wrench[2])
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._features = _MODE_FEATURES[task.observation]
        n = self._features.stop - self._features.start
        feature_space = spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.views: SearchViews | None = None
        """The cameras and the masks the policy sees (None in the two-modal observations)."""
        self.observe_masks = True
        """Segment the camera frames into the observation's masks (a deployment that runs the
        segmentation in its decision process turns it off: the masks are then zeros)."""
        if task.observation == "tri-modal":
            self.views = SearchViews(self.model, task)
            masks = spaces.Box(0, 2, self.views.shape, np.uint8)
            self.observation_space: spaces.Space[Any] = spaces.Dict(
                {"masks": masks, "features": feature_space}
            )
        else:
            self.observation_space = feature_space
        self.features = task.feature_map()
        """Eq. 25 and the observation mode's entries (what a deployment's decision process
        builds the observation with)."""
        self.last_raw = np.zeros(12)
        """The raw observation (mm, deg, N, N·m) behind the last observation returned."""
        self._step_m = task.max_translation_mm * 1e-3
        self._box_m = (
            (np.array([task.offset_x_mm, task.offset_y_mm]) + task.hole_tolerance_mm) * 1e-3
            if task.keep_to_offsets
            else None
        )
        axis = self.hole_rot[:, 2].copy()
        desired = config.control.force.desired_wrench[2]
        self.monitor = SafetyMonitor(
            config.control.guard,
            axis,
            threshold_n=self.detector.threshold_n,
            halt_samples=config.detector.halt_samples,
            floor_n=config.detector.halt_at_once_fraction * desired,
        )
        self._yield_normal = axis if config.control.guard.yield_at_halt else None
        self._q_home = self.home(self.mouth + self.hole_rot @ np.array([0, 0, 1e-3]))
        reach = math.hypot(task.offset_x_mm, task.offset_y_mm) + config.scene.peg.size_mm / 2
        self._start_lift_mm = tilt_slope(config.randomize.hole_tilt_deg) * reach
        """Lift of the first pose over the believed face: the most a tilt within the
        randomized range can raise the face under the peg (0 with no tilt range)."""
        if task.touch_off:
            clearance, tolerance = config.scene.hole.clearance_mm, task.hole_tolerance_mm
            self.make_probe(task.touch, clearance, tolerance, task.touch_off_from_truth)
        if task.zero_sensor:
            self.zero_sensor_at_start()
        self.feeler: FeelSearch | None = None
        if task.feel_after is not None:
            self.feeler = FeelSearch(self.controller, task.feel, self.sensor_lever_m())
        self._start = np.zeros(3)  # hole frame, m: where the search began
        self._step, self._feel_s = 0, 0.0  # policy steps; simulated time felt for, s
        self.last_log: StepLog | None = None

    # ------------------------------------------------------------------ helpers
    def _features_raw(
        self, tip_world: np.ndarray, rotvec: np.ndarray, wrench: np.ndarray
    ) -> np.ndarray:
        tip = self.to_hole(tip_world)
        raw = np.empty(12)
        raw[:2] = (tip[:2] - self._start[:2]) * 1e3
        raw[2] = tip[2] * 1e3  # height above the face plane
        raw[3:6] = np.degrees(self.hole_rot.T @ self.tool_rotvec(rotvec))
        raw[6:] = wrench
        self.last_raw = raw
        return raw

    def _observe(self, raw: np.ndarray) -> Any:
        features = self.features(raw)
        if self.views is None:
            return features
        if not self.observe_masks:
            return {"masks": np.zeros(self.views.shape, np.uint8), "features": features}
        return {"masks": self.views.masks(self.data), "features": features}

    @property
    def cameras(self) -> Any:
        """The two search cameras (:class:`~peg_in_hole.vision.render.SegmentedCameras`), or
        None in the two-modal observation."""
        return None if self.views is None else self.views.cameras

    def masks(self) -> np.ndarray:
        """The per-pixel classes the policy sees now, (n_cameras, H, W) uint8."""
        assert self.views is not None, "masks need the tri-modal observation"
        return self.views.masks(self.data)

    def _out_of_range(self, truth: np.ndarray) -> bool:
        """The tip (true offset, mm) beyond the search range."""
        return bool(abs(truth[0]) > self.task.range_x_mm or abs(truth[1]) > self.task.range_y_mm)

    def offset_mm(self) -> np.ndarray:
        """Ground truth: the tip relative to the mouth, hole frame, mm (3,)."""
        pos, _ = self.controller.tcp_pose()
        out: np.ndarray = self.to_true_hole(pos) * 1e3
        return out

    # ------------------------------------------------------------------ API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self.seed_controller(int(self.np_random.integers(2**31)))
        t = self.task
        if options and "offset_mm" in options:
            dx, dy = (float(v) for v in options["offset_mm"])
        else:
            dx = float(self.np_random.uniform(-t.offset_x_mm, t.offset_x_mm))
            dy = float(self.np_random.uniform(-t.offset_y_mm, t.offset_y_mm))
        drawn = self.randomize_episode()
        if self.views is not None and self.views.realism is not None:
            seed = int(self.np_random.integers(2**31))
            camera = self.views.realism.draw(np.random.default_rng(seed))
            drawn = {**drawn, **{f"camera_{k}": v for k, v in camera.items()}}
            self.drawn = drawn
        self.adopt_frame(self.nominal_rot, None)
        start_hole = np.array([dx, dy, t.start_gap_mm + self._start_lift_mm]) * 1e-3
        start = self.mouth + self.hole_rot @ start_hole
        q = self.home(start, seed=self._q_home)
        mujoco.mj_resetData(self.model, self.data)  # the tool float at rest, time at zero
        self.controller.reset(q, start)
        touch = self.measure_axis(np.array([dx, dy, t.start_gap_mm]) * 1e-3)
        if touch is not None:  # watch, yield and press along the measured axis
            axis = self.hole_rot[:, 2].copy()
            self.monitor.set_axis(axis)
            self._yield_normal = axis if self.config.control.guard.yield_at_halt else None
        for _ in range(t.settle_steps):
            self.controller.step(np.zeros(6))
        if self.views is not None:
            level = t.view_rectification and touch is not None
            turn = self.hole_rot @ self.nominal_rot.T
            self.views.start(
                self.data, t.camera_registration, (self.mouth, turn) if level else None
            )
        pos, rotvec = self.controller.tcp_pose()
        tip = self.to_hole(pos)
        self._start = np.array([tip[0], tip[1], 0.0])  # where the search starts, as measured
        # The fall is measured from the face's plane, which the estimated hole pose gives (the
        # peg may already be over the mouth at the start, with no face to rest on).
        self.detector.reset(0.0)
        self._step, self._feel_s = 0, 0.0
        self.last_log = None
        raw = self._features_raw(pos, rotvec, self.controller.wrench)
        truth = self.to_true_hole(pos) * 1e3
        info: dict[str, Any] = {
            "start_offset_mm": (dx, dy),
            "offset_mm": tuple(float(v) for v in truth),
        }
        if drawn:
            info["randomization"] = drawn
        if self.views is not None and self.views.image_shift is not None:
            info["image_shift_px"] = self.views.image_shift.tolist()
        if touch is not None:
            info.update(self.touch_off_info(touch))
        return self._observe(raw), info

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        a = self.check_action(action)
        delta = np.zeros(6)
        if self._box_m is None:
            delta[:3] = self.hole_rot @ np.array([a[0], a[1], 0.0]) * self._step_m
        else:  # keep to the box round the start that holds the hole
            at = self.last_raw[:2] * 1e-3
            move = np.clip(at + np.array([a[0], a[1]]) * self._step_m, -self._box_m, self._box_m)
            move -= at
            delta[:3] = self.hole_rot @ np.array([move[0], move[1], 0.0])
        self.disturb()
        log = self.controller.step(delta, halt=self.monitor, yield_normal=self._yield_normal)
        tripped = bool(log.safety_tripped or self.monitor.tripped)
        self.last_log = log
        self._step += 1
        tip_world = log.final_pos
        raw = self._features_raw(tip_world, log.final_rotvec, log.wrench[-1])
        unstable = bool(log.unstable or not np.isfinite(raw).all())
        truth = self.to_true_hole(tip_world) * 1e3 if not unstable else np.zeros(3)
        normal = log.wrench[:, :3] @ self.hole_rot[:, 2]  # force along the hole axis, N (n,)
        success = (
            not unstable
            and not tripped
            and self.detector.update(normal, raw[2])  # encoder height above the face, mm
        )
        out_of_range = self._out_of_range(truth)
        failure = (out_of_range or tripped) and not success
        peak = np.abs(log.wrench).max(axis=0) if not unstable else np.zeros(6)
        feel = None
        ongoing = not (success or failure or unstable)
        if self.feeler is not None and self._step == self.task.feel_after and ongoing:
            # the policy has not found it: feel on from where the peg is
            feel = self.feeler.run(self.mouth, self.hole_rot, recentre=False)
            self._feel_s = feel.time_s
            tip_world, rotvec = self.controller.tcp_pose()
            truth = self.to_true_hole(tip_world) * 1e3
            raw = self._features_raw(tip_world, rotvec, self.controller.wrench)
            success, failure, tripped = feel.found, not feel.found, feel.tripped
            out_of_range = self._out_of_range(truth)
            peak = np.maximum(peak, [feel.max_force_n] * 3 + [feel.max_torque_nm] * 3)
        terms = self.reward_fn(
            float(truth[0]), float(truth[1]), self._step, success=success, failure=failure
        )
        terminated = bool(success or failure or unstable)
        truncated = not terminated and self._step >= self.task.max_steps
        info: dict[str, Any] = {
            **terms.as_info(),
            "offset_mm": tuple(float(v) for v in truth),
            "in_mouth": bool(truth[2] <= -self.task.in_mouth_mm),
            "is_success": bool(success),
            "out_of_range": out_of_range,
            "max_force_n": float(peak[:3].max()),
            "max_torque_nm": float(peak[3:].max()),
            "force_limit": tripped,
            "sim_unstable": unstable,
            "steps": self._step,
            "time_s": self.setup_s
            + self._feel_s
            + self._step * self.controller.config.ticks_per_step * self.controller.config.tick_s,
        }
        if feel is not None:
            info["feel_search"] = feel.record()
        reward = float(terms.total) if not unstable else 0.0
        return self._observe(raw), reward, terminated, truncated, info

    def close(self) -> None:
        if self.views is not None:
            self.views.close()
        super().close()


__all__ = [
    "FEATURE_NAMES",
    "MASK_SOURCES",
    "OBS_MODES",
    "SearchEnv",
    "SearchEnvConfig",
    "SearchTaskConfig",
    "search_control",
    "search_scene",
]
