"""Kinematics of the MJCF arm against an independent DH chain; IK reach and the per-tick IK."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from peg_in_hole.control import ArmKinematics, ResolvedRateIK
from peg_in_hole.control.ik import quat_from_rotvec, rotvec_between
from peg_in_hole.sim import SceneConfig, build_model, names

Array = NDArray[np.float64]

# Universal Robots' published UR5e DH table, typed here on purpose: the truth the MJCF must match.
UR5E_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)  # m
UR5E_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)  # m
UR5E_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)  # rad

HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
SEED = np.array([math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
TOOL_DOWN = np.array([0.0, 1.0, 0.0, 0.0])  # world turned π about x: peg axis along −z

MODEL = build_model()


def dh_flange(q: Array) -> Array:
    """Base → flange transform (4, 4) by standard DH: T_i = Rz(θ) Tz(d) Tx(a) Rx(α)."""
    out = np.eye(4)
    for theta, d, a, alpha in zip(q, UR5E_D, UR5E_A, UR5E_ALPHA, strict=True):
        ct, st = math.cos(theta), math.sin(theta)
        ca, sa = math.cos(alpha), math.sin(alpha)
        out = out @ np.array(
            [
                [ct, -st * ca, st * sa, a * ct],
                [st, ct * ca, -ct * sa, a * st],
                [0.0, sa, ca, d],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return out


def mjcf_flange(q: Array) -> tuple[Array, Array]:
    """Flange position (3,) and rotation matrix (3, 3) of the MJCF arm at ``q``."""
    data = mujoco.MjData(MODEL)
    for joint, angle in zip(names.JOINTS, q, strict=True):
        data.qpos[MODEL.joint(joint).qposadr[0]] = angle
    mujoco.mj_kinematics(MODEL, data)
    site = MODEL.site(names.FLANGE_SITE).id
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


def working_config(kin: ArmKinematics) -> tuple[Array, Array]:
    """Joint angles with the peg tip 1 mm above the hole mouth, tool down; and that tip position."""
    tip = np.array(SceneConfig().hole.position) + np.array([0.0, 0.0, 0.001])
    result = kin.solve(SEED, tip, TOOL_DOWN)
    assert result.converged
    return result.q, tip


def rotation_angle(q_target: Array, q_current: Array) -> float:
    return float(np.linalg.norm(rotvec_between(q_target, q_current)))


def test_forward_kinematics_matches_published_dh_table() -> None:
    rng = np.random.default_rng(20240501)
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 6)
        pos, rot = mjcf_flange(q)
        truth = dh_flange(q)
        np.testing.assert_allclose(pos, truth[:3, 3], rtol=0, atol=1e-6)
        np.testing.assert_allclose(rot, truth[:3, :3], rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    ("q", "expected"),
    [
        (HOME, (-0.4919, -0.1333, 0.4879)),  # UR home: x = a3 − d5, y = −d4, z = d1 − a2 − d6
        # All zeros: the arm stretched along −x; y = −(d4 + d6), z = d1 − d5.
        (np.zeros(6), (-0.8172, -0.2329, 0.0628)),
        # Pan by π mirrors the home pose through the z axis.
        (SEED, (0.4919, 0.1333, 0.4879)),
    ],
)
def test_known_flange_positions(q: Array, expected: tuple[float, float, float]) -> None:
    pos, _ = mjcf_flange(q)
    np.testing.assert_allclose(pos, expected, rtol=0, atol=1e-4)


def test_jacobian_matches_finite_differences() -> None:
    kin = ArmKinematics(MODEL)
    q0, _ = working_config(kin)
    q = q0 + np.random.default_rng(7).uniform(-0.3, 0.3, 6)
    kin.forward(q)
    jac = kin.jacobian()
    h = 1e-6
    numeric = np.zeros((6, 6))
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        p_plus, r_plus = kin.forward(q + dq)
        p_minus, r_minus = kin.forward(q - dq)
        numeric[:3, i] = (p_plus - p_minus) / (2 * h)
        numeric[3:, i] = rotvec_between(r_plus, r_minus) / (2 * h)
    np.testing.assert_allclose(jac, numeric, rtol=0, atol=1e-6)


@pytest.mark.parametrize("case", range(8))
def test_ik_reaches_reachable_targets(case: int) -> None:
    kin = ArmKinematics(MODEL, names.PEG_TIP_SITE)
    q0, _ = working_config(kin)
    q_true = q0 + np.random.default_rng(case).uniform(-0.3, 0.3, 6)
    pos, quat = kin.forward(q_true)
    result = kin.solve(q0, pos, quat)
    reached_pos, reached_quat = kin.forward(result.q)
    assert result.converged
    assert np.linalg.norm(reached_pos - pos) < 0.05e-3
    assert math.degrees(rotation_angle(quat, reached_quat)) < 0.05


def test_ik_reports_an_unreachable_target() -> None:
    kin = ArmKinematics(MODEL)
    q0, _ = working_config(kin)
    result = kin.solve(q0, np.array([2.0, 0.0, 0.5]), TOOL_DOWN)  # 2 m out; the arm spans ~1 m
    assert not result.converged
    assert result.position_error_m > 0.5


@pytest.mark.parametrize(
    ("direction", "axis"),
    [
        ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
        ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
        ((1.0, 1.0, -1.0), (1.0, -1.0, 1.0)),
    ],
)
def test_resolved_rate_ik_tracks_small_moves(
    direction: tuple[float, float, float], axis: tuple[float, float, float]
) -> None:
    kin = ArmKinematics(MODEL)
    q0, tip = working_config(kin)
    move = 1e-3 * np.array(direction) / np.linalg.norm(direction)  # 1 mm
    turn = math.radians(0.5) * np.array(axis) / np.linalg.norm(axis)  # 0.5°, world frame
    target_pos = tip + move
    target_quat = np.zeros(4)
    mujoco.mju_mulQuat(target_quat, quat_from_rotvec(turn), TOOL_DOWN)

    ik = ResolvedRateIK(kin)
    ik.reset(q0)
    ik.correct(tip, TOOL_DOWN)
    ticks = 25
    for _ in range(ticks):
        ik.increment(np.concatenate((move, turn)) / ticks)
    # Increments alone leave only the Jacobian's second-order change: micrometres.
    drift = kin.pose_error(ik.q, target_pos, target_quat)
    assert np.linalg.norm(drift[:3]) < 50e-6
    assert np.linalg.norm(drift[3:]) < 1e-4

    ik.correct(target_pos, target_quat)
    error = kin.pose_error(ik.q, target_pos, target_quat)
    assert np.linalg.norm(error[:3]) < 1e-6
    assert np.linalg.norm(error[3:]) < 1e-6
