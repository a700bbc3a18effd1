"""The compiled tick loop (control/_tickloop.c) against the Python loop it replaces.

Both loops must give the same bits: the committed insertion results were computed with the
Python loop, and the C loop is what runs them now.
"""

from __future__ import annotations

import copy
import ctypes
import itertools
from typing import Any

import mujoco
import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.control import tickloop
from peg_in_hole.control.steplog import StepLog
from peg_in_hole.envs import InsertionEnv, InsertionEnvConfig
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.sim import names


def test_the_install_built_the_compiled_loop() -> None:
    # `make install` compiles it (setup.py); without it every step runs the Python loop.
    assert tickloop.available()
    env = InsertionEnv()
    assert env.controller.use_compiled


def _episode_logs(compiled: bool, changes: dict[str, Any], steps: int) -> list[StepLog]:
    env = InsertionEnv(override(InsertionEnvConfig(), {"task.max_steps": 10**6, **changes}))
    ctl = env.controller
    ctl.use_compiled = compiled
    env.reset(seed=11, options={"offset_mm": (0.8, -0.5)})
    rng = np.random.default_rng(5)
    logs = []
    for _ in range(steps):
        action = 0.001 * rng.uniform(-1.0, 1.0, 6)  # up to 1 mm / 1 mrad per step
        action[2] -= 0.0015  # and down into the rim
        logs.append(ctl.step(action))
    return logs


def _as_arrays(log: StepLog) -> list[np.ndarray]:
    flags = np.array([log.safety_tripped, log.unstable], dtype=np.float64)
    return [
        log.time_s,
        log.qpos,
        log.wrench,
        log.compliance,
        log.final_pos,
        log.final_rotvec,
        flags,
    ]


CASES = {
    "default": {},
    "ramp (Eq. 21)": {"control.ramp": True},
    "0.1 mm clearance": {"scene.hole.clearance_mm": 0.1},
    "sensor bias": {"control.sensor.bias": (1.0, -2.0, 3.0, 0.1, -0.2, 0.05)},
    "square peg": {"scene.peg.shape": "square"},
    "sensor noise": {"control.sensor.noise_std": (0.5, 0.5, 0.5, 0.01, 0.01, 0.01)},
    "10 ticks per step": {"control.ticks_per_step": 10},
    "500 Hz sensor": {"control.sensor.rate_hz": 500.0},
    "position control": {"control.force.ki": (0.0,) * 6},
}


@pytest.mark.parametrize("changes", CASES.values(), ids=CASES.keys())
def test_compiled_and_python_loops_give_the_same_bits(changes: dict[str, Any]) -> None:
    fast = _episode_logs(True, changes, 24)
    slow = _episode_logs(False, changes, 24)
    for a, b in zip(fast, slow, strict=True):
        for x, y in zip(_as_arrays(a), _as_arrays(b), strict=True):
            assert x.shape == y.shape
            assert x.tobytes() == y.tobytes()
    assert any(np.abs(log.wrench[:, 2]).max() > 5.0 for log in fast)  # it was in contact


def test_a_safety_trip_stops_both_loops_at_the_same_tick() -> None:
    changes = {"control.limits.max_force_n": 40.0}
    fast = _episode_logs(True, changes, 12)
    slow = _episode_logs(False, changes, 12)
    tripped = [i for i, log in enumerate(fast) if log.safety_tripped]
    assert tripped, "the 40 N limit must trip in this episode"
    first = tripped[0]
    assert fast[first].ticks < 25
    for a, b in zip(fast[: first + 1], slow[: first + 1], strict=True):
        assert a.ticks == b.ticks
        for x, y in zip(_as_arrays(a), _as_arrays(b), strict=True):
            assert x.tobytes() == y.tobytes()


def test_a_mujoco_error_inside_the_loop_raises_and_leaves_the_hook_as_it_was() -> None:
    # A scene whose arena is too small for its contacts: MuJoCo raises inside mj_step.
    bodies = "".join(
        f'<body pos="0 0 {0.05 * i}"><freejoint/><geom type="box" size=".1 .1 .1"/></body>'
        for i in range(20)
    )
    m = mujoco.MjModel.from_xml_string(
        f'<mujoco><size memory="20K"/><worldbody>{bodies}</worldbody></mujoco>'
    )
    d = mujoco.MjData(m)
    with pytest.raises(mujoco.FatalError):
        mujoco.mj_step(m, d)  # what the bindings do
    ext = tickloop._extension()
    symbols = tickloop._mujoco_symbols()
    assert ext is not None and symbols is not None
    step, hook = symbols
    scratch = np.zeros(32)  # stands in for ctrl, qpos, sensordata and the site frame
    places = {
        "step": step,
        "model": m._address,
        "data": d._address,
        "ctrl": scratch.ctypes.data,
        "qpos": scratch.ctypes.data + 8 * 6,
        "sensor": scratch.ctypes.data + 8 * 12,
        "xmat": scratch.ctypes.data + 8 * 21,
        "error_hook": hook,
    }
    addresses = np.zeros(ext.ADDRESSES, dtype=np.uint64)
    for name, value in places.items():
        addresses[ext.ADDRESS_LAYOUT[name][0]] = value
    params = np.zeros(ext.PARAMS)
    for name, value in (
        ("max_offset", 1.0),  # displacement and step limits
        ("max_step", 1.0),
        ("max_force_sq", 1e30),  # no safety trip
        ("max_torque_sq", 1e30),
    ):
        offset, length = ext.PARAM_LAYOUT[name]
        params[offset : offset + length] = value
    state = np.zeros(ext.STATE)
    noise = 0  # none
    shares, ik_map = np.zeros((1, 6)), np.eye(6)
    firsts = np.array([2, 2], dtype=np.int64)
    logs = [np.zeros((2, 6)) for _ in range(3)]
    before = ctypes.c_void_p.from_address(hook).value
    for _ in range(2):  # and again: the loop is usable after an error
        with pytest.raises(RuntimeError, match="stackAlloc"):
            ext.run(
                addresses.ctypes.data,
                params.ctypes.data,
                state.ctypes.data,
                noise,
                shares.ctypes.data,
                False,
                ik_map.ctypes.data,
                firsts.ctypes.data,
                2,
                5,
                *(log.ctypes.data for log in logs),
                0,  # from the first tick
                0,  # no watch
            )
    assert ctypes.c_void_p.from_address(hook).value == before


@pytest.mark.parametrize(
    ("layout", "fields", "count"),
    [
        ("PARAM_LAYOUT", tickloop.PARAM_FIELDS, "PARAMS"),
        ("STATE_LAYOUT", tickloop.STATE_FIELDS, "STATE"),
        ("ADDRESS_LAYOUT", tickloop.ADDRESS_FIELDS, "ADDRESSES"),
        ("WATCH_LAYOUT", tickloop.WATCH_FIELDS, "WATCH"),
    ],
)
def test_python_fills_the_layouts_the_extension_reports(
    layout: str, fields: dict[str, int], count: str
) -> None:
    ext = tickloop._extension()
    assert ext is not None
    reported: dict[str, tuple[int, int]] = getattr(ext, layout)
    # Python fills exactly the extension's fields, at their lengths, and they tile the array.
    assert {name: length for name, (_, length) in reported.items()} == fields
    places = sorted(reported.values())
    assert places[0][0] == 0
    assert all(a + n == b for (a, n), (b, _) in itertools.pairwise(places))
    assert places[-1][0] + places[-1][1] == getattr(ext, count)
    with pytest.raises(RuntimeError, match="rebuild"):
        tickloop.layout_slices({**reported, "extra": (99, 1)}, fields, "test")


def test_the_loop_sees_each_value_where_the_layout_puts_it() -> None:
    env = InsertionEnv(paper_config("insertion"))  # the config's gains on every axis
    env.reset(seed=2)
    ctl = env.controller
    compiled = ctl._compiled
    assert compiled is not None
    env.step(np.zeros(6, dtype=np.float32))
    ext = tickloop._extension()
    assert ext is not None

    def param(name: str) -> list[float]:
        offset, length = ext.PARAM_LAYOUT[name]
        return compiled.params[offset : offset + length].tolist()  # type: ignore[no-any-return]

    def state(name: str) -> list[float]:
        offset, length = ext.STATE_LAYOUT[name]
        return compiled.state[offset : offset + length].tolist()  # type: ignore[no-any-return]

    cfg = ctl.config
    assert param("desired") == list(cfg.force.desired_wrench)
    assert param("ki") == list(cfg.force.ki)
    assert param("kp") == [cfg.force.rho * k for k in cfg.force.ki]
    assert param("max_offset") == list(cfg.force.max_offset)
    assert param("max_step") == list(cfg.force.max_step)
    assert param("dt") == [cfg.tick_s]
    assert param("weight") == ctl.sensor.weight
    assert param("com") == ctl.sensor.com
    assert param("bias") == list(cfg.sensor.bias)
    assert param("max_force_sq") == [cfg.limits.max_force_n**2]
    assert param("max_torque_sq") == [cfg.limits.max_torque_nm**2]
    # The state after the step is what the controller took back.
    assert state("output") == ctl.force.displacement
    assert state("integral") == ctl.force.integral.tolist()
    assert tuple(state("values")) == ctl.sensor.values
    assert state("q") == ctl.ik.q.tolist()
    assert state("force_sq") == [ctl.sensor.force_sq]
    assert state("torque_sq") == [ctl.sensor.torque_sq]
    address = {name: int(compiled.addresses[o]) for name, (o, _) in ext.ADDRESS_LAYOUT.items()}
    assert address["data"] == env.data._address
    assert address["model"] == env.model._address
    assert address["ctrl"] == env.data.ctrl.ctypes.data + 8 * int(
        env.model.actuator(names.JOINTS[0]).id
    )


def test_a_deep_copied_env_steps_its_own_data() -> None:
    env = InsertionEnv()
    env.reset(seed=3)
    twin = copy.deepcopy(env)
    before = env.data.qpos.copy()
    action = np.zeros(6, dtype=np.float32)
    action[2] = -1.0
    a = twin.step(action)[0]
    assert np.array_equal(env.data.qpos, before)  # the original did not move
    b = env.step(action)[0]
    assert a.tobytes() == b.tobytes()  # and the two agree step for step
