"""Build any task's env from its config: the one place envs are made for training, model
selection and evaluation.

Most tasks' envs are built from their config alone. The phased insertion skill
(:class:`~peg_in_hole.envs.handoff.HandoffInsertionEnv`) also needs the search policy that makes
its hand-offs; loading a model is this layer's job, not the env's, so it is built here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from peg_in_hole.agents.policies import make_policy
from peg_in_hole.envs.handoff import HandoffInsertionEnv
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.mixture import ConditionMixture, TrainingConditions
from peg_in_hole.envs.registry import task, task_of
from peg_in_hole.processes import require_main_guard


def make_env(config: Any, render_mode: str | None = None, time_feature: bool = False) -> Any:
    """The env of the task ``config`` belongs to (see :func:`~peg_in_hole.envs.registry.task_of`);
    ``time_feature``: the insertion's observation with the fraction of its step limit left
    (:class:`TimeFeature`, a learner's aid that a policy trained with it is evaluated with)."""
    spec = task_of(config)
    if time_feature and spec.env_class is not InsertionEnv:
        raise ValueError(
            f"time_feature: the {spec.name} task keeps its observation; the time feature is "
            "for the insertion task alone"
        )
    if time_feature:
        return TimeFeature(InsertionEnv(config, render_mode=render_mode), config.task.max_steps)
    if spec.env_class is not HandoffInsertionEnv:
        return spec.env_class(config, render_mode=render_mode)
    env = HandoffInsertionEnv(config, render_mode=render_mode)
    env.driver = make_policy(task("search"), config.search_policy, env.search)
    return env


def make_mixed_env(config: Any, conditions: TrainingConditions, time_feature: bool = False) -> Any:
    """The env of ``config``, or with ``conditions`` that mix parts or materials, one env per
    condition drawn at each reset (:class:`~peg_in_hole.envs.mixture.ConditionMixture`)."""
    if not conditions.mixed:
        return make_env(config, time_feature=time_feature)
    return ConditionMixture(
        conditions.configs(config), lambda c: make_env(c, time_feature=time_feature)
    )


class TimeFeature(gym.Wrapper):
    """The observation with one more entry: the fraction of the step limit left, 1 − k/k_max.

    The insertion reward pays a time term and, on success, a completion bonus, both in the step
    count k. Without k in the observation a learned value cannot tell a state early in an
    episode from the same state near its end. The RL Baselines3 Zoo adds this feature (sb3-contrib's
    TimeFeatureWrapper) for DDPG, TD3, SAC and PPO on its time-limited control tasks.
    """

    def __init__(self, env: Any, max_steps: int) -> None:
        super().__init__(env)
        self.max_steps = int(max_steps)
        self._k = 0
        low, high = env.observation_space.low, env.observation_space.high
        self.observation_space = gym.spaces.Box(
            np.append(low, 0.0).astype(np.float32), np.append(high, 1.0).astype(np.float32)
        )

    def __getattr__(self, name: str) -> Any:
        # the protocol and model selection read the task env's own state (its controller, the
        # last tick log, the hole frame) through this wrapper, as they do on the bare env
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.env, name)

    def reset(self, **kwargs: Any) -> Any:
        self._k = 0
        obs, info = self.env.reset(**kwargs)
        return self._with_time(obs), info

    def step(self, action: Any) -> Any:
        self._k += 1
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._with_time(obs), reward, terminated, truncated, info

    def _with_time(self, obs: np.ndarray) -> np.ndarray:
        left = max(0.0, 1.0 - self._k / self.max_steps)
        return np.append(obs, left).astype(np.float32)


TIME_LIMITS = ("bootstrap", "terminal")
"""How a training run's learner treats the env's step limit (``TrainConfig.time_limit``)."""


class StepLimitEnds(gym.Wrapper):
    """The env's step limit reported as the end of the task, not as a truncation.

    The insertion and search tasks fail a trial at their step limit, and their rewards depend on
    the step count (the time term, the completion bonus), which the observation does not hold.
    SB3 treats a truncation as a cut in an endless task: DDPG, SAC and TD3 keep ``done`` false
    for it in the replay buffer, and PPO adds γ·V of the last observation, so the value of a
    state near the limit leans on rewards past it. Reported as terminal, targets stop at the
    limit, as the task does (Pardo et al., "Time Limits in Reinforcement Learning", ICML 2018).
    """

    def step(self, action: Any) -> Any:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated or truncated, False, info


__all__ = ["TIME_LIMITS", "StepLimitEnds", "TimeFeature", "make_env", "worker_envs"]


def worker_envs(builders: list[Callable[[], Any]]) -> DummyVecEnv | SubprocVecEnv:
    """The envs of ``builders``: one subprocess each (the forkserver start method: each worker
    starts from a clean interpreter, not a fork of this one's threads) where there are more
    than one, else in this process. A script with no ``__main__`` guard is refused first."""
    if len(builders) == 1:
        return DummyVecEnv(builders)
    require_main_guard(f"{len(builders)} subprocess envs (n_envs > 1)")
    return SubprocVecEnv(builders, start_method="forkserver")
