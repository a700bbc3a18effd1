"""The search-stage reward (paper §3.2.2, Eq. 4–10, Table 1, Table 2).

``r_se = w1·r¹ + w2·r² + w3·r³`` with ``r¹ = −k/k_max`` (speed), ``r²`` the fuzzy quality of
the lateral offset (|d_x|, |d_y|), and ``r³`` the sparse outcome (−2 failure, 1 success, 0 else).

Orientation (shared/DESIGN.md): the quality rises as the peg nears the hole, 0.9 at
d_x = d_y = 0 and 0.1 at the far corner (20 mm, 5 mm). Table 2 is kept verbatim; its first label
(VG, value 0.1) sits at the far edge of each domain, its last (VB, value 0.9) at zero offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from peg_in_hole.rewards.fuzzy import FuzzyInputConfig, FuzzySystem, FuzzySystemConfig
from peg_in_hole.rewards.terms import (
    FloatOrArray,
    RewardTerms,
    as_inputs,
    check_finite,
    check_positive,
    clip01,
    completion,
    weighted_total,
)

PAPER_TABLE_2: tuple[tuple[float, ...], ...] = (
    (0.1, 0.2, 0.3, 0.4, 0.5),
    (0.2, 0.3, 0.4, 0.5, 0.6),
    (0.3, 0.4, 0.5, 0.6, 0.7),
    (0.4, 0.5, 0.6, 0.7, 0.8),
    (0.5, 0.6, 0.7, 0.8, 0.9),
)
"""Table 2 as printed: rows d_y, columns d_x, labels VG, G, M, B, VB."""

TABLE_1_DY_WIDTH_MM = 1.25
"""Table 1's literal c − a for d_y; it leaves no set firing at 0.625 + k·1.25 mm."""

SEARCH_QUALITIES = ("fuzzy", "traditional")
"""Valid values of :attr:`SearchRewardConfig.quality`."""


def _search_fuzzy_default() -> FuzzySystemConfig:
    return FuzzySystemConfig(
        rows=FuzzyInputConfig(domain=(0.0, 5.0), first_set_at="high"),
        cols=FuzzyInputConfig(domain=(0.0, 20.0), first_set_at="high"),
        table=PAPER_TABLE_2,
    )


@dataclass(frozen=True)
class TraditionalSearchConfig:
    """The deterministic alternative to r²: a weighted sum of normalized lateral closeness."""

    w_x: float = 0.5
    """Weight of the x closeness 1 − |d_x|/d_x,max (with ``w_y`` it sums to 1)."""
    w_y: float = 0.5
    """Weight of the y closeness 1 − |d_y|/d_y,max."""
    dx_max_mm: float = 20.0
    """|d_x| at which the x closeness reaches 0, mm."""
    dy_max_mm: float = 5.0
    """|d_y| at which the y closeness reaches 0, mm."""


@dataclass(frozen=True)
class SearchRewardConfig:
    """Weights and parts of the search reward; defaults are the paper's values."""

    w_time: float = 4.0
    """ω¹_se, weight of the speed term r¹ = −k/k_max (Eq. 4)."""
    w_quality: float = 12.0
    """ω²_se, weight of the quality term r² (Eq. 4)."""
    w_outcome: float = 4.0
    """ω³_se, weight of the sparse outcome term r³ (Eq. 4)."""
    max_steps: int = 30
    """k^m_se, the step limit of a search episode (Eq. 5): the env fills in its
    ``task.max_steps``, and refuses another value here (set ``task.max_steps``)."""
    failure_value: float = -2.0
    """r³ when the search fails (Eq. 10)."""
    success_value: float = 1.0
    """r³ when the search succeeds (Eq. 10)."""
    quality: str = "fuzzy"
    """Which r² to use: "fuzzy" (the paper's method) or "traditional"."""
    fuzzy: FuzzySystemConfig = field(default_factory=_search_fuzzy_default)
    """The fuzzy system of r²: rows |d_y| in mm, columns |d_x| in mm (Table 1, Table 2)."""
    traditional: TraditionalSearchConfig = field(default_factory=TraditionalSearchConfig)
    """The deterministic r² used when ``quality == "traditional"``."""
    success_completion: bool = False
    """On success, also pay the steps left as if held at the best offset (term ``completion``).

    Eq. 4 pays up to 12 per step for being near the hole, so dropping in ends the income and a
    policy learns to hover beside the mouth (the degradation of the first search runs: 72% at
    5k steps, 28–42% by 25k). With this on, the success step adds Σ_{k'=k+1}^{k_max}
    (ω²_se − ω¹_se·k'/k_max), the most any continuation could earn. Off: Eq. 4 exactly.
    """

    @classmethod
    def paper_literal(cls) -> SearchRewardConfig:
        """The configuration with Table 1's literal d_y width (1.25 mm) instead of the uniform."""
        base = cls()
        rows = replace(base.fuzzy.rows, width=TABLE_1_DY_WIDTH_MM)
        return replace(base, fuzzy=replace(base.fuzzy, rows=rows))


class SearchReward:
    """The search reward of Eq. 4 for one configuration; floats or arrays in, same out."""

    def __init__(self, config: SearchRewardConfig | None = None) -> None:
        config = SearchRewardConfig() if config is None else config
        for name in ("w_time", "w_quality", "w_outcome", "failure_value", "success_value"):
            check_finite(f"search.{name}", getattr(config, name))
        if not isinstance(config.max_steps, int) or config.max_steps < 1:
            raise ValueError(f"search.max_steps must be an integer >= 1, got {config.max_steps!r}")
        if config.quality not in SEARCH_QUALITIES:
            raise ValueError(
                f"search.quality must be one of {SEARCH_QUALITIES}, got {config.quality!r}"
            )
        trad = config.traditional
        check_positive("search.traditional.dx_max_mm", trad.dx_max_mm)
        check_positive("search.traditional.dy_max_mm", trad.dy_max_mm)
        if abs(trad.w_x + trad.w_y - 1.0) > 1e-9 or min(trad.w_x, trad.w_y) < 0:
            raise ValueError(
                f"search.traditional.w_x and w_y must be >= 0 and sum to 1, "
                f"got {trad.w_x!r} and {trad.w_y!r}"
            )
        self.config = config
        self._fuzzy = FuzzySystem(config.fuzzy, name="search.fuzzy")
        self.weights = {
            "time": config.w_time,
            "quality": config.w_quality,
            "outcome": config.w_outcome,
        }

    def quality(self, dx_mm: FloatOrArray, dy_mm: FloatOrArray) -> FloatOrArray:
        """r² in [0, 1] of the lateral offset, mm; symmetric in the sign of each offset."""
        dx, dy = as_inputs(dx_mm=dx_mm, dy_mm=dy_mm)
        return self._quality(abs(dx), abs(dy))

    def _quality(self, dx: FloatOrArray, dy: FloatOrArray) -> FloatOrArray:
        if self.config.quality == "fuzzy":
            return self._fuzzy(dy, dx)
        t = self.config.traditional
        cx = 1.0 - clip01(dx / t.dx_max_mm)
        cy = 1.0 - clip01(dy / t.dy_max_mm)
        return t.w_x * cx + t.w_y * cy

    def __call__(
        self,
        dx_mm: FloatOrArray,
        dy_mm: FloatOrArray,
        step: FloatOrArray,
        success: FloatOrArray = False,
        failure: FloatOrArray = False,
    ) -> RewardTerms:
        """Terms ``time``, ``quality``, ``outcome`` and their weighted total after ``step`` steps.

        ``success`` and ``failure`` are booleans (or boolean arrays) for the episode's outcome at
        this step; failure wins when both are set.
        """
        dx, dy, k = as_inputs(dx_mm=dx_mm, dy_mm=dy_mm, step=step)
        c = self.config
        terms = {
            "time": -k / c.max_steps,
            "quality": self._quality(abs(dx), abs(dy)),
            "outcome": _outcome(success, failure, c),
        }
        if not c.success_completion:
            return weighted_total(terms, self.weights)
        won = np.asarray(success, dtype=bool) & ~np.asarray(failure, dtype=bool)
        terms["completion"] = completion(k, won, c.max_steps, c.w_quality, c.w_time)
        return weighted_total(terms, {**self.weights, "completion": 1.0})


def _outcome(success: FloatOrArray, failure: FloatOrArray, cfg: SearchRewardConfig) -> FloatOrArray:
    if isinstance(success, bool) and isinstance(failure, bool):
        return cfg.failure_value if failure else cfg.success_value if success else 0.0
    s, f = np.asarray(success, dtype=bool), np.asarray(failure, dtype=bool)
    return np.where(f, cfg.failure_value, np.where(s, cfg.success_value, 0.0))


@lru_cache(maxsize=1)
def _default_search() -> SearchReward:
    return SearchReward()


def search_fuzzy_reward(dx_mm: FloatOrArray, dy_mm: FloatOrArray) -> FloatOrArray:
    """r² in [0, 1] of the paper's search reward at lateral offset (dx_mm, dy_mm), mm.

    Default configuration: Table 1 domains (|d_x| ≤ 20, |d_y| ≤ 5 mm, uniform partitions),
    Table 2 rules, min firing. Floats give a float; equal-shaped arrays give that shape.
    """
    return _default_search().quality(dx_mm, dy_mm)
