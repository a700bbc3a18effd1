"""Build any task's env from its config: the one place envs are made for training, model
selection and evaluation.

Most tasks' envs are built from their config alone. The phased insertion skill
(:class:`~peg_in_hole.envs.handoff.HandoffInsertionEnv`) also needs the search policy that makes
its hand-offs; loading a model is this layer's job, not the env's, so it is built here.
"""

from __future__ import annotations

from typing import Any

from peg_in_hole.agents.policies import make_policy
from peg_in_hole.envs.handoff import HandoffInsertionEnv
from peg_in_hole.envs.registry import task, task_of


def make_env(config: Any, render_mode: str | None = None) -> Any:
    """The env of the task ``config`` belongs to (see :func:`~peg_in_hole.envs.registry.task_of`)."""
    spec = task_of(config)
    if spec.env_class is not HandoffInsertionEnv:
        return spec.env_class(config, render_mode=render_mode)
    env = HandoffInsertionEnv(config, render_mode=render_mode)
    env.driver = make_policy(task("search"), config.search_policy, env.search)
    return env


__all__ = ["make_env"]
