"""Fuzzy quality evaluation: the paper's search and insertion rewards (§3.2) and the traditional
deterministic alternative of its ablation (§5.2). Pure functions of the state; floats or arrays."""

from peg_in_hole.rewards.fuzzy import (
    SET_LABELS,
    T_NORMS,
    FuzzyInputConfig,
    FuzzySystem,
    FuzzySystemConfig,
)
from peg_in_hole.rewards.insertion import (
    PAPER_FIG4_FORCE,
    PAPER_FIG4_LAYER2,
    PAPER_FIG4_POSITION,
    SUCCESS_DEPTH_MM,
    InsertionReward,
    InsertionRewardConfig,
    TraditionalInsertionConfig,
    insertion_fuzzy_reward,
)
from peg_in_hole.rewards.search import (
    PAPER_TABLE_2,
    TABLE_1_DY_WIDTH_MM,
    SearchReward,
    SearchRewardConfig,
    TraditionalSearchConfig,
    search_fuzzy_reward,
)
from peg_in_hole.rewards.terms import RewardTerms

__all__ = [
    "PAPER_FIG4_FORCE",
    "PAPER_FIG4_LAYER2",
    "PAPER_FIG4_POSITION",
    "PAPER_TABLE_2",
    "SET_LABELS",
    "SUCCESS_DEPTH_MM",
    "TABLE_1_DY_WIDTH_MM",
    "T_NORMS",
    "FuzzyInputConfig",
    "FuzzySystem",
    "FuzzySystemConfig",
    "InsertionReward",
    "InsertionRewardConfig",
    "RewardTerms",
    "SearchReward",
    "SearchRewardConfig",
    "TraditionalInsertionConfig",
    "TraditionalSearchConfig",
    "insertion_fuzzy_reward",
    "search_fuzzy_reward",
]
