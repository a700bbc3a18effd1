"""Training plumbing: tiny runs of every algorithm, determinism, save/load, resume, export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from peg_in_hole.agents import ALGORITHMS, TrainConfig, load_train_config, train
from peg_in_hole.agents.curves import load_monitor
from peg_in_hole.agents.export import load_numpy_policy
from peg_in_hole.agents.policies import ModelPolicy, Policy
from peg_in_hole.agents.training import default_train_config, make_vec_env
from peg_in_hole.config import override
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.bundling import bundle_run
from peg_in_hole.experiments.protocol import EvalConfig, evaluate, run_trials

BUNDLED = task("insertion").bundled_model
BUNDLED_SEARCH = task("search").bundled_model

TINY = {
    "n_envs": 1,
    "timesteps": 256,
    "ppo.n_steps": 128,
    "ppo.batch_size": 64,
    "ppo.n_epochs": 2,
    "off_policy.learning_starts": 64,
    "off_policy.buffer_size": 1000,
    "off_policy.batch_size": 32,
    "eval_every": 128,
    "eval_episodes": 2,
    "checkpoint_every": 128,
}

OBS = np.random.default_rng(0).uniform(-1, 1, (16, 12)).astype(np.float32)


def tiny(algo: str = "ppo", seed: int = 0, **changes: object) -> TrainConfig:
    return override(TrainConfig(), {**TINY, "algo": algo, "seed": seed, **changes})


def actions(run: Path, folder: str = "final", algo: str = "ppo") -> np.ndarray:
    policy = ModelPolicy.load(run / folder / "model.zip", algo)
    assert isinstance(policy, Policy)
    return np.array([policy.act(o) for o in OBS])


@pytest.mark.parametrize("algo", ALGORITHMS)
def test_tiny_training_run_writes_a_complete_run_folder(algo: str, tmp_path: Path) -> None:
    result = train(tiny(algo), tmp_path, progress=False)
    assert result["num_timesteps"] >= 256
    for name in ("final", "last", "best"):
        assert (tmp_path / name / "model.zip").is_file()
        assert (tmp_path / name / "vecnormalize.pkl").is_file()
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["config"]["algo"] == algo and config["config"]["seed"] == 0
    assert config["git"] and config["versions"]["stable_baselines3"] != "missing"
    assert (tmp_path / "curves.png").is_file()
    assert any((tmp_path / "tb").iterdir())
    assert np.all(np.abs(actions(tmp_path, algo=algo)) <= 1.0)


def test_same_seed_gives_the_same_actions(tmp_path: Path) -> None:
    train(tiny(seed=3), tmp_path / "a", progress=False)
    train(tiny(seed=3), tmp_path / "b", progress=False)
    train(tiny(seed=4), tmp_path / "c", progress=False)
    a, b, c = (actions(tmp_path / x) for x in "abc")
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_save_load_gives_identical_actions_and_the_numpy_export_agrees(tmp_path: Path) -> None:
    train(tiny(), tmp_path, progress=False)
    loaded = actions(tmp_path)
    again = actions(tmp_path)
    assert np.array_equal(loaded, again)
    exported = load_numpy_policy(tmp_path / "final" / "model.zip")
    assert isinstance(exported, Policy)
    numpy_actions = np.array([exported.act(o) for o in OBS])
    assert np.max(np.abs(numpy_actions - loaded)) < 1e-5
    model = PPO.load(tmp_path / "final" / "model.zip", device="cpu")
    assert exported.layers[0][0].shape == (64, 12)
    assert model.policy is not None


def test_resume_continues_from_the_last_checkpoint(tmp_path: Path) -> None:
    train(tiny(), tmp_path, progress=False)
    first = json.loads((tmp_path / "last" / "state.json").read_text())["num_timesteps"]
    assert first >= 256
    episodes_before = len(load_monitor(tmp_path / "monitor"))
    cfg = load_train_config(tmp_path / "config.json", {"timesteps": 512})
    result = train(cfg, tmp_path, resume=True, progress=False)
    assert result["num_timesteps"] >= 512
    assert json.loads((tmp_path / "last" / "state.json").read_text())["num_timesteps"] >= 512
    # The resumed run adds its episodes; the first run's stay.
    assert len(list((tmp_path / "monitor").glob("*.monitor.csv"))) == 2
    assert len(load_monitor(tmp_path / "monitor")) > episodes_before
    with pytest.raises(ValueError, match="already holds a run"):
        train(tiny(), tmp_path, progress=False)


def test_an_off_policy_resume_goes_on_with_its_replay_buffer(tmp_path: Path) -> None:
    changes = {
        **TINY,
        "algo": "sac",
        "timesteps": 128,
        "checkpoint_every": 64,
        "off_policy.learning_starts": 32,
        "off_policy.buffer_size": 1000,
    }
    train(override(TrainConfig(), changes), tmp_path, progress=False)
    state = json.loads((tmp_path / "last" / "state.json").read_text())
    assert state["replay_transitions"] == state["num_timesteps"] >= 128  # one env: one a step
    assert (tmp_path / "last" / "replay_buffer.pkl").is_file()
    cfg = load_train_config(tmp_path / "config.json", {"timesteps": 192})
    train(cfg, tmp_path, resume=True, progress=False)
    after = json.loads((tmp_path / "last" / "state.json").read_text())
    # the resumed run kept what the first had collected, and added its own
    assert after["replay_transitions"] == after["num_timesteps"] >= 192


@pytest.mark.parametrize("time_limit", ["bootstrap", "terminal"])
def test_the_step_limit_reaches_the_learner_as_a_truncation_or_as_the_end(time_limit: str) -> None:
    cfg = tiny(time_limit=time_limit, **{"env.task.max_steps": 2})
    venv = make_vec_env(cfg, None)
    venv.reset()
    zero = np.zeros((1, *venv.action_space.shape), dtype=np.float32)
    _, _, done, infos = venv.step(zero)
    assert not done[0]
    _, _, done, infos = venv.step(zero)
    assert done[0]  # the limit ends the episode either way (2 steps cannot reach the depth)
    # SB3's replay buffers and PPO bootstrap past exactly the episodes this flag marks
    assert infos[0]["TimeLimit.truncated"] is (time_limit == "bootstrap")
    venv.close()
    with pytest.raises(ValueError, match=r"time_limit must be one of \('bootstrap', 'terminal'\)"):
        tiny(time_limit="episodic").validate()


def test_unknown_keys_are_refused_with_the_valid_ones() -> None:
    with pytest.raises(
        ValueError, match=r"unknown config key 'ppo\.lr'; valid keys: .*ppo\.learning_rate"
    ):
        load_train_config(None, {"ppo.lr": "1e-3"})
    with pytest.raises(ValueError, match="algo must be one of"):
        train(override(TrainConfig(), {"algo": "a2c"}), "/nonexistent", progress=False)


@pytest.mark.skipif(not BUNDLED.is_file(), reason="the bundled policy is not in this checkout")
def test_bundled_policy_passes_a_short_evaluation() -> None:
    trials = run_trials(EvalConfig(policy="bundled", groups=1, trials=20, seed=77), progress=False)
    assert all(t.success for t in trials)
    assert all(t.max_force_n < 150 for t in trials)


@pytest.mark.parametrize("observation", ["tri-modal", "force"])
def test_tiny_search_training_and_its_model_runs_the_search_protocol(
    observation: str, tmp_path: Path
) -> None:
    keys = {**TINY, "env.task.observation": observation}
    if observation == "force":  # trained on the touch-off's shortcut, which bundling drops
        keys.update({"env.task.touch_off": True, "env.task.touch_off_from_truth": True})
    cfg = override(default_train_config("search"), keys)
    result = train(cfg, tmp_path, progress=False)
    assert result["num_timesteps"] >= 256
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["task"] == "search"
    assert load_train_config(tmp_path / "config.json", {}) == cfg  # the run folder rebuilds it
    summary = evaluate(
        EvalConfig(
            task="search",
            policy=str(tmp_path / "best" / "model.zip"),
            groups=1,
            trials=2,
            env=cfg.env,
        ),
        progress=False,
    )
    assert summary["n_trials"] == 2
    if observation == "force":  # bundling: the selected model and its evaluation, with provenance
        manifest, rows = bundle_run(
            tmp_path, seed=5, command="t", groups=1, trials=2, dest=tmp_path / "ship"
        )
        shipped = json.loads(manifest.read_text())
        assert (tmp_path / "ship" / "model.zip").is_file()
        assert shipped["evaluation"]["n_trials"] == 2 and shipped["wall_time_s"] > 0
        assert shipped["train_config"]["env"]["task"]["observation"] == "force"
        assert shipped["train_config"]["env"]["task"]["touch_off_from_truth"]
        assert not shipped["evaluation_env"]["task"]["touch_off_from_truth"]  # the real touches
        assert len(rows) == 1


@pytest.mark.skipif(
    not BUNDLED_SEARCH.is_file(), reason="the bundled search policy is not in this checkout"
)
def test_bundled_search_policy_finds_the_hole_with_the_unet_masks() -> None:
    env = override(task("search").config_class(), {"task.masks": "unet"})
    trials = run_trials(
        EvalConfig(task="search", policy="bundled", groups=1, trials=20, seed=77, env=env),
        progress=False,
    )
    assert all(t.success for t in trials)
    assert not any(t.fields["out_of_range"] for t in trials)
