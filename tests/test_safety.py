"""The control layer's safety: the per-tick monitor's golden cases, the raw limits apart from
the search's guards, and the configs' refusals."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from peg_in_hole.control import ControlConfig, GuardConfig, LimitsConfig, SafetyMonitor

Z = np.array([0.0, 0.0, 1.0])
SEARCH = GuardConfig(average_samples=3, lateral_n=30.0)
"""The search's guards: averaged over 3 readings, a 30 N guarded move."""
DROP = {"threshold_n": 18.75, "halt_samples": 3, "floor_n": 6.25}
"""The search's drop halt at 25 N desired: 0.75 and 0.25 of it, 3 readings running."""


def w(fz: float, fx: float = 0.0, fy: float = 0.0, mx: float = 0.0) -> tuple[float, ...]:
    return (fx, fy, fz, mx, 0.0, 0.0)


PRESSED = w(25.0)
LOW = w(15.0)  # below the threshold, above the floor

# (name, config, drop halt, readings, expected watch() per reading, tripped at the end)
CASES = [
    ("pressed: never", SEARCH, DROP, [PRESSED] * 6, [False] * 6, False),
    ("three low running", SEARCH, DROP, [LOW] * 4, [False, False, True, True], False),
    (
        "a pressed reading restarts the count",
        SEARCH,
        DROP,
        [LOW, LOW, PRESSED, LOW, LOW, LOW],
        [False, False, False, False, False, True],
        False,
    ),
    ("below the floor: at once", SEARCH, DROP, [PRESSED, w(5.0)], [False, True], False),
    (
        "a pull (negative normal) is below the floor",
        SEARCH,
        {**DROP, "floor_n": 0.0},
        [w(-1.0)],
        [True],
        False,
    ),
    (
        "floor at 0: a low reading waits",
        SEARCH,
        {**DROP, "floor_n": 0.0},
        [w(1.0), w(1.0), w(1.0)],
        [False, False, True],
        False,
    ),
    (
        "the count falls back after it fired",
        SEARCH,
        DROP,
        [LOW] * 3 + [PRESSED] * 2,
        [False, False, True, False, False],
        False,
    ),
    (
        "guard: 30 N across the axis passes",
        SEARCH,
        DROP,
        [PRESSED, w(25.0, fx=30.1)],
        [False, True],
        False,
    ),
    ("guard: exactly 30 N does not", SEARCH, DROP, [w(25.0, fx=30.0)], [False], False),
    (
        "guard: latched for the step",
        SEARCH,
        DROP,
        [w(25.0, fy=-31.0), PRESSED],
        [True, True],
        False,
    ),
    ("guard off", replace(SEARCH, lateral_n=0.0), DROP, [w(25.0, fx=500.0)], [False], False),
    (
        "averaged: a single spike does not trip",
        SEARCH,
        DROP,
        [PRESSED, PRESSED, w(400.0), PRESSED],
        [False] * 4,
        False,
    ),
    (
        "averaged: the mean of 3 passes 150 N",
        SEARCH,
        DROP,
        [PRESSED, w(200.0), w(200.0), w(60.0)],
        [False, False, False, True],
        True,
    ),
    ("averaged: torque", SEARCH, DROP, [w(25.0, mx=3.5)] * 3, [False, False, True], True),
    ("averaged: only a full window counts", SEARCH, DROP, [w(500.0)] * 2, [False, False], False),
    (
        "no averaged monitor",
        replace(SEARCH, average_samples=0),
        DROP,
        [w(500.0)] * 4,
        [False] * 4,
        False,
    ),
    ("drop halt off by default", SEARCH, {}, [w(-50.0)] * 4, [False] * 4, False),
]


@pytest.mark.parametrize(
    ("config", "drop", "readings", "expected", "tripped"),
    [case[1:] for case in CASES],
    ids=[case[0] for case in CASES],
)
def test_watch_golden_cases(
    config: GuardConfig,
    drop: dict[str, float],
    readings: list[tuple[float, ...]],
    expected: list[bool],
    tripped: bool,
) -> None:
    monitor = SafetyMonitor(config, Z, **drop)  # type: ignore[arg-type]
    assert [monitor.watch(r) for r in readings] == expected
    assert monitor.tripped is tripped


def test_reset_forgets_the_step() -> None:
    monitor = SafetyMonitor(SEARCH, Z, **DROP)  # type: ignore[arg-type]
    for r in [w(200.0)] * 3 + [w(25.0, fx=40.0), LOW, LOW]:
        monitor.watch(r)
    assert monitor.tripped
    monitor.reset()
    assert not monitor.tripped
    # The window, the guard and the count start again: two low readings and two spikes pass.
    assert [monitor.watch(r) for r in (LOW, LOW, w(400.0), PRESSED)] == [False] * 4


def test_the_normal_is_taken_along_the_given_axis() -> None:
    tilted = np.array([math.sin(0.2), 0.0, math.cos(0.2)])
    monitor = SafetyMonitor(SEARCH, tilted, **DROP)  # type: ignore[arg-type]
    along = (*tuple(25.0 * tilted), 0.0, 0.0, 0.0)
    assert not monitor.watch(along)
    monitor.reset()
    assert [monitor.watch((*tuple(15.0 * tilted), 0.0, 0.0, 0.0)) for _ in range(3)][-1]


def test_yield_normal_follows_the_config() -> None:
    assert SafetyMonitor(SEARCH, Z).yield_normal is None
    yielding = SafetyMonitor(replace(SEARCH, yield_at_halt=True), Z)
    assert yielding.yield_normal is not None
    np.testing.assert_array_equal(yielding.yield_normal, Z)


def test_control_config_holds_the_raw_limits_apart_from_the_guards() -> None:
    config = ControlConfig()
    assert config.limits == LimitsConfig() and config.guard == GuardConfig()
    assert (config.limits.max_force_n, config.limits.max_torque_nm) == (150.0, 3.0)
    assert not hasattr(config, "max_force_n") and not hasattr(config, "safety")
    off = GuardConfig()
    assert (off.average_samples, off.lateral_n, off.yield_at_halt) == (0, 0.0, False)


@pytest.mark.parametrize(
    ("part", "field", "value"),
    [
        ("limits", "max_force_n", 0.0),
        ("limits", "max_force_n", math.nan),
        ("limits", "max_torque_nm", -3.0),
        ("guard", "average_samples", -1),
        ("guard", "average_samples", 2.5),
        ("guard", "average_max_force_n", math.inf),
        ("guard", "average_max_torque_nm", 0.0),
        ("guard", "lateral_n", -1.0),
        ("guard", "lateral_n", math.nan),
        ("guard", "yield_at_halt", 1),
    ],
)
def test_invalid_config_is_refused_with_the_field_named(
    part: str, field: str, value: object
) -> None:
    default = getattr(ControlConfig(), part)
    config = replace(default, **{field: value})
    named = rf"^control\.{part}\.{field} "
    with pytest.raises(ValueError, match=named) as refused:
        config.validate()
    assert "\n" not in str(refused.value)
    with pytest.raises(ValueError, match=named):
        ControlConfig(**{part: config}).validate()
    if part == "guard":
        with pytest.raises(ValueError, match=named):
            SafetyMonitor(config, Z)


def test_halt_samples_must_be_a_count() -> None:
    with pytest.raises(ValueError, match="halt_samples"):
        SafetyMonitor(SEARCH, Z, halt_samples=0)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("control.guard.lateral_n", 20.0),
        ("control.guard.average_samples", 3),
        ("control.guard.yield_at_halt", True),
    ],
)
def test_the_insertion_refuses_what_only_the_searchs_moves_use(key: str, value: object) -> None:
    from peg_in_hole.envs.assembly import AssemblyEnv
    from peg_in_hole.envs.insertion import InsertionEnv

    name = key.rsplit(".", 1)[1]
    with pytest.raises(ValueError, match=rf"control\.guard\.{name} only acts on the search"):
        InsertionEnv(**{key: value})
    with pytest.raises(ValueError, match=rf"control\.guard\.{name} only acts on the search"):
        AssemblyEnv(**{f"insertion.{key}": value})
    AssemblyEnv(**{f"search.{key}": value}).close()  # the search's own: taken
