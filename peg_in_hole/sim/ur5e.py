"""The UR5e from its published kinematics and dynamics (Universal Robots, "DH parameters").

Standard DH convention: frame i = frame i−1 · Rz(θ_i) · Tz(d_i) · Tx(a_i) · Rx(α_i).
"""

from __future__ import annotations

import math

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
