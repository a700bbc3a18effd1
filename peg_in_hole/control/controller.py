"""The interaction control layer: one policy step = 25 control ticks of 5 ms (paper §3.1, §4.3).

Each tick: take the held F/T sample, run the PI force law, add the tick's share of the policy's
increment to the nominal pose (Eq. 1, or the Eq. 21 ramp), turn the nominal pose plus the
compliant displacement into joint targets (IK), and let the physics run 5 ms. The sensor is
latched at its own 300 Hz schedule inside that interval. The step returns the tick-level log.

The tick loop runs in C (``_tickloop.c``, see ``tickloop.py``) where the extension was built
and the step needs no halt callback or penetration record; otherwise in Python. A noisy sensor
draws the step's noise for all its ticks at the start of the step, in either loop.
The two give bit-identical results.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.force import ForceControlConfig, PIForceController
from peg_in_hole.control.ik import ArmKinematics, ResolvedRateIK, quat_from_rotvec, rotvec_between
from peg_in_hole.control.sensing import ForceTorqueSensor, SensorConfig, latch_schedule
from peg_in_hole.control.tickloop import CompiledTicks, available
from peg_in_hole.sim import names

Array = NDArray[np.float64]

_BAD_STATE = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


@dataclass(frozen=True)
class ControlConfig:
    """Rates, interpolation and safety limits of the control layer."""

    ticks_per_step: int = 25
    """Control ticks per policy step N (8 Hz policy, 200 Hz control; Eq. 1 e = 1/N)."""
    tick_s: float = 0.005
    """Control tick, s."""
    ramp: bool = False
    """Spread actions with the linear ramp of Eq. 21 instead of equal shares (Eq. 1)."""
    max_force_n: float = 150.0
    """Safety limit on |F|, N; above it the step is cut short and flagged."""
    max_torque_nm: float = 3.0
    """Safety limit on |M|, N·m."""
    force: ForceControlConfig = field(default_factory=ForceControlConfig)
    """The PI force law."""
    sensor: SensorConfig = field(default_factory=SensorConfig)
    """The F/T sensor model."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        if not isinstance(self.ticks_per_step, int) or self.ticks_per_step < 1:
            raise ValueError(
                f"control.ticks_per_step must be an integer >= 1, got {self.ticks_per_step!r}"
            )
        for name in ("tick_s", "max_force_n", "max_torque_nm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"control.{name} must be a finite number > 0, got {value!r}")
        self.force.validate()
        self.sensor.validate()
        if self.sensor.rate_hz * self.tick_s < 1.0:
            raise ValueError(
                f"sensor.rate_hz must be at least the control rate {1 / self.tick_s:g} Hz "
                f"(each tick holds the newest sample), got {self.sensor.rate_hz!r}"
            )


@dataclass
class StepLog:
    """What one policy step did, tick by tick (row j is the state at the end of tick j).

    The tick loop records joint angles only; tip poses per tick are computed from them on first
    access (forward kinematics), so a training step pays for the final pose alone.
    """

    time_s: Array
    """Simulated time, s (n,)."""
    qpos: Array
    """Arm joint angles, rad (n, 6)."""
    kinematics: ArmKinematics = field(repr=False)
    """Forward kinematics of the tip, for the per-tick poses."""
    reference_mat: Array = field(repr=False)
    """The reference (tool-down) orientation, (3, 3)."""
    final_pos: Array
    """Tip position at the last tick, world, m (3,)."""
    final_rotvec: Array
    """Orientation at the last tick relative to the reference, world, rad (3,)."""
    wrench: Array
    """Held F/T reading used by the force law: N, N·m, world axes (n, 6)."""
    compliance: Array
    """Compliant displacement P_s of the force law: m, rad (n, 6)."""
    safety_tripped: bool = False
    """|F| or |M| passed its limit; the step stopped at that tick."""
    unstable: bool = False
    """The physics diverged (MuJoCo reset the state or it went non-finite)."""
    penetration_m: Array | None = None
    """Deepest contact penetration at the end of each tick, m (n,); only when recorded."""

    @cached_property
    def _poses(self) -> tuple[Array, Array]:
        pos, mats = np.empty((self.ticks, 3)), np.empty((self.ticks, 3, 3))
        for j, q in enumerate(self.qpos):
            pos[j], quat = self.kinematics.forward(q)
            flat = np.zeros(9)
            mujoco.mju_quat2Mat(flat, quat)
            mats[j] = flat.reshape(3, 3)
        return pos, mats

    @property
    def tcp_pos(self) -> Array:
        """Peg tip position of each tick, world, m (n, 3)."""
        return self._poses[0]

    @property
    def tcp_rotvec(self) -> Array:
        """Orientation of each tick relative to the reference, world, rad (n, 3)."""
        return rotvecs_from_mats(self._poses[1], self.reference_mat)

    @property
    def ticks(self) -> int:
        """Ticks actually run."""
        return int(self.time_s.shape[0])


class ComplianceController:
    """Runs the control layer on a MuJoCo model and data it does not own."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: ControlConfig | None = None,
        seed: int | None = None,
    ) -> None:
        config = ControlConfig() if config is None else config
        config.validate()
        self.model, self.data, self.config = model, data, config
        self.kinematics = ArmKinematics(model)
        self.ik = ResolvedRateIK(self.kinematics)
        self.force = PIForceController(config.force)
        self.sensor = ForceTorqueSensor(model, config.sensor, seed=seed)
        steps = config.tick_s / model.opt.timestep
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"control.tick_s ({config.tick_s}) must be a whole number of physics steps "
                f"({model.opt.timestep} s)"
            )
        self._steps_per_tick = round(steps)
        n = config.ticks_per_step
        self._time_offsets = (n - 1 - np.arange(n)) * config.tick_s  # tick j's time before the last
        period = Fraction(config.tick_s * config.sensor.rate_hz).limit_denominator(1000).denominator
        self._latch = latch_schedule(
            config.sensor.rate_hz, config.tick_s, model.opt.timestep, period
        )
        self._site = model.site(names.PEG_TIP_SITE).id
        ids = [int(model.actuator(j).id) for j in names.JOINTS]
        contiguous = ids == list(range(ids[0], ids[0] + 6))
        self._act: slice | Array = slice(ids[0], ids[0] + 6) if contiguous else np.array(ids)
        self._qadr = self.kinematics.qadr
        a0 = int(self._qadr[0])
        contiguous_q = self._qadr.tolist() == list(range(a0, a0 + 6))
        self._qslice: slice | Array = slice(a0, a0 + 6) if contiguous_q else self._qadr
        self._tick = 0
        self.reference_quat = np.array([0.0, 1.0, 0.0, 0.0])  # tool down: world turned π about x
        flat = np.zeros(9)
        mujoco.mju_quat2Mat(flat, self.reference_quat)
        self._reference_mat = flat.reshape(3, 3)
        self.nominal = np.zeros(6)  # policy's target: tip position m, rotation vector rad (world)
        self._prev_action = np.zeros(6)
        self.record_penetration = False  # StepLog.penetration_m costs a little per tick
        self._f2 = config.max_force_n**2
        self._m2 = config.max_torque_nm**2
        self._firsts = np.array(
            [self._latch[j % len(self._latch)] for j in range(len(self._latch) + n)], dtype=np.int64
        )
        self._compiled: CompiledTicks | None = None
        if available() and isinstance(self._act, slice) and isinstance(self._qslice, slice):
            self._compiled = CompiledTicks(
                model,
                data,
                self._act,
                self._qslice,
                self.sensor,
                self.force,
                config.max_force_n,
                config.max_torque_nm,
            )
        self.use_compiled = self._compiled is not None
        """Run the ticks in C (``_tickloop.c``) where the step allows; same results either way."""

    # ------------------------------------------------------------------ reset
    def reset(self, q: Array, target_pos: Array, target_rotvec: Array | None = None) -> None:
        """Put the arm at joint angles ``q`` (at rest) and aim the controller at the target."""
        d = self.data
        d.qpos[self._qadr] = q
        d.qvel[:] = 0.0
        d.ctrl[self._act] = q
        mujoco.mj_forward(self.model, d)
        self.nominal[:3] = target_pos
        self.nominal[3:] = 0.0 if target_rotvec is None else target_rotvec
        self.force.reset()
        self.ik.reset(q)
        self._prev_action[:] = 0.0
        self._tick = 0
        self._warnings = self._warning_count()
        self.sensor.read(d)

    def target_quat(self, rotvec: Array) -> Array:
        """Orientation quaternion of a rotation vector relative to the reference."""
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, quat_from_rotvec(rotvec), self.reference_quat)
        return out

    def tcp_pose(self) -> tuple[Array, Array]:
        """Current tip position (3,) m and rotation vector (3,) rad, world, from the data."""
        mujoco.mj_kinematics(self.model, self.data)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self._site])
        return self.data.site_xpos[self._site].copy(), rotvec_between(quat, self.reference_quat)

    def _warning_count(self) -> int:
        warning = self.data.warning
        return int(sum(warning[w].number for w in _BAD_STATE))

    # ------------------------------------------------------------------ step
    def step(
        self,
        action: Array,
        halt: Callable[[tuple[float, ...]], bool] | None = None,
        yield_normal: Array | None = None,
    ) -> StepLog:
        """Spread the pose increment ``action`` (6,: m, rad, world) over one policy step.

        ``halt`` sees each tick's F/T sample; once it returns True the rest of the increment
        is dropped (the force law goes on), so a contact event stops the motion within a tick
        (the search's drop detection does this). With ``yield_normal`` (a unit vector, world)
        the halt also moves the position target, in the plane normal to it, onto where the
        tip is: a position-controlled arm stopped against a wall stops pushing on it.
        """
        cfg, d = self.config, self.data
        n = cfg.ticks_per_step
        if cfg.ramp:
            # Eq. 21: the tick's action ramps from the previous action to this one.
            frac = np.arange(1, n + 1)[:, None] / n
            shares = (self._prev_action + frac * (action - self._prev_action)) / n
        else:
            shares = (np.asarray(action, dtype=np.float64) / n)[None, :]  # Eq. 1, every tick
        self._prev_action = np.array(action, dtype=np.float64)
        pen = np.zeros(n) if self.record_penetration else None
        # Correct the commanded joints onto the current target once per policy step.
        target = self.nominal + self.force.output
        ik = self.ik
        ik.correct(target[:3], self.target_quat(target[3:]))
        share_dq = shares @ ik.map.T  # joint increments of the policy's shares
        start = self._tick % len(self._latch)
        firsts = self._firsts[start : start + n]  # physics steps before each tick's latch
        noise = self.sensor.draw_noise(n) if self.sensor.noisy else None
        compiled = self._compiled
        if compiled is not None and self.use_compiled and halt is None and pen is None:
            logs = (np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)))
            ran, tripped, q = compiled.run(
                ik.q.tolist(),
                noise,
                np.ascontiguousarray(share_dq),
                share_dq.shape[0] > 1,
                np.ascontiguousarray(ik.map),
                firsts,
                self._steps_per_tick,
                logs,
            )
            moved = ran
            qlog, wrench_log, comp_log = (log[:ran] for log in logs)
        else:
            q, ran, moved, tripped, qlog, wrench_log, comp_log = self._python_ticks(
                shares, share_dq, firsts, noise, halt, yield_normal, pen
            )
        ik.q[:] = q
        self.sensor.wrench[:] = self.sensor.values
        self._tick += ran
        time_s = d.time - self._time_offsets[n - ran :]
        self.nominal += _travel(shares, moved)
        unstable = self._warning_count() > self._warnings or not np.isfinite(d.qpos).all()
        pos, rotvec = self.tcp_pose()
        return StepLog(
            time_s,
            qlog,
            self.kinematics,
            self._reference_mat,
            pos,
            rotvec,
            wrench_log,
            comp_log,
            tripped,
            unstable,
            None if pen is None else pen[:ran],
        )

    def _python_ticks(
        self,
        shares: Array,
        share_dq_array: Array,
        firsts_array: NDArray[np.int64],
        noise_array: Array | None,
        halt: Callable[[tuple[float, ...]], bool] | None,
        yield_normal: Array | None,
        pen: Array | None,
    ) -> tuple[list[float], int, int, bool, Array, Array, Array]:
        """The tick loop in Python (what ``_tickloop.c`` runs in C, plus the halt and the
        penetration records). Returns the commanded joints, ticks run, ticks that moved,
        whether the safety limit tripped, and the joint, wrench and compliance logs."""
        cfg, m, d = self.config, self.model, self.data
        n = cfg.ticks_per_step
        qlog: list[list[float]] = []
        wrench_log: list[tuple[float, ...]] = []
        comp_log: list[list[float]] = []
        ctrl, qpos, qadr = d.ctrl, d.qpos, self._qslice
        act, spt = self._act, self._steps_per_tick
        sensor, force, ik = self.sensor, self.force, self.ik
        update, read, physics = force.update_floats, sensor.read_floats, mujoco.mj_step
        # The shares' joint increments and the IK map as floats (see force.py).
        share_dq = share_dq_array.tolist()
        per_tick = len(share_dq) > 1
        rows = ik.map.tolist()
        q = ik.q.tolist()
        firsts = firsts_array.tolist()
        noise = [None] * n if noise_array is None else noise_array.tolist()
        displacement = force.displacement
        tripped = False
        ran = n
        moved = n  # ticks that carried a share of the increment
        for j in range(n):
            c0, c1, c2, c3, c4, c5 = update(sensor.values)  # the sample held at this tick
            q = [
                qk + sk + r0 * c0 + r1 * c1 + r2 * c2 + r3 * c3 + r4 * c4 + r5 * c5
                for qk, sk, (r0, r1, r2, r3, r4, r5) in zip(
                    q, share_dq[j if per_tick else 0], rows, strict=True
                )
            ]
            ctrl[act] = q
            first = firsts[j]
            physics(m, d, first)
            wrench = read(d, noise[j])  # the sample the next tick will hold
            if first < spt:
                physics(m, d, spt - first)
            qlog.append(qpos[qadr].tolist())
            wrench_log.append(wrench)
            comp_log.append(displacement[:])
            if pen is not None and d.ncon:
                pen[j] = max(0.0, -float(d.contact.dist[: d.ncon].min()))
            if sensor.force_sq > self._f2 or sensor.torque_sq > self._m2:
                tripped, ran = True, j + 1
                break
            if halt is not None and moved == n and halt(wrench):
                moved = j + 1
                share_dq = [[0.0] * 6]
                per_tick = False
                if yield_normal is not None:
                    done = _travel(shares, moved)
                    commanded = self.nominal[:3] + done[:3] + np.array(displacement[:3])
                    err = d.site_xpos[self._site] - commanded
                    err -= (err @ yield_normal) * yield_normal
                    correction = np.concatenate((err, np.zeros(3)))
                    self.nominal += correction
                    q = [qk + dk for qk, dk in zip(q, (ik.map @ correction).tolist(), strict=True)]
        moved = min(moved, ran)
        return q, ran, moved, tripped, np.array(qlog), np.array(wrench_log), np.array(comp_log)


def _travel(shares: Array, ticks: int) -> Array:
    """The pose increment of a step's first ``ticks`` shares (one row: every tick's share)."""
    out: Array = shares[:ticks].sum(axis=0) if len(shares) > 1 else shares[0] * ticks
    return out


def rotvecs_from_mats(mats: Array, reference: Array) -> Array:
    """Rotation vectors (n, 3) of ``mats[i] @ reference.T``, world frame, rad."""
    rel = mats @ reference.T
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    vee = np.stack(
        (rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]),
        axis=1,
    )
    sin = np.sin(angle)
    scale = np.where(sin > 1e-9, angle / (2.0 * np.where(sin > 1e-9, sin, 1.0)), 0.5)
    out: Array = vee * scale[:, None]
    return out
