"""The task registry, the one policy interface and the one evaluation protocol, per task."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import peg_in_hole
from peg_in_hole.agents.environments import make_env
from peg_in_hole.agents.episodes import run_episode, selection_score
from peg_in_hole.agents.policies import BUILDERS, Policy, make_policy
from peg_in_hole.agents.training import TrainConfig, default_train_config
from peg_in_hole.config import override
from peg_in_hole.envs.registry import TASKS, task, task_of
from peg_in_hole.experiments.protocol import EvalConfig, evaluate

SMALL: dict[str, dict[str, Any]] = {
    "insertion": {},
    "search": {"task.observation": "force-position"},
    "assembly": {},
    "assembly-insertion": {},
}
"""Per task, env keys that keep a test cheap (no rendering where the task allows)."""
SINGLE = ("insertion", "search")
"""The one-stage tasks (their config has a ``task`` section)."""
ZERO = {"assembly": "spiral+zero", "assembly-insertion": "zero"}
"""A policy of each task that needs no file."""


def _env(name: str) -> Any:
    return make_env(override(task(name).config_class(), SMALL[name]))


@pytest.mark.parametrize("name", sorted(TASKS))
def test_every_task_is_found_by_name_by_config_and_by_gym_id(name: str) -> None:
    spec = task(name)
    assert spec.name == name
    assert task_of(spec.config_class()) is spec
    if spec.registered:
        assert spec.env_id in gym.registry and spec.env_id in peg_in_hole.ENV_IDS
        env = gym.make(spec.env_id, **SMALL[name])
        assert isinstance(env.unwrapped, spec.env_class)
        env.close()
    else:  # it needs its search policy: built by make_env, not by gym.make
        assert spec.env_id not in gym.registry and spec.env_id not in peg_in_hole.ENV_IDS
    assert spec.policies[0] == "bundled"
    if spec.stages:  # A+B: one built-in or shipped policy per stage
        for combo in spec.policies[1:]:
            for part, stage in zip(combo.split("+"), spec.stages, strict=True):
                assert part in task(stage).policies
    else:
        assert set(spec.policies[1:]) <= set(BUILDERS) | set(spec.aliases) | set(spec.shipped)
    assert task_of(default_train_config(name).env) is spec


def test_unknown_tasks_and_configs_are_refused_with_the_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"task must be one of \('insertion', 'search', 'assem"):
        task("welding")
    with pytest.raises(ValueError, match="env must be one of InsertionEnvConfig, SearchEnvConfig"):
        task_of(TrainConfig())


def test_a_bare_train_config_is_the_insertion_tasks_training_default() -> None:
    assert TrainConfig() == default_train_config("insertion")
    assert TrainConfig().env.reward.success_completion


@pytest.mark.parametrize("name", SINGLE)
def test_the_time_limit_is_the_tasks_own_max_steps(name: str) -> None:
    # An action that never succeeds: pull the peg up (insertion), stand still (search).
    env = gym.make(task(name).env_id, **SMALL[name], **{"task.max_steps": 7})
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    if name == "insertion":
        action[2] = 1.0
    steps, truncated, terminated = 0, False, False
    while not (truncated or terminated):
        _, _, terminated, truncated, _ = env.step(action)
        steps += 1
    assert (steps, truncated, terminated) == (7, True, False)
    env.close()


def test_a_longer_limit_than_the_default_is_not_cut_at_the_default() -> None:
    env = gym.make("PegInHole-Insertion-v0", **{"task.max_steps": 33})
    env.reset(seed=0)
    up = np.array([0, 0, 1, 0, 0, 0], dtype=np.float32)
    for _ in range(32):
        assert env.step(up)[3] is False
    assert env.step(up)[3] is True
    env.close()


@pytest.mark.parametrize(
    ("name", "policy"),
    # the model files (bundled, the named shipped ones) are the tasks' own tests' business
    [
        (n, p)
        for n in sorted(TASKS)
        for p in task(n).policies
        if p != "bundled" and p not in task(n).shipped
    ],
)
def test_every_built_in_policy_has_the_one_interface(name: str, policy: str) -> None:
    spec = task(name)
    env = _env(name)
    built = make_policy(spec, policy, env)
    assert isinstance(built, Policy)
    obs, _ = env.reset(seed=3)
    built.reset()
    action = built.act(obs)
    assert action.dtype == np.float32 and env.action_space.contains(action)
    env.close()


def test_a_policy_the_task_does_not_offer_is_refused_with_its_valid_ones() -> None:
    spec = task("search")
    env = spec.env_class(**SMALL["search"])
    with pytest.raises(
        ValueError,
        match=r"policy must be one of \('bundled', 'small', 'conditions', 'spiral', 'zero'\)",
    ):
        make_policy(spec, "impedance", env)
    env.close()


@pytest.mark.parametrize("name", sorted(TASKS))
def test_one_protocol_evaluates_every_task(name: str) -> None:
    env = task(name).config_class()
    policy = ZERO.get(name, "zero")
    cfg = EvalConfig(
        task=name, policy=policy, groups=2, trials=2, seed=11, env=override(env, SMALL[name])
    )
    summary = evaluate(cfg, progress=False)
    assert summary["task"] == name and summary["n_trials"] == 4 and len(summary["groups"]) == 2
    for key in ("success_rate", "steps", "time_s", "max_force_n", "max_torque_nm", "git"):
        assert key in summary
    # The task adds its own fields, nothing else does.
    assert ("detector" in summary) == (name == "search")
    assert ("handoff" in summary) == (name == "assembly")
    if name == "search":
        assert summary["detector"]["episodes"] == 4 and "range_violations" in summary


def test_model_selection_runs_the_evaluation_loop_without_tick_records() -> None:
    spec = task("insertion")
    env = spec.env_class()
    policy = make_policy(spec, "scripted", env)
    full = [run_episode(env, policy, seed) for seed in (1, 2)]
    light = [run_episode(env, policy, seed, record_ticks=False) for seed in (1, 2)]
    for a, b in zip(full, light, strict=True):
        assert (a.success, a.steps, a.episode_return) == (b.success, b.steps, b.episode_return)
        assert b.wrench.shape == (0, 6) and a.wrench.shape[0] > 0
    score = selection_score(light)
    keys = {"success_rate", "mean_steps", "p95_peak_force_n", "mean_return", "sim_unstable"}
    assert set(score) == keys and score["sim_unstable"] == 0
    env.close()


def test_an_env_config_of_another_task_is_refused() -> None:
    with pytest.raises(ValueError, match="not a search config"):
        EvalConfig(task="search", env=task("insertion").config_class())
