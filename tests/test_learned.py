"""The learned-against-classical comparison: a paired bootstrap and issue 37's rule."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.experiments.learned import compare


def _trials(success: list[bool], time_s: list[float], force: list[float]) -> dict[str, np.ndarray]:
    return {
        "success": np.array(success),
        "time_s": np.array(time_s),
        "max_force_n": np.array(force),
    }


N = 200
RNG = np.random.default_rng(3)
FORCE = RNG.uniform(10, 30, N)
TIME = RNG.uniform(0.4, 0.6, N)


def test_higher_success_earns_its_place() -> None:
    learned = _trials([True] * N, list(TIME), list(FORCE))
    other = _trials([k % 4 != 0 for k in range(N)], list(TIME), list(FORCE + 5))
    c = compare(learned, other)
    assert c["success_points"] == pytest.approx(25.0) and c["success_ci"][0] > 0
    assert c["earns_its_place"]


def test_at_equal_success_twice_as_fast_or_gentler_earns_it_and_neither_does_not() -> None:
    learned = _trials([True] * N, list(TIME), list(FORCE))
    slow = _trials([True] * N, list(3 * TIME), list(FORCE + 2))
    assert compare(learned, slow)["time_ratio_ci"][0] > 2.9
    assert compare(learned, slow)["earns_its_place"]
    gentle = _trials([True] * N, list(1.5 * TIME), list(FORCE - 4))
    c = compare(learned, gentle)
    assert c["p95_force_n"] > 0 and c["p95_force_ci"][0] > 0
    assert not c["earns_its_place"]  # 1.5x the time is not 2x, and it pushes harder
    softer = _trials([True] * N, list(1.5 * TIME), list(FORCE + 6))
    assert compare(learned, softer)["earns_its_place"]  # lower p95 at equal success


def test_a_stage_that_never_ran_is_left_out_of_the_force_and_the_rows_must_pair() -> None:
    force = FORCE.copy()
    force[:10] = np.nan  # no insertion in those trials
    learned = _trials([k >= 10 for k in range(N)], list(TIME), list(force))
    assert np.isfinite(compare(learned, learned)["p95_force_n"])
    with pytest.raises(ValueError, match="same trials"):
        compare(learned, _trials([True] * 5, [0.5] * 5, [1.0] * 5))
