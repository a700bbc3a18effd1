"""The whole assembly: one scene, the contact-state hand-off, no reset between the stages."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from peg_in_hole.agents.environments import make_env
from peg_in_hole.agents.policies import BasePolicy, ScriptedInsertion, StagedPolicy, make_policy
from peg_in_hole.cli import main
from peg_in_hole.config import override
from peg_in_hole.envs.assembly import AssemblyEnv
from peg_in_hole.envs.handoff import HandoffInsertionConfig, HandoffInsertionEnv
from peg_in_hole.envs.registry import paper_config, task
from peg_in_hole.experiments.protocol import EvalConfig, evaluate


def _search_action(dx_mm: float, dy_mm: float) -> np.ndarray:
    """An assembly action moving the peg by (dx, dy) mm in the search stage."""
    action = np.zeros(6, dtype=np.float32)
    action[:2] = np.array([dx_mm, dy_mm]) / 10.0  # max_translation_mm
    return action


class StraightToTheHole(BasePolicy):
    """A scripted search that knows the start offset (a test's oracle): move onto the hole."""

    def __init__(self) -> None:
        self.offset = np.zeros(2)
        self.moved = False

    def reset(self) -> None:
        self.moved = False

    def act(self, obs: Any) -> np.ndarray:
        out = np.zeros(2, dtype=np.float32) if self.moved else (-self.offset / 10.0)
        self.moved = True
        return np.clip(out, -1, 1).astype(np.float32)


def test_the_handoff_fires_on_a_drop_into_the_mouth() -> None:
    env = AssemblyEnv(paper_config("assembly"))
    obs, _ = env.reset(seed=0, options={"offset_mm": (4.0, 0.0)})
    assert obs["features"][-1] == -1.0 and env.stage == "search"
    _, _, terminated, truncated, info = env.step(_search_action(-4.0, 0.0))
    if env.stage == "search":  # the fall may need a further step of the force law
        _, _, terminated, truncated, info = env.step(_search_action(0.0, 0.0))
    assert env.stage == "insertion" and not (terminated or truncated)
    handoff = info["handoff"]
    assert handoff["in_mouth"] and not info["false_handoff"]
    assert handoff["tick"] == 25 * handoff["step"]  # every step runs its 25 ticks
    assert handoff["lateral_mm"] < 1.5 and handoff["offset_mm"][2] < -0.3
    env.close()


def test_the_handoff_does_not_fire_on_a_slide_across_the_face() -> None:
    env = AssemblyEnv(paper_config("assembly"))
    env.reset(seed=0, options={"offset_mm": (10.0, 3.0)})
    for _ in range(4):  # away from the hole, along the face
        info = env.step(_search_action(2.0, 0.0))[4]
        assert env.stage == "search" and info["handoff"] is None
        assert not info["in_mouth"]
    env.close()


def test_a_false_handoff_fails_the_assembly_and_is_counted() -> None:
    # A detector that takes any dip of the force for a drop fires on the face.
    env = AssemblyEnv(**{"search.detector.drop_mm": 0.01, "search.detector.force_fraction": 0.99})
    env.reset(seed=1, options={"offset_mm": (10.0, 3.0)})
    info: dict[str, Any] = {}
    for _ in range(10):
        _, _, terminated, truncated, info = env.step(_search_action(2.0, 0.0))
        if info["handoff"] is not None:
            break
    assert info["handoff"] is not None and not info["handoff"]["in_mouth"]
    assert info["false_handoff"]
    done = False
    down = np.array([0, 0, -1, 0, 0, 0], dtype=np.float32)
    while not done:
        _, _, terminated, truncated, info = env.step(down)
        done = terminated or truncated
    assert not info["is_success"] and info["false_handoff"]
    env.close()


def test_the_insertion_starts_from_the_searchs_final_state_without_a_reset() -> None:
    env = AssemblyEnv(paper_config("assembly"))
    env.reset(seed=0, options={"offset_mm": (3.0, 1.0)})
    calls = []
    original = env.search.controller.arm.reset
    env.search.controller.arm.reset = lambda q: calls.append(q) or original(q)  # type: ignore[method-assign]
    env.step(_search_action(-3.0, -1.0))
    for _ in range(3):
        if env.stage == "insertion":
            break
        env.step(_search_action(0.0, 0.0))
    assert env.stage == "insertion"
    search_log = env.search.last_log
    assert not calls  # the arm was never reset at the hand-off
    time_at_handoff = float(env.data.time)
    qpos_at_handoff = env.data.qpos.copy()
    assert time_at_handoff == pytest.approx(float(search_log.time_s[-1]))
    # The insertion controller commands what the search's was commanding: no jump at the switch.
    search_ctrl, insert_ctrl = env.search.controller, env.insertion.controller
    np.testing.assert_array_equal(insert_ctrl.ik.q, search_ctrl.ik.q)
    np.testing.assert_allclose(
        insert_ctrl.nominal, search_ctrl.nominal + np.asarray(search_ctrl.force.output)
    )
    env.step(np.zeros(6, dtype=np.float32))
    log = env.insertion.last_log
    assert log.time_s[0] == pytest.approx(time_at_handoff + 0.005)
    arm = slice(0, 6)
    assert np.abs(log.qpos[0] - qpos_at_handoff[arm]).max() < 2e-3  # one tick on from there
    env.close()


def test_a_scripted_assembly_succeeds_in_one_episode() -> None:
    env = AssemblyEnv(paper_config("assembly"))
    search = StraightToTheHole()
    policy = StagedPolicy(search, ScriptedInsertion(env.insertion))
    obs, info = env.reset(seed=5)
    search.offset = np.array(info["start_offset_mm"])
    policy.reset()
    stages = []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        stages.append(info["stage"])
        done = terminated or truncated
    assert info["is_success"], info
    assert stages[0] == "search" and stages[-1] == "insertion"
    assert info["steps"] == info["search_steps"] + info["insertion_steps"] == len(stages)
    assert info["time_s"] == pytest.approx(0.125 * (3 + len(stages)))  # settle steps counted
    env.close()


def test_the_same_seed_gives_the_same_assembly() -> None:
    def episode() -> list[Any]:
        env = AssemblyEnv(paper_config("assembly"))
        policy = make_policy(task("assembly"), "spiral+impedance", env)
        obs, _ = env.reset(seed=42)
        policy.reset()
        out = [obs["features"].copy()]
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy.act(obs))
            out += [obs["features"].copy(), reward, info["stage"]]
            done = terminated or truncated
        env.close()
        return out

    first, second = episode(), episode()
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_assembly_env_passes_gymnasiums_and_sb3s_checkers() -> None:
    env = gym.make("PegInHole-Assembly-v0")
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped)
    env.close()


def test_the_phased_insertion_env_starts_at_real_handoffs_and_passes_the_checkers() -> None:
    env = make_env(HandoffInsertionConfig())
    assert isinstance(env, HandoffInsertionEnv)
    obs, info = env.reset(seed=3)
    assert obs.shape == (12,) and info["handoff"]["in_mouth"]
    assert env.assembly.stage == "insertion"
    _, _, _, _, step_info = env.step(np.zeros(6, dtype=np.float32))
    assert step_info["steps"] == 1 and step_info["time_s"] == pytest.approx(0.125)
    check_env(env, skip_render_check=True)
    sb3_check_env(env)
    env.close()
    with pytest.raises(ValueError, match="needs the search policy"):
        HandoffInsertionEnv().reset(seed=0)


def test_the_shipped_policies_pass_twenty_assemblies() -> None:
    """At most one of twenty fails, and never by a false hand-off. The shipped assembly scores
    100% on 5×50 where its table was made and 99.2% on an AMD EPYC without AVX-512 (two
    insertions end on the force limit; `peg-in-hole evaluate assembly --seed 2024`): same-seed
    contact episodes differ in their last bits between processor classes, and on the second
    class one of these twenty trials (index 19) jams."""
    spec = task("assembly")
    env = dict(spec.bundled_env)
    cfg = EvalConfig(
        task="assembly",
        policy="bundled",
        groups=1,
        trials=20,
        seed=777,
        env=override(spec.config_class(), env),
    )
    summary = evaluate(cfg, progress=False)
    assert summary["success_rate"] >= 19 / 20, summary["handoff"]
    assert summary["handoff"]["false_handoffs"] == 0


def test_view_says_in_one_line_that_there_is_no_display(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("no display here") and "\n" not in err
