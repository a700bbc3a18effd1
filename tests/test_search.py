"""The search stage: drop detection, episode ends, reward terms, the spiral baseline."""

from __future__ import annotations

import math

import numpy as np
import pytest

from peg_in_hole.config import override
from peg_in_hole.control.contact_state import ContactStateConfig, DropDetector
from peg_in_hole.control.spiral import ArchimedesSpiral, SpiralConfig
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.experiments.protocol import EvalConfig, evaluate


@pytest.fixture(scope="module")
def env() -> SearchEnv:
    return SearchEnv(paper_config("search", **{"task.observation": "force-position"}))


def test_detector_needs_both_the_force_collapse_and_the_fall() -> None:
    d = DropDetector(ContactStateConfig(drop_mm=0.4, force_fraction=0.5), desired_force_n=25.0)
    d.reset(rest_height_mm=0.0)
    assert not d.update(np.full(25, 25.0), height_mm=-0.6)  # fell, force held: no
    assert not d.update(np.full(25, 5.0), height_mm=-0.1)  # force gone, not fallen yet: no
    assert d.update(np.full(25, 20.0), height_mm=-0.5)  # the fall follows the collapse: yes
    d.reset(0.0)
    assert not d.update(np.full(25, 20.0), height_mm=-0.5)  # a new search forgets the collapse


@pytest.mark.parametrize("bad", [{"drop_mm": 0.0}, {"force_fraction": 1.5}])
def test_detector_refuses_bad_thresholds(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=r"detector\."):
        DropDetector(ContactStateConfig(**bad), 25.0)


def test_detector_fires_on_a_scripted_drop(env: SearchEnv) -> None:
    env.reset(seed=0, options={"offset_mm": (4.0, 1.0)})
    _, reward, terminated, _, info = env.step(np.array([-0.4, -0.1], dtype=np.float32))
    assert terminated and info["is_success"] and info["in_mouth"]
    assert info["reward_outcome"] == 1.0
    assert reward == pytest.approx(
        4 * info["reward_time"] + 12 * info["reward_quality"] + 4 * info["reward_outcome"]
    )
    assert np.hypot(*info["offset_mm"][:2]) < 1.0


def test_detector_does_not_fire_on_a_slide_across_the_face(env: SearchEnv) -> None:
    env.reset(seed=1, options={"offset_mm": (-18.0, -4.0)})
    for _ in range(6):  # 1.5 mm per step along +y, well away from the mouth
        _, _, terminated, _, info = env.step(np.array([0.0, 0.15], dtype=np.float32))
        assert not terminated and not info["is_success"] and not info["in_mouth"]
        assert info["max_force_n"] < 60.0  # the tool float keeps the sliding contact calm


def test_leaving_the_search_range_is_a_failure(env: SearchEnv) -> None:
    env.reset(seed=2, options={"offset_mm": (18.0, 0.0)})
    terminated = False
    for _ in range(3):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and info["out_of_range"] and not info["is_success"]
    assert info["reward_outcome"] == -2.0


def test_position_features_start_at_zero_and_follow_the_motion(env: SearchEnv) -> None:
    obs, _ = env.reset(seed=3, options={"offset_mm": (10.0, -2.0)})
    raw_start = obs[:2]
    obs, *_ = env.step(np.array([0.2, 0.0], dtype=np.float32))  # 2 mm along +x
    low, high = np.array(env.task.obs_low[:2]), np.array(env.task.obs_high[:2])
    moved = low + (obs[:2] + 1) * 0.5 * (high - low)
    assert np.allclose(low + (raw_start + 1) * 0.5 * (high - low), 0.0, atol=0.05)
    assert moved[0] == pytest.approx(2.0, abs=0.2) and abs(moved[1]) < 0.2


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"task.observation": "vision"}, "task.observation must be one of"),
        ({"task.masks": "sam"}, "task.masks must be one of"),
        ({"task.offset_x_mm": 30.0}, "inside the search range"),
        ({"scene.tool.stiffness_n_per_m": -1.0}, "scene.tool.stiffness_n_per_m must be"),
    ],
)
def test_bad_search_configuration_names_the_field(
    overrides: dict[str, object], message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        SearchEnv(**overrides)


def test_spiral_turns_are_one_pitch_apart_and_steps_one_arc_apart() -> None:
    spiral = ArchimedesSpiral(SpiralConfig(pitch_mm=2.0, step_mm=0.05, aspect=1.0))
    points = np.array([spiral.next() for _ in range(4000)])
    gaps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert gaps == pytest.approx(0.05, rel=0.02)  # chords of 0.05 mm arcs
    radius = np.linalg.norm(points, axis=1)
    angle = np.unwrap(np.arctan2(points[:, 1], points[:, 0]))
    assert np.polyfit(angle, radius, 1)[0] == pytest.approx(2.0 / (2 * math.pi), rel=1e-3)


def test_spiral_baseline_runs_the_protocol_and_scores_the_detector() -> None:
    cfg = EvalConfig(
        task="search",
        policy="spiral",
        groups=1,
        trials=2,
        seed=5,
        env=override(
            SearchEnvConfig(),
            {
                "task.observation": "force-position",
                "task.offset_x_mm": 2.0,
                "task.offset_y_mm": 1.0,
                "task.max_steps": 40,
            },
        ),
    )
    summary = evaluate(cfg, progress=False)
    assert summary["task"] == "search" and summary["n_trials"] == 2
    assert 0.0 <= summary["success_rate"] <= 1.0
    assert summary["detector"]["episodes"] == 2
    for key in (
        "groups",
        "steps",
        "time_s",
        "max_force_n",
        "max_torque_nm",
        "range_violations",
        "git",
    ):
        assert key in summary


def test_motion_stops_on_the_force_signal_and_safety_ignores_one_spike() -> None:
    env = SearchEnv(**{"task.observation": "force", "control.guard.lateral_n": 0.0})
    env.reset(seed=0)
    monitor = env.monitor
    watch = monitor.watch
    held = (0.0, 0.0, 25.0, 0.0, 0.0, 0.0)
    low = (0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    spike = (100.0, 0.0, 25.0, 0.0, 4.0, 0.0)  # one 5 ms stick-slip reading
    monitor.reset()
    assert not any(watch(w) for w in (held, low, low, held, spike, held, held))
    assert not monitor.tripped
    assert [watch(w) for w in (low, low, low)] == [False, False, True]  # the face gave way
    monitor.reset()
    assert [watch(w) for w in (held, spike, spike, spike)] == [False, False, False, True]
    assert monitor.tripped  # a sustained excess is a collision
    monitor.reset()
    assert not monitor.tripped
    env.close()


def test_straight_moves_to_the_hole_succeed_without_tripping(env: SearchEnv) -> None:
    outcomes = []
    for seed in range(6):
        _, info = env.reset(seed=100 + seed)
        offset = np.array(info["offset_mm"][:2])
        for _ in range(env.task.max_steps):
            _, _, terminated, truncated, info = env.step(np.clip(-offset / 10.0, -1, 1))
            offset = np.array(info["offset_mm"][:2])
            if terminated or truncated:
                break
        outcomes.append((info["is_success"], info["force_limit"], info["steps"]))
    assert all(ok and not trip for ok, trip, _ in outcomes), outcomes
    assert max(steps for _, _, steps in outcomes) <= 3


def test_the_guard_stops_the_motion_on_a_lateral_force_without_ending_the_episode() -> None:
    env = SearchEnv(**{"task.observation": "force"})  # guard at 30 N across the tool axis
    env.reset(seed=0)
    monitor = env.monitor
    watch = monitor.watch
    monitor.reset()
    assert not watch((20.0, 0.0, 25.0, 0.0, 0.0, 0.0))  # sliding friction and the arm's push
    assert watch((0.0, 35.0, 25.0, 0.0, 0.0, 0.0))  # the rim caught: stop moving
    assert watch((0.0, 0.0, 25.0, 0.0, 0.0, 0.0))  # and stay stopped for the rest of the step
    assert not monitor.tripped
    monitor.reset()
    assert not watch((0.0, 0.0, 25.0, 0.0, 0.0, 0.0))  # the next step moves again
    env.close()


def test_yielding_at_the_halt_moves_the_target_in_the_plane_only() -> None:
    nominal = {}
    for yielding in (False, True):
        env = SearchEnv(**{"task.observation": "force", "control.guard.yield_at_halt": yielding})
        env.reset(seed=0, options={"offset_mm": (4.0, 1.0)})
        _, _, terminated, _, info = env.step(np.array([-0.4, -0.1], dtype=np.float32))
        assert terminated and info["is_success"]
        nominal[yielding] = env.controller.nominal[:3] @ env.hole_rot  # hole frame, m
        env.close()
    shift = nominal[True] - nominal[False]
    assert shift[2] == pytest.approx(0.0, abs=1e-12)  # along the axis the force law rules
    assert 1e-6 < np.hypot(*shift[:2]) < 2e-3  # in the plane: onto the halted tip
