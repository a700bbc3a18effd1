"""Systems (peg_in_hole/systems.py): the method as one named object, apart from the scenario;
``robust`` is what the command line runs unless told otherwise, ``paper`` is the nominal
method the paper's tables are made with."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest

from peg_in_hole.cli import _build_parser, main
from peg_in_hole.config import as_dict, flatten
from peg_in_hole.envs.registry import TASKS, system_config, system_of, task
from peg_in_hole.systems import DEFAULT_SYSTEM, ROBUST_SKILLS, SYSTEMS, Skill, system

SKILL_TESTS = {
    "tool_float": "tests/test_tool_float.py",
    "accurate_contacts": "tests/test_contact_side.py",
    "zero_sensor": "tests/test_zero_sensor.py",
    "touch_off": "tests/test_feel.py",
    "rectify": "tests/test_rectify.py",
    "gentle_press": "tests/test_safety.py",
    "kept_box": "tests/test_search_feel.py",
    "feel_walk": "tests/test_search_feel.py",
    "feel_entry": "tests/test_feel_entry.py",
    "handoff_origin": "tests/test_origin.py",
    "soft_insert": "tests/test_force_control.py",
    "yielding_insert": "tests/test_yielding_insert.py",
    "fast_bore": "tests/test_fast_bore.py",
    "entry_walk": "tests/test_entry_walk.py",
}
"""Where each of ``robust``'s skills is shown to do what it says."""

ROOT = Path(__file__).resolve().parent.parent


def test_robust_is_the_default_and_its_method_the_configs_defaults() -> None:
    assert DEFAULT_SYSTEM == "robust" and set(SYSTEMS) == {"robust", "paper"}
    for name in ("assembly", "search", "insertion", "assembly-insertion"):
        spec = task(name)
        defaults = as_dict(spec.config_class())
        robust = system_config(name, "robust", bundled=False)
        # no option of the method defaults to anything but what robust runs
        assert as_dict(robust) == defaults
        assert system_of(spec.config_class()) == "robust"
        paper = system_config(name, "paper", bundled=False)
        assert system_of(paper) == "paper"


def test_paper_is_every_skill_off_and_nothing_else() -> None:
    for name in ("assembly", "search", "insertion"):
        defaults = flatten(as_dict(task(name).config_class()))
        paper = flatten(as_dict(system_config(name, "paper", bundled=False)))
        changed = {k for k in defaults if _plain(defaults[k]) != _plain(paper[k])}
        offs = {k for skill in ROBUST_SKILLS for k in skill.keys_in(name, on=False)}
        assert changed == offs, name  # the paper's system differs only in its skills' keys
        for skill in ROBUST_SKILLS:
            for key, value in skill.keys_in(name, on=False).items():
                assert _plain(paper[key]) == _plain(value), (name, skill.name, key)


def test_a_skill_sets_the_same_keys_on_and_off() -> None:
    with pytest.raises(ValueError, match="keys and off must set the same keys"):
        Skill("x", "y", "search", {"task.touch_off": True}, {})


def test_every_robust_skill_is_on_in_robust_and_off_in_paper() -> None:
    for name in ("assembly", "search", "insertion"):
        robust = flatten(as_dict(system_config(name, "robust")))
        paper = flatten(as_dict(system_config(name, "paper")))
        for skill in ROBUST_SKILLS:
            for key, value in skill.keys_in(name).items():
                assert list(_plain(robust[key])) == list(_plain(value)), (name, skill.name, key)
                assert _plain(paper[key]) != _plain(value), (name, skill.name, key)


def test_each_skill_has_its_own_test() -> None:
    assert set(SKILL_TESTS) == {s.name for s in ROBUST_SKILLS}
    for skill in ROBUST_SKILLS:
        text = (ROOT / SKILL_TESTS[skill.name]).read_text()
        leaves = [key.rsplit(".", 1)[-1] for key in skill.keys]
        assert any(leaf in text for leaf in leaves), (skill.name, leaves)


def test_a_skill_lands_in_the_stage_it_belongs_to() -> None:
    robust = system("robust")
    assert robust.skill("touch_off").keys_in("assembly") == {"search.task.touch_off": True}
    assert robust.skill("touch_off").keys_in("insertion") == {}  # the insertion has no search
    assert robust.skill("handoff_origin").keys_in("search") == {}
    # the reset's tare belongs to the stage that begins the episode
    assert robust.skill("zero_sensor").keys_in("assembly") == {"search.task.zero_sensor": True}
    assert robust.skill("zero_sensor").keys_in("insertion") == {"task.zero_sensor": True}
    assert robust.keys("assembly")["scene.contact.ccd_tolerance"] == 1e-10


def test_a_scenario_never_switches_a_method_on() -> None:
    scenario = {"scene.hole.tilt_deg": (5.0, -3.0), "scene.hole.clearance_mm": 0.3}
    tilted = system_config("assembly", "paper", scenario)
    assert system_of(tilted) == "paper"
    assert system_of(system_config("assembly", "robust", scenario)) == "robust"
    # and the systems hold no scenario: no part, fit, material, tilt or randomization key
    scenario_roots = ("scene.hole.", "scene.peg.", "scene.material", "randomize.")
    for s in SYSTEMS.values():
        for name in TASKS:
            if name in ("assembly", "search", "insertion", "assembly-insertion"):
                assert not [k for k in s.keys(name) if k.startswith(scenario_roots)]


def test_a_user_key_wins_over_the_system_and_the_result_says_which_system_ran() -> None:
    off = system_config("assembly", "robust", {"search.task.touch_off": False})
    assert not off.search.task.touch_off
    label = system_of(off)
    assert label.startswith("custom: ") and "touch_off" not in label and "feel_walk" in label


def test_bad_names_are_refused_with_the_valid_ones(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(ValueError, match=r"--system must be one of \['paper', 'robust'\]"):
        system("nominal")
    with pytest.raises(ValueError, match="has no skill 'spiral'"):
        system("robust").skill("spiral")
    with pytest.raises(ValueError, match="stage must be one of"):
        Skill("x", "y", "arm", {}, {})
    with pytest.raises(SystemExit):
        main(["evaluate", "assembly", "--system", "nominal"])
    assert "invalid choice: 'nominal'" in capsys.readouterr().err


def test_the_command_line_runs_robust_unless_told() -> None:
    parser = _build_parser()
    for name in ("assembly", "search", "insertion"):
        assert parser.parse_args(["evaluate", name]).system == "robust"
        assert parser.parse_args(["evaluate", name, "--system", "paper"]).system == "paper"
    assert parser.parse_args(["demo"]).system is None  # both, side by side


def test_evaluate_records_the_system_that_ran(tmp_path: Path) -> None:
    for name in ("paper", "robust"):
        out = tmp_path / name
        argv = ["evaluate", "insertion", "--policy", "zero", "--system", name]
        assert main([*argv, "--groups", "1", "--trials", "2", "--out", str(out)]) == 0
        summary = (out / "summary.json").read_text()
        assert f'"system": "{name}"' in summary


def test_skills_are_frozen_data() -> None:
    assert {f.name for f in fields(Skill)} == {"name", "summary", "stage", "keys", "off"}


def _plain(value: object) -> object:
    return tuple(value) if isinstance(value, (list, tuple)) else (value,)


def test_train_learns_inside_the_system_it_is_given(tmp_path: Path) -> None:
    import json

    from peg_in_hole.config import override as set_keys
    from peg_in_hole.envs.insertion import InsertionEnvConfig

    tiny = ["--timesteps", "64", "--set", "ppo.n_steps=64", "--set", "ppo.batch_size=32"]
    tiny += ["--set", "ppo.n_epochs=1", "--set", "eval_every=64", "--set", "eval_episodes=1"]
    tiny += ["--set", "checkpoint_every=64", "--n-envs", "1"]
    for name in ("robust", "paper"):
        out = tmp_path / name
        assert main(["train", "insertion", "--system", name, *tiny, "--out", str(out)]) == 0
        env = json.loads((out / "config.json").read_text())["config"]["env"]
        assert env["scene"]["contact"]["ccd_tolerance"] == (1e-10 if name == "robust" else 1e-6)
        assert env["task"]["zero_sensor"] is (name == "robust")
    assert set_keys(InsertionEnvConfig(), {}).task.zero_sensor is True  # robust: the default
    both = ["train", "insertion", "--system", "paper", "--config", str(tmp_path / "x.json")]
    assert main(both) == 2  # one line: give --config or --system, not both


def test_the_v1_ids_run_the_robust_system_and_the_v0_ids_the_paper_s() -> None:
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import peg_in_hole

    assert len(peg_in_hole.ROBUST_ENV_IDS) == len(peg_in_hole.ENV_IDS)
    for v0, v1 in zip(peg_in_hole.ENV_IDS, peg_in_hole.ROBUST_ENV_IDS, strict=True):
        assert v1 == v0.replace("-v0", "-v1") and v1 in gym.registry
        old, new = gym.make(v0), gym.make(v1, **{"scene.hole.clearance_mm": 0.5})
        assert system_of(old.unwrapped.config) == "paper"
        assert system_of(new.unwrapped.config) == "robust"  # a scenario key leaves it robust
        assert new.unwrapped.config.scene.hole.clearance_mm == 0.5
        old.close()
        new.close()
    for env_id in ("PegInHole-Insertion-v1", "PegInHole-Search-v1"):  # same seed, same episode
        env = gym.make(env_id)  # (the sensor tared at every reset included)
        check_env(env.unwrapped, skip_render_check=True)
        env.close()


def test_each_system_ships_a_policy_of_every_task_it_names() -> None:
    for name, sys_ in SYSTEMS.items():
        for task_name, policy in sys_.policies.items():
            spec = task(task_name)
            assert policy == "bundled" or policy in spec.shipped, (name, task_name, policy)
            assert spec.shipped_model(policy).is_file(), (name, task_name, policy)


def test_bundled_stands_for_what_the_config_s_system_ships() -> None:
    from peg_in_hole.envs.registry import shipped_policy

    for task_name in ("insertion", "assembly-insertion"):
        spec = task(task_name)
        robust = system_config(task_name, "robust", {})
        expected = SYSTEMS["robust"].policies.get(task_name, "bundled")
        assert shipped_policy(spec, robust) == expected
        assert shipped_policy(spec, system_config(task_name, "paper", {})) == "bundled"
        custom = system_config(task_name, "robust", {"scene.contact.ccd_tolerance": 1e-6})
        assert system_of(custom).startswith("custom") and shipped_policy(spec, custom) == "bundled"
