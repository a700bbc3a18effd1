"""The ``ur`` backend: a UR e-Series arm through ur_rtde behind the arm interface.

UNTESTED ON HARDWARE: nobody has run this against a real UR5e yet; docs/deploy.md gives the
bring-up checklist to follow before the first run. ``--dry-run`` runs it against
:class:`DryRunRobot`, which logs the command stream it would send and answers as an arm that
follows its commands exactly (no contact: the wrench stays zero).

:class:`URArm` is an :class:`~peg_in_hole.control.backend.ArmBackend`: each tick it turns the
control layer's joint targets into the tool pose they reach (the model's kinematics: the
peg-tip TCP) and streams it with ``servoL`` at the control period (RTDEControlInterface), then
reads the joints and the TCP wrench (RTDEReceiveInterface), turned into world axes. ``reset``
moves to the start joints with ``moveJ`` and zeroes the F/T sensor (``zeroFtSensor``) there, so
the peg's weight is tared as the simulation's sensor is. A protective stop or a lost
connection makes :meth:`~URArm.unstable` true (the episode ends flagged) and stops streaming.
The measured joints are mirrored into the model's data every tick, so the observation code and
the simulated cameras of the twin see the arm where it is.
"""

from __future__ import annotations

import contextlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.ik import ArmKinematics, quat_from_rotvec, rotvec_between
from peg_in_hole.sim import names

Array = NDArray[np.float64]


@dataclass(frozen=True)
class URConfig:
    """How the arm is driven and where its base stands in the model's world."""

    robot_ip: str = "192.168.1.10"
    """The controller's address."""
    tick_s: float = 0.005
    """Control period: servoL's ``dt`` (the e-Series streams at up to 500 Hz)."""
    lookahead_s: float = 0.03
    """servoL's lookahead time, s (0.03-0.2: smaller follows tighter)."""
    gain: float = 300.0
    """servoL's proportional gain (100-2000)."""
    move_speed: float = 0.3
    """moveJ joint speed to the start pose, rad/s."""
    move_accel: float = 0.5
    """moveJ joint acceleration, rad/s²."""
    force_sign: float = 1.0
    """+1 if pressing the peg down onto a surface reads Fz > 0 (the force on the peg, this
    project's convention); −1 to flip a controller that reports the opposite."""


class DryRunRobot:
    """Stands in for both RTDE interfaces: logs every command, follows it exactly.

    Each call is one JSON line in ``log`` (``t``, ``call``, ``args``). The joints follow the
    streamed pose through the model's IK (warm-started from the last joints).
    """

    def __init__(self, kinematics: ArmKinematics, base: tuple[Array, Array], log: Path) -> None:
        self.kin, self.base = kinematics, base
        self.log = Path(log)
        self.log.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.log.open("w")
        self.q = np.zeros(6)
        self.calls = 0

    def _write(self, call: str, *args: Any) -> None:
        record = {"t": time.time(), "call": call, "args": [_plain(a) for a in args]}
        self._file.write(json.dumps(record) + "\n")
        self.calls += 1

    # RTDEControlInterface
    def moveJ(self, q: list[float], speed: float, accel: float) -> bool:  # noqa: N802 (ur_rtde)
        self._write("moveJ", q, speed, accel)
        self.q = np.asarray(q, dtype=np.float64)
        return True

    def servoL(self, pose: list[float], *args: float) -> bool:  # noqa: N802
        self._write("servoL", pose, *args)
        pos, quat = _world_pose(self.base, pose)
        self.q = self.kin.solve(self.q, pos, quat, max_iters=20).q
        return True

    def servoStop(self, *args: float) -> bool:  # noqa: N802
        self._write("servoStop", *args)
        return True

    def zeroFtSensor(self) -> bool:  # noqa: N802
        self._write("zeroFtSensor")
        return True

    def isConnected(self) -> bool:  # noqa: N802
        return True

    def stopScript(self) -> None:  # noqa: N802
        self._write("stopScript")
        self._file.close()

    # RTDEReceiveInterface
    def getActualQ(self) -> list[float]:  # noqa: N802
        return [float(v) for v in self.q]

    def getActualTCPForce(self) -> list[float]:  # noqa: N802
        return [0.0] * 6

    def getActualTCPPose(self) -> list[float]:  # noqa: N802
        pos, quat = self.kin.forward(self.q)
        return _base_pose(self.base, pos, quat)

    def isProtectiveStopped(self) -> bool:  # noqa: N802
        return False


class URArm:
    """A UR arm over ur_rtde (``control``/``receive``: the two RTDE interfaces, or one
    :class:`DryRunRobot` for both) as an arm backend of the model ``model``, whose ``data``
    mirrors the measured joints. ``base``: the robot base's position (3,) and rotation (3, 3)
    in the model's world."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        control: Any,
        receive: Any,
        config: URConfig,
        base: tuple[Array, Array],
    ) -> None:
        self.model, self.data, self.config = model, data, config
        self.control, self.receive = control, receive
        self.kin = ArmKinematics(model)
        self.base = base
        self._qadr = np.array([model.joint(j).qposadr[0] for j in names.JOINTS])
        self._site = model.site(names.PEG_TIP_SITE).id
        self._q_cmd = np.zeros(6)
        self._wrench: tuple[float, ...] = (0.0,) * 6
        self._start = time.perf_counter()
        self._bad = False
        self.stop_reason = ""
        """Why the arm stopped streaming (a protective stop, a lost connection), or ""."""

    @property
    def time_s(self) -> float:
        return time.perf_counter() - self._start

    def reset(self, q: Array) -> None:
        cfg = self.config
        self.control.moveJ([float(v) for v in q], cfg.move_speed, cfg.move_accel)
        self.control.zeroFtSensor()  # at the start pose: the peg's weight is tared
        self._q_cmd = np.asarray(q, dtype=np.float64).copy()
        self._start = time.perf_counter()
        self._bad, self.stop_reason = False, ""
        self._read()

    def joints(self) -> list[float]:
        return [float(v) for v in self.data.qpos[self._qadr]]

    def wrench(self) -> tuple[float, ...]:
        return self._wrench

    def command(self, q: list[float]) -> None:
        self._q_cmd = np.asarray(q, dtype=np.float64)

    def begin_step(self, ticks: int) -> None:
        """Nothing to prepare: the robot streams tick by tick."""

    def advance(self) -> tuple[float, ...]:
        """Stream the tick's target pose, then read joints and wrench."""
        if self._bad:
            return self._wrench
        cfg = self.config
        pos, quat = self.kin.forward(self._q_cmd)
        pose = _base_pose(self.base, pos, quat)
        self.control.servoL(pose, 0.0, 0.0, cfg.tick_s, cfg.lookahead_s, cfg.gain)
        self._read()
        return self._wrench

    def _read(self) -> None:
        if not self.control.isConnected():
            self._stop("the RTDE connection was lost")
            return
        if self.receive.isProtectiveStopped():
            self._stop("the robot is in a protective stop")
            return
        self.data.qpos[self._qadr] = self.receive.getActualQ()
        mujoco.mj_kinematics(self.model, self.data)
        raw = np.asarray(self.receive.getActualTCPForce(), dtype=np.float64)
        rot = self.base[1]
        force = self.config.force_sign * (rot @ raw[:3])
        torque = self.config.force_sign * (rot @ raw[3:])
        self._wrench = tuple(float(v) for v in (*force, *torque))

    def _stop(self, reason: str) -> None:
        self._bad, self.stop_reason = True, reason
        with contextlib.suppress(Exception):  # the connection may be gone already
            self.control.servoStop(2.0)

    def tip_pose(self) -> tuple[Array, Array]:
        return _world_pose(self.base, self.receive.getActualTCPPose())

    def tip_position(self) -> Array:
        out: Array = self.data.site_xpos[self._site].copy()
        return out

    def unstable(self) -> bool:
        return self._bad

    def close(self) -> None:
        """Stop servoing and the control script."""
        self._stop("closed")
        self.control.stopScript()


def connect_robot(config: URConfig) -> tuple[Any, Any]:
    """The two RTDE interfaces of the robot at ``config.robot_ip`` (needs ``pip install
    peg_in_hole[ur]``)."""
    try:
        import rtde_control  # the optional extra [ur]
        import rtde_receive
    except ImportError:
        raise ValueError(
            "backend 'ur' needs ur_rtde: pip install 'peg_in_hole[ur]' (or use --dry-run)"
        ) from None
    receive = None
    try:
        receive = rtde_receive.RTDEReceiveInterface(config.robot_ip)
        control = rtde_control.RTDEControlInterface(config.robot_ip)
    except (RuntimeError, OSError) as err:  # refused, unreachable, timed out, a bad address
        if receive is not None:
            with contextlib.suppress(Exception):
                receive.disconnect()
        why = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ValueError(
            f"cannot reach the robot at {config.robot_ip} ({why}): check --robot-ip, the "
            "network and that the controller is in remote control"
        ) from None
    return control, receive


def _base_pose(base: tuple[Array, Array], pos: Array, quat: Array) -> list[float]:
    """World pose → UR pose [x, y, z, rx, ry, rz] in the base frame (m, rotation vector)."""
    p0, rot = base
    p = rot.T @ (np.asarray(pos) - p0)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, quat)
    local = rot.T @ mat.reshape(3, 3)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, local.reshape(-1))
    rv = rotvec_between(q, np.array([1.0, 0.0, 0.0, 0.0]))
    return [float(v) for v in (*p, *rv)]


def _world_pose(base: tuple[Array, Array], pose: list[float]) -> tuple[Array, Array]:
    """UR pose in the base frame → world position (3,) and quaternion (4,)."""
    p0, rot = base
    pos = p0 + rot @ np.asarray(pose[:3], dtype=np.float64)
    local = np.zeros(9)
    mujoco.mju_quat2Mat(local, quat_from_rotvec(np.asarray(pose[3:], dtype=np.float64)))
    world = rot @ local.reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, world.reshape(-1))
    return pos, quat


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    return value


__all__ = ["DryRunRobot", "URArm", "URConfig", "connect_robot"]
