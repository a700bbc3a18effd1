"""MuJoCo plumbing shared by the tasks: model, data, controller, seeding, rendering."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from peg_in_hole.control import ComplianceController, ControlConfig
from peg_in_hole.control.force import ForceControlConfig
from peg_in_hole.control.ik import rotvec_between
from peg_in_hole.control.touchoff import (
    FaceProbe,
    TouchOff,
    TouchOffConfig,
    probe_geometry,
)
from peg_in_hole.sim import SceneConfig, build_model, names
from peg_in_hole.sim.randomize import PhysicsRandomizationConfig, PhysicsRandomizer

ZERO_TICKS = 20
"""Control ticks whose readings the sensor's zero is the mean of (0.1 s at 200 Hz)."""

HOME_SEED = np.array([np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])
"""Joint angles the homing IK starts from: elbow up, wrist down, facing the hole."""


class MujocoTaskEnv(gym.Env[np.ndarray, np.ndarray]):
    """A Gymnasium env over one scene and the compliance controller; tasks add the MDP.

    ``share``: another task env whose model, data and arm this one runs on (a later stage of
    one assembly, with its own control configuration on the same hardware).

    ``randomize``: the per-episode physics and sensing ranges (domain randomization, off by
    default). Two hole frames then differ: :attr:`mouth` and :attr:`hole_rot` are the nominal
    pose, the one the robot believes in, and every observation and action is in it;
    :attr:`true_mouth` and :attr:`true_rot` are where this episode's hole really is, and only
    the scoring (success, ground truth in ``info``) reads them. A stage built with ``share``
    reads the first stage's randomizer, which draws once per episode.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}  # noqa: RUF012 (gymnasium API)

    def __init__(
        self,
        scene: SceneConfig,
        control: ControlConfig,
        render_mode: str | None = None,
        share: MujocoTaskEnv | None = None,
        randomize: PhysicsRandomizationConfig | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        self.scene = scene
        self.render_mode = render_mode
        if share is None:
            self.model = build_model(scene)
            self.data = mujoco.MjData(self.model)
            self.controller = ComplianceController(self.model, self.data, control)
        else:
            # Another stage on the same hardware: its model, data and arm (one sensor).
            mine, theirs = control, share.controller.config
            if mine.tick_s != theirs.tick_s or mine.sensor != theirs.sensor:
                raise ValueError(
                    "stages share one arm and sensor: control.tick_s and control.sensor must "
                    "match the first stage's"
                )
            self.model, self.data = share.model, share.data
            self.controller = share.controller.sibling(control)
        self._mouth_site = self.model.site(names.HOLE_MOUTH_SITE).id
        self._peg_body = self.model.body(names.PEG_BODY).id
        mujoco.mj_kinematics(self.model, self.data)
        self.mouth = self.data.site_xpos[self._mouth_site].copy()  # world, m
        self.hole_rot = self.data.site_xmat[self._mouth_site].reshape(3, 3).copy()  # hole → world
        self.true_mouth, self.true_rot = self.mouth, self.hole_rot
        self._renderer: Any = None
        self._share = share
        self.randomizer: PhysicsRandomizer | None = None
        if randomize is not None and randomize.active():
            if share is not None:
                raise ValueError("a stage built with share= is randomized by the first stage")
            self.randomizer = PhysicsRandomizer(
                self.model, randomize, clearance_mm=scene.hole.clearance_mm
            )
        self.drawn: dict[str, float] = {}
        """This episode's randomized values by name (empty when randomization is off)."""
        self._fluctuation_n = 0.0
        self._disturbance_rng = np.random.default_rng(0)
        self._errors: tuple[Any, Any, int] = (None, None, 0)
        self.randomize_config = PhysicsRandomizationConfig() if randomize is None else randomize
        self.nominal_rot = self.hole_rot
        """The believed hole frame before anything is measured."""
        self.aligned_quat: np.ndarray | None = None
        """The tool's orientation along a measured axis (None: tool-down, the nominal)."""
        self.probe: FaceProbe | None = None
        self.probe_from_truth = False
        """The touch-off takes the true axis instead of touching (a training shortcut)."""
        self._probe_at = (0.0, 0.0)
        self.setup_s = 0.0
        """Simulated time of the moves before the episode's first step (a zeroing, a
        touch-off), s."""
        self._holder: ComplianceController | None = None
        """Holds the pose while the sensor is zeroed (:meth:`zero_sensor_at_start`)."""

    def make_probe(
        self,
        config: TouchOffConfig,
        clearance_mm: float,
        tolerance_mm: float,
        from_truth: bool = False,
    ) -> None:
        """Measure the hole's axis at every reset (a touch-off, :mod:`peg_in_hole.control.
        touchoff`, as ``config``, the task's ``task.touch``); ``clearance_mm``: the scene's;
        ``tolerance_mm``: how far the robot believes the hole may lie from its nominal position
        (the task's ``hole_tolerance_mm``); ``from_truth``: take the true axis instead of
        touching (a training shortcut, :meth:`FaceProbe.run`'s ``given_normal``)."""
        if self._share is not None:
            raise ValueError("task.touch_off: a stage that takes over measures nothing")
        self.probe = FaceProbe(self.controller, config)
        self.probe_from_truth = from_truth
        r, p, h = self.randomize_config, self.scene.peg, self.scene.hole
        self._probe_at = probe_geometry(
            p.shape,
            p.size_mm,
            max(clearance_mm, r.clearance_mm[1]),
            h.wall_mm,
            tolerance_mm,
            r.hole_tilt_deg,
            self.probe.config,
            h.chamfer_mm,
            h.edge_radius_mm,
        )

    def zero_sensor_at_start(self) -> None:
        """Zero the F/T sensor at every reset, before the peg touches anything, as a real
        cell does (UR's ``zeroFtSensor`` before the search, :mod:`peg_in_hole.deploy.ur`):
        :meth:`measure_axis` takes the mean reading of the last 20 ticks of a policy step held
        at rest in free air (the tool float settled) as the sensor's zero: the touch-off's
        last step at the start, or without a touch-off one held at the start pose. A
        randomized bias is then left only as the noise of 20 readings."""
        if self._share is not None:
            raise ValueError("task.zero_sensor: a stage that takes over zeroes nothing")
        c = self.controller
        self._holder = c.sibling(replace(c.config, force=ForceControlConfig(ki=(0.0,) * 6)))

    def _zero_sensor(self, readings: np.ndarray | None = None) -> float:
        """Zero the sensor on the mean of ``readings``' last ticks (the peg at rest in free
        air); None: hold the pose for a step first and read that. The time taken, s."""
        holder, controller = self._holder, self.controller
        assert holder is not None
        if controller.simulated_sensor is None:  # a real arm tares its own sensor at its
            return 0.0  # reset, in free air at the start pose (UR's zeroFtSensor)
        time_s = 0.0
        if readings is None:
            holder.take_over(controller)
            log = holder.step(np.zeros(6))
            controller.take_over(holder)
            readings, time_s = log.wrench, float(log.ticks * holder.config.tick_s)
        settled = readings[-ZERO_TICKS:]
        controller.sensor.zero(settled[np.isfinite(settled).all(axis=1)].mean(axis=0))
        return time_s

    def sensor_lever_m(self) -> float:
        """The distance from the F/T sensor's origin to the peg's tip, m (the model's)."""
        sensor, tip = self.model.site(names.FT_SITE).id, self.model.site(names.PEG_TIP_SITE).id
        return float(np.linalg.norm(self.data.site_xpos[sensor] - self.data.site_xpos[tip]))

    def measure_axis(self, end: np.ndarray) -> TouchOff | None:
        """With a probe: touch off, make the measured axis this episode's frame (observation,
        actions, start) and finish at ``end`` (hole frame, m) along it, tool turned onto it.
        Without one: the nominal frame. Zeroes the sensor first where
        :meth:`zero_sensor_at_start` asked it to. Call at reset, after the arm is homed."""
        self.hole_rot, self.aligned_quat, self.setup_s = self.nominal_rot, None, 0.0
        zeroing = self._holder is not None and self.controller.simulated_sensor is not None
        if zeroing and self.randomizer is None:  # no draw gave this episode its bias: undo
            self.controller.sensor.set_errors()  # the last zero (same seed, same episode)
        if self.probe is None:
            if self._holder is not None:
                self.setup_s = self._zero_sensor()
            return None
        given = self.true_rot[:, 2] if self.probe_from_truth else None
        touch = self.probe.run(self.mouth, self.nominal_rot, *self._probe_at, end, given)
        self.adopt_frame(
            touch.rotation @ self.nominal_rot, self.controller.target_quat(touch.rotvec)
        )
        self.setup_s = touch.time_s
        if self._holder is not None:  # the touch-off ends at rest at the start, in free air
            self._zero_sensor(touch.rest_wrench)
        return touch

    def adopt_frame(self, hole_rot: np.ndarray, aligned_quat: np.ndarray | None) -> None:
        """Count observations and actions in the hole frame ``hole_rot`` (a measured axis),
        rotations from the tool orientation ``aligned_quat`` (None: tool-down)."""
        self.hole_rot, self.aligned_quat = hole_rot, aligned_quat

    def tool_rotvec(self, rotvec: np.ndarray) -> np.ndarray:
        """A tool rotation vector (world, from tool-down) counted from the tool along the
        episode's axis instead (itself when the axis is the nominal one)."""
        if self.aligned_quat is None:
            return rotvec
        return rotvec_between(self.controller.target_quat(rotvec), self.aligned_quat)

    def touch_off_info(self, touch: TouchOff) -> dict[str, Any]:
        """The reset info of a touch-off: its outcome, and its peaks for the trial's."""
        error = math.degrees(math.acos(min(1.0, float(self.hole_rot[:, 2] @ self.true_rot[:, 2]))))
        return {
            "touch_off": {
                "measured_tilt_deg": touch.tilt_deg,
                "axis_error_deg": error,
                "time_s": touch.time_s,
                "max_force_n": touch.max_force_n,
                "max_torque_nm": touch.max_torque_nm,
                "touched": bool(touch.touched),
            },
            "setup_peak": (touch.max_force_n, touch.max_torque_nm),
        }

    def randomize_episode(self) -> dict[str, float]:
        """Draw this episode's physics and sensing (nothing when off, and no draw from the
        env's generator then), apply it, and find where the hole really is. Call at reset,
        before the arm is homed."""
        if self.randomizer is None:
            return {}
        rng = np.random.default_rng(int(self.np_random.integers(2**31)))
        self.drawn = self.randomizer.sample(rng)
        errors = self.randomizer.errors
        noise = errors.noise_std
        if errors.noise_scale != 1.0:
            base = self.controller.sensor.config.noise_std if noise is None else noise
            noise = tuple(v * errors.noise_scale for v in base)
        self._errors = (errors.bias, noise, errors.latency_ticks)
        self.controller.set_errors(*self._errors)
        self._fluctuation_n = errors.force_fluctuation_n
        self.data.xfrc_applied[self._peg_body] = 0.0
        self._disturbance_rng = rng
        mujoco.mj_kinematics(self.model, self.data)
        self.true_mouth = self.data.site_xpos[self._mouth_site].copy()
        self.true_rot = self.data.site_xmat[self._mouth_site].reshape(3, 3).copy()
        return self.drawn

    def follow_randomization(self) -> None:
        """A stage built with ``share``: take this episode's hole pose and draw from the first
        stage (at the hand-off)."""
        first = self._share
        if first is not None:
            self.true_mouth, self.true_rot = first.true_mouth, first.true_rot
            self.drawn = first.drawn
            self._fluctuation_n = first._fluctuation_n
            self._disturbance_rng = first._disturbance_rng
            if first.randomizer is not None:
                self.controller.set_errors(*first._errors)  # its own loop, the same sensor

    def disturb(self) -> None:
        """The contact-force fluctuation of this policy step: a random force on the peg (none
        when the randomization draws none)."""
        if self._fluctuation_n > 0:
            self.data.xfrc_applied[self._peg_body, :3] = self._disturbance_rng.normal(
                0.0, self._fluctuation_n, 3
            )

    def to_true_hole(self, world_points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in m → coordinates in this episode's real hole frame, m."""
        out: np.ndarray = (world_points - self.true_mouth) @ self.true_rot
        return out

    def check_action(self, action: Any) -> np.ndarray:
        """The action as float64 clipped to [-1, 1]; one clear ``ValueError`` for a wrong shape
        or a value that is not finite (it must never reach the controller)."""
        a = np.asarray(action, dtype=np.float64)
        shape = self.action_space.shape
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        out: np.ndarray = np.clip(a, -1.0, 1.0)
        return out

    def __getstate__(self) -> dict[str, Any]:
        # A renderer belongs to this process's GL context: a copy makes its own on first use.
        return {**self.__dict__, "_renderer": None}

    def to_hole(self, world_points: np.ndarray) -> np.ndarray:
        """World points (..., 3) in m → hole-frame coordinates (..., 3) in m."""
        out: np.ndarray = (world_points - self.mouth) @ self.hole_rot
        return out

    def home(self, tip_world: np.ndarray, seed: np.ndarray | None = None) -> np.ndarray:
        """Joint angles that put the peg tip at ``tip_world``, tool down."""
        result = self.controller.kinematics.solve(
            HOME_SEED if seed is None else seed, tip_world, self.controller.reference_quat
        )
        if not result.converged:
            raise ValueError(
                f"the start pose {np.round(tip_world, 4).tolist()} m is out of the arm's reach"
            )
        return result.q

    def seed_controller(self, seed: int) -> None:
        """Reseed the sensor noise from the env's generator (a real sensor has none)."""
        sensor = self.controller.simulated_sensor
        if sensor is not None:
            sensor.rng = np.random.default_rng(seed)

    def render(self) -> np.ndarray | None:
        """An RGB frame from the front camera when ``render_mode == "rgb_array"``."""
        if self.render_mode is None:
            return None
        if self._renderer is None:
            cam = self.scene.camera
            self._renderer = mujoco.Renderer(self.model, cam.height, cam.width)
        self._renderer.update_scene(self.data, camera=names.CAMERAS[0])
        frame: np.ndarray = self._renderer.render()
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
