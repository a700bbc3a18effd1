"""``peg-in-hole run``: whole assemblies through the decision and the control process.

:func:`run` exports the shipped policies to ONNX where the folder lacks them (or they are of
other models), starts the control process (it binds its port and builds the arm's backend), then
the decision process, and waits for the control process's report: success, times, deadline
misses and the timing statistics (tick lateness, observation → action round trip, decision
time). Both are separate OS processes (``multiprocessing``'s spawn) talking over TCP.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import queue
import traceback
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control import ComplianceController
from peg_in_hole.control.ik import ArmKinematics
from peg_in_hole.deploy.artifacts import ensure_onnx
from peg_in_hole.deploy.clock import PacedArm, TickClock
from peg_in_hole.deploy.control import ControlLoop, ControlProcessConfig, DecisionLostError
from peg_in_hole.deploy.decision import DecisionConfig, decision_process
from peg_in_hole.deploy.link import Link
from peg_in_hole.deploy.onnxpolicy import OnnxSegmenter, deployed_config
from peg_in_hole.deploy.ur import DryRunRobot, URArm, URConfig, connect_robot
from peg_in_hole.envs.assembly import AssemblyEnv
from peg_in_hole.io import write_json
from peg_in_hole.provenance import provenance
from peg_in_hole.sim import names

BACKENDS = ("sim", "ur")
"""The arms behind the control process."""


@dataclass(frozen=True)
class RunConfig:
    """One ``peg-in-hole run``."""

    backend: str = "sim"
    """``sim`` (MuJoCo at wall-clock pace) or ``ur`` (ur_rtde; see ``deploy/ur.py``)."""
    control: ControlProcessConfig = field(default_factory=ControlProcessConfig)
    """The control process: link, trials, seed, failure handling."""
    onnx: str = "runs/deploy/onnx"
    """Folder of the exported policies (exported there when missing)."""
    env: tuple[tuple[str, Any], ...] = ()
    """Dotted ``AssemblyEnvConfig`` keys on top of the shipped policies' settings."""
    ur: URConfig = field(default_factory=URConfig)
    """The ``ur`` backend's robot and streaming settings."""
    dry_run: bool = False
    """``ur`` backend: log the command stream to ``dry_run_log`` instead of a robot."""
    dry_run_log: str = "runs/deploy/dry_run.jsonl"
    """Where the dry run writes the commands it would send."""
    decision_spin_ms: float = 0.0
    """The decision process's :attr:`~peg_in_hole.deploy.decision.DecisionConfig.spin_ms`."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        self.control.validate()
        if not (math.isfinite(self.decision_spin_ms) and 0 <= self.decision_spin_ms <= 50):
            raise ValueError(
                f"decision_spin_ms must be in [0, 50] ms, got {self.decision_spin_ms!r}"
            )


def deployed_env(changes: tuple[tuple[str, Any], ...] = ()) -> AssemblyEnv:
    """The assembly scene as the shipped policies run it, the masks left to the decision
    process."""
    config = deployed_config(changes)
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
    cameras' frames, and the 12 features (``seed``: the resets', a development seed). What the
    search graph is timed on: about 180 of its first layer's 8,160 inputs are nonzero here,
    against two thirds of them with random masks."""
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


def sim_env(changes: tuple[tuple[str, Any], ...] = ()) -> tuple[AssemblyEnv, PacedArm]:
    """The ``sim`` backend: the deployed scene, its MuJoCo arm on a wall clock."""
    env = deployed_env(changes)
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


def ur_env(config: RunConfig) -> tuple[AssemblyEnv, PacedArm]:
    """The assembly's control side on a UR arm (ur_rtde, or the dry run's logging stand-in):
    the model is the arm's kinematic twin, mirrored from the measured joints."""
    env = deployed_env(config.env)
    model, data = env.model, env.data
    mujoco.mj_kinematics(model, data)
    base_body = model.body(names.LINK_BODIES[0]).parentid[0]
    base = (data.xpos[base_body].copy(), data.xmat[base_body].reshape(3, 3).copy())
    ur = replace(config.ur, tick_s=env.search.controller.config.tick_s)
    if config.dry_run:
        robot = DryRunRobot(ArmKinematics(model), base, Path(config.dry_run_log))
        control, receive = robot, robot
    else:
        control, receive = connect_robot(ur)
    return env, _pace(env, URArm(model, data, control, receive, ur, base))


def _controllers(env: AssemblyEnv) -> list[ComplianceController]:
    """Every controller on the assembly's arm: each stage's, and its touch-off probe's."""
    stages = (env.search, env.insertion)
    probes = [stage.probe.probe for stage in stages if stage.probe is not None]
    return [stage.controller for stage in stages] + probes


def control_main(config: RunConfig, out: Any) -> None:
    """The control process: bind, report the port on ``out``, serve, put the report there."""
    try:
        link = Link(config.control.link)
    except ValueError as err:
        out.put(("error", str(err)))
        return
    out.put(("port", link.port))
    loop, arm = None, None
    try:
        env, arm = sim_env(config.env) if config.backend == "sim" else ur_env(config)
        loop = ControlLoop(config.control, env, arm, arm.clock, link)
        out.put(("report", loop.run()))
    except DecisionLostError as err:
        out.put(("report", loop.report(aborted=str(err)) if loop else {"aborted": str(err)}))
    except Exception as err:  # the parent prints one line; the trace goes with it
        out.put(("error", f"{type(err).__name__}: {err}\n{traceback.format_exc()}"))
    finally:
        link.close()
        if arm is not None and isinstance(arm.inner, URArm):
            arm.inner.close()  # stop servoing and the robot's control script


def run(config: RunConfig, json_path: str | Path | None = None) -> dict[str, Any]:
    """Run the trials through the two processes; the control process's report."""
    config.validate()
    if config.backend == "ur" and not config.dry_run and find_spec("rtde_control") is None:
        raise ValueError("backend 'ur' needs ur_rtde: pip install 'peg_in_hole[ur]' (or --dry-run)")
    folder = ensure_onnx(config.onnx, config.env)
    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    control = ctx.Process(target=control_main, args=(config, results), name="control")
    control.start()
    kind, value = results.get(timeout=120)
    if kind == "error":
        control.join()
        raise ValueError(value)
    link = config.control.link
    decision_cfg = DecisionConfig(
        host=link.host if link.host != "0.0.0.0" else "127.0.0.1",
        port=int(value),
        token=link.token,
        onnx=str(folder),
        spin_ms=config.decision_spin_ms,
    )
    decision = ctx.Process(target=decision_process, args=(decision_cfg,), name="decision")
    decision.start()
    report: dict[str, Any] | None = None
    while report is None:
        try:
            kind, value = results.get(timeout=1.0)
        except queue.Empty:
            if not control.is_alive():
                raise RuntimeError("the control process died without a report") from None
            if decision.exitcode not in (None, 0) and control.is_alive():
                control.terminate()
                control.join()
                raise RuntimeError(
                    f"the decision process exited with status {decision.exitcode} before "
                    "the run ended (its message is above)"
                ) from None
            continue
        if kind == "error":
            decision.kill()
            decision.join()
            raise RuntimeError(f"control process: {value}")
        report = dict(value)
    control.join(timeout=10)
    decision.join(timeout=10)
    if decision.is_alive():
        decision.kill()
    report["backend"] = config.backend
    report["dry_run"] = config.backend == "ur" and config.dry_run
    report["config"] = asdict(config)
    report["onnx_manifest"] = json.loads((folder / "manifest.json").read_text())
    report.update(provenance())
    report["versions"]["onnxruntime"] = metadata.version("onnxruntime")
    if json_path is not None:
        write_json(json_path, report)
    return report


def with_link(config: RunConfig, **changes: Any) -> RunConfig:
    """``config`` with link fields changed."""
    control = replace(config.control, link=replace(config.control.link, **changes))
    return replace(config, control=control)


__all__ = [
    "BACKENDS",
    "RunConfig",
    "control_main",
    "deployed_env",
    "run",
    "scene_observations",
    "sim_env",
    "ur_env",
    "with_link",
]
