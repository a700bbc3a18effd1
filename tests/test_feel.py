"""The search by feel for a hole that is not where the robot believes it (control/feel.py)."""

from __future__ import annotations

import numpy as np
import pytest

from peg_in_hole.agents.episodes import trial_seeds
from peg_in_hole.control.feel import FeelConfig, centre_of_pressure
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.sim.randomize import randomize_keys

TRIANGLE_IN_NYLON = {
    **randomize_keys(),
    "scene.hole.clearance_mm": 0.3,
    "scene.peg.shape": "triangle",
    "scene.contact.material": "nylon",
    "task.feel_after": 0,
}
"""Table 8's triangle in nylon at 0.3 mm, randomized, felt for first."""


def test_the_centre_of_pressure_comes_back_from_the_wrench_about_the_sensor() -> None:
    lever = 0.05
    for point, force in (
        ((3e-3, -2e-3), (1.0, -0.5, 10.0)),
        ((-8e-3, 0.0), (-3.2, 0.1, 8.0)),
        ((0.0, 9.5e-3), (0.0, 0.0, 5.0)),
    ):
        r = np.array([point[0], point[1], -lever])  # from the sensor to the contact
        f = np.array(force)
        wrench = np.concatenate([f, np.cross(r, f)])
        assert np.allclose(centre_of_pressure(wrench, lever), point, atol=1e-12)
    assert np.array_equal(centre_of_pressure(np.zeros(6), lever), np.zeros(2))


@pytest.mark.parametrize(
    ("field", "value"),
    [("press_n", 0.0), ("step_mm", float("nan")), ("unload", 1.0), ("max_steps", 0)],
)
def test_a_bad_setting_names_its_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"feel.{field}"):
        FeelConfig(**{field: value}).validate()
    with pytest.raises(ValueError, match=f"feel.{field}"):
        InsertionEnv(**{"task.feel_after": 0, f"task.feel.{field}": value})


def test_off_by_default_the_episode_starts_as_before() -> None:
    plain = InsertionEnv(paper_config("insertion"))
    explicit = InsertionEnv(paper_config("insertion", **{"task.feel_after": None}))
    a, info_a = plain.reset(seed=5)
    b, info_b = explicit.reset(seed=5)
    assert np.array_equal(a, b)
    assert "feel_search" not in info_a and "feel_search" not in info_b
    assert plain.setup_s == 0.0


@pytest.mark.parametrize("shift", [(0.25, 0.25), (-0.3, -0.2)])
def test_a_peg_on_the_rim_is_felt_into_the_mouth(shift: tuple[float, float]) -> None:
    # 0.3 mm of diametral clearance: 0.15 mm of radial play against 0.28-0.35 mm of error
    env = InsertionEnv(
        paper_config(
            "insertion",
            **{
                "scene.hole.clearance_mm": 0.3,
                "task.feel_after": 0,
                "randomize.hole_shift_mm": shift,  # x and y each drawn in this range
            },
        )
    )
    _, info = env.reset(seed=1)
    error = (env.true_mouth - env.mouth) @ env.hole_rot * 1e3
    assert np.hypot(error[0], error[1]) > 0.2  # the believed axis lands the peg on the rim
    feel = info["feel_search"]
    assert feel["found"] and feel["readings"] >= 1 and not feel["tripped"]
    tip = env.to_true_hole(env.controller.tcp_pose()[0]) * 1e3
    assert tip[2] < -0.1  # below the real mouth: in the hole
    assert np.hypot(tip[0], tip[1]) < 0.15 + 0.05  # within the radial play (and the tilt)
    assert info["depth_mm"] == pytest.approx(-tip[2])
    # the observation counts the lateral position from where the peg entered
    assert np.allclose(env.last_raw[:2], 0.0, atol=1e-6)
    assert env.setup_s == pytest.approx(feel["time_s"]) and feel["time_s"] > 0
    assert info["setup_peak"][0] == feel["max_force_n"]
    _, _, _, _, step = env.step(np.zeros(6))
    assert step["time_s"] == pytest.approx(feel["time_s"] + 0.125)


def test_with_no_error_the_peg_drops_in_without_reading() -> None:
    env = InsertionEnv(**{"scene.hole.clearance_mm": 0.3, "task.feel_after": 0})
    _, info = env.reset(seed=3)
    assert info["feel_search"]["found"] and info["feel_search"]["readings"] == 0
    assert info["feel_search"]["max_force_n"] < 1.0  # it never touched the face


@pytest.mark.parametrize("tare", [False, True])
def test_the_tare_reads_the_sensors_offset_in_free_air(tare: bool) -> None:
    env = InsertionEnv(
        paper_config(
            "insertion",
            **{
                "scene.hole.clearance_mm": 0.3,
                "task.feel_after": 0,
                "task.feel.tare": tare,
                "randomize.hole_shift_mm": (0.25, 0.25),
                "randomize.ft_force_bias_n": (0.4, 0.4),  # the same 0.4 N on each sensor axis
            },
        )
    )
    _, info = env.reset(seed=1)
    assert info["feel_search"]["found"]
    assert env.feeler is not None
    if not tare:
        assert env.feeler.offset is None
        return
    offset = env.feeler.offset
    assert offset is not None
    assert np.linalg.norm(offset[:3]) == pytest.approx(0.4 * np.sqrt(3), abs=0.05)
    assert np.linalg.norm(offset[3:]) < 0.005  # no torque bias drawn: the moments read zero


def test_a_triangle_on_a_vertex_is_felt_in_once_touched_off_and_tared() -> None:
    # On the paper's rigid tool (on robust's float this trial's walk finds the mouth untared).
    # Development seed 77 (Table 8's triangle in nylon at 0.3 mm, randomized). In trial 2, on a
    # face tilted by half a degree, the peg rests on one vertex, and a 0.4 N offset across the
    # axis moves the centre of pressure read by millimetres; the walk then wedges the peg
    # against a wall until the torque limit trips. Aligned on the measured face and tared, no
    # walk of the first 40 trials trips or presses 30 N, and 39 find the mouth (trial 2's
    # walk runs out of steps).
    keys = TRIANGLE_IN_NYLON
    seeds = trial_seeds(77, 40)
    _, plain = InsertionEnv(paper_config("insertion", **keys)).reset(seed=seeds[2])
    assert not plain["feel_search"]["found"] and plain["feel_search"]["tripped"]
    tared = InsertionEnv(
        paper_config("insertion", **{**keys, "task.touch_off": True, "task.feel.tare": True})
    )
    walks = [tared.reset(seed=seed)[1]["feel_search"] for seed in seeds]
    assert not any(w["tripped"] for w in walks)
    assert max(w["max_force_n"] for w in walks) < 30.0
    assert sum(w["found"] for w in walks) >= 39


def test_a_slow_touch_off_meets_the_face_gently() -> None:
    # The paper's insertion tool is rigid: at the default 0.5 mm a step the touches of aluminium
    # peak at 17-45 N; at 0.1 mm a step, started 0.5 mm above the face, below 12 N.
    keys = {
        **randomize_keys(),
        "scene.hole.clearance_mm": 0.5,
        "scene.peg.shape": "triangle",
        "scene.contact.material": "aluminium_6061",
        "task.touch_off": True,
    }
    gentle = {**keys, "task.touch.descent_mm": 0.1, "task.touch.lift_mm": 0.5}
    fast = InsertionEnv(paper_config("insertion", **keys))
    slow = InsertionEnv(paper_config("insertion", **gentle))
    peaks = []
    for seed in trial_seeds(11, 3):
        hard = fast.reset(seed=seed)[1]["touch_off"]
        soft = slow.reset(seed=seed)[1]["touch_off"]
        assert hard["max_force_n"] > 15.0 and soft["max_force_n"] < 12.0
        assert soft["axis_error_deg"] < 0.05
        peaks.append(hard["max_force_n"])
    assert max(peaks) > 40.0


@pytest.mark.parametrize(("field", "value"), [("touch.descent_mm", -0.1), ("touch.lift_mm", 0.0)])
def test_a_bad_touch_off_setting_names_its_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"task.{field}"):
        InsertionEnv(**{"task.touch_off": True, f"task.{field}": value})


def test_a_trial_felt_for_reads_the_same_after_another_trial_as_alone() -> None:
    # The walk's controller shares the arm's sensor; an episode's bias (set by the task's
    # controller) must reach its compiled loop too, not stay the first episode's.
    keys = TRIANGLE_IN_NYLON
    first, second = trial_seeds(77, 3)[2], trial_seeds(77, 3)[0]
    alone = InsertionEnv(**keys).reset(seed=second)[1]["feel_search"]
    env = InsertionEnv(**keys)
    env.reset(seed=first)
    after = env.reset(seed=second)[1]["feel_search"]
    assert after == alone
