"""The interval estimates (rliable) against values computed by hand on small tables."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from peg_in_hole.experiments import statistics as st


def test_the_iqm_is_the_mean_of_the_middle_half() -> None:
    # five seeds: one cut from each end (25% of 5, in whole scores)
    assert st.iqm([0.9, 0.0, 0.536, 0.2, 0.7]) == pytest.approx((0.2 + 0.536 + 0.7) / 3)
    # eight: two from each end
    eight = [0.1, 0.9, 0.3, 0.5, 0.2, 1.0, 0.0, 0.6]
    assert st.iqm(eight) == pytest.approx((0.2 + 0.3 + 0.5 + 0.6) / 4)
    # a (seeds, tasks) table: the middle half of all its scores
    assert st.iqm(np.array([[0.0, 1.0], [0.5, 0.5]])) == pytest.approx(0.5)


def _exact_bootstrap_percentiles(scores: list[float], q: tuple[float, float]) -> np.ndarray:
    """The percentile interval of the IQM over every one of the n^n equally likely resamples
    (the distribution the Monte Carlo bootstrap samples)."""
    n = len(scores)
    picks = np.sort(np.array(scores)[np.array(list(itertools.product(range(n), repeat=n)))])
    cut = n // 4  # the IQM's trim, in whole scores (checked against st.iqm above)
    return np.percentile(picks[:, cut : n - cut].mean(axis=1), q)


def test_the_iqm_interval_is_the_bootstrap_distributions_percentiles() -> None:
    scores = [0.42, 0.6, 0.74, 0.9, 0.98]
    exact = _exact_bootstrap_percentiles(scores, (2.5, 97.5))
    got = st.iqm_intervals({"row": scores}, reps=10_000, seed=3)["row"]
    assert got.point == pytest.approx(st.iqm(scores))
    # 3,125 resamples, 10,000 draws: the Monte Carlo percentiles land within 0.02 of the exact
    assert got.low == pytest.approx(exact[0], abs=0.02)
    assert got.high == pytest.approx(exact[1], abs=0.02)
    assert got.low < got.point < got.high


def test_a_fixed_seed_gives_the_same_interval_to_the_digit() -> None:
    scores = {"a": [0.5, 0.7, 0.8, 0.95], "b": [0.1, 0.3, 0.45, 0.5, 0.6, 0.64, 0.8, 0.9]}
    first = st.iqm_intervals(scores, reps=500, seed=7)
    assert st.iqm_intervals(scores, reps=500, seed=7) == first
    assert st.iqm_intervals(scores, reps=500, seed=8)["b"] != first["b"]


def test_the_bootstrap_leaves_numpys_global_generator_as_it_was() -> None:
    np.random.seed(123)
    expected = np.random.random()
    np.random.seed(123)
    st.iqm_intervals({"a": [0.1, 0.5, 0.9]}, reps=100, seed=0)
    assert np.random.random() == expected


def test_the_probability_of_improvement_counts_ties_a_half() -> None:
    # pairs (x > y): 1 > 0.5, 1 > 0, 0.5 = 0.5 (a half), 0.5 > 0: 3.5 of 4
    got = st.improvement_probabilities({"x": [1.0, 0.5], "y": [0.5, 0.0]}, "x", reps=500)
    assert got["y"].point == pytest.approx(0.875)
    assert 0.0 <= got["y"].low <= got["y"].point <= got["y"].high <= 1.0
    # every seed above every seed: 1 in every resample
    sure = st.improvement_probabilities({"x": [1.0, 0.99], "y": [0.2, 0.0]}, "x", reps=500)
    assert sure["y"] == st.Interval(1.0, 1.0, 1.0)


def test_the_performance_profile_is_the_fraction_of_seeds_above_each_level() -> None:
    profiles = st.performance_profiles({"r": [0.2, 0.6, 0.9, 1.0]}, [0.0, 0.5, 0.95], reps=500)
    fraction, band = profiles["r"]
    assert fraction.tolist() == pytest.approx([1.0, 0.75, 0.25])
    assert band.shape == (2, 3)
    assert (band[0] <= fraction + 1e-12).all() and (fraction <= band[1] + 1e-12).all()


def test_the_profile_figure_is_written(tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = st.plot_performance_profiles(
        {"PPO": [1.0, 0.996, 1.0], "SAC": [0.5, 0.0, 0.7]}, tmp_path / "profile.png", "test"
    )
    assert path.is_file() and path.stat().st_size > 1_000


@pytest.mark.parametrize(
    ("scores", "match"),
    [({}, "at least one row"), ({"a": []}, "one score per seed"), ({"a": [0.5, np.nan]}, "finite")],
)
def test_bad_scores_get_one_clear_line(scores: dict[str, list[float]], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        st.iqm_intervals(scores, reps=10)


def test_an_unknown_reference_row_is_named() -> None:
    with pytest.raises(ValueError, match="reference must be one of the rows"):
        st.improvement_probabilities({"a": [0.5]}, "PPO", reps=10)


def test_the_tables_interval_section_compares_rows_of_the_reference_task() -> None:
    from peg_in_hole.experiments.cells import Spec
    from peg_in_hole.experiments.runner import format_intervals, interval_rows

    spec = Spec("t", "a table", (), reference="PPO")
    rows = [
        {"label": "PPO", "task": "insertion", "seeds": 2, "success_per_seed": [1.0, 1.0]},
        {"label": "SAC", "task": "insertion", "seeds": 2, "success_per_seed": [0.5, 0.0]},
        {"label": "skill", "task": "search", "seeds": 2, "success_per_seed": [1.0, 1.0]},
        {"label": "impedance", "task": "insertion", "seeds": 1, "success_per_seed": [0.9]},
    ]
    out = {r["label"]: r for r in interval_rows(spec, rows, reps=500)}
    assert set(out) == {"PPO", "SAC", "skill"}  # one seed gives no interval
    assert out["SAC"]["iqm"] == {"point": 0.25, "low": 0.0, "high": 0.5}
    assert out["SAC"]["p_PPO_better"] == {"point": 1.0, "low": 1.0, "high": 1.0}
    assert out["skill"]["p_PPO_better"] is None  # another task: not compared
    assert out["PPO"]["p_PPO_better"] is None
    text = format_intervals(spec, list(out.values()), reps=500)
    assert "| SAC | 2 | 25.0% [0.0, 50.0] | 1.00 [1.00, 1.00] |" in text
    assert format_intervals(spec, []) == ""
