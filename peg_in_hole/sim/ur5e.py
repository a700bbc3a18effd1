"""The UR5e from its published kinematics and dynamics (Universal Robots, "DH parameters"),
and its bodies and servos in a scene's ``MjSpec``.

Standard DH convention: frame i = frame i−1 · Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco

from peg_in_hole.sim import names
from peg_in_hole.sim.rounding import written, written_all

DH_D = (0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996)
"""d_i, m."""
DH_A = (0.0, -0.425, -0.3922, 0.0, 0.0, 0.0)
"""a_i, m."""
DH_ALPHA = (math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0)
"""α_i, rad."""
LINK_MASS = (3.761, 8.058, 2.846, 1.37, 1.3, 0.365)
"""Link masses, kg."""
LINK_COM = (
    (0.0, -0.02561, 0.00193),
    (0.2125, 0.0, 0.11336),
    (0.15, 0.0, 0.0265),
    (0.0, -0.0018, 0.01634),
    (0.0, 0.0018, 0.01634),
    (0.0, 0.0, -0.001159),
)
"""Link centres of mass in DH frame i, m."""
JOINT_LIMIT = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
"""Symmetric joint limits, rad (the elbow is limited to ±180° by the arm itself)."""
JOINT_TORQUE = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
"""Joint torque limits, N·m (size-3 and size-1 joints)."""
LINK_RADIUS = (0.060, 0.054, 0.040, 0.035, 0.035, 0.032)
"""Radii of the visual capsules and of the cylinders behind the inertia estimate, m."""

NO_COLLISION = {"contype": 0, "conaffinity": 0}
"""Geom attributes of a geom outside the contact pairs (the scene lists its pairs explicitly)."""
ARM_RGBA = (0.7, 0.72, 0.75, 1.0)
"""Colour of the links."""


def link_inertia(i: int) -> tuple[list[float], list[float]]:
    """Position of the COM of link ``i`` (in its body frame) and a diagonal inertia estimate."""
    # The published COM is in DH frame i = body frame · Tz(d) · Tx(a) · Rx(α).
    cx, cy, cz = LINK_COM[i]
    ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
    com = (cx + DH_A[i], cy * ca - cz * sa, cy * sa + cz * ca + DH_D[i])
    m, r = LINK_MASS[i], LINK_RADIUS[i]
    length = max(abs(DH_A[i]), abs(DH_D[i]), 0.1)
    side = m * (3 * r * r + length * length) / 12  # a solid cylinder of the link's length
    return written_all(com), written_all((side, side, m * r * r / 2))


def add_arm(base: mujoco.MjsBody, armature: Sequence[float]) -> mujoco.MjsBody:
    """The nested link bodies from the DH table under ``base``; returns the flange body.

    ``armature``: reflected rotor inertia of each joint, kg·m².
    """
    body = base
    for i, joint in enumerate(names.JOINTS):
        com, inertia = link_inertia(i)
        if i == 0:
            pos, quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
        else:
            alpha = DH_ALPHA[i - 1]
            pos = (DH_A[i - 1], 0.0, DH_D[i - 1])
            quat = (math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)  # Rx(α_{i−1})
        limit = written(JOINT_LIMIT[i], ".6f")
        body = body.add_body(
            name=names.LINK_BODIES[i], pos=written_all(pos), quat=written_all(quat), gravcomp=1.0
        )
        body.explicitinertial = True
        body.ipos, body.mass, body.inertia = com, LINK_MASS[i], inertia
        body.add_joint(name=joint, axis=[0, 0, 1], range=[-limit, limit], armature=armature[i])
        link = body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, *written_all((DH_A[i], 0.0, DH_D[i]))],
            rgba=ARM_RGBA,
            group=1,
            **NO_COLLISION,
        )
        link.size[0] = LINK_RADIUS[i]
    # Flange: DH frame 6, at the end of the last link.
    flange = body.add_body(name="flange", pos=[0, 0, DH_D[5]], gravcomp=1.0)
    site = flange.add_site(name=names.FLANGE_SITE)
    site.size[0] = 0.005
    return flange


def add_servos(
    spec: mujoco.MjSpec, kp: Sequence[float], damping_ratio: float, armature: Sequence[float]
) -> None:
    """A position servo on each joint, named after it: gain ``kp`` (N·m/rad), damping
    ``damping_ratio`` of critical at the joint's ``armature``, the joint's torque limit."""
    for i, joint in enumerate(names.JOINTS):
        kv = 2 * damping_ratio * math.sqrt(kp[i] * armature[i])
        limit = written(JOINT_LIMIT[i], ".6f")
        servo = spec.add_actuator(
            name=joint,
            target=joint,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrlrange=[-limit, limit],
            forcerange=[-JOINT_TORQUE[i], JOINT_TORQUE[i]],
        )
        servo.set_to_position(kp=kp[i], kv=written(kv, ".6g"))
