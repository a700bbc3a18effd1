"""The compiled tick loop (``_tickloop.c``) and what it needs from Python.

``ComplianceController.step`` runs its ticks in C when the extension was built at install and
the step needs nothing the C loop lacks (a halt callback, penetration records);
otherwise it runs the same loop in Python. Both give bit-identical results (tests/test_tickloop.py).
The C loop calls MuJoCo's ``mj_step`` directly, through the address of the function in the
``libmujoco`` that the ``mujoco`` package loaded, so one policy step is one call from Python.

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

from peg_in_hole.control.force import PIForceController
from peg_in_hole.control.sensing import ForceTorqueSensor

Array = NDArray[np.float64]


def _extension() -> ModuleType | None:
    if os.environ.get("PEG_IN_HOLE_TICKLOOP", "").lower() == "python":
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


class CompiledTicks:
    """Feeds one controller's state to the C loop and back, one policy step per call."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        act: slice,
        qpos: slice,
        sensor: ForceTorqueSensor,
        force: PIForceController,
        max_force_n: float,
        max_torque_nm: float,
    ) -> None:
        ext, symbols = _extension(), _mujoco_symbols()
        if ext is None or symbols is None:
            raise RuntimeError("the compiled tick loop is not available here")
        self._run = ext.run
        self._symbols = symbols
        # The loop holds raw addresses: keep what they point into alive with it.
        self._model, self._data, self._act, self._qpos = model, data, act, qpos
        self._sensor, self._force = sensor, force
        self._limits = (max_force_n**2, max_torque_nm**2)
        self.addresses = np.zeros(ext.ADDRESSES, dtype=np.uint64)
        self.params = np.zeros(ext.PARAMS)
        self._params_for: object = None
        self.state = np.zeros(ext.STATE)
        self._bind()

    def _bind(self) -> None:
        """Take the addresses of the step function, model, data and this object's arrays."""
        data, sensor = self._data, self._sensor
        step, hook = self._symbols
        self.addresses[:] = [
            step,
            self._model._address,
            data._address,
            data.ctrl[self._act].ctypes.data,
            data.qpos[self._qpos].ctypes.data,
            data.sensordata[sensor.adr : sensor.adr + 6].ctypes.data,
            data.site_xmat[sensor.site].ctypes.data,
            hook,
        ]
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
        force, sensor = self._force, self._sensor
        axes = force.axes
        if axes is self._params_for:
            return
        desired, kp, ki, offset, step = (list(col) for col in zip(*axes, strict=True))
        self.params[:] = [
            *desired,
            *kp,
            *ki,
            *offset,
            *step,
            force.dt,
            *sensor.weight,
            *sensor.com,
            *sensor.bias,
            *self._limits,
        ]
        self._params_for = axes

    def run(
        self,
        q: list[float],
        noise: Array | None,
        shares: Array,
        per_tick: bool,
        ik_map: Array,
        firsts: NDArray[np.int64],
        steps_per_tick: int,
        logs: tuple[Array, Array, Array],
    ) -> tuple[int, bool, list[float]]:
        """Run the step's ticks; returns (ticks run, tripped, commanded joints).

        ``noise`` (ticks, 6) is added to the readings (None: a noiseless sensor); ``logs`` are
        (ticks, 6) arrays the loop fills: joints, held wrench, compliance.
        """
        self._refresh_params()
        force, sensor, state = self._force, self._sensor, self.state
        state[:] = [*force.state_floats(), *sensor.values, *q, sensor.force_sq, sensor.torque_sq]
        qlog, wlog, clog = logs
        try:
            ran, tripped = self._run(
                *self._ptr,
                0 if noise is None else noise.ctypes.data,
                shares.ctypes.data,
                per_tick,
                ik_map.ctypes.data,
                firsts.ctypes.data,
                len(firsts),
                steps_per_tick,
                qlog.ctypes.data,
                wlog.ctypes.data,
                clog.ctypes.data,
            )
        except RuntimeError as err:  # a MuJoCo error: what the bindings would have raised
            raise mujoco.FatalError(str(err)) from None
        out = state.tolist()
        force.load_state(out[0:6], out[6:12], out[12:18])
        sensor.load_values(tuple(out[18:24]), out[30], out[31])
        return ran, tripped, out[24:30]
