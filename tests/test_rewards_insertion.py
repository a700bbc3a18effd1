"""The insertion reward (Eq. 11–15, Fig. 4) and the traditional reward of §5.2."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from peg_in_hole.rewards import (
    PAPER_FIG4_FORCE,
    PAPER_FIG4_LAYER2,
    PAPER_FIG4_POSITION,
    FuzzySystem,
    InsertionReward,
    InsertionRewardConfig,
    TraditionalInsertionConfig,
    insertion_fuzzy_reward,
)

DEPTH = 10.0  # default success depth, mm
# Centres in label order VG, G, M, B, VB (VG is the best state of each layer-1 input).
DEPTH_CENTRES = (10.0, 7.5, 5.0, 2.5, 0.0)
DZ_CENTRES = (0.8, 0.6, 0.4, 0.2, 0.0)
FORCE_CENTRES = (0.0, 37.5, 75.0, 112.5, 150.0)
TORQUE_CENTRES = (0.0, 0.75, 1.5, 2.25, 3.0)
LEVEL_CENTRES = (0.1, 0.325, 0.55, 0.775, 1.0)  # layer 2 reads low to high
CORNERS_AND_CENTRE = [(0, 0), (0, 4), (4, 0), (4, 4), (2, 2)]


@pytest.mark.parametrize(("r", "c"), CORNERS_AND_CENTRE)
@pytest.mark.parametrize("t_norm", ["min", "product"])
def test_position_system_at_set_centres(r: int, c: int, t_norm: str) -> None:
    reward = InsertionReward(InsertionRewardConfig().with_t_norm(t_norm))
    out = reward.layers(DEPTH_CENTRES[c], DZ_CENTRES[r], 0.0, 0.0)
    assert out["position"] == PAPER_FIG4_POSITION[r][c]


@pytest.mark.parametrize(("r", "c"), CORNERS_AND_CENTRE)
@pytest.mark.parametrize("t_norm", ["min", "product"])
def test_force_system_at_set_centres(r: int, c: int, t_norm: str) -> None:
    reward = InsertionReward(InsertionRewardConfig().with_t_norm(t_norm))
    out = reward.layers(DEPTH, 0.8, FORCE_CENTRES[r], TORQUE_CENTRES[c])
    assert out["force"] == PAPER_FIG4_FORCE[r][c]


@pytest.mark.parametrize(("r", "c"), CORNERS_AND_CENTRE)
def test_layer2_at_set_centres(r: int, c: int) -> None:
    layer2 = FuzzySystem(InsertionRewardConfig().layer2)
    assert layer2(LEVEL_CENTRES[r], LEVEL_CENTRES[c]) == PAPER_FIG4_LAYER2[r][c]


def test_orientation_best_and_worst() -> None:
    assert insertion_fuzzy_reward(DEPTH, 0.8, 0.0, 0.0) == 1.0
    assert insertion_fuzzy_reward(0.0, 0.0, 150.0, 3.0) == 0.11
    # Beyond the domains clamps: deeper, faster, more force, a step backwards.
    assert insertion_fuzzy_reward(25.0, 3.0, 0.0, 0.0) == 1.0
    assert insertion_fuzzy_reward(0.0, -0.5, 900.0, 7.0) == 0.11


@pytest.mark.parametrize(
    ("depth", "dz", "force", "torque", "layer", "expected"),
    [
        (8.75, 0.8, 0.0, 0.0, "position", (1.0 + 0.9) / 2),
        (10.0, 0.7, 0.0, 0.0, "position", 1.0),
        (6.25, 0.5, 0.0, 0.0, "position", (0.9 + 0.7 + 0.8 + 0.7) / 4),
        (10.0, 0.8, 37.5, 0.375, "force", (1.0 + 0.9) / 2),
        (10.0, 0.8, 93.75, 0.0, "force", (0.8 + 0.6) / 2),
    ],
)
def test_layer1_between_centres_hand_computed(
    depth: float, dz: float, force: float, torque: float, layer: str, expected: float
) -> None:
    out = InsertionReward().layers(depth, dz, force, torque)
    assert out[layer] == pytest.approx(expected, abs=1e-12)


def test_two_layers_hand_computed() -> None:
    # Position 1.0 (VB level of layer 2); force system at |F| = 75 N (M), |M| = 0 gives 0.8.
    # Layer 2 at force level 0.8: 1/9 of the way from B (0.775) to VB (1.0), so memberships
    # 8/9 and 1/9 on row VB: 0.69 * 8/9 + 1.00 * 1/9.
    assert insertion_fuzzy_reward(DEPTH, 0.8, 75.0, 0.0) == pytest.approx((0.69 * 8 + 1.0) / 9)


inputs = st.tuples(
    st.floats(-2.0, 12.0), st.floats(-0.5, 1.0), st.floats(-200.0, 200.0), st.floats(-4.0, 4.0)
)


@given(inputs, st.sampled_from(["min", "product"]))
def test_output_in_range(x: tuple[float, float, float, float], t_norm: str) -> None:
    r = InsertionReward(InsertionRewardConfig().with_t_norm(t_norm))
    assert 0.11 - 1e-12 <= r.quality(*x) <= 1.0 + 1e-12


@given(inputs)
def test_symmetric_in_the_sign_of_force_and_torque(x: tuple[float, float, float, float]) -> None:
    d, dz, f, m = x
    assert insertion_fuzzy_reward(d, dz, f, m) == insertion_fuzzy_reward(d, dz, -f, -m)


# Product firing makes every layer a bilinear interpolation of its table, monotone wherever the
# table is. Min firing is not exactly monotone between set centres: through two layers a dense
# scan (4,000 random lines of 401 points per input) found dips of up to 0.027 in depth and in
# progress and 0.013 in torque, none in force.
TOLERANCE = {"product": 1e-12, "min": 0.03}


def _monotone(
    t_norm: str, base: tuple[float, float, float, float], axis: int, a: float, b: float, sign: int
) -> None:
    r = InsertionReward(InsertionRewardConfig().with_t_norm(t_norm))
    lo, hi = list(base), list(base)
    lo[axis], hi[axis] = sorted((a, b))
    assert sign * (r.quality(*hi) - r.quality(*lo)) >= -TOLERANCE[t_norm]


@given(inputs, st.floats(-1.0, 12.0), st.floats(-1.0, 12.0), st.sampled_from(["min", "product"]))
def test_monotone_rising_in_depth(
    x: tuple[float, float, float, float], a: float, b: float, t_norm: str
) -> None:
    _monotone(t_norm, x, 0, a, b, +1)


@given(inputs, st.floats(5.0, 12.0), st.floats(-0.5, 1.0), st.floats(-0.5, 1.0))
def test_monotone_rising_in_progress_where_the_table_is(
    x: tuple[float, float, float, float], depth: float, a: float, b: float
) -> None:
    # Fig. 4's B column (d_z = 2.5 mm) falls then rises down Δz; from d_z = 5 mm on it is monotone.
    for t_norm in ("min", "product"):
        _monotone(t_norm, (depth, x[1], x[2], x[3]), 1, a, b, +1)


@given(inputs, st.floats(0.0, 200.0), st.floats(0.0, 200.0), st.sampled_from(["min", "product"]))
def test_monotone_falling_in_force(
    x: tuple[float, float, float, float], a: float, b: float, t_norm: str
) -> None:
    _monotone(t_norm, x, 2, a, b, -1)


@given(inputs, st.floats(0.0, 4.0), st.floats(0.0, 4.0), st.sampled_from(["min", "product"]))
def test_monotone_falling_in_torque(
    x: tuple[float, float, float, float], a: float, b: float, t_norm: str
) -> None:
    _monotone(t_norm, x, 3, a, b, -1)


@given(st.lists(inputs, min_size=1, max_size=30), st.sampled_from(["fuzzy", "traditional"]))
def test_batch_equals_scalar_element_by_element(
    points: list[tuple[float, float, float, float]], quality: str
) -> None:
    r = InsertionReward(replace(InsertionRewardConfig(), quality=quality))
    cols = [np.array(c) for c in zip(*points, strict=True)]
    batch = r.quality(*cols)
    assert batch.shape == (len(points),)
    assert [float(v) for v in batch] == [r.quality(*p) for p in points]


@pytest.mark.parametrize("quality", ["fuzzy", "traditional"])
def test_total_is_the_weighted_sum_of_terms(quality: str) -> None:
    rng = np.random.default_rng(2)
    reward = InsertionReward(replace(InsertionRewardConfig(), quality=quality))
    for _ in range(200):
        x = (rng.uniform(0, 10), rng.uniform(-0.2, 0.8), rng.uniform(0, 150), rng.uniform(0, 3))
        k = int(rng.integers(0, 31))
        out = reward(*x, step=k)
        assert out.weights == {"quality": 14.0, "time": 8.0}
        assert out.total == pytest.approx(sum(out.weights[n] * v for n, v in out.terms.items()))
        assert out.terms["time"] == -k / 30
        assert out.as_info()["reward_total"] == out.total


def test_traditional_quality_is_the_paper_weighted_sum() -> None:
    r = InsertionReward(replace(InsertionRewardConfig(), quality="traditional"))
    assert r.quality(DEPTH, 0.8, 0.0, 0.0) == pytest.approx(1.0)
    assert r.quality(0.0, 0.0, 150.0, 0.0) == pytest.approx(0.0)
    # depth 5/10, progress 0.2/0.8, force 30/150 = 0.2 vs torque 1.5/3 = 0.5: the torque governs.
    expected = 0.3 * (0.5 * 0.5 + 0.5 * 0.25) + 0.7 * (1.0 - 0.5)
    assert r.quality(5.0, 0.2, 30.0, 1.5) == pytest.approx(expected)


def test_success_depth_moves_the_depth_domain() -> None:
    r = InsertionReward(InsertionRewardConfig().with_success_depth(20.0))
    assert r.layers(20.0, 0.8, 0.0, 0.0)["position"] == 1.0
    assert r.layers(10.0, 0.8, 0.0, 0.0)["position"] == PAPER_FIG4_POSITION[0][2]


@pytest.mark.parametrize(
    ("config", "message"),
    [
        (replace(InsertionRewardConfig(), quality="learned"), "insertion.quality must be one of"),
        (replace(InsertionRewardConfig(), max_steps=-3), "insertion.max_steps"),
        (
            replace(InsertionRewardConfig(), traditional=TraditionalInsertionConfig(w1=0.5)),
            r"w1 \+ w2 must equal 1",
        ),
        (
            replace(
                InsertionRewardConfig(), traditional=TraditionalInsertionConfig(w3=-0.5, w4=1.5)
            ),
            "w3 must be >= 0",
        ),
        (InsertionRewardConfig().with_t_norm("max"), "insertion.position.t_norm must be one of"),
        (InsertionRewardConfig().with_success_depth(-1.0), "insertion.position.cols.domain"),
        (
            replace(
                InsertionRewardConfig(),
                layer2=replace(InsertionRewardConfig().layer2, table=PAPER_FIG4_LAYER2[:3]),
            ),
            "insertion.layer2.table must have 5 rows of 5",
        ),
    ],
)
def test_bad_configuration_is_refused(config: InsertionRewardConfig, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        InsertionReward(config)


@pytest.mark.parametrize("field", ["depth_mm", "dz_mm", "max_force_n", "max_torque_nm"])
def test_bad_input_names_the_field(field: str) -> None:
    args = {"depth_mm": 1.0, "dz_mm": 0.1, "max_force_n": 5.0, "max_torque_nm": 0.1}
    args[field] = float("nan")
    with pytest.raises(ValueError, match=f"{field} must be a finite number"):
        insertion_fuzzy_reward(**args)


def test_success_completion_pays_the_best_continuation() -> None:
    cfg = replace(InsertionRewardConfig(), success_completion=True)
    r = InsertionReward(cfg)
    k = 10
    done = r(DEPTH, 0.8, 0.0, 0.0, k, success=True)
    best_rest = sum(14.0 - 8.0 * j / 30 for j in range(k + 1, 31))
    assert done.terms["completion"] == pytest.approx(best_rest)
    assert done.total == pytest.approx(14.0 - 8.0 * k / 30 + best_rest)
    # Succeeding now is worth at least as much as any continuation of quality <= 1.
    assert done.total >= sum(14.0 - 8.0 * j / 30 for j in range(k, 31)) - 1e-9
    assert r(DEPTH, 0.8, 0.0, 0.0, k, success=False).terms["completion"] == 0.0
    batch = r(
        np.full(3, DEPTH),
        np.full(3, 0.8),
        np.zeros(3),
        np.zeros(3),
        np.array([5, 10, 30]),
        success=np.array([True, False, True]),
    )
    assert batch.terms["completion"][1] == 0.0 and batch.terms["completion"][2] == 0.0
    assert "completion" not in InsertionReward()(DEPTH, 0.8, 0.0, 0.0, k, success=True).terms
