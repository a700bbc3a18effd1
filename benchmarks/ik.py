"""Per-tick IK of the control layer: cost and tracking accuracy of three ways to do it.

    python benchmarks/ik.py [--ticks 2000]

1. resolved rate (what the controller uses): once per policy step a Newton correction and a
   Jacobian factor; each tick one 6×6 matrix-vector product.
2. damped least squares every tick: forward kinematics, Jacobian and a 6×6 solve per tick.
3. mink (``pip install mink``): a FrameTask and one ``solve_ik`` (daqp) per tick, velocity
   integrated over the tick.

All three follow the same target: the tip moving 0.8 mm and turning 0.5° per policy step (the
action limits) along a fixed direction, 25 ticks a step. Accuracy is the commanded joints'
pose error to the target at the end of each tick (forward kinematics of the command).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import mujoco
import numpy as np

from peg_in_hole.control.ik import ArmKinematics, ResolvedRateIK, quat_from_rotvec
from peg_in_hole.envs.base import HOME_SEED
from peg_in_hole.sim import SceneConfig, build_model

REFERENCE = np.array([0.0, 1.0, 0.0, 0.0])
TICKS_PER_STEP = 25


def targets(start: np.ndarray, ticks: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Tip pose targets (position m, quaternion) for each tick."""
    direction = np.array([0.6, 0.3, -0.74]) / np.linalg.norm([0.6, 0.3, -0.74])
    axis = np.array([1.0, -0.5, 0.2]) / np.linalg.norm([1.0, -0.5, 0.2])
    out = []
    for k in range(1, ticks + 1):
        s = k / TICKS_PER_STEP
        pos = start + direction * 0.8e-3 * s
        rot = np.zeros(4)
        mujoco.mju_mulQuat(rot, quat_from_rotvec(axis * np.radians(0.5) * s), REFERENCE)
        out.append((pos, rot))
    return out


def errors(
    kin: ArmKinematics, q: np.ndarray, pos: np.ndarray, quat: np.ndarray
) -> tuple[float, float]:
    err = kin.pose_error(q, pos, quat)
    return float(np.linalg.norm(err[:3])), float(np.linalg.norm(err[3:]))


def run(
    name: str,
    step: Callable[[int, np.ndarray, np.ndarray], np.ndarray],
    plan: list[tuple[np.ndarray, np.ndarray]],
    kin: ArmKinematics,
) -> None:
    qs = []
    start = time.perf_counter()
    for k, (pos, quat) in enumerate(plan):
        qs.append(step(k, pos, quat).copy())
    per_tick = (time.perf_counter() - start) / len(plan) * 1e6
    errs = np.array([errors(kin, q, p, r) for q, (p, r) in zip(qs, plan, strict=True)])
    print(
        f"{name:<34}{per_tick:>9.1f}{errs[:, 0].max() * 1e6:>14.3f}{np.degrees(errs[:, 1].max()):>14.5f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    args = parser.parse_args()
    cfg = SceneConfig()
    model = build_model(cfg)
    kin = ArmKinematics(model)
    start = np.array(cfg.hole.position) + np.array([0, 0, 0.001])
    q0 = kin.solve(HOME_SEED, start, REFERENCE).q
    plan = targets(start, args.ticks)
    print(f"{'method':<34}{'µs/tick':>9}{'max pos err µm':>14}{'max rot err °':>14}")

    rr = ResolvedRateIK(ArmKinematics(model))
    rr.reset(q0)
    # The controller knows each tick's change of target without computing it from poses.
    previous = [(start, REFERENCE), *plan[:-1]]
    deltas = [
        np.concatenate((p - p0, _rotvec(r, r0)))
        for (p, r), (p0, r0) in zip(plan, previous, strict=True)
    ]

    def resolved_rate(k: int, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        if k % TICKS_PER_STEP == 0:
            rr.correct(*previous[k])
        return rr.increment(deltas[k])

    run("resolved rate (controller)", resolved_rate, plan, kin)

    dls = ArmKinematics(model)
    q_dls = q0.copy()

    def dls_tick(k: int, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        nonlocal q_dls
        err = dls.pose_error(q_dls, pos, quat)
        jac = dls.jacobian()
        q_dls = q_dls + jac.T @ np.linalg.solve(jac @ jac.T + 1e-8 * np.eye(6), err)
        return q_dls

    run("damped least squares every tick", dls_tick, plan, kin)

    try:
        import mink
    except ImportError:
        print("mink not installed: skipped (pip install mink)")
        return
    config = mink.Configuration(model)
    config.update(np.concatenate((q0, np.zeros(model.nq - 6))))
    task = mink.FrameTask("peg_tip", "site", position_cost=1.0, orientation_cost=1.0)
    dt = 0.005

    def mink_tick(k: int, pos: np.ndarray, quat: np.ndarray) -> np.ndarray:
        task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(quat), pos))
        vel = mink.solve_ik(config, [task], dt, "daqp", damping=1e-8)
        config.integrate_inplace(vel, dt)
        q: np.ndarray = np.asarray(config.q[:6], dtype=np.float64)
        return q

    run("mink solve_ik (daqp) every tick", mink_tick, plan, kin)


def _rotvec(q_to: np.ndarray, q_from: np.ndarray) -> np.ndarray:
    from peg_in_hole.control.ik import rotvec_between

    return rotvec_between(q_to, q_from)


if __name__ == "__main__":
    main()
