"""Zeroing the F/T sensor at each reset (``task.zero_sensor``), as a real cell zeroes it before
the peg touches anything: a randomized bias is left only as the noise of the readings the zero
was taken from; off, nothing changes."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.control.sensing import ForceTorqueSensor
from peg_in_hole.envs.base import ZERO_TICKS
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.envs.search import SearchEnv
from peg_in_hole.sim import SceneConfig, build_model

FAST = {"task.observation": "force-position"}  # no cameras
BIAS_ONLY = {  # a large bias, nothing else randomized
    "randomize.ft_force_bias_n": [-2.0, 2.0],
    "randomize.ft_torque_bias_nm": [-0.1, 0.1],
}


def test_the_zero_is_subtracted_from_every_reading_after_it() -> None:
    sensor = ForceTorqueSensor(build_model(SceneConfig()))
    sensor.set_errors(bias=(0.4, -0.3, 0.2, 0.01, -0.02, 0.005))
    sensor.zero(np.array([0.5, -0.3, 0.0, 0.01, 0.0, 0.0]))
    assert sensor.bias == pytest.approx([-0.1, 0.0, 0.2, 0.0, -0.02, 0.005])
    sensor.set_errors()  # a new episode's errors undo it
    assert sensor.bias == [0.0] * 6


def _drawn_bias(env: SearchEnv | InsertionEnv) -> np.ndarray:
    d = env.drawn
    return np.array(
        [d[f"ft_force_bias_{a}_n"] for a in "xyz"] + [d[f"ft_torque_bias_{a}_nm"] for a in "xyz"]
    )


@pytest.mark.parametrize(
    "make",
    [
        lambda k: SearchEnv(paper_config("search", **{**FAST, **k})),
        lambda k: InsertionEnv(paper_config("insertion", **k)),
    ],
)
def test_a_bias_is_zeroed_in_free_air_and_off_it_stays(make) -> None:  # type: ignore[no-untyped-def]
    plain, zeroed = make(BIAS_ONLY), make({**BIAS_ONLY, "task.zero_sensor": True})
    for seed in (3, 4):
        plain.reset(seed=seed)
        assert np.allclose(plain.controller.sensor.bias, _drawn_bias(plain))
        assert np.abs(_drawn_bias(plain)).max() > 0.5  # a bias worth zeroing
        zeroed.reset(seed=seed)
        assert np.allclose(_drawn_bias(zeroed), _drawn_bias(plain))  # the same draw
        # noiseless and untouched: the zero is the bias to within the free air's dynamics
        assert np.abs(zeroed.controller.sensor.bias).max() < 1e-3
        step_s = zeroed.controller.config.ticks_per_step * zeroed.controller.config.tick_s
        assert zeroed.setup_s == pytest.approx(step_s)  # its time counts (no touch-off here)


def test_with_noise_the_zero_is_left_with_the_mean_of_the_noise() -> None:
    noisy = {**BIAS_ONLY, "randomize.ft_force_noise_n": [0.3, 0.3], "task.zero_sensor": True}
    env = SearchEnv(paper_config("search", **{**FAST, **noisy}))
    left = []
    for seed in range(6):
        env.reset(seed=seed)
        left.append(env.controller.sensor.bias[:3])
    spread = 0.3 / np.sqrt(ZERO_TICKS)  # the standard deviation of a mean of 20 readings
    assert 0.3 * spread < np.std(left) < 2.0 * spread


def test_the_same_seed_gives_the_same_zero() -> None:
    a, b = (SearchEnv(**{**FAST, **BIAS_ONLY, "task.zero_sensor": True}) for _ in range(2))
    a.reset(seed=9), b.reset(seed=9)
    assert a.controller.sensor.bias == b.controller.sensor.bias


def test_a_stage_that_takes_over_zeroes_nothing() -> None:
    first = SearchEnv(**FAST)
    with pytest.raises(ValueError, match=r"task\.zero_sensor"):
        InsertionEnv(share=first, **{"task.zero_sensor": True})


def test_in_the_assembly_the_search_zeroes_the_shared_sensor() -> None:
    from peg_in_hole.envs.assembly import AssemblyEnv

    env = AssemblyEnv(paper_config("assembly", **BIAS_ONLY))
    zeroed = AssemblyEnv(paper_config("assembly", **{**BIAS_ONLY, "search.task.zero_sensor": True}))
    env.reset(seed=5), zeroed.reset(seed=5)
    assert np.abs(env.search.controller.sensor.bias).max() > 0.1
    assert np.abs(zeroed.search.controller.sensor.bias).max() < 1e-3
    assert zeroed.insertion.controller.sensor is zeroed.search.controller.sensor
    env.close(), zeroed.close()
