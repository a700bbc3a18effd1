"""The adaptive impedance baseline: its adaptation laws and an easy insertion."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.control.impedance import AdaptiveImpedance, ImpedanceConfig
from peg_in_hole.envs import InsertionEnv, InsertionEnvConfig

FREE = np.zeros(6)
DESIRED_FZ = 25.0  # N, the caller's set point (the force law's desired F_z)


def test_reference_follows_the_axial_force_error() -> None:
    c = AdaptiveImpedance(None, DESIRED_FZ)
    cfg = c.config
    # Below the desired force the reference moves in, above it back out, by η·(F_d − F)/B.
    dp, _ = c.step(np.zeros(3), np.array([0, 0, 15.0, 0, 0, 0]))
    assert dp[2] == pytest.approx(-cfg.eta * (25.0 - 15.0) / cfg.damping_n_per_mm)
    dp, _ = c.step(np.zeros(3), np.array([0, 0, 45.0, 0, 0, 0]))
    assert dp[2] == pytest.approx(cfg.eta * (45.0 - 25.0) / cfg.damping_n_per_mm)
    assert c.reference_shift_mm == pytest.approx((-10.0 + 20.0) / cfg.damping_n_per_mm)
    dp, _ = c.step(np.zeros(3), np.array([0, 0, 25.0, 0, 0, 0]))
    assert dp[2] == 0.0  # at the desired force the reference holds
    dp, _ = c.step(np.zeros(3), FREE)
    assert dp[2] == -cfg.free_descent_mm  # no contact: descend


def test_lateral_stiffness_softens_under_force_error_and_recovers() -> None:
    c = AdaptiveImpedance(None, DESIRED_FZ)
    cfg = c.config
    pushed = np.array([8.0, 0.0, 25.0, 0, 0, 0])  # a wall pushes with 8 N
    history = []
    for _ in range(20):
        c.step(np.array([0.4, 0.0, -1.0]), pushed)
        history.append(c.stiffness)
    assert history[0] == pytest.approx(cfg.stiffness_nominal - cfg.stiffness_rate * (8.0 - 2.0))
    assert min(history) == cfg.stiffness_min  # softened to its floor
    for _ in range(40):
        c.step(np.array([0.4, 0.0, -1.0]), np.array([0, 0, 25.0, 0, 0, 0]))
    assert c.stiffness == cfg.stiffness_nominal  # free again: back to nominal
    c.reset()
    assert c.stiffness == cfg.stiffness_nominal and c.reference_shift_mm == 0.0


def test_lateral_motion_is_toward_the_axis_and_along_the_contact_force() -> None:
    c = AdaptiveImpedance(None, DESIRED_FZ)
    dp, do = c.step(np.array([0.5, -0.5, 1.0]), FREE)
    assert dp[0] < 0 < dp[1]  # toward the axis
    dp, do = c.step(np.zeros(3), np.array([3.0, 0.0, 25.0, 0.2, 0.0, 0.0]))
    assert dp[0] > 0 and do[0] > 0  # comply along the force and the torque


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("eta", 1.5, r"impedance\.eta must be in \(0, 1\]"),
        ("stiffness_min", 2.0, r"impedance\.stiffness_min"),
        ("damping_n_per_mm", 0.0, r"impedance\.damping_n_per_mm"),
        ("compliance_mm_per_n", -1.0, r"impedance\.compliance_mm_per_n"),
    ],
)
def test_bad_configuration_names_the_field(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        AdaptiveImpedance(replace(ImpedanceConfig(), **{field: value}), DESIRED_FZ)


@pytest.mark.parametrize("desired", [0.0, -25.0, math.nan, math.inf])
def test_a_bad_desired_force_is_refused(desired: float) -> None:
    with pytest.raises(ValueError, match="desired force"):
        AdaptiveImpedance(None, desired)


def test_the_desired_force_comes_from_the_caller() -> None:
    c = AdaptiveImpedance(ImpedanceConfig(), 40.0)
    dp, _ = c.step(np.zeros(3), np.array([0, 0, 30.0, 0, 0, 0]))
    assert dp[2] == -c.config.eta * (40.0 - 30.0) / c.config.damping_n_per_mm


def test_impedance_succeeds_on_the_easy_case() -> None:
    # The law on the insertion env, as the impedance policy runs it: Δp mm and Δo deg
    # scaled to the env's action limits.
    env = InsertionEnv(override(InsertionEnvConfig(), {"task.offset_mm": 0.0}))
    desired = env.config.control.force.desired_wrench[2]
    law = AdaptiveImpedance(None, desired)
    limits = np.array([env.task.max_translation_mm] * 3 + [env.task.max_rotation_deg] * 3)
    for seed in range(5):
        obs, _ = env.reset(seed=3 + seed)
        law.reset()
        success = False
        for _ in range(env.task.max_steps):
            raw = env.denormalize(obs)
            dp, do = law.step(raw[:3], raw[6:])
            action = np.clip(np.concatenate((dp, do)) / limits, -1.0, 1.0).astype(np.float32)
            obs, _, terminated, truncated, info = env.step(action)
            success = bool(info["is_success"])
            if terminated or truncated:
                break
        assert success
