"""Gymnasium environments of the two assembly stages."""

from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig, InsertionTaskConfig

__all__ = ["InsertionEnv", "InsertionEnvConfig", "InsertionTaskConfig"]
