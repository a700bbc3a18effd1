"""The arm as the control layer sees it: joint angles and F/T readings in, joint targets out.

``ComplianceController`` talks to an :class:`ArmBackend`, never to ``MjData``: each control
tick it commands joint position targets and advances the arm one tick, which returns the F/T
reading latched during it. :class:`MujocoArm` is the simulator behind the interface: it owns
the physics stepping of a tick (with the sensor's latch point inside it), the F/T sensor model
and the instability check. A real UR5e (ur_rtde: joint targets out, joints and F/T in, one
control period per tick) is another implementation of the same interface.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.sensing import ForceTorqueSensor, SensorConfig, latch_schedule
from peg_in_hole.sim import names

Array = NDArray[np.float64]

_BAD_STATE = (  # a step after any of these is not physics to score
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)


class ArmBackend(Protocol):
    """What the control layer needs from an arm with a wrist F/T sensor.

    Joint angles in rad, in the order of ``names.JOINTS``; wrenches as six floats (F N, M N·m),
    world axes, on the peg, the peg's weight tared away; positions in m, world.
    """

    @property
    def time_s(self) -> float:
        """The arm's clock, s (simulated time in a simulator)."""
        ...

    def reset(self, q: Array) -> None:
        """Put the arm at joint angles ``q`` (6,), at rest, holding them; take a reading."""
        ...

    def joints(self) -> list[float]:
        """The measured joint angles (6 floats)."""
        ...

    def wrench(self) -> tuple[float, ...]:
        """The held F/T reading: the one latched in the last tick (or at reset)."""
        ...

    def command(self, q: list[float]) -> None:
        """Joint position targets for the next tick (6 floats)."""
        ...

    def begin_step(self, ticks: int) -> None:
        """A policy step of at most ``ticks`` calls of :meth:`advance` starts."""
        ...

    def advance(self) -> tuple[float, ...]:
        """Run one control tick toward the commanded targets; return the F/T reading latched
        during it, which is held from now on."""
        ...

    def tip_pose(self) -> tuple[Array, Array]:
        """The peg tip's position (3,) m and orientation quaternion (4,), world, now."""
        ...

    def tip_position(self) -> Array:
        """The peg tip's position (3,), world, m, at the arm's last state sample inside the
        tick (cheaper than :meth:`tip_pose`; what a tick-level decision may use)."""
        ...

    def unstable(self) -> bool:
        """Whether the arm's state went bad since :meth:`reset` (simulation diverged)."""
        ...


class MujocoArm:
    """The arm in MuJoCo: one tick is ``tick_s / timestep`` physics steps on ``data``.

    The F/T sensor (:class:`~peg_in_hole.control.sensing.ForceTorqueSensor`) samples at its own
    rate; each tick holds the newest sample, taken after the physics step of the tick at which
    it falls (:func:`~peg_in_hole.control.sensing.latch_schedule`). A noisy sensor draws the
    noise of a step's readings at :meth:`begin_step`. The model and data are not owned.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        tick_s: float,
        sensor: SensorConfig | None = None,
        seed: int | None = None,
    ) -> None:
        sensor = SensorConfig() if sensor is None else sensor
        self.model, self.data = model, data
        self.sensor = ForceTorqueSensor(model, sensor, seed=seed)
        """The F/T sensor model (its ``rng`` draws the noise)."""
        self._read = self.sensor.read_floats
        steps = tick_s / model.opt.timestep
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"control.tick_s ({tick_s}) must be a whole number of physics steps "
                f"({model.opt.timestep} s)"
            )
        self.steps_per_tick = round(steps)
        """Physics steps per control tick."""
        period = Fraction(tick_s * sensor.rate_hz).limit_denominator(1000).denominator
        self._latch = latch_schedule(sensor.rate_hz, tick_s, model.opt.timestep, period)
        self._schedules: dict[int, NDArray[np.int64]] = {}
        self._site = model.site(names.PEG_TIP_SITE).id
        ids = [int(model.actuator(j).id) for j in names.JOINTS]
        contiguous = ids == list(range(ids[0], ids[0] + 6))
        self.act: slice | NDArray[np.int64] = (
            slice(ids[0], ids[0] + 6) if contiguous else np.array(ids)
        )
        """The arm's actuators in ``ctrl``."""
        qadr = [int(model.joint(j).qposadr[0]) for j in names.JOINTS]
        contiguous = qadr == list(range(qadr[0], qadr[0] + 6))
        self.qpos_index: slice | NDArray[np.int64] = (
            slice(qadr[0], qadr[0] + 6) if contiguous else np.array(qadr)
        )
        """The arm's joints in ``qpos``."""
        self._qadr = np.array(qadr)
        self._tick = 0  # ticks since reset before this step: the place in the latch schedule
        self._j = 0  # ticks into this step
        self._firsts: list[int] = []
        self._noise: list[list[float]] | list[None] = []
        self.step_firsts: NDArray[np.int64] = np.zeros(0, dtype=np.int64)
        """This step's physics steps before each tick's latch (set by :meth:`begin_step`)."""
        self.step_noise: Array | None = None
        """This step's sensor noise (ticks, 6), or None for a noiseless sensor."""
        self._warnings = self._warning_count()
        self._physics = mujoco.mj_step
        self._ctrl, self._qpos = data.ctrl, data.qpos  # views (MjData makes one per access)

    def __setstate__(self, state: dict[str, object]) -> None:
        # A copied or unpickled arm has its own data: take the views into it.
        self.__dict__.update(state)
        self._ctrl, self._qpos = self.data.ctrl, self.data.qpos

    @property
    def time_s(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    def reset(self, q: Array) -> None:
        """Put the arm at ``q`` at rest with the servos holding it; latch a first reading."""
        m, d = self.model, self.data
        d.qpos[self._qadr] = q
        d.qvel[:] = 0.0
        d.ctrl[self.act] = q
        mujoco.mj_forward(m, d)
        self._tick = self._j = 0
        self._warnings = self._warning_count()
        self.sensor.read(d)

    def joints(self) -> list[float]:
        """The joint angles in ``qpos`` (6 floats)."""
        out: list[float] = self._qpos[self.qpos_index].tolist()
        return out

    def wrench(self) -> tuple[float, ...]:
        """The held reading."""
        return self.sensor.values

    def command(self, q: list[float]) -> None:
        """Write the joint targets to the servos' ``ctrl``."""
        self._ctrl[self.act] = q

    def begin_step(self, ticks: int) -> None:
        """Take the step's latch schedule and draw its noise (all ``ticks`` readings at once,
        the same numbers as one at a time); :meth:`command`, :meth:`advance` and
        :meth:`joints` act on the data as it is now."""
        self._tick += self._j  # the last step's ticks
        start = self._tick % len(self._latch)
        schedule = self._schedules.get(ticks)
        if schedule is None:
            period = len(self._latch)
            schedule = np.array(
                [self._latch[j % period] for j in range(period + ticks)], dtype=np.int64
            )
            self._schedules[ticks] = schedule
        self.step_firsts = schedule[start : start + ticks]
        self.step_noise = self.sensor.draw_noise(ticks) if self.sensor.noisy else None
        self._firsts = self.step_firsts.tolist()
        self._noise = [None] * ticks if self.step_noise is None else self.step_noise.tolist()
        self._j = 0
        self._physics = mujoco.mj_step  # looked up once a step (a profiler may wrap it)

    def advance(self) -> tuple[float, ...]:
        """Physics up to the tick's latch point, the reading, the rest of the tick."""
        j = self._j
        self._j = j + 1
        first = self._firsts[j]
        physics, m, d = self._physics, self.model, self.data
        physics(m, d, first)
        wrench = self._read(d, self._noise[j])  # the sample the next tick holds
        rest = self.steps_per_tick - first
        if rest > 0:
            physics(m, d, rest)
        return wrench

    def count_ticks(self, ticks: int) -> None:
        """Count ``ticks`` run outside :meth:`advance` (the compiled tick loop)."""
        self._j += ticks

    def tip_pose(self) -> tuple[Array, Array]:
        """Forward kinematics of the data now: tip position (3,) m and quaternion (4,)."""
        mujoco.mj_kinematics(self.model, self.data)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, self.data.site_xmat[self._site])
        return self.data.site_xpos[self._site].copy(), quat

    def tip_position(self) -> Array:
        """The tip position MuJoCo computed at the start of its last physics step, m (3,)."""
        out: Array = self.data.site_xpos[self._site].copy()
        return out

    def penetration_m(self) -> float:
        """The deepest contact penetration now, m (0 without contact)."""
        d = self.data
        if not d.ncon:
            return 0.0
        return max(0.0, -float(d.contact.dist[: d.ncon].min()))

    def _warning_count(self) -> int:
        warning = self.data.warning
        return int(sum(warning[w].number for w in _BAD_STATE))

    def unstable(self) -> bool:
        """MuJoCo warned of a bad state since :meth:`reset`, or a position is not finite."""
        return self._warning_count() > self._warnings or not bool(np.isfinite(self.data.qpos).all())
