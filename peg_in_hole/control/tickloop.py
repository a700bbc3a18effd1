"""The compiled tick loop (``_tickloop.c``) and what it needs from Python.

``ComplianceController.step`` runs its ticks in C when the arm is a ``MujocoArm``, the extension
was built at install and the step needs nothing the C loop lacks (penetration records, a tick
observer, an averaging window longer than the loop holds); otherwise it runs the same loop in
Python, through the arm backend. A step's halt (a
:class:`~peg_in_hole.control.safety.SafetyMonitor`) is data the C loop checks each tick. Both
give bit-identical results (tests/test_tickloop.py).
The C loop calls MuJoCo's ``mj_step`` directly, through the address of the function in the
``libmujoco`` that the ``mujoco`` package loaded, so one policy step is one call from Python.

The extension reports the layouts of the arrays it shares with Python (``PARAM_LAYOUT``,
``STATE_LAYOUT``, ``ADDRESS_LAYOUT``: name → (offset, length), built from its enums); this
module fills and reads them by name.

Set ``PEG_IN_HOLE_TICKLOOP=python`` to run the Python loop everywhere.
"""

from __future__ import annotations

import ctypes
import os
from functools import cache
from pathlib import Path
from types import ModuleType

import mujoco
import numpy as np
from numpy.typing import NDArray

from peg_in_hole.control.backend import MujocoArm
from peg_in_hole.control.force import PIForceController
from peg_in_hole.control.safety import SafetyMonitor

Array = NDArray[np.float64]


TICKLOOPS = ("", "compiled", "python")
"""Values of ``PEG_IN_HOLE_TICKLOOP``: unset, empty or ``compiled`` (the C loop where it was
built), ``python`` (the Python loop everywhere)."""


def requested_loop() -> str:
    """The loop ``PEG_IN_HOLE_TICKLOOP`` asks for; any other value is refused in one line."""
    value = os.environ.get("PEG_IN_HOLE_TICKLOOP", "").lower()
    if value not in TICKLOOPS:
        raise ValueError(
            f"PEG_IN_HOLE_TICKLOOP must be one of {TICKLOOPS[1:]} (or unset), got {value!r}"
        )
    return value or "compiled"


def _extension() -> ModuleType | None:
    if requested_loop() == "python":
        return None
    try:
        from peg_in_hole.control import _tickloop  # type: ignore[attr-defined]
    except ImportError:
        return None
    return _tickloop  # type: ignore[no-any-return]


@cache
def _mujoco_symbols() -> tuple[int, int] | None:
    """Addresses of ``mj_step`` and of the legacy error hook ``mju_user_error``, or None.

    Opens the library file the ``mujoco`` package ships, only if it is the copy already in the
    process (``RTLD_NOLOAD`` where the platform has it): one set of globals, the one the
    bindings use, never a second library of another version.
    """
    noload = getattr(os, "RTLD_NOLOAD", 0)
    mode = noload | getattr(os, "RTLD_NOW", 0) if noload else ctypes.DEFAULT_MODE
    folder = Path(mujoco.__file__).parent
    candidates = [
        *sorted(folder.glob("libmujoco.so*")),
        *sorted(folder.glob("libmujoco*.dylib")),
        *sorted(folder.glob("mujoco.dll")),
    ]
    for path in candidates:
        try:
            lib = ctypes.CDLL(str(path), mode=mode)
            step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
            hook = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mju_user_error"))
        except (OSError, AttributeError, ValueError):
            continue
        if step:
            return int(step), int(hook)
    return None


def available() -> bool:
    """Whether the compiled loop can run here (extension built, MuJoCo's symbols found)."""
    return _extension() is not None and _mujoco_symbols() is not None


PARAM_FIELDS = {
    "desired": 6,  # desired wrench
    "kp": 6,
    "ki": 6,
    "max_offset": 6,  # largest displacement
    "max_step": 6,  # largest change per tick
    "dt": 1,  # tick, s
    "weight": 3,  # peg weight, world
    "com": 3,  # peg centre of mass from the sensor site, site frame
    "bias": 6,  # sensor bias
    "max_force_sq": 1,  # |F|² limit
    "max_torque_sq": 1,  # |M|² limit
}
"""What Python puts in the loop's parameter array: name → length."""
STATE_FIELDS = {
    "integral": 6,  # ∫e dt of the force law
    "output": 6,  # compliant displacement P_s
    "change": 6,  # last change of P_s
    "values": 6,  # held F/T reading
    "q": 6,  # commanded joints
    "force_sq": 1,  # |F|² of the held reading
    "torque_sq": 1,
}
"""What Python copies in and out of the loop's state array: name → length."""
WATCH_FIELDS = {
    "axis": 3,  # the tool axis, world
    "bias": 3,  # taken off the force before it is projected on the axis
    "below": 1,  # the drop halt's threshold
    "need": 1,  # its readings running
    "floor": 1,  # its floor
    "above": 1,  # the touch halt's threshold
    "guard_sq": 1,  # the guarded move's |F across|² limit
    "window": 1,  # readings averaged
    "average_force_sq": 1,  # |F|² limit of the average
    "average_torque_sq": 1,  # |M|² limit of the average
}
"""What :class:`~peg_in_hole.control.safety.SafetyMonitor` puts in the loop's watch array."""
ADDRESS_FIELDS = dict.fromkeys(
    ("step", "model", "data", "ctrl", "qpos", "sensor", "xmat", "error_hook"), 1
)
"""The addresses the loop reads: name → count."""


def layout_slices(
    layout: dict[str, tuple[int, int]], fields: dict[str, int], what: str
) -> dict[str, slice]:
    """Each field's place in one of the loop's arrays, from the layout the extension reports;
    a layout that does not hold exactly these fields, at these lengths, is refused."""
    if set(layout) != set(fields) or any(layout[k][1] != n for k, n in fields.items()):
        raise RuntimeError(
            f"the compiled tick loop's {what} layout {layout} does not match the fields "
            f"{fields} of tickloop.py; rebuild the extension (setup.py build_ext)"
        )
    return {name: slice(offset, offset + length) for name, (offset, length) in layout.items()}


class CompiledTicks:
    """Feeds one controller's state to the C loop and back, one policy step per call."""

    def __init__(
        self, arm: MujocoArm, force: PIForceController, max_force_n: float, max_torque_nm: float
    ) -> None:
        ext, symbols = _extension(), _mujoco_symbols()
        if ext is None or symbols is None:
            raise RuntimeError("the compiled tick loop is not available here")
        if not (isinstance(arm.act, slice) and isinstance(arm.qpos_index, slice)):
            raise ValueError(
                "the compiled tick loop needs the arm's actuators and joints contiguous"
            )
        self._run = ext.run
        self._symbols = symbols
        # The loop holds raw addresses: keep what they point into alive with it.
        self._arm, self._force = arm, force
        self._limits = (max_force_n**2, max_torque_nm**2)
        self._p = layout_slices(ext.PARAM_LAYOUT, PARAM_FIELDS, "parameter")
        self._s = layout_slices(ext.STATE_LAYOUT, STATE_FIELDS, "state")
        self._a = layout_slices(ext.ADDRESS_LAYOUT, ADDRESS_FIELDS, "address")
        self._w = layout_slices(ext.WATCH_LAYOUT, WATCH_FIELDS, "watch")
        self._watch_size = int(ext.WATCH)
        self.max_window = int(ext.MAX_WINDOW)
        """The longest averaging window the loop's watch holds (a longer one runs in Python)."""
        s = self._s
        self._state_slices = (
            s["integral"],
            s["output"],
            s["change"],
            s["values"],
            s["q"],
            s["force_sq"].start,
            s["torque_sq"].start,
        )
        self.addresses = np.zeros(ext.ADDRESSES, dtype=np.uint64)
        self.params = np.zeros(ext.PARAMS)
        self._params_for: object = None
        self.state = np.zeros(ext.STATE)
        self._bind()

    def _bind(self) -> None:
        """Take the addresses of the step function, model, data and this object's arrays."""
        arm = self._arm
        data, sensor = arm.data, arm.sensor
        step, hook = self._symbols
        a = self._a
        values = [0] * len(self.addresses)
        values[a["step"]] = [step]
        values[a["model"]] = [arm.model._address]
        values[a["data"]] = [data._address]
        values[a["ctrl"]] = [data.ctrl[arm.act].ctypes.data]
        values[a["qpos"]] = [data.qpos[arm.qpos_index].ctypes.data]
        values[a["sensor"]] = [data.sensordata[sensor.adr : sensor.adr + 6].ctypes.data]
        values[a["xmat"]] = [data.site_xmat[sensor.site].ctypes.data]
        values[a["error_hook"]] = [hook]
        self.addresses[:] = values
        self._ptr = (
            int(self.addresses.ctypes.data),
            int(self.params.ctypes.data),
            int(self.state.ctypes.data),
        )

    def __setstate__(self, state: dict[str, object]) -> None:
        # A copied or unpickled controller has its own model, data and arrays: point at them.
        self.__dict__.update(state)
        self._bind()

    def _refresh_params(self) -> None:
        force, sensor = self._force, self._arm.sensor
        axes = force.axes
        # The bias is the sensor's, which every controller on the arm shares (a touch-off's and
        # a search by feel's too): a new episode's bias (a new list, ``set_errors``) reloads the
        # parameters of each of them, not only of the controller that set it.
        held = self._params_for
        if isinstance(held, tuple) and held[0] is axes and held[1] is sensor.bias:
            return
        desired, kp, ki, offset, step = (list(col) for col in zip(*axes, strict=True))
        p = self._p
        values = [0.0] * len(self.params)
        values[p["desired"]] = desired
        values[p["kp"]] = kp
        values[p["ki"]] = ki
        values[p["max_offset"]] = offset
        values[p["max_step"]] = step
        values[p["dt"]] = [force.dt]
        values[p["weight"]] = sensor.weight
        values[p["com"]] = sensor.com
        values[p["bias"]] = sensor.bias
        values[p["max_force_sq"]] = [self._limits[0]]
        values[p["max_torque_sq"]] = [self._limits[1]]
        self.params[:] = values
        self._params_for = (axes, sensor.bias)  # held, so neither can be freed and its id reused

    def can_watch(self, monitor: SafetyMonitor) -> bool:
        """Whether the loop can run ``monitor``'s rules (its averaging window fits)."""
        return monitor.config.average_samples <= self.max_window

    def run(
        self,
        q: list[float],
        shares: Array,
        per_tick: bool,
        ik_map: Array,
        logs: tuple[Array, Array, Array],
        start: int = 0,
        monitor: SafetyMonitor | None = None,
    ) -> tuple[int, bool, bool, list[float]]:
        """Run the step's ticks from ``start`` (after the arm's ``begin_step``); returns (the
        tick count the step has run, tripped, halted, commanded joints).

        ``shares`` (ticks or 1, 6) are the joint increments of the policy's shares; ``logs`` are
        (ticks, 6) arrays the loop fills: joints, held wrench, compliance. With ``monitor`` the
        loop watches each reading and returns after the one it halts on (the monitor then
        holds the outcome, :meth:`SafetyMonitor.settle`).
        """
        self._refresh_params()
        arm, force = self._arm, self._force
        sensor, state = arm.sensor, self.state
        integral, output, change, held, commanded, force_sq, torque_sq = self._state_slices
        values = [0.0] * len(state)
        forces = force.state_floats()
        values[integral] = forces[0:6]
        values[output] = forces[6:12]
        values[change] = forces[12:18]
        values[held] = sensor.values
        values[commanded] = q
        values[force_sq] = sensor.force_sq
        values[torque_sq] = sensor.torque_sq
        state[:] = values
        noise, firsts = arm.step_noise, arm.step_firsts
        qlog, wlog, clog = logs
        watch = None if monitor is None else monitor.watch_values(self._w, self._watch_size)
        try:
            ran, tripped, halted, averaged = self._run(
                *self._ptr,
                0 if noise is None else noise.ctypes.data,
                shares.ctypes.data,
                per_tick,
                ik_map.ctypes.data,
                firsts.ctypes.data,
                len(firsts),
                arm.steps_per_tick,
                qlog.ctypes.data,
                wlog.ctypes.data,
                clog.ctypes.data,
                start,
                0 if watch is None else watch.ctypes.data,
            )
        except RuntimeError as err:  # a MuJoCo error: what the bindings would have raised
            raise mujoco.FatalError(str(err)) from None
        arm.count_ticks(ran - start)
        if monitor is not None:
            monitor.settle(halted, averaged)
        out = state.tolist()
        force.load_state(out[integral], out[output], out[change])
        sensor.load_values(tuple(out[held]), out[force_sq], out[torque_sq])
        return ran, tripped, halted, out[commanded]
