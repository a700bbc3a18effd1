"""The fuzzy inference engine: memberships, firing, defuzzification, validation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from peg_in_hole.rewards import FuzzyInputConfig, FuzzySystem, FuzzySystemConfig

TABLE_3X3 = ((0.0, 1.0, 2.0), (3.0, 4.0, 5.0), (6.0, 7.0, 8.0))


def system(t_norm: str = "min", width: float | None = None, first: str = "low") -> FuzzySystem:
    rows = FuzzyInputConfig(domain=(0.0, 2.0), n_sets=3, width=width, first_set_at=first)
    cols = FuzzyInputConfig(domain=(10.0, 30.0), n_sets=3)
    return FuzzySystem(FuzzySystemConfig(rows, cols, TABLE_3X3, t_norm=t_norm))


@pytest.mark.parametrize("t_norm", ["min", "product"])
@pytest.mark.parametrize(
    ("x", "y", "expected"),
    [
        (0.0, 10.0, 0.0),
        (0.0, 30.0, 2.0),
        (2.0, 10.0, 6.0),
        (1.0, 20.0, 4.0),
        (2.0, 30.0, 8.0),
        (-5.0, 0.0, 0.0),  # below the domain: clamped to the low corner
        (9.0, 99.0, 8.0),  # above the domain: clamped to the high corner
    ],
)
def test_set_centres_give_table_entries_exactly(
    t_norm: str, x: float, y: float, expected: float
) -> None:
    assert system(t_norm)(x, y) == expected


@pytest.mark.parametrize(
    ("t_norm", "x", "y", "expected"),
    [
        # Halfway on one input: the mean of two neighbours, whatever the t-norm.
        ("min", 0.5, 10.0, (0.0 + 3.0) / 2),
        ("product", 0.5, 20.0, (1.0 + 4.0) / 2),
        # x = 0.25 -> (0.75, 0.25); y = 15 -> (0.5, 0.5).
        # min: firings 0.5, 0.5, 0.25, 0.25 over rules 0, 1, 3, 4.
        ("min", 0.25, 15.0, (0.5 * 0 + 0.5 * 1 + 0.25 * 3 + 0.25 * 4) / 1.5),
        # product: firings 0.375, 0.375, 0.125, 0.125 (sum 1): bilinear interpolation.
        ("product", 0.25, 15.0, 0.375 * 0 + 0.375 * 1 + 0.125 * 3 + 0.125 * 4),
        # x = 0.8 -> (0.2, 0.8); y = 26 -> (0.4, 0.6) over columns 1, 2.
        # min: firings min(.2,.4)=.2, min(.2,.6)=.2, min(.8,.4)=.4, min(.8,.6)=.6.
        ("min", 0.8, 26.0, (0.2 * 1 + 0.2 * 2 + 0.4 * 4 + 0.6 * 5) / 1.4),
    ],
)
def test_between_centres_hand_computed(t_norm: str, x: float, y: float, expected: float) -> None:
    assert system(t_norm)(x, y) == pytest.approx(expected, abs=1e-12)


def test_first_set_at_high_reverses_the_axis() -> None:
    assert system(first="high")(0.0, 10.0) == 6.0
    assert system(first="high")(2.0, 10.0) == 0.0


def test_narrow_sets_leave_a_gap_that_falls_back_to_interpolation() -> None:
    # Width 1 on a spacing of 1 (half the uniform width): no set fires at x = 0.5.
    narrow = system(width=1.0)
    assert narrow(0.5, 10.0) == pytest.approx(1.5)  # mean of rules 0 and 3, no division by zero
    assert narrow(0.4, 10.0) == 0.0  # only set 0 fires
    assert narrow(0.6, 10.0) == 3.0  # only set 1 fires
    batch = narrow(np.array([0.4, 0.5, 0.6]), np.full(3, 10.0))
    assert np.array_equal(batch, [0.0, 1.5, 3.0])


@given(
    st.lists(st.floats(-1.0, 3.0), min_size=1, max_size=20),
    st.sampled_from(["min", "product"]),
    st.sampled_from([None, 1.0, 1.5]),
)
def test_batch_equals_scalar_bit_for_bit(xs: list[float], t_norm: str, width: float | None) -> None:
    f = system(t_norm, width)
    ys = [10.0 + 7.3 * k % 20.0 for k in range(len(xs))]
    batch = f(np.array(xs), np.array(ys))
    assert batch.shape == (len(xs),)
    assert [float(v) for v in batch] == [f(x, y) for x, y in zip(xs, ys, strict=True)]


@given(st.floats(-10.0, 10.0), st.floats(0.0, 40.0), st.sampled_from(["min", "product"]))
def test_output_stays_inside_the_table_range(x: float, y: float, t_norm: str) -> None:
    assert 0.0 <= system(t_norm)(x, y) <= 8.0


def inp(**kw: object) -> FuzzyInputConfig:
    return FuzzyInputConfig(**{"domain": (0.0, 1.0), **kw})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (FuzzySystemConfig(inp(domain=(-1.0, 1.0)), inp(), ((0.0,) * 5,) * 5), "rows.domain"),
        (FuzzySystemConfig(inp(), inp(domain=(2.0, 1.0)), ((0.0,) * 5,) * 5), "cols.domain"),
        (FuzzySystemConfig(inp(domain=(0.0, float("nan"))), inp(), ((0.0,) * 5,) * 5), "finite"),
        (FuzzySystemConfig(inp(), inp(), ((0.0,) * 5,) * 4), "5 rows of 5"),
        (FuzzySystemConfig(inp(), inp(), ((0.0,) * 4,) * 5), "5 rows of 5"),
        (FuzzySystemConfig(inp(), inp(), ((0.0,) * 5,) * 5, t_norm="max"), "'min', 'product'"),
        (FuzzySystemConfig(inp(first_set_at="left"), inp(), ((0.0,) * 5,) * 5), "'low', 'high'"),
        (FuzzySystemConfig(inp(width=0.6), inp(), ((0.0,) * 5,) * 5), "width"),
        (FuzzySystemConfig(inp(n_sets=1), inp(), ((0.0,),) * 1), "n_sets"),
        (FuzzySystemConfig(inp(), inp(), ((float("inf"),) * 5,) * 5), "finite"),
    ],
)
def test_bad_configuration_is_refused_at_construction(
    config: FuzzySystemConfig, message: str
) -> None:
    with pytest.raises(ValueError, match=message) as err:
        FuzzySystem(config, name="sys")
    assert str(err.value).startswith("sys.")
