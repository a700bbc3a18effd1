"""The interaction control layer: one policy step = 25 control ticks of 5 ms (paper §3.1, §4.3).

Each tick: take the held F/T sample, run the PI force law, add the tick's share of the policy's
increment to the nominal pose (Eq. 1, or the Eq. 21 ramp), turn the nominal pose plus the
compliant displacement into joint targets (IK), and let the physics run 5 ms. The sensor is
latched at its own 300 Hz schedule inside that interval. The step returns the tick-level log.

The controller talks to the arm through an :class:`~peg_in_hole.control.backend.ArmBackend`
(joint targets out; joint angles and F/T readings in; one tick at a time); MuJoCo is one
implementation (:class:`~peg_in_hole.control.backend.MujocoArm`). On a ``MujocoArm`` the tick
loop runs in C (``_tickloop.c``, see ``tickloop.py``) where the extension was built and the step
needs no penetration record and no tick observer (a video's recorder, ``observe``), its halt (a
:class:`~peg_in_hole.control.safety.SafetyMonitor`) checked there each tick; otherwise in
Python, through the backend. A noisy sensor draws the step's noise for all its ticks at the
start of the step, in either loop. The two give bit-identical results.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.backend import ArmBackend, MujocoArm
from peg_in_hole.control.control_config import ControlConfig
from peg_in_hole.control.force import PIForceController
from peg_in_hole.control.ik import ArmKinematics, ResolvedRateIK, quat_from_rotvec, rotvec_between
from peg_in_hole.control.safety import SafetyMonitor
from peg_in_hole.control.sensing import ForceTorqueSensor
from peg_in_hole.control.steplog import StepLog
from peg_in_hole.control.tickloop import CompiledTicks, available

Array = NDArray[np.float64]
TickObserver = Callable[[tuple[float, ...]], None]  # gets a tick's latched reading; only reads


class ComplianceController:
    """Runs the control layer on an arm it does not own.

    ``arm`` is an :class:`~peg_in_hole.control.backend.ArmBackend`, or MuJoCo data, on which a
    :class:`~peg_in_hole.control.backend.MujocoArm` is built (``seed``: its sensor's noise).
    ``model`` gives the arm's kinematics (IK, tip poses).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        arm: ArmBackend | mujoco.MjData,
        config: ControlConfig | None = None,
        seed: int | None = None,
    ) -> None:
        config = ControlConfig() if config is None else config
        config.validate()
        if isinstance(arm, mujoco.MjData):
            arm = MujocoArm(model, arm, config.tick_s, config.sensor, seed=seed)
        elif seed is not None:
            raise ValueError("seed seeds a simulated sensor: pass it to MujocoArm")
        self.model, self.arm, self.config = model, arm, config
        self.family: list[ComplianceController] = [self]
        """Every controller on this arm made by :meth:`sibling` (this one among them)."""
        self.kinematics = ArmKinematics(model)
        self.ik = ResolvedRateIK(self.kinematics)
        self.force = PIForceController(config.force, dt=config.tick_s)
        n = config.ticks_per_step
        self._time_offsets = (n - 1 - np.arange(n)) * config.tick_s  # tick j's time before the last
        self.reference_quat = np.array([0.0, 1.0, 0.0, 0.0])  # tool down: world turned π about x
        flat = np.zeros(9)
        mujoco.mju_quat2Mat(flat, self.reference_quat)
        self._reference_mat = flat.reshape(3, 3)
        self.nominal = np.zeros(6)  # policy's target: tip position m, rotation vector rad (world)
        self._prev_action = np.zeros(6)
        self.record_penetration = False  # StepLog.penetration_m (a MujocoArm) costs a little
        limits = config.limits
        self._f2, self._m2 = limits.max_force_n**2, limits.max_torque_nm**2
        self._compiled: CompiledTicks | None = None
        if (
            available()
            and isinstance(arm, MujocoArm)
            and isinstance(arm.act, slice)
            and isinstance(arm.qpos_index, slice)
        ):
            self._compiled = CompiledTicks(
                arm, self.force, limits.max_force_n, limits.max_torque_nm
            )
        self.use_compiled = self._compiled is not None
        """Run the ticks in C (``_tickloop.c``) where the step allows; same results either way."""
        self.latency_ticks = 0
        """Control latency, ticks: an action reaches the arm this many ticks after the step
        starts; the previous action's last shares run meanwhile (:meth:`set_errors`)."""
        self._pending = np.zeros((0, 6))  # shares sent but not yet applied (latency, 6)
        self.loop_steps = {"compiled": 0, "python": 0}
        """Policy steps each tick loop has run (results record which loop made them)."""
        self.tick_observer: TickObserver | None = None
        """Called after each tick this controller runs (:meth:`observe`); None: none."""

    def observe(self, observer: TickObserver | None) -> None:
        """Call ``observer`` after every tick of each controller on this arm (:attr:`family`);
        None stops. Observed steps run in Python (bit-identical to the C loop)."""
        for member in self.family:
            member.tick_observer = observer

    @property
    def simulated_sensor(self) -> ForceTorqueSensor | None:
        """The simulated F/T sensor behind the arm, or None (a real arm's sensor)."""
        sensor = getattr(self.arm, "sensor", None)
        return sensor if isinstance(sensor, ForceTorqueSensor) else None

    @property
    def sensor(self) -> ForceTorqueSensor:
        """The simulated F/T sensor of a :class:`MujocoArm`, or of an arm wrapping one (its
        held reading, its noise)."""
        sensor = self.simulated_sensor
        if sensor is None:
            raise TypeError(f"only a MujocoArm has a simulated sensor, not {type(self.arm)}")
        return sensor

    def set_errors(
        self,
        bias: tuple[float, ...] | None = None,
        noise_std: tuple[float, ...] | None = None,
        latency_ticks: int = 0,
    ) -> None:
        """An episode's sensor bias and noise (None: the sensor config's) and control latency
        (domain randomization, :class:`~peg_in_hole.sim.randomize.SensorErrors`)."""
        n = self.config.ticks_per_step
        if not (isinstance(latency_ticks, int) and 0 <= latency_ticks < n):
            raise ValueError(
                f"latency_ticks must be a whole number in [0, {n}), got {latency_ticks!r}"
            )
        self.sensor.set_errors(bias, noise_std)  # a new bias list: every compiled loop reloads
        self.latency_ticks = latency_ticks
        self._pending = np.zeros((latency_ticks, 6))

    @property
    def wrench(self) -> Array:
        """The held F/T reading (6,): N, N·m, world axes."""
        return np.array(self.arm.wrench())

    # ------------------------------------------------------------------ reset
    def reset(self, q: Array, target_pos: Array, target_rotvec: Array | None = None) -> None:
        """Put the arm at joint angles ``q`` (at rest) and aim the controller at the target."""
        self.arm.reset(q)
        self.nominal[:3] = target_pos
        self.nominal[3:] = 0.0 if target_rotvec is None else target_rotvec
        self.force.reset()
        self.ik.reset(q)
        self._prev_action[:] = 0.0
        self._pending[:] = 0.0

    def sibling(self, config: ControlConfig) -> ComplianceController:
        """Another controller with ``config`` on this one's arm (one sensor, one step count):
        a touch-off's, a walk's or a zeroing's moves, handed over with :meth:`take_over`."""
        other = ComplianceController(self.model, self.arm, config)
        other.loop_steps = self.loop_steps
        other.family = self.family
        other.tick_observer = self.tick_observer
        self.family.append(other)
        return other

    def take_over(self, other: ComplianceController) -> None:
        """Go on from where ``other`` leaves the arm they share, with no reset (a stage
        hand-off): the same commanded joints, and as pose target the one ``other`` was
        commanding (its nominal plus its law's compliant displacement), so the arm does not
        move at the switch; this controller's force law starts with its integrator at zero."""
        if other.arm is not self.arm:
            raise ValueError("take_over needs a controller of the same arm")
        self.nominal[:] = other.nominal + np.asarray(other.force.output, dtype=np.float64)
        self.force.reset()
        self.ik.reset(other.ik.q)
        self._prev_action[:] = 0.0
        self._pending[:] = 0.0

    def hold(self) -> tuple[float, ...]:
        """One control tick with no policy motion: the force law acts on the held reading and
        the nominal pose stays (what a real-time loop runs while it waits for a late action).
        Returns the reading latched during the tick."""
        arm, ik = self.arm, self.ik
        target = self.nominal + self.force.output
        ik.correct(target[:3], self.target_quat(target[3:]))  # as a step starts
        arm.begin_step(1)
        change = np.asarray(self.force.update_floats(arm.wrench()), dtype=np.float64)
        ik.q += ik.map @ change
        arm.command(ik.q.tolist())
        held = arm.advance()
        if self.tick_observer is not None:
            self.tick_observer(held)
        return held

    def anchor(self, q: Array) -> None:
        """Go on from commanded joints ``q`` the arm was held at (a motion stopped in the
        middle of a step): the pose target becomes the pose of ``q`` less the force law's
        compliant displacement, so the next step starts where the arm is held."""
        self.ik.reset(q)
        pos, quat = self.kinematics.forward(np.asarray(q, dtype=np.float64))
        self.nominal[:3] = pos
        self.nominal[3:] = rotvec_between(quat, self.reference_quat)
        self.nominal -= np.asarray(self.force.output, dtype=np.float64)
        self._pending[:] = 0.0

    def _delay(self, shares: Array, n: int) -> Array:
        applied, self._pending = _delay_shares(self._pending, shares, n)
        return applied

    def target_quat(self, rotvec: Array) -> Array:
        """Orientation quaternion of a rotation vector relative to the reference."""
        out = np.zeros(4)
        mujoco.mju_mulQuat(out, quat_from_rotvec(rotvec), self.reference_quat)
        return out

    def tcp_pose(self) -> tuple[Array, Array]:
        """Current tip position (3,) m and rotation vector (3,) rad, world, from the arm."""
        pos, quat = self.arm.tip_pose()
        return pos, rotvec_between(quat, self.reference_quat)

    # ------------------------------------------------------------------ step
    def step(
        self,
        action: Array,
        halt: SafetyMonitor | None = None,
        yield_normal: Array | None = None,
    ) -> StepLog:
        """Spread the pose increment ``action`` (6,: m, rad, world) over one policy step.

        ``halt`` watches each tick's F/T sample (it is reset first); once it halts, the rest of
        the increment is dropped (the force law goes on), so a contact event stops the motion
        within a tick; ``halt.halted`` and ``halt.tripped`` then tell the step's outcome. With
        ``yield_normal`` (a unit vector, world) the halt also moves the position target, in the
        plane normal to it, onto where the tip is: a position-controlled arm stopped against a
        wall stops pushing on it.
        """
        cfg, arm = self.config, self.arm
        n = cfg.ticks_per_step
        if cfg.ramp:
            # Eq. 21: the tick's action ramps from the previous action to this one.
            frac = np.arange(1, n + 1)[:, None] / n
            shares = (self._prev_action + frac * (action - self._prev_action)) / n
        else:
            shares = (np.asarray(action, dtype=np.float64) / n)[None, :]  # Eq. 1, every tick
        self._prev_action = np.array(action, dtype=np.float64)
        if self.latency_ticks:
            shares = self._delay(shares, n)
        pen = None
        if self.record_penetration:
            if not isinstance(arm, MujocoArm):
                raise TypeError("record_penetration needs a MujocoArm")
            pen = np.zeros(n)
        # Correct the commanded joints onto the current target once per policy step.
        target = self.nominal + self.force.output
        ik = self.ik
        ik.correct(target[:3], self.target_quat(target[3:]))
        share_dq = shares @ ik.map.T  # joint increments of the policy's shares
        arm.begin_step(n)  # a simulated sensor takes its latch schedule and noise here
        if halt is not None:
            halt.reset()
        compiled = self._compiled
        if (
            compiled is not None
            and self.use_compiled
            and pen is None
            and self.tick_observer is None
            and (halt is None or compiled.can_watch(halt))
        ):
            logs = (np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6)))
            ik_map = np.ascontiguousarray(ik.map)
            ran, tripped, halted, q = compiled.run(
                ik.q.tolist(),
                np.ascontiguousarray(share_dq),
                share_dq.shape[0] > 1,
                ik_map,
                logs,
                monitor=halt,
            )
            moved = ran
            if halted:  # the rest of the step without the motion, and no more watch
                if yield_normal is not None:
                    q = self._yield(q, shares, moved, yield_normal)
                if ran < n:
                    ran, tripped, _, q = compiled.run(q, _STILL, False, ik_map, logs, start=ran)
            qlog, wrench_log, comp_log = (log[:ran] for log in logs)
            self.loop_steps["compiled"] += 1
        else:
            self.loop_steps["python"] += 1
            q, ran, moved, tripped, qlog, wrench_log, comp_log = self._python_ticks(
                shares, share_dq, halt, yield_normal, pen
            )
        ik.q[:] = q
        if moved < n:
            self._pending[:] = 0.0  # a halt drops the rest of the motion, in flight or not
        time_s = np.asarray(arm.time_s - self._time_offsets[n - ran :], dtype=np.float64)
        self.nominal += _travel(shares, moved)
        unstable = arm.unstable()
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
        halt: SafetyMonitor | None,
        yield_normal: Array | None,
        pen: Array | None,
    ) -> tuple[list[float], int, int, bool, Array, Array, Array]:
        """The tick loop in Python over the arm backend (what ``_tickloop.c`` runs in C, plus
        the halt and the penetration records). Returns the commanded joints, ticks run, ticks
        that moved, whether the safety limit tripped, and the joint, wrench and compliance
        logs."""
        n = self.config.ticks_per_step
        qlog: list[list[float]] = []
        wrench_log: list[tuple[float, ...]] = []
        comp_log: list[list[float]] = []
        arm, force, ik = self.arm, self.force, self.ik
        command, advance, joints = arm.command, arm.advance, arm.joints
        deepest = arm.penetration_m if isinstance(arm, MujocoArm) else None
        update, f2, m2 = force.update_floats, self._f2, self._m2
        # The shares' joint increments and the IK map as floats (see force.py).
        share_dq = share_dq_array.tolist()
        per_tick = len(share_dq) > 1
        rows = ik.map.tolist()
        q = ik.q.tolist()
        displacement = force.displacement
        observer = self.tick_observer
        held = arm.wrench()  # the sample held at the first tick
        tripped = False
        ran = n
        moved = n  # ticks that carried a share of the increment
        for j in range(n):
            c0, c1, c2, c3, c4, c5 = update(held)
            q = [
                qk + sk + r0 * c0 + r1 * c1 + r2 * c2 + r3 * c3 + r4 * c4 + r5 * c5
                for qk, sk, (r0, r1, r2, r3, r4, r5) in zip(
                    q, share_dq[j if per_tick else 0], rows, strict=True
                )
            ]
            command(q)
            held = advance()  # the sample the next tick will hold
            qlog.append(joints())
            wrench_log.append(held)
            comp_log.append(displacement[:])
            if pen is not None and deepest is not None:
                pen[j] = deepest()
            if observer is not None:
                observer(held)
            w0, w1, w2, w3, w4, w5 = held  # the raw limits on |F|², |M|²
            if w0 * w0 + w1 * w1 + w2 * w2 > f2 or w3 * w3 + w4 * w4 + w5 * w5 > m2:
                tripped, ran = True, j + 1
                break
            if halt is not None and moved == n and halt.watch(held):
                moved = j + 1
                share_dq = [[0.0] * 6]
                per_tick = False
                if yield_normal is not None:
                    q = self._yield(q, shares, moved, yield_normal)
        moved = min(moved, ran)
        return q, ran, moved, tripped, np.array(qlog), np.array(wrench_log), np.array(comp_log)

    def _yield(self, q: list[float], shares: Array, moved: int, normal: Array) -> list[float]:
        """A halt's yield: the position target moves, in the plane normal to ``normal``, onto
        where the tip is; returns the commanded joints ``q`` so moved."""
        done = _travel(shares, moved)
        commanded = self.nominal[:3] + done[:3] + np.array(self.force.displacement[:3])
        err = self.arm.tip_position() - commanded
        err -= (err @ normal) * normal
        correction = np.concatenate((err, np.zeros(3)))
        self.nominal += correction
        return [qk + dk for qk, dk in zip(q, (self.ik.map @ correction).tolist(), strict=True)]


_STILL = np.zeros((1, 6))
"""The joint increments of a step's ticks after a halt: none."""


def _delay_shares(pending: Array, shares: Array, n: int) -> tuple[Array, Array]:
    """The ``n`` shares a step applies when the ``len(pending)`` shares still in flight go
    first, and the new pending ones (the tail of this step's)."""
    sent = np.concatenate((pending, np.broadcast_to(shares, (n, 6))))
    return np.ascontiguousarray(sent[:n]), sent[n:].copy()


def _travel(shares: Array, ticks: int) -> Array:
    """The pose increment of a step's first ``ticks`` shares (one row: every tick's share)."""
    out: Array = shares[:ticks].sum(axis=0) if len(shares) > 1 else shares[0] * ticks
    return out


__all__ = ["ComplianceController", "ControlConfig"]
