"""Bad input never gives a wrong result, a hang or lost work (issue 36): configuration values,
the Gymnasium API and training inputs are refused in one line naming the key."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import peg_in_hole
from peg_in_hole.agents.episodes import run_episode
from peg_in_hole.agents.training import (
    TrainConfig,
    default_train_config,
    load_train_config,
    train,
)
from peg_in_hole.cli import main
from peg_in_hole.config import as_dict, override
from peg_in_hole.envs.handoff import HandoffInsertionEnv
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig
from peg_in_hole.experiments.protocol import EvalConfig, format_table, summarize
from peg_in_hole.experiments.reward_surfaces import MAX_POINTS, reward_surfaces
from peg_in_hole.sim import SceneConfig, build_spec

TINY = {
    "n_envs": 1,
    "timesteps": 64,
    "ppo.n_steps": 64,
    "ppo.batch_size": 32,
    "ppo.n_epochs": 1,
    "eval_every": 64,
    "eval_episodes": 1,
    "checkpoint_every": 64,
}
"""A training run of one rollout (64 steps)."""


def _one_error_line(capsys: pytest.CaptureFixture[str], *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err, err
    assert "Traceback" not in err
    for word in words:
        assert word in err, err
    return err


# ----------------------------------------------------------------- physics-meaningless values
@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("contact.iterations", 0, "scene.contact.iterations"),
        ("contact.iterations", -3, "scene.contact.iterations"),
        ("contact.iterations", 100_000, "scene.contact.iterations"),
        ("contact.timestep_s", 0.5, "scene.contact.timestep_s"),
        ("robot.damping_ratio", math.nan, "scene.robot.damping_ratio"),
        ("robot.damping_ratio", -1.0, "scene.robot.damping_ratio"),
        ("robot.kp", (1.0, 1.0, 1.0, 1.0, 1.0, math.inf), "scene.robot.kp"),
        ("robot.armature", (2.0, 2.0, 1.0, 0.2, 0.2, -0.1), "scene.robot.armature"),
        ("hole.tilt_deg", (1000.0, 0.0), "scene.hole.tilt_deg"),
        ("hole.tilt_deg", (0.0, math.nan), "scene.hole.tilt_deg"),
        ("hole.position", (0.45, math.nan, 0.08), "scene.hole.position"),
        ("hole.pieces", 100_000, "scene.hole.pieces"),
        ("camera.width", 0, "scene.camera.width"),
        ("camera.width", 100_000, "scene.camera.width"),
        ("camera.height", 0, "scene.camera.height"),
        ("camera.height", 100_000, "scene.camera.height"),
        ("camera.fovy_deg", 0.0, "scene.camera.fovy_deg"),
        ("camera.distance_m", math.nan, "scene.camera.distance_m"),
        ("peg.mass_kg", math.nan, "scene.peg.mass_kg"),
    ],
)
def test_scene_values_out_of_range_are_refused(key: str, value: Any, named: str) -> None:
    cfg = override(SceneConfig(), {key: value})
    with pytest.raises(ValueError, match=named.replace(".", r"\.")):
        build_spec(cfg)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("control.ticks_per_step", 10**9),  # a policy step that never ends
        ("control.ticks_per_step", 0),
        ("randomize.hole_tilt_deg", (-1000.0, 1000.0)),
        ("randomize.friction_scale", (math.nan, 1.0)),
        ("task.bore_depth_mm", -1.0),
        ("task.bore_axial", (2e-3, 0.0)),
    ],
)
def test_env_values_out_of_range_are_refused(key: str, value: Any) -> None:
    cfg = override(InsertionEnvConfig(), {key: value})
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        cfg.validate()


def test_physics_values_refused_on_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for pair, named in (
        ("scene.contact.iterations=0", "scene.contact.iterations"),
        ("scene.robot.damping_ratio=NaN", "scene.robot.damping_ratio"),
        ("scene.hole.tilt_deg=[1000,0]", "scene.hole.tilt_deg"),
    ):
        args = ["evaluate", "insertion", "--policy", "zero", "--groups", "1", "--trials", "1"]
        assert main([*args, "--set", pair, "--out", str(tmp_path / "e")]) == 2
        _one_error_line(capsys, named)
        assert not (tmp_path / "e" / "summary.json").exists()


def test_a_diverging_episode_is_flagged_and_left_out_of_the_forces() -> None:
    env = InsertionEnv()
    trial = run_episode(env, _Diverging(env), seed=0)
    env.close()
    assert trial.sim_unstable and not trial.success and trial.steps == 1
    stable = [
        replace(trial, sim_unstable=False, max_force_n=f, index=k) for k, f in enumerate((10, 20))
    ]
    cfg = EvalConfig(policy="zero", groups=1, trials=3)
    summary = summarize([*stable, replace(trial, max_force_n=0.0)], cfg)
    assert summary["sim_unstable_trials"] == 1
    assert summary["max_force_n"]["median"] == 15.0  # the diverged trial's 0 N is not a force
    table = format_table([("zero", summary)])
    assert "*" in table.splitlines()[2]
    assert "1 of 3 trials diverged" in table
    everything_diverged = summarize([replace(trial, max_force_n=0.0)], replace(cfg, trials=1))
    row = format_table([("zero", everything_diverged)]).splitlines()[2]
    assert "0.00" not in row and "–*" in row


def test_a_run_whose_every_trial_diverged_has_no_force_anywhere_it_is_reported(
    tmp_path: Path,
) -> None:
    from peg_in_hole.agents.episodes import selection_score
    from peg_in_hole.agents.selection import _score
    from peg_in_hole.experiments.bundling import _check_not_worse
    from peg_in_hole.experiments.runner import _rows, format_rows
    from peg_in_hole.experiments.specs import table6

    env = InsertionEnv()
    trial = run_episode(env, _Diverging(env), seed=0)
    env.close()
    assert trial.sim_unstable
    # model selection: a diverged episode is a failure whose 0 N is no force, and the worst
    ok = replace(trial, sim_unstable=False, success=True, step_peak_force_n=40.0)
    assert selection_score([ok, trial])["p95_peak_force_n"] == 40.0
    diverged = selection_score([trial, trial])
    assert diverged["p95_peak_force_n"] is None and diverged["sim_unstable"] == 2
    assert _score(diverged) < _score(selection_score([ok, ok]))
    # a table's row: no p95 to take the largest of, and none printed
    cfg = EvalConfig(policy="zero", groups=1, trials=1)
    summary = summarize([replace(trial, max_force_n=0.0)], cfg)
    spec = table6()
    rows = _rows(spec, [{"label": "zero", "summary": summary}])
    assert rows[0]["p95_peak_force_n"] is None
    assert "0.00" not in format_rows(spec, rows, quick=False).splitlines()[-1]
    # bundling: a run with no measured force never passes for one at least as gentle
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    (shipped / "manifest.json").write_text(
        json.dumps({"evaluation": summary | {"max_force_n": {"p95": 5.0}}})
    )
    with pytest.raises(ValueError, match="evaluates worse"):
        _check_not_worse(shipped, summary, force=False)


class _Diverging:
    """A policy that breaks the physics on its first action."""

    def __init__(self, env: InsertionEnv) -> None:
        self.env = env

    def reset(self) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.env.model.actuator_gainprm[:, 0] = np.nan
        return np.zeros(6, dtype=np.float32)


# ----------------------------------------------------------------- training hyperparameters
@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("ppo.gamma", 2.0),
        ("ppo.gamma", math.nan),
        ("ppo.gae_lambda", -0.1),
        ("ppo.gae_lambda", 1.5),
        ("ppo.learning_rate", 0.0),
        ("ppo.learning_rate", math.inf),
        ("ppo.clip_range", 0.0),
        ("ppo.n_epochs", 0),
        ("ppo.n_steps", 1),
        ("ppo.batch_size", 0),
        ("ppo.batch_size", 1),
        ("ppo.ent_coef", -1.0),
        ("ppo.net_arch", (64, 0)),
        ("off_policy.gamma", 1.5),
        ("off_policy.tau", 0.0),
        ("off_policy.learning_rate", -1.0),
        ("off_policy.batch_size", 0),
        ("off_policy.buffer_size", 0),
        ("off_policy.train_freq", 0),
        ("off_policy.gradient_steps", 0),
        ("off_policy.learning_starts", -1),
        ("off_policy.action_noise_std", math.nan),
    ],
)
def test_algorithm_hyperparameters_out_of_range_are_refused(key: str, value: Any) -> None:
    cfg = override(TrainConfig(), {key: value})
    with pytest.raises(ValueError, match=key.replace(".", r"\.")):
        cfg.validate()


def test_a_batch_larger_than_the_rollout_is_refused() -> None:
    cfg = override(TrainConfig(), {"ppo.n_steps": 64, "ppo.batch_size": 256, "n_envs": 1})
    with pytest.raises(ValueError, match=r"ppo\.batch_size \(256\) must not exceed a rollout"):
        cfg.validate()


@pytest.mark.parametrize(
    "pair",
    [
        "ppo.n_steps=1",
        "ppo.batch_size=0",
        "env.scene.camera.width=0",
        "env.scene.hole.pieces=100000",
    ],
)
def test_a_refused_training_config_leaves_no_run_and_the_retry_works(
    pair: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", "insertion", "--set", pair, "--out", str(out)]) == 2
    _one_error_line(capsys, pair.split("=")[0].removeprefix("env."))
    assert not (out / "config.json").exists()
    if pair == "ppo.n_steps=1":  # the corrected retry into the same folder trains
        result = train(override(TrainConfig(), TINY), out, progress=False)
        assert result["num_timesteps"] == 64
        assert (out / "config.json").is_file()


def test_seeds_must_not_be_negative(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["train", "insertion", "--seed", "-1", "--out", str(out)]) == 2
    _one_error_line(capsys, "seed must be an integer >= 0")
    assert not out.exists()
    assert main(["evaluate", "insertion", "--seed", "-1", "--out", str(tmp_path / "e")]) == 2
    _one_error_line(capsys, "seed must be an integer >= 0")


# ----------------------------------------------------------------- keys that take no effect
@pytest.mark.parametrize(
    ("config_class", "env_class"),
    [(InsertionEnvConfig, InsertionEnv), (SearchEnvConfig, SearchEnv)],
)
def test_reward_max_steps_is_the_task_step_limit(config_class: Any, env_class: Any) -> None:
    with pytest.raises(ValueError, match=r"reward\.max_steps .*set task\.max_steps"):
        override(config_class(), {"reward.max_steps": 50}).validate()
    env = env_class(override(config_class(), {"task.max_steps": 50}))
    assert env.reward_fn.config.max_steps == 50
    assert env.config.reward.max_steps == 50
    env_class(env.config).close()  # an env's own config builds it again
    env.close()
    # its own default is refused as well where the task's limit differs (the search's 20)
    limit = config_class().task.max_steps
    for value in {30, limit + 1}:
        if value != limit:
            with pytest.raises(ValueError, match=r"follows task\.max_steps"):
                override(config_class(), {"reward.max_steps": value})
    assert override(config_class(), {"reward.max_steps": limit}).task.max_steps == limit


def test_a_saved_config_with_its_derived_step_limit_loads(tmp_path: Path) -> None:
    from peg_in_hole.agents.training import default_train_config, load_train_config

    saved = as_dict(default_train_config("search"))
    assert saved["env"]["reward"]["max_steps"] != saved["env"]["task"]["max_steps"]  # 30, 20
    path = tmp_path / "config.json"
    path.write_text(json.dumps({"task": "search", "config": saved}))
    assert load_train_config(path, {}, task_name="search") == default_train_config("search")


def test_reward_max_steps_refused_before_a_training_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", "insertion", "--set", "env.reward.max_steps=50", "--out", str(out)]) == 2
    _one_error_line(capsys, "reward.max_steps", "task.max_steps")
    assert not (out / "config.json").exists()


# ----------------------------------------------------------------- the Gymnasium API
@pytest.mark.parametrize("env_id", peg_in_hole.ENV_IDS)
def test_every_registered_env_renders_rgb_frames(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    inner = env.unwrapped
    camera = (inner.search if hasattr(inner, "search") else inner).scene.camera
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (camera.height, camera.width, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # a picture, not a blank buffer
    env.close()
    with pytest.raises(ValueError, match="render_mode must be one of"):
        gym.make(env_id, render_mode="ansi")


def test_the_handed_over_insertion_renders() -> None:
    env = HandoffInsertionEnv(render_mode="rgb_array")
    frame = env.render()
    camera = env.search.scene.camera
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (camera.height, camera.width, 3) and frame.dtype == np.uint8
    env.close()
    with pytest.raises(ValueError, match="render_mode must be one of"):
        HandoffInsertionEnv(render_mode="ansi")


# ----------------------------------------------------------------- reward surfaces
def test_reward_surface_points_are_bounded(capsys: pytest.CaptureFixture[str]) -> None:
    for points in (1, MAX_POINTS + 1, 100_000):
        with pytest.raises(ValueError, match=r"--points must be an integer in \[2, 1000\]"):
            reward_surfaces(points=points)
    assert main(["rewards", "surfaces", "--points", "100000"]) == 2
    _one_error_line(capsys, "--points")


# ----------------------------------------------------------------- training across tasks
def test_a_config_file_of_another_task_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "config.json"
    record = {"task": "search", "config": as_dict(default_train_config("search"))}
    path.write_text(json.dumps(record, default=list))
    with pytest.raises(ValueError, match=r"is a search config .* not a insertion one"):
        load_train_config(path, {}, task_name="insertion")
    search = default_train_config("search")
    assert load_train_config(path, {}, task_name="search") == search
    assert load_train_config(path, {}) == search  # the file decides
    out = tmp_path / "run"
    assert main(["train", "insertion", "--config", str(path), "--out", str(out)]) == 2
    _one_error_line(capsys, "search", "insertion")
    assert not out.exists()


def test_resume_refuses_another_task_fewer_steps_and_a_corrupt_state(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = override(TrainConfig(), TINY)
    train(cfg, tmp_path, progress=False)
    done = json.loads((tmp_path / "last" / "state.json").read_text())["num_timesteps"]

    assert main(["train", "search", "--resume", str(tmp_path), "--timesteps", "1"]) == 2
    _one_error_line(capsys, "insertion task, not the search task")

    with pytest.raises(ValueError, match=rf"--timesteps 1 is below the {done} steps"):
        train(override(cfg, {"timesteps": 1}), tmp_path, resume=True, progress=False)
    assert main(["train", "insertion", "--resume", str(tmp_path), "--timesteps", "1"]) == 2
    _one_error_line(capsys, "--timesteps 1", str(done))

    (tmp_path / "last" / "state.json").write_text('{"num_timesteps": 6')  # cut short
    more = override(cfg, {"timesteps": 128})
    with pytest.raises(ValueError, match=r"state\.json is not valid JSON"):
        train(more, tmp_path, resume=True, progress=False, command="again")
    resumes = json.loads((tmp_path / "config.json").read_text())["resumes"]
    assert [r["timesteps"] for r in resumes] == [1, 1, 128]
    assert all("refused" in r for r in resumes)
    assert "state.json" in resumes[-1]["refused"] and resumes[-1]["command"] == "again"
    assert not (tmp_path / "lock").exists()

    (tmp_path / "last" / "state.json").write_text(json.dumps({"num_timesteps": done}))
    assert train(more, tmp_path, resume=True, progress=False)["num_timesteps"] == 128


def test_null_turns_off_a_field_that_may_be_none_and_is_refused_elsewhere() -> None:
    from peg_in_hole.envs.registry import system_config

    assert system_config("search", "robust", {}).task.feel_after == 4
    assert system_config("search", "robust", {"task.feel_after": "null"}).task.feel_after is None
    with pytest.raises(ValueError, match=r"task\.offset_mm must be a float, got None"):
        system_config("insertion", "robust", {"task.offset_mm": "null"})
