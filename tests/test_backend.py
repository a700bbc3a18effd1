"""The arm-backend seam: what the controller asks of an arm, tick by tick, and MujocoArm behind it.

A scripted arm stands in for the robot: its joints are exactly the last command, its F/T
readings come from a script, and it records every call. The controller must command once and
advance once per tick, hold the reading the last tick latched, and command joints that follow
the PI force law and the action's share (a unit test of the control layer, not of hardware).
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from peg_in_hole.control import (
    ArmBackend,
    ArmKinematics,
    ComplianceController,
    ControlConfig,
    ForceControlConfig,
    GuardConfig,
    LimitsConfig,
    MujocoArm,
    PIForceController,
    ResolvedRateIK,
    SafetyMonitor,
)
from peg_in_hole.sim import SceneConfig, build_model

Array = NDArray[np.float64]

MODEL = build_model()
SEED = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
TARGET = np.array(SceneConfig().hole.position) + np.array([0.0, 0.0, 0.01])  # 10 mm above
TOOL_DOWN = np.array([0.0, 1.0, 0.0, 0.0])


class ScriptedArm:
    """An ArmBackend double: joints follow the commands at once, readings come from a script."""

    def __init__(self, readings: list[tuple[float, ...]], tick_s: float = 0.005) -> None:
        self.calls: list[str] = []
        self.commands: list[list[float]] = []
        self.readings = list(readings)
        self._next = 0
        self._q = [0.0] * 6
        self._held: tuple[float, ...] = (0.0,) * 6
        self._tick_s = tick_s
        self._time = 0.0
        self._kinematics = ArmKinematics(MODEL)

    def _read(self) -> tuple[float, ...]:
        reading = self.readings[min(self._next, len(self.readings) - 1)]
        self._next += 1
        return reading

    @property
    def time_s(self) -> float:
        return self._time

    def reset(self, q: Array) -> None:
        self.calls.append("reset")
        self._q = [float(v) for v in q]
        self._held = self._read()

    def joints(self) -> list[float]:
        self.calls.append("joints")
        return list(self._q)

    def wrench(self) -> tuple[float, ...]:
        self.calls.append("wrench")
        return self._held

    def command(self, q: list[float]) -> None:
        self.calls.append("command")
        self.commands.append(list(q))

    def begin_step(self, ticks: int) -> None:
        self.calls.append(f"begin_step {ticks}")

    def advance(self) -> tuple[float, ...]:
        self.calls.append("advance")
        self._q = list(self.commands[-1])
        self._time += self._tick_s
        self._held = self._read()
        return self._held

    def tip_pose(self) -> tuple[Array, Array]:
        self.calls.append("tip_pose")
        return self._kinematics.forward(np.array(self._q))

    def tip_position(self) -> Array:
        self.calls.append("tip_position")
        return self._kinematics.forward(np.array(self._q))[0]

    def unstable(self) -> bool:
        self.calls.append("unstable")
        return False


def start_q() -> Array:
    result = ArmKinematics(MODEL).solve(SEED, TARGET, TOOL_DOWN)
    assert result.converged
    return result.q


def scripted(
    readings: list[tuple[float, ...]], config: ControlConfig | None = None
) -> tuple[ComplianceController, ScriptedArm]:
    arm = ScriptedArm(readings)
    controller = ComplianceController(MODEL, arm, config)
    controller.reset(start_q(), TARGET)
    return controller, arm


def expected_commands(
    config: ControlConfig, readings: list[tuple[float, ...]], action: Array, ticks: int
) -> Array:
    """The joint targets of one step from rest, computed apart from the controller: the IK
    correction onto the target, then per tick q += share's joints + map · ΔP_s (PI law on the
    reading held at that tick: the reset's, then each tick's)."""
    ik = ResolvedRateIK(ArmKinematics(MODEL))
    ik.reset(start_q())
    ik.correct(TARGET, TOOL_DOWN)
    law = PIForceController(config.force, dt=config.tick_s)
    q = ik.q.copy()
    share = ik.map @ (action / config.ticks_per_step)
    out = []
    for j in range(ticks):
        change = law.update(np.array(readings[j]))
        q = q + share + ik.map @ change
        out.append(q)
    return np.array(out)


Reading = tuple[float, ...]
PRESS: Reading = (0.0, 0.0, 31.0, 0.0, 0.0, 0.0)  # 6 N over the desired 25 N
READINGS: list[Reading] = [
    (0.05 * k, -0.02 * k, 31.0 + 0.1 * k, 0.001 * k, 0.0, -0.002 * k) for k in range(60)
]


def test_each_tick_commands_once_and_advances_once() -> None:
    controller, arm = scripted(READINGS)
    assert arm.calls == ["reset"]
    for _ in range(2):
        arm.calls.clear()
        log = controller.step(np.zeros(6))
        n = controller.config.ticks_per_step
        assert arm.calls == [
            "begin_step 25",
            "wrench",  # the reading held at the first tick
            *["command", "advance", "joints"] * n,
            "unstable",
            "tip_pose",
        ]
        assert log.ticks == n
    assert len(arm.commands) == 2 * 25
    assert not controller.use_compiled  # the C loop is MuJoCo's fast path only


def test_the_log_holds_what_the_arm_reported() -> None:
    controller, arm = scripted(READINGS)
    log = controller.step(np.zeros(6))
    np.testing.assert_array_equal(log.wrench, np.array(READINGS[1:26]))  # latched each tick
    np.testing.assert_array_equal(log.qpos, np.array(arm.commands))  # joints follow commands
    np.testing.assert_allclose(log.time_s, 0.005 * np.arange(1, 26), rtol=0, atol=1e-12)
    pos, _ = ArmKinematics(MODEL).forward(np.array(arm.commands[-1]))
    np.testing.assert_array_equal(log.final_pos, pos)
    np.testing.assert_array_equal(controller.wrench, np.array(READINGS[25]))


@pytest.mark.parametrize(
    "action",
    [np.zeros(6), np.array([2e-3, -1e-3, -0.8e-3, 0.0, 0.0, 0.0]), np.array([0, 0, 0, 5e-3, 0, 0])],
)
def test_commands_follow_the_pi_law_and_the_share_of_the_action(action: Array) -> None:
    controller, arm = scripted(READINGS)
    controller.step(action)
    expected = expected_commands(controller.config, READINGS, action, 25)
    np.testing.assert_allclose(np.array(arm.commands), expected, rtol=0, atol=1e-12)


def test_without_gains_a_step_moves_the_joints_by_the_action() -> None:
    config = ControlConfig(force=ForceControlConfig.position_only())
    controller, arm = scripted(READINGS, config)
    action = np.array([1e-3, 0.5e-3, -0.8e-3, 0.0, 0.0, 2e-3])
    controller.step(action)
    commands = np.array(arm.commands)
    share = controller.ik.map @ (action / 25)
    np.testing.assert_allclose(np.diff(commands, axis=0), np.tile(share, (24, 1)), atol=1e-14)
    np.testing.assert_allclose(controller.nominal[:3], TARGET + action[:3], atol=1e-12)


def test_a_halt_drops_the_rest_of_the_share_and_the_law_goes_on() -> None:
    config = ControlConfig(force=ForceControlConfig.position_only())
    controller, arm = scripted(READINGS, config)
    # every reading is below an infinite threshold: the drop halt fires at the 10th
    halt = SafetyMonitor(
        GuardConfig(), np.array([0.0, 0.0, 1.0]), threshold_n=math.inf, halt_samples=10
    )
    action = np.array([2e-3, 0.0, 0.0, 0.0, 0.0, 0.0])
    log = controller.step(action, halt=halt)
    assert halt.halted and not halt.tripped
    assert log.ticks == 25 and arm.calls.count("advance") == 25  # the law goes on
    steps = np.diff(np.array(arm.commands), axis=0)
    assert np.all(np.abs(steps[:9]).max(axis=1) > 1e-6) and np.all(steps[9:] == 0.0)
    np.testing.assert_allclose(controller.nominal[:3], TARGET + action[:3] * 10 / 25, atol=1e-12)
    controller.step(action, halt=halt)  # a new step: the watch starts over
    assert halt.halted
    assert np.all(np.diff(np.array(arm.commands[25:]), axis=0)[:9].any(axis=1))


def test_the_raw_limit_stops_the_step_at_the_tick_that_passed_it() -> None:
    readings: list[Reading] = [PRESS] * 8 + [(0.0, 0.0, 200.0, 0.0, 0.0, 0.0)] * 5
    controller, arm = scripted(readings)
    log = controller.step(np.zeros(6))
    assert log.safety_tripped and log.ticks == 8  # the reset took reading 0
    assert arm.calls.count("advance") == arm.calls.count("command") == 8


def test_the_torque_limit_uses_the_limits_config() -> None:
    config = ControlConfig(limits=LimitsConfig(max_torque_nm=0.5))
    readings: list[Reading] = [PRESS] * 3 + [(0.0, 0.0, 25.0, 0.3, 0.4, 0.1)] * 5  # |M| = 0.51 N·m
    controller, _ = scripted(readings, config)
    log = controller.step(np.zeros(6))
    assert log.safety_tripped and log.ticks == 3


def test_mujoco_only_features_are_refused_on_another_backend() -> None:
    controller, _ = scripted(READINGS)
    with pytest.raises(TypeError, match="MujocoArm"):
        _ = controller.sensor
    controller.record_penetration = True
    with pytest.raises(TypeError, match="MujocoArm"):
        controller.step(np.zeros(6))
    with pytest.raises(ValueError, match="seed"):
        ComplianceController(MODEL, ScriptedArm(READINGS), seed=3)


def test_mujoco_arm_is_an_arm_backend() -> None:
    arm: ArmBackend = MujocoArm(MODEL, mujoco.MjData(MODEL), 0.005)
    assert isinstance(arm, MujocoArm)


def test_a_mujoco_arm_tick_is_its_physics_steps_with_the_latch_inside() -> None:
    data, twin = mujoco.MjData(MODEL), mujoco.MjData(MODEL)
    arm = MujocoArm(MODEL, data, 0.005)
    other = MujocoArm(MODEL, twin, 0.005)
    q = start_q()
    arm.reset(q)
    other.reset(q)
    arm.begin_step(4)
    for first in (3, 5, 3, 5):  # the 300 Hz sensor's schedule at 200 Hz, 1 ms physics
        arm.command(q.tolist())
        reading = arm.advance()
        twin.ctrl[arm.act] = q
        mujoco.mj_step(MODEL, twin, first)
        assert reading == other.sensor.read_floats(twin)
        mujoco.mj_step(MODEL, twin, 5 - first)
        assert data.time == twin.time
        assert arm.joints() == twin.qpos[arm.qpos_index].tolist()
    assert arm.time_s == pytest.approx(0.02)
    assert not arm.unstable()


def test_a_controller_on_a_mujoco_arm_is_the_one_built_on_data() -> None:
    config = replace(ControlConfig(), sensor=replace(ControlConfig().sensor, noise_std=(0.3,) * 6))
    logs = []
    for build in ("data", "arm"):
        data = mujoco.MjData(MODEL)
        if build == "data":
            controller = ComplianceController(MODEL, data, config, seed=4)
        else:
            arm = MujocoArm(MODEL, data, config.tick_s, config.sensor, seed=4)
            controller = ComplianceController(MODEL, arm, config)
        controller.reset(start_q(), TARGET)
        logs.append([controller.step(np.array([0, 0, -1e-3, 0, 0, 0])) for _ in range(3)])
    for a, b in zip(*logs, strict=True):
        assert a.wrench.tobytes() == b.wrench.tobytes()
        assert a.qpos.tobytes() == b.qpos.tobytes()
