"""The search stage's finish by feel (``task.feel_after``): the centre of pressure of the
crescent a peg rests on, read in the hole's frame, walks it into the mouth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from peg_in_hole.config import override
from peg_in_hole.control.feel import centre_of_pressure
from peg_in_hole.envs.insertion import InsertionEnv
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.experiments.protocol import EvalConfig, evaluate
from peg_in_hole.experiments.trials import load_trials

FAST = {"task.observation": "force-position"}  # no cameras: the feel needs none


def test_the_centre_of_pressure_is_read_in_the_frame_of_a_tilted_peg() -> None:
    lever = 0.05
    frame = Rotation.from_euler("xy", [9.0, -7.0], degrees=True).as_matrix()
    point = np.array([4e-3, -6e-3])
    r = frame @ np.array([point[0], point[1], -lever])  # sensor to contact, world
    f = frame @ np.array([0.8, -0.3, 20.0])  # mostly along the peg's axis
    wrench = np.concatenate([f, np.cross(r, f)])
    assert np.allclose(centre_of_pressure(wrench, lever, frame), point, atol=1e-12)
    # read in world axes the same wrench is off by about the lever times the tilt's sine
    assert np.linalg.norm(centre_of_pressure(wrench, lever) - point) > 5e-3
    level = np.concatenate([f, np.cross(r, f)])
    assert np.array_equal(
        centre_of_pressure(level, lever, np.eye(3)), centre_of_pressure(level, lever)
    )


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("task.feel_after", -1, "task.feel_after"),
        ("task.feel_after", 1.5, "task.feel_after"),
        ("task.feel_after", 0, "task.feel_after"),  # before the first step: the insertion's
        ("task.feel_after", True, "task.feel_after"),
        ("task.feel.first_step_mm", -2.0, "feel.first_step_mm"),
    ],
)
def test_a_bad_setting_names_its_field(key: str, value: float, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        SearchEnv(**{**FAST, key: value})


def test_one_trigger_walks_the_insertion_before_its_first_step() -> None:
    assert InsertionEnv(paper_config("insertion")).feeler is None
    assert InsertionEnv(paper_config("insertion", **{"task.feel_after": 0})).feeler is not None
    for value in (1, 0.0, False):
        with pytest.raises(ValueError, match=r"task\.feel_after"):
            InsertionEnv(**{"task.feel_after": value})


def test_off_by_default_the_search_runs_as_before() -> None:
    plain = SearchEnv(paper_config("search", **FAST))
    later = SearchEnv(paper_config("search", **{**FAST, "task.feel_after": 5}))
    assert plain.feeler is None
    for env in (plain, later):
        env.reset(seed=4, options={"offset_mm": (6.0, -2.0)})
    for action in ([0.3, 0.1], [-0.2, 0.2], [0.0, 0.0]):
        a = plain.step(np.array(action, np.float32))
        b = later.step(np.array(action, np.float32))
        assert np.array_equal(a[0], b[0]) and a[1] == b[1]
        assert "feel_search" not in a[4] and "feel_search" not in b[4]


def _felt(env: SearchEnv, offset: tuple[float, float]) -> dict:
    env.reset(seed=2, options={"offset_mm": offset})
    _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))  # the policy stays
    assert terminated and not truncated
    return info


def test_a_peg_millimetres_off_the_mouth_is_felt_into_it() -> None:
    env = SearchEnv(paper_config("search", **{**FAST, "task.feel_after": 1}))
    # 4.5 mm off a 1 mm clearance: 30 steps of 0.1 mm would not reach; halving 2 mm steps do
    info = _felt(env, (-3.9, 2.25))
    feel = info["feel_search"]
    assert feel["found"] and not feel["tripped"] and info["is_success"] and info["in_mouth"]
    assert feel["steps"] <= env.task.feel.max_steps
    tick = env.controller.config.ticks_per_step * env.controller.config.tick_s
    assert info["time_s"] == pytest.approx(feel["time_s"] + tick)


def test_on_a_tilted_face_the_walk_keeps_to_the_measured_frame() -> None:
    env = SearchEnv(
        **{
            **FAST,
            "task.feel_after": 1,
            "task.touch_off": True,
            "task.touch_off_from_truth": True,
            "randomize.hole_tilt_deg": [8.0, 9.0],
        }
    )
    info = _felt(env, (3.0, -2.5))
    assert info["feel_search"]["found"] and info["is_success"] and info["in_mouth"]


def test_in_the_assembly_the_felt_search_hands_off_and_its_time_counts() -> None:
    from peg_in_hole.envs.assembly import AssemblyEnv

    env = AssemblyEnv(**{"search.task.feel_after": 1})
    env.reset(seed=2, options={"offset_mm": (-3.9, 2.25)})
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
    feel = info["feel_search"]
    assert feel["found"] and info["handoff"] is not None and info["handoff"]["in_mouth"]
    assert not terminated and info["stage"] == "search"  # the insertion goes on from here
    tick = env.search.controller.config.tick_s
    assert info["ticks"] == env.search.controller.config.ticks_per_step + round(
        feel["time_s"] / tick
    )
    env.close()


def test_each_trial_records_the_walk_and_the_summary_counts_them(tmp_path) -> None:
    keys = {**FAST, "task.feel_after": 1, "task.offset_x_mm": 4.0, "task.offset_y_mm": 2.0}
    cfg = EvalConfig(
        task="search",
        policy="zero",
        groups=1,
        trials=3,
        seed=6,
        env=override(SearchEnvConfig(), keys),
    )
    summary = evaluate(cfg, out=tmp_path, progress=False)
    records = load_trials(tmp_path / "trials.npz")
    walks = [r.fields["feel_search"] for r in records if "feel_search" in r.fields]
    assert walks and all(w["found"] for w in walks)  # a start over the mouth drops at once
    assert summary["feel_search"] == {"episodes": len(walks), "found": len(walks)}
    assert summary["success_rate"] == 1.0


def test_kept_to_the_offsets_the_peg_stops_at_the_box_that_holds_the_hole() -> None:
    # the hole lies within 3 mm of the start on x, and the robot allows for no more
    keys = {**FAST, "task.offset_x_mm": 3.0, "task.hole_tolerance_mm": 0.0}
    plain = SearchEnv(paper_config("search", **keys))
    kept = SearchEnv(paper_config("search", **{**keys, "task.keep_to_offsets": True}))
    reached = []
    for env in (plain, kept):
        env.reset(seed=2, options={"offset_mm": (2.5, 0.0)})  # the hole 2.5 mm to -x
        towards = env.step(np.array([-0.1, 0.05], np.float32))  # inside the box: as asked
        env.reset(seed=2, options={"offset_mm": (2.5, 0.0)})
        for _ in range(3):  # 2 mm a step away from the hole
            env.step(np.array([0.2, 0.0], np.float32))
        reached.append((towards[0], float(env.last_raw[0])))
    assert np.array_equal(reached[0][0], reached[1][0])
    assert reached[0][1] > 5.5  # walked on out
    assert 2.9 < reached[1][1] < 3.3  # held at the box's edge, to the arm's tracking
