"""Eq. 25's feature map: one map for the env and the deployed decision process."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.envs.features import FeatureMap
from peg_in_hole.envs.insertion import InsertionTaskConfig
from peg_in_hole.envs.search_config import SearchTaskConfig


def test_eq25_maps_the_bounds_to_minus_one_and_one_and_clips_past_them() -> None:
    fmap = InsertionTaskConfig().feature_map()
    assert np.array_equal(fmap(fmap.low), -np.ones(12, np.float32))
    assert np.array_equal(fmap(fmap.high), np.ones(12, np.float32))
    assert np.array_equal(fmap(fmap.high + 1e3), np.ones(12, np.float32))
    assert np.array_equal(fmap(np.full(12, np.nan)), np.zeros(12, np.float32))
    middle = fmap.inverse(np.zeros(12))
    assert np.allclose(middle, (fmap.low + fmap.high) / 2)


def test_the_plain_python_path_gives_the_numpy_path_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    for fmap in (
        InsertionTaskConfig().feature_map(),
        SearchTaskConfig().feature_map(),
        SearchTaskConfig(observation="force").feature_map(),
    ):
        for _ in range(500):
            raw = fmap.inverse(rng.uniform(-1.3, 1.3, 12)) + rng.normal(0, 1e-9, 12)
            fast = np.array(fmap.values(raw.tolist()), np.float32)
            assert np.array_equal(fast, fmap(raw))


def test_a_map_travels_as_json_and_refuses_bad_bounds() -> None:
    fmap = SearchTaskConfig(observation="position").feature_map()
    back = FeatureMap.from_dict(fmap.to_dict())
    assert back.to_dict() == fmap.to_dict() and back.select == (0, 6)
    with pytest.raises(ValueError, match="12 lower and 12 higher bounds"):
        FeatureMap([0.0] * 12, [0.0] * 12)
    with pytest.raises(ValueError, match="select must be"):
        FeatureMap([0.0] * 12, [1.0] * 12, (6, 13))
