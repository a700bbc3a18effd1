"""The PI force law (Eq. 2) against analytic truth: a spring contact, windup, zero gains, refusals.

The plant of the pure-law tests is ideal: each tick the peg sits exactly at the policy's target
plus the law's compliant displacement, and a flat surface pushes back as a linear spring,
F_z = k · max(0, penetration). Only the MuJoCo test at the end runs the real scene.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from peg_in_hole.control import (
    ArmKinematics,
    ComplianceController,
    ControlConfig,
    ForceControlConfig,
    PIForceController,
    SensorConfig,
)
from peg_in_hole.sim import SceneConfig, build_model

Array = NDArray[np.float64]

DEFAULT = ForceControlConfig()
TICK_S = 0.005  # s, the control tick (ControlConfig.tick_s)
DESIRED_FZ = 25.0  # N, the default set point
MAX_STEP = np.array(DEFAULT.max_step)
MAX_OFFSET = np.array(DEFAULT.max_offset)
KI = np.array(DEFAULT.ki)


def press(
    surface_z: Sequence[float | None],
    stiffness: float = 1e5,
    nominal_z: float = -1e-3,
    config: ForceControlConfig = DEFAULT,
) -> tuple[PIForceController, Array, Array, Array]:
    """Run the law on the spring plant, one tick per entry (None: no surface, contact lost).

    Returns the controller and, per tick, F_z (n,) N, the integral (n, 6) and the step (n, 6).
    """
    law = PIForceController(config, dt=TICK_S)
    wrench = np.zeros(6)
    forces, integrals, steps = [], [], []
    for surface in surface_z:
        z = nominal_z + law.output[2]  # the peg follows its command exactly
        wrench[2] = 0.0 if surface is None else stiffness * max(0.0, surface - z)
        steps.append(law.update(wrench).copy())
        forces.append(wrench[2])
        integrals.append(law.integral.copy())
    return law, np.array(forces), np.array(integrals), np.array(steps)


@pytest.mark.parametrize(
    ("error", "axis", "expected"),
    [
        # One tick from rest: P_s = ρ·K_i·e + K_i·e·dt (unclamped).
        (5.0, 2, 0.002 * 4e-4 * 5.0 + 4e-4 * 5.0 * 0.005),
        (-5.0, 2, -(0.002 * 4e-4 * 5.0 + 4e-4 * 5.0 * 0.005)),
        (10.0, 0, 0.002 * 2e-4 * 10.0 + 2e-4 * 10.0 * 0.005),
        (0.1, 4, 0.002 * 0.02 * 0.1 + 0.02 * 0.1 * 0.005),
        # Too large for one tick: the change stops at max_step (z: 25 µm).
        (100.0, 2, 2.5e-5),
        (-100.0, 2, -2.5e-5),
    ],
)
def test_first_tick_golden_values(error: float, axis: int, expected: float) -> None:
    law = PIForceController(dt=TICK_S)
    wrench = np.array(DEFAULT.desired_wrench)
    wrench[axis] += error
    step = law.update(wrench)
    assert step[axis] == pytest.approx(expected, rel=1e-12)
    assert law.output[axis] == step[axis]
    others = np.delete(np.arange(6), axis)
    assert np.all(step[others] == 0.0)  # axes decoupled; zero error, zero change


@pytest.mark.parametrize(
    ("stiffness", "nominal_z"),
    [
        (1e5, -1e-3),  # target 1 mm inside the surface: starts at 100 N
        (1e5, -0.1e-3),  # starts below the set point: 10 N
        (1e5, +2e-3),  # target 2 mm above: approaches at max_step, then presses
        (3e4, -1e-3),  # softer contact
        (2e5, -0.5e-3),  # stiffer contact
    ],
)
def test_spring_contact_settles_on_the_set_point(stiffness: float, nominal_z: float) -> None:
    law, forces, _, steps = press([0.0] * 800, stiffness, nominal_z)
    last = forces[-100:]
    assert np.all(np.abs(last - DESIRED_FZ) < 1.0)
    assert last.std() < 0.05  # no sustained oscillation
    assert last[-1] == pytest.approx(DESIRED_FZ, abs=1e-6)  # zero steady-state error
    # At rest the peg sits where the spring gives 25 N: z = nominal + P_s = −25 N / k.
    assert law.output[2] == pytest.approx(-DESIRED_FZ / stiffness - nominal_z, abs=1e-9)
    assert np.all(np.abs(steps) <= MAX_STEP)


def test_set_point_change_is_followed() -> None:
    law, forces, _, _ = press([0.0] * 400)
    law.set_desired(np.array([0.0, 0.0, 40.0, 0.0, 0.0, 0.0]))
    wrench = np.zeros(6)
    for _ in range(400):
        wrench[2] = 1e5 * max(0.0, 0.0 - (-1e-3 + law.output[2]))
        law.update(wrench)
    assert forces[-1] == pytest.approx(25.0, abs=1e-6)
    assert wrench[2] == pytest.approx(40.0, abs=1e-6)


def test_contact_loss_keeps_integral_and_rate_bounded() -> None:
    ticks_lost = 400  # 2 s without the spring
    surface: list[float | None] = [0.0] * 400 + [None] * ticks_lost + [0.0] * 800
    _, forces, integrals, steps = press(surface)
    assert np.all(np.abs(integrals * KI) <= MAX_OFFSET)
    assert np.all(np.abs(steps) <= MAX_STEP)
    # Back on the spring where it was: the peg can have travelled no faster than max_step, so
    # the force peaks where it lands and falls from there; no windup drives it further.
    peak = 1e5 * (DESIRED_FZ / 1e5 + ticks_lost * MAX_STEP[2])
    after = forces[400 + ticks_lost :]
    assert after.max() <= peak + 1e-9
    assert np.argmax(after) == 0
    assert np.all(np.abs(after[-100:] - DESIRED_FZ) < 1.0)
    assert after[-1] == pytest.approx(DESIRED_FZ, abs=1e-6)


def test_recontact_after_a_drop_does_not_overshoot() -> None:
    # The surface falls away by 10 mm: 2 s and more of free travel toward it at max_step or
    # less. A wound-up integral would carry the peg on into the new surface (~170 N with plain
    # integration); back-calculation arrives with the integral the travel needed.
    surface = [0.0] * 400 + [-0.01] * 1200
    _, forces, integrals, steps = press(surface)
    lost = np.flatnonzero(forces[401:] == 0.0)
    # Out of contact for the whole 10 mm less the 25 N preload, travelled at the full max_step.
    assert lost.size >= (0.01 - DESIRED_FZ / 1e5) / MAX_STEP[2] - 2
    assert forces[400:].max() <= DESIRED_FZ + 1e5 * MAX_STEP[2]  # at most one tick's travel over
    assert np.all(np.abs(integrals * KI) <= MAX_OFFSET)
    assert np.all(np.abs(steps) <= MAX_STEP)
    assert forces[-1] == pytest.approx(DESIRED_FZ, abs=1e-6)


def test_output_never_passes_max_offset() -> None:
    # No surface at all, for 10 s: the peg travels to the offset limit and stops there.
    law, _, integrals, _ = press([None] * 2000)
    assert law.output[2] == pytest.approx(-MAX_OFFSET[2], abs=1e-12)
    assert np.all(np.abs(integrals * KI) <= MAX_OFFSET)


def test_zero_gains_give_zero_output_forever() -> None:
    law = PIForceController(ForceControlConfig.position_only(), dt=TICK_S)
    rng = np.random.default_rng(3)
    for _ in range(1000):
        step = law.update(rng.normal(0.0, 200.0, 6))
        assert np.all(step == 0.0)
    assert np.all(law.output == 0.0)


def test_reset_zeroes_the_state() -> None:
    law, _, _, _ = press([0.0] * 100)
    assert np.any(law.output != 0.0)
    law.reset()
    assert np.all(law.output == 0.0)
    assert np.all(law.integral == 0.0)


NAN6 = (math.nan, 0.0, 0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"ki": (2e-4, 2e-4, -4e-4, 0.02, 0.02, 0.02)}, "force.ki"),
        ({"ki": NAN6}, "force.ki"),
        ({"ki": (2e-4,) * 5}, "force.ki"),
        ({"desired_wrench": NAN6}, "force.desired_wrench"),
        ({"desired_wrench": (0.0, 0.0, 25.0)}, "force.desired_wrench"),
        ({"desired_wrench": (0.0, 0.0, math.inf, 0.0, 0.0, 0.0)}, "force.desired_wrench"),
        ({"max_step": (1e-5,) * 7}, "force.max_step"),
        ({"max_step": (0.0,) * 6}, "force.max_step"),
        ({"max_offset": NAN6}, "force.max_offset"),
        ({"max_offset": (-0.01,) * 6}, "force.max_offset"),
        ({"rho": -0.001}, "force.rho"),
        ({"rho": math.nan}, "force.rho"),
    ],
)
def test_invalid_config_is_refused_with_the_field_named(
    changes: dict[str, object], field: str
) -> None:
    config = replace(DEFAULT, **changes)  # type: ignore[arg-type]
    with pytest.raises(ValueError) as refused:
        PIForceController(config, dt=TICK_S)
    message = str(refused.value)
    assert message.startswith("force.")
    assert field in message


@pytest.mark.parametrize("dt", [0.0, -0.005, math.nan, math.inf])
def test_a_bad_tick_is_refused(dt: float) -> None:
    with pytest.raises(ValueError, match=r"control\.tick_s"):
        PIForceController(dt=dt)


def test_the_law_takes_its_tick_from_the_control_config() -> None:
    config = ControlConfig(tick_s=0.01, sensor=SensorConfig(rate_hz=300.0))
    model = build_model()
    controller = ComplianceController(model, mujoco.MjData(model), config)
    assert controller.force.dt == 0.01
    assert ControlConfig().step_s == 0.125  # 25 ticks of 5 ms
    assert config.step_s == 25 * 0.01


def test_press_on_the_hole_block_top_face() -> None:
    """The real scene: the controller holds 25 N on the flat top face beside the hole."""
    started = time.perf_counter()
    model = build_model()
    data = mujoco.MjData(model)
    mouth = np.array(SceneConfig().hole.position)
    target = mouth + np.array([0.010, 0.0, 0.0003])  # 10 mm off the axis, 0.3 mm above
    seed = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    ik = ArmKinematics(model).solve(seed, target, np.array([0.0, 1.0, 0.0, 0.0]))
    assert ik.converged
    controller = ComplianceController(model, data)
    controller.reset(ik.q, target)
    logs = [controller.step(np.zeros(6)) for _ in range(14)]
    assert not any(log.safety_tripped or log.unstable for log in logs)
    fz = np.concatenate([log.wrench[:, 2] for log in logs])[-100:]
    assert abs(fz.mean() - DESIRED_FZ) < 1.0
    assert fz.std() < 0.5
    assert time.perf_counter() - started < 5.0
