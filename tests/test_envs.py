"""Invariants of every registered environment (Gymnasium's and dm_control's env tests).

Each search observation mode is a case of its own: the ablations train on them. The whole
assembly is one more (its phased insertion skill's env, which needs a search policy, is checked
in tests/test_assembly.py).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import peg_in_hole
from peg_in_hole.envs import InsertionEnv
from peg_in_hole.envs.search import OBS_MODES

CASES = (
    [("PegInHole-Insertion-v0", {})]
    + [("PegInHole-Search-v0", {"task.observation": mode}) for mode in OBS_MODES]
    + [("PegInHole-Assembly-v0", {})]
)
NAMES = ["insertion"] + [f"search-{mode}" for mode in OBS_MODES] + ["assembly"]


def make(case: tuple[str, dict[str, Any]]) -> gym.Env:
    env_id, kwargs = case
    return gym.make(env_id, **kwargs)


def arrays(obs: Any) -> list[np.ndarray]:
    return [obs[k] for k in sorted(obs)] if isinstance(obs, dict) else [obs]


def as_bytes(obs: Any) -> bytes:
    return b"".join(a.tobytes() for a in arrays(obs))


def rollout(env: gym.Env, seed: int, steps: int) -> list[tuple[Any, float, bool, bool]]:
    rng = np.random.default_rng(seed)
    shape = env.action_space.shape
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, False, False)]
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(
            rng.uniform(-1, 1, shape).astype(np.float32)
        )
        out.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            obs, _ = env.reset()
    return out


def test_every_registered_id_is_covered() -> None:
    assert {c[0] for c in CASES} == set(peg_in_hole.ENV_IDS)


@pytest.mark.parametrize("case", CASES, ids=NAMES)
def test_gymnasium_check_env(case: tuple[str, dict[str, Any]]) -> None:
    check_env(make(case).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("case", CASES, ids=NAMES)
def test_sb3_check_env(case: tuple[str, dict[str, Any]]) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(make(case).unwrapped, warn=True)


@pytest.mark.parametrize("case", CASES, ids=NAMES)
def test_same_seed_rollouts_are_bit_identical(case: tuple[str, dict[str, Any]]) -> None:
    steps = 40 if case[0].endswith("Insertion-v0") else 12
    a = rollout(make(case), seed=7, steps=steps)
    b = rollout(make(case), seed=7, steps=steps)
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(a, b, strict=True):
        assert as_bytes(oa) == as_bytes(ob)
        assert (ra, ta, ua) == (rb, tb, ub)


@pytest.mark.parametrize("case", CASES, ids=NAMES)
def test_reset_state_equal_across_same_seed_resets(case: tuple[str, dict[str, Any]]) -> None:
    env = make(case)
    first, _ = env.reset(seed=3)
    qpos = env.unwrapped.data.qpos.copy()
    env.step(env.action_space.sample())
    second, _ = env.reset(seed=3)
    assert as_bytes(first) == as_bytes(second)
    assert np.array_equal(qpos, env.unwrapped.data.qpos)
    third, _ = env.reset(seed=4)
    assert as_bytes(third) != as_bytes(first)


@pytest.mark.parametrize("case", CASES, ids=NAMES)
def test_observations_inside_space_and_not_shared(case: tuple[str, dict[str, Any]]) -> None:
    env = make(case)
    obs0, _ = env.reset(seed=0)
    obs1, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs0) and env.observation_space.contains(obs1)
    for a0, a1 in zip(arrays(obs0), arrays(obs1), strict=True):
        assert not np.shares_memory(a0, a1)
    kept = [a.copy() for a in arrays(obs1)]
    env.step(env.action_space.sample())
    for k, a in zip(kept, arrays(obs1), strict=True):
        assert np.array_equal(k, a)  # a later step does not write into an earlier observation


def test_registered_time_limit_truncates_not_terminates() -> None:
    env = gym.make("PegInHole-Insertion-v0")
    env.reset(seed=0)
    hold = np.array([0, 0, 1, 0, 0, 0], dtype=np.float32)  # pull back: never reaches depth
    for k in range(1, 31):
        _, _, terminated, truncated, info = env.step(hold)
        assert not terminated
        assert truncated == (k == 30)
    assert info["steps"] == 30


def test_info_carries_every_reward_term_and_the_total() -> None:
    env = gym.make("PegInHole-Insertion-v0")
    env.reset(seed=1)
    _, reward, *_, info = env.step(np.zeros(6, dtype=np.float32))
    for key in (
        "reward_quality",
        "reward_time",
        "reward_total",
        "depth_mm",
        "dz_mm",
        "max_force_n",
        "max_torque_nm",
        "sim_unstable",
        "is_success",
        "force_limit",
    ):
        assert key in info
    assert (
        reward
        == info["reward_total"]
        == pytest.approx(14 * info["reward_quality"] + 8 * info["reward_time"])
    )


def test_non_finite_state_ends_the_episode_flagged() -> None:
    env = gym.make("PegInHole-Insertion-v0")
    env.reset(seed=2)
    env.unwrapped.data.qvel[:] = np.nan
    obs, reward, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert terminated and info["sim_unstable"]
    assert np.isfinite(obs).all() and reward == 0.0
    env.reset(seed=2)  # and the env recovers
    _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert not info["sim_unstable"]


def test_traditional_reward_is_selectable_by_key() -> None:
    env = gym.make("PegInHole-Insertion-v0", **{"reward.quality": "traditional"})
    env.reset(seed=0)
    *_, info = env.step(np.zeros(6, dtype=np.float32))
    assert info["reward_total"] == pytest.approx(
        14 * info["reward_quality"] + 8 * info["reward_time"]
    )


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"scene.peg.shape": "hexagon"}, "peg.shape must be one of"),
        ({"scene.hole.clearance_mm": -1.0}, "hole.clearance_mm"),
        ({"task.offset_mm": float("nan")}, "task.offset_mm"),
        ({"scene.hole.lid": 1}, "unknown config key 'scene.hole.lid'; valid keys:"),
        ({"scene.hole.depth_mm": 5.0}, "at least task.success_depth_mm"),
    ],
)
def test_bad_configuration_names_the_field(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        InsertionEnv(**overrides)


def test_random_actions_raise_nothing_short() -> None:
    env = gym.make("PegInHole-Insertion-v0")
    out = rollout(env, seed=11, steps=600)
    assert all(np.isfinite(o).all() for o, *_ in out)


@pytest.mark.slow
def test_random_actions_raise_nothing_1e5_steps() -> None:
    env = gym.make("PegInHole-Insertion-v0")
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    unstable = 0
    for _ in range(100_000):
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        assert np.isfinite(obs).all()
        unstable += info["sim_unstable"]
        if terminated or truncated:
            env.reset()
    assert unstable == 0
