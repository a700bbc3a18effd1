"""The search reward (Eq. 4–10, Table 1, Table 2): golden values, properties, totals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from peg_in_hole.rewards import (
    PAPER_TABLE_2,
    SearchReward,
    SearchRewardConfig,
    TraditionalSearchConfig,
    search_fuzzy_reward,
)

CENTRES_DX = (0.0, 5.0, 10.0, 15.0, 20.0)  # Table 1 c for d_x
CENTRES_DY = (0.0, 1.25, 2.5, 3.75, 5.0)  # Table 1 c for d_y


def with_t_norm(t_norm: str) -> SearchReward:
    cfg = SearchRewardConfig()
    return SearchReward(replace(cfg, fuzzy=replace(cfg.fuzzy, t_norm=t_norm)))


@pytest.mark.parametrize("i", range(5))
@pytest.mark.parametrize("j", range(5))
def test_all_25_cells_of_table_2_at_set_centres(i: int, j: int) -> None:
    # Offset 0 is Table 2's last label (VB): zero offset earns the top value 0.9.
    expected = PAPER_TABLE_2[4 - i][4 - j]
    assert search_fuzzy_reward(CENTRES_DX[j], CENTRES_DY[i]) == expected
    assert with_t_norm("product").quality(CENTRES_DX[j], CENTRES_DY[i]) == expected


def test_orientation_best_and_worst() -> None:
    assert search_fuzzy_reward(0.0, 0.0) == 0.9
    assert search_fuzzy_reward(20.0, 5.0) == 0.1
    assert search_fuzzy_reward(-20.0, -5.0) == 0.1
    assert search_fuzzy_reward(80.0, 9.0) == 0.1  # beyond the domain clamps to its edge


@pytest.mark.parametrize(
    ("t_norm", "dx", "dy", "expected"),
    [
        ("min", 2.5, 0.0, (0.9 + 0.8) / 2),
        ("min", 2.5, 0.625, (0.9 + 0.8 + 0.8 + 0.7) / 4),
        # dx = 1 -> (0.8 at 0 mm, 0.2 at 5 mm); dy = 0.25 -> (0.8 at 0, 0.2 at 1.25 mm).
        ("min", 1.0, 0.25, (0.8 * 0.9 + 0.2 * 0.8 + 0.2 * 0.8 + 0.2 * 0.7) / 1.4),
        ("product", 1.0, 0.25, 0.64 * 0.9 + 0.16 * 0.8 + 0.16 * 0.8 + 0.04 * 0.7),
        # dx = 12 -> (0.6 at 10, 0.4 at 15); dy = 4.5 -> (0.4 at 3.75, 0.6 at 5).
        # min firings .4 .6 .4 .4 over values (3.75,10)=.4, (5,10)=.3, (3.75,15)=.3, (5,15)=.2
        ("min", 12.0, 4.5, (0.4 * 0.4 + 0.6 * 0.3 + 0.4 * 0.3 + 0.4 * 0.2) / 1.8),
    ],
)
def test_between_centres_hand_computed(t_norm: str, dx: float, dy: float, expected: float) -> None:
    assert with_t_norm(t_norm).quality(dx, dy) == pytest.approx(expected, abs=1e-12)


def test_literal_table_1_width_has_a_defined_value_where_no_set_fires() -> None:
    literal = SearchReward(SearchRewardConfig.paper_literal())
    # At d_y = 0.625 mm both neighbouring sets are zero: the mean of their two rules.
    assert literal.quality(0.0, 0.625) == pytest.approx((0.9 + 0.8) / 2)
    assert literal.quality(0.0, 0.62) == pytest.approx(0.9)  # only the 0 mm set fires
    assert literal.quality(0.0, 0.63) == pytest.approx(0.8)  # only the 1.25 mm set fires
    batch = literal.quality(np.zeros(4), np.array([0.625, 1.875, 3.125, 4.375]))
    assert np.all(np.isfinite(batch))


offsets = st.tuples(st.floats(-25.0, 25.0), st.floats(-6.0, 6.0))
t_norms = st.sampled_from(["min", "product"])


@given(offsets, t_norms)
def test_output_in_range_and_symmetric_in_sign(d: tuple[float, float], t_norm: str) -> None:
    r = with_t_norm(t_norm)
    dx, dy = d
    q = r.quality(dx, dy)
    assert 0.1 <= q <= 0.9
    assert q == r.quality(-dx, dy) == r.quality(dx, -dy) == r.quality(-dx, -dy)


@given(st.floats(0.0, 25.0), st.floats(0.0, 25.0), st.floats(0.0, 6.0), t_norms)
def test_monotone_falling_in_dx(a: float, b: float, dy: float, t_norm: str) -> None:
    lo, hi = sorted((a, b))
    r = with_t_norm(t_norm)
    assert r.quality(lo, dy) >= r.quality(hi, dy)


@given(st.floats(0.0, 6.0), st.floats(0.0, 6.0), st.floats(0.0, 25.0), t_norms)
def test_monotone_falling_in_dy(a: float, b: float, dx: float, t_norm: str) -> None:
    lo, hi = sorted((a, b))
    r = with_t_norm(t_norm)
    assert r.quality(dx, lo) >= r.quality(dx, hi)


@given(st.lists(offsets, min_size=1, max_size=30))
def test_batch_equals_scalar_element_by_element(points: list[tuple[float, float]]) -> None:
    dx = np.array([p[0] for p in points])
    dy = np.array([p[1] for p in points])
    batch = search_fuzzy_reward(dx, dy)
    assert batch.shape == dx.shape
    assert [float(v) for v in batch] == [search_fuzzy_reward(x, y) for x, y in points]


def test_shapes_are_kept() -> None:
    grid = np.zeros((3, 4))
    assert search_fuzzy_reward(grid, grid).shape == (3, 4)
    assert isinstance(search_fuzzy_reward(np.float32(1.0), np.array(2.0)), float)


@pytest.mark.parametrize("quality", ["fuzzy", "traditional"])
def test_total_is_the_weighted_sum_of_terms(quality: str) -> None:
    rng = np.random.default_rng(0)
    reward = SearchReward(replace(SearchRewardConfig(), quality=quality))
    for _ in range(200):
        dx, dy, k = rng.uniform(-20, 20), rng.uniform(-5, 5), int(rng.integers(0, 31))
        success, failure = bool(rng.integers(2)), bool(rng.integers(2))
        out = reward(dx, dy, k, success=success, failure=failure)
        assert out.total == pytest.approx(sum(out.weights[n] * v for n, v in out.terms.items()))
        assert out.weights == {"time": 4.0, "quality": 12.0, "outcome": 4.0}
        assert out.terms["time"] == -k / 30
        assert out.terms["outcome"] == (-2.0 if failure else 1.0 if success else 0.0)


def test_batch_totals_match_scalar_totals() -> None:
    rng = np.random.default_rng(1)
    dx, dy = rng.uniform(-20, 20, 50), rng.uniform(-5, 5, 50)
    k = rng.integers(0, 31, 50)
    succ, fail = rng.integers(0, 2, 50).astype(bool), rng.integers(0, 2, 50).astype(bool)
    batch = SearchReward()(dx, dy, k, success=succ, failure=fail)
    for n in range(50):
        one = SearchReward()(dx[n], dy[n], int(k[n]), success=bool(succ[n]), failure=bool(fail[n]))
        assert batch.total[n] == pytest.approx(one.total, abs=1e-12)


def test_traditional_search_quality() -> None:
    r = SearchReward(replace(SearchRewardConfig(), quality="traditional"))
    assert r.quality(0.0, 0.0) == 1.0
    assert r.quality(20.0, 5.0) == 0.0
    assert r.quality(10.0, 0.0) == pytest.approx(0.75)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dx_mm": float("nan"), "dy_mm": 0.0}, "dx_mm must be a finite number"),
        ({"dx_mm": 0.0, "dy_mm": float("inf")}, "dy_mm must be a finite number"),
        ({"dx_mm": np.array([0.0, np.nan]), "dy_mm": np.zeros(2)}, "dx_mm must be finite"),
        ({"dx_mm": np.zeros(2), "dy_mm": np.zeros(3)}, "one shape"),
        ({"dx_mm": "left", "dy_mm": 0.0}, "dx_mm must be a number"),
    ],
)
def test_bad_input_names_the_field(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        search_fuzzy_reward(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (replace(SearchRewardConfig(), quality="learned"), "search.quality must be one of"),
        (replace(SearchRewardConfig(), max_steps=0), "search.max_steps"),
        (replace(SearchRewardConfig(), w_quality=float("nan")), "search.w_quality"),
        (
            replace(SearchRewardConfig(), traditional=TraditionalSearchConfig(w_x=0.7)),
            "sum to 1",
        ),
        (
            replace(
                SearchRewardConfig(),
                fuzzy=replace(SearchRewardConfig().fuzzy, t_norm="lukasiewicz"),
            ),
            "search.fuzzy.t_norm must be one of",
        ),
    ],
)
def test_bad_configuration_is_refused(config: SearchRewardConfig, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SearchReward(config)


def test_success_completion_makes_dropping_in_worth_more_than_hovering() -> None:
    r = SearchReward(replace(SearchRewardConfig(), success_completion=True, max_steps=20))
    k = 3
    done = r(0.0, 0.0, k, success=True)
    best_rest = sum(12.0 - 4.0 * j / 20 for j in range(k + 1, 21))
    assert done.terms["completion"] == pytest.approx(best_rest)
    # Hovering at the best quality for every step left earns less than succeeding now.
    hover = sum(r(2.0, 0.5, j).total for j in range(k, 21))
    assert done.total > hover
    assert r(0.0, 0.0, k, success=True, failure=True).terms["completion"] == 0.0
    batch = r(np.zeros(2), np.zeros(2), np.array([3, 3]), success=np.array([True, False]))
    assert batch.terms["completion"][0] == pytest.approx(best_rest)
    assert batch.terms["completion"][1] == 0.0
    assert "completion" not in SearchReward()(0.0, 0.0, k, success=True).terms
