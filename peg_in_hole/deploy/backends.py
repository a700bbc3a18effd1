"""The arms the control process runs the assembly on, each behind a wall clock: the deployed
scene (:func:`deployed_env`) on its MuJoCo arm (:func:`sim_env`, the ``sim`` backend) or on a UR
arm through ur_rtde or the dry run's stand-in (:func:`ur_env`, the ``ur`` backend); and the
scene's first search observations, on which the exported graphs are timed
(:func:`scene_observations`)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control import ComplianceController
from peg_in_hole.control.ik import ArmKinematics
from peg_in_hole.deploy.artifacts import deployed_config
from peg_in_hole.deploy.clock import PacedArm, TickClock
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter
from peg_in_hole.deploy.ur import DryRunRobot, URArm, URConfig, connect_robot
from peg_in_hole.envs.assembly import AssemblyEnv
from peg_in_hole.sim import names
from peg_in_hole.systems import DEFAULT_SYSTEM


def deployed_env(
    changes: tuple[tuple[str, Any], ...] = (), system: str = DEFAULT_SYSTEM
) -> AssemblyEnv:
    """The assembly scene as ``system`` runs it with ``changes``, the masks left to the
    decision process."""
    config = deployed_config(changes, system)
    search = config.search.task
    if search.camera_realism or search.camera_registration:
        raise ValueError(
            "search.task.camera_realism and camera_registration must be off: the deployed "
            "cameras send their frames as they are"
        )
    env = AssemblyEnv(config)
    env.render_masks = False  # the phased insertion skill sees only the features
    env.search.observe_masks = False  # the decision process segments the frames
    return env


def scene_observations(
    folder: str | Path, count: int = 20, seed: int = 78
) -> list[dict[str, NDArray[Any]]]:
    """The search policy's first observation in ``count`` searches of the deployed scene, as the
    decision process builds it: the masks the exported U-Net in ``folder`` segments from both
    cameras' frames, and the 12 features (``seed``: the resets', apart from the evaluation
    seeds). What the search graph is timed on: about 180 of its first layer's 8,160 inputs are
    nonzero here, against two thirds of them with random masks."""
    segmenter = OnnxSegmenter(Path(folder) / "unet.onnx")
    env = deployed_env()
    out: list[dict[str, NDArray[Any]]] = []
    for s in np.random.default_rng(seed).integers(2**31, size=count):
        obs, _ = env.reset(seed=int(s))
        masks: NDArray[Any] = segmenter.predict(env.search.cameras.rgb(env.data))
        features: NDArray[Any] = np.asarray(obs["features"][:12], np.float32)
        out.append({"masks": masks, "features": features})
    env.close()
    return out


def sim_env(
    changes: tuple[tuple[str, Any], ...] = (), system: str = DEFAULT_SYSTEM
) -> tuple[AssemblyEnv, PacedArm]:
    """The ``sim`` backend: the deployed scene, its MuJoCo arm on a wall clock."""
    env = deployed_env(changes, system)
    return env, _pace(env, env.search.controller.arm)


def _pace(env: AssemblyEnv, arm: Any) -> PacedArm:
    """Put ``arm`` on a wall clock of the control period behind every controller of the
    assembly (the C tick loop is turned off: it would bypass the clock)."""
    inner = env.search.controller.arm
    paced = PacedArm(arm, TickClock(env.search.controller.config.tick_s))
    for controller in _controllers(env):
        if controller.arm is inner:
            controller.arm = paced
            controller.use_compiled = False
    return paced


def ur_env(
    changes: tuple[tuple[str, Any], ...],
    system: str,
    ur_config: URConfig,
    dry_run_log: str | None = None,
) -> tuple[AssemblyEnv, PacedArm]:
    """The assembly's control side on a UR arm (ur_rtde, or with ``dry_run_log`` the dry
    run's logging stand-in): the model is the arm's kinematic twin, mirrored from the measured
    joints. ``changes`` and ``system`` make the assembly config as :func:`deployed_env`."""
    env = deployed_env(changes, system)
    model, data = env.model, env.data
    mujoco.mj_kinematics(model, data)
    base_body = model.body(names.LINK_BODIES[0]).parentid[0]
    base = (data.xpos[base_body].copy(), data.xmat[base_body].reshape(3, 3).copy())
    ur = replace(ur_config, tick_s=env.search.controller.config.tick_s)
    if dry_run_log is not None:
        robot = DryRunRobot(ArmKinematics(model), base, Path(dry_run_log))
        control, receive = robot, robot
    else:
        control, receive = connect_robot(ur)
    return env, _pace(env, URArm(model, data, control, receive, ur, base))


def _controllers(env: AssemblyEnv) -> list[ComplianceController]:
    """Every controller on the assembly's arm: each stage's and those of the moves a system's
    skills make (a touch-off's probe, a walk's, a zeroing's hold), all siblings of the
    search's."""
    return list(env.search.controller.family)


__all__ = ["deployed_env", "scene_observations", "sim_env", "ur_env"]
