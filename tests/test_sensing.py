"""The F/T sensor model: 300 Hz → 200 Hz latching, taring, the wrench's sign, noise and bias."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from peg_in_hole.control import ForceTorqueSensor, SensorConfig, latch_schedule
from peg_in_hole.sim import build_model, names

Array = NDArray[np.float64]

MODEL = build_model()
SEED = (math.pi, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)  # over the hole
FREE_CONFIGS = [
    SEED,
    (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),  # UR home
    (0.3, -1.0, 1.2, -0.4, 0.7, 2.0),  # peg tilted, no axis aligned
    (1.0, -2.0, 0.5, 1.0, -1.2, -0.8),
]


def at_rest(q: tuple[float, ...]) -> mujoco.MjData:
    """Data with the arm still at ``q``, servos holding it there, after ``mj_forward``."""
    data = mujoco.MjData(MODEL)
    for joint, angle in zip(names.JOINTS, q, strict=True):
        data.qpos[MODEL.joint(joint).qposadr[0]] = angle
        data.ctrl[MODEL.actuator(joint).id] = angle
    mujoco.mj_forward(MODEL, data)
    assert data.ncon == 0  # free space
    return data


def test_latch_schedule_keeps_10_of_15_samples_at_300_hz() -> None:
    tick, dt = 0.005, 0.001
    schedule = latch_schedule(300.0, tick, dt, 10)
    assert schedule == [3, 5] * 5
    # Which 300 Hz sample each tick holds, counted from t = 0: the latch falls on the last
    # physics step at or before the sample's instant, so the sample index is the ceiling.
    latched = [math.ceil((j * tick + steps * dt) * 300 - 1e-9) for j, steps in enumerate(schedule)]
    assert latched == [1, 3, 4, 6, 7, 9, 10, 12, 13, 15]
    assert latch_schedule(300.0, tick, dt, 30) == [3, 5] * 15  # the pattern repeats every 50 ms


@pytest.mark.parametrize(
    ("rate_hz", "expected"),
    [
        (1000.0, [5, 5, 5, 5]),  # a fresh sample at every tick
        (500.0, [4, 5, 4, 5]),  # samples at 4, 10, 14, 20 ms
        (300.0, [3, 5, 3, 5]),
        (200.0, [5, 5, 5, 5]),  # one sample per tick, at the tick
    ],
)
def test_latch_schedule_golden_values(rate_hz: float, expected: list[int]) -> None:
    assert latch_schedule(rate_hz, 0.005, 0.001, 4) == expected


def test_a_sensor_slower_than_the_control_rate_is_refused() -> None:
    # Every tick holds the newest sample, so the schedule needs a sample per tick at least.
    from peg_in_hole.control import ControlConfig, SensorConfig

    with pytest.raises(
        ValueError, match=r"sensor\.rate_hz must be at least the control rate 200 Hz"
    ):
        ControlConfig(sensor=SensorConfig(rate_hz=100.0)).validate()
    ControlConfig(sensor=SensorConfig(rate_hz=200.0)).validate()


@pytest.mark.parametrize("q", FREE_CONFIGS)
def test_peg_at_rest_in_free_space_reads_zero(q: tuple[float, ...]) -> None:
    data = at_rest(q)
    sensor = ForceTorqueSensor(MODEL)
    raw = data.sensordata[:3]  # the flange carries the peg's weight: 0.25 kg · 9.81
    assert np.linalg.norm(raw) == pytest.approx(0.25 * 9.81, rel=1e-9)
    np.testing.assert_allclose(sensor.read(data), np.zeros(6), rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("force", "torque"),
    [
        ((0.0, 0.0, 25.0), (0.0, 0.0, 0.0)),  # the table pushes the peg up
        ((3.0, -2.0, 5.0), (0.1, 0.2, -0.3)),
        ((-10.0, 0.0, 0.0), (0.0, 0.0, 0.5)),
    ],
)
def test_reading_is_the_wrench_on_the_peg_about_the_sensor(
    force: tuple[float, float, float], torque: tuple[float, float, float]
) -> None:
    # A known external wrench on the peg (xfrc_applied acts at its centre of mass), solved with
    # the peg held still (inverse dynamics at zero acceleration).
    data = at_rest(FREE_CONFIGS[2])
    peg = MODEL.body(names.PEG_BODY).id
    data.xfrc_applied[peg] = np.concatenate((force, torque))
    data.qacc[:] = 0.0
    mujoco.mj_inverse(MODEL, data)
    lever = data.xipos[peg] - data.site_xpos[MODEL.site(names.FT_SITE).id]  # sensor → COM
    expected = np.concatenate((force, np.array(torque) + np.cross(lever, force)))
    np.testing.assert_allclose(ForceTorqueSensor(MODEL).read(data), expected, rtol=0, atol=1e-9)


NOISE_STD = (0.5, 1.0, 2.0, 0.01, 0.02, 0.05)


def test_noise_is_reproducible_with_a_seed() -> None:
    data = at_rest(FREE_CONFIGS[0])
    config = SensorConfig(noise_std=NOISE_STD)
    first = ForceTorqueSensor(MODEL, config, seed=11)
    second = ForceTorqueSensor(MODEL, config, seed=11)
    other = ForceTorqueSensor(MODEL, config, seed=12)
    a = np.array([first.read(data).copy() for _ in range(100)])
    b = np.array([second.read(data).copy() for _ in range(100)])
    c = np.array([other.read(data).copy() for _ in range(100)])
    np.testing.assert_array_equal(a, b)
    assert not np.any(a == c)


def test_noise_has_the_configured_std() -> None:
    data = at_rest(FREE_CONFIGS[0])
    sensor = ForceTorqueSensor(MODEL, SensorConfig(noise_std=NOISE_STD), seed=5)
    n = 20_000
    reads = np.array([sensor.read(data).copy() for _ in range(n)])
    std = np.array(NOISE_STD)
    # Standard errors: σ/√n for the mean, σ/√(2n) for the std (0.5 %); allow 6 of them.
    np.testing.assert_array_less(np.abs(reads.mean(axis=0)), 6 * std / math.sqrt(n))
    np.testing.assert_allclose(reads.std(axis=0), std, rtol=6 / math.sqrt(2 * n))
    # Independent from axis to axis and from read to read.
    white = reads / std
    assert np.abs(np.corrcoef(white.T) - np.eye(6)).max() < 0.05
    assert np.abs(np.mean(white[1:] * white[:-1], axis=0)).max() < 0.05


def test_bias_adds_exactly() -> None:
    data = at_rest(FREE_CONFIGS[2])
    bias = (1.5, -2.0, 0.25, 0.01, -0.02, 0.003)
    plain = ForceTorqueSensor(MODEL).read(data).copy()
    biased = ForceTorqueSensor(MODEL, SensorConfig(bias=bias)).read(data)
    np.testing.assert_array_equal(biased, plain + np.array(bias))


def test_read_holds_the_sample() -> None:
    data = at_rest(FREE_CONFIGS[0])
    sensor = ForceTorqueSensor(MODEL, SensorConfig(bias=(1.0,) * 6))
    held = sensor.read(data)
    assert held.tolist() == list(sensor.values) == sensor.wrench.tolist()  # the held reading
    np.testing.assert_allclose(sensor.wrench, np.ones(6), rtol=0, atol=1e-9)
    sensor.wrench[:] = 0.0  # a copy: the held reading stays
    assert held.tolist() == sensor.wrench.tolist()


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"rate_hz": 0.0}, "sensor.rate_hz"),
        ({"rate_hz": -300.0}, "sensor.rate_hz"),
        ({"rate_hz": math.nan}, "sensor.rate_hz"),
        ({"rate_hz": math.inf}, "sensor.rate_hz"),
        ({"noise_std": (0.1,) * 5}, "sensor.noise_std"),
        ({"noise_std": (math.nan,) * 6}, "sensor.noise_std"),
        ({"noise_std": (0.1, 0.1, -0.1, 0.0, 0.0, 0.0)}, "sensor.noise_std"),
        ({"bias": (0.0,) * 7}, "sensor.bias"),
        ({"bias": (math.inf, 0.0, 0.0, 0.0, 0.0, 0.0)}, "sensor.bias"),
    ],
)
def test_invalid_sensor_config_is_refused_with_the_field_named(
    changes: dict[str, object], field: str
) -> None:
    config = replace(SensorConfig(), **changes)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=rf"^{field} "):
        ForceTorqueSensor(MODEL, config)
