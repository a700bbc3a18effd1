"""Gymnasium environments of the two assembly stages."""

from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig, InsertionTaskConfig
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig, SearchTaskConfig

__all__ = [
    "InsertionEnv",
    "InsertionEnvConfig",
    "InsertionTaskConfig",
    "SearchEnv",
    "SearchEnvConfig",
    "SearchTaskConfig",
]
