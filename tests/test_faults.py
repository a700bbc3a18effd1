"""Bad input and faults (issue 13): one clear line for bad input, no silent wrong result, no
wait without a limit, no two processes in one run folder or cell."""

from __future__ import annotations

import copy
import json
import os
import pickle
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import pytest

from peg_in_hole.agents.environments import make_env
from peg_in_hole.agents.policies import ModelPolicy, make_policy
from peg_in_hole.agents.training import TrainConfig, default_train_config, load_train_config, train
from peg_in_hole.cli import main
from peg_in_hole.config import as_dict, override
from peg_in_hole.envs import InsertionEnv, SearchEnv
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments.bundling import _check_not_worse, bundle_run
from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.runner import (
    NO_RECORD,
    CellBusyError,
    reproduce,
    run_cell,
    steps_to_success,
)
from peg_in_hole.locks import LockBusyError, acquire, holder, process_start
from peg_in_hole.vision.unet import load_weights

TINY = {
    "n_envs": 1,
    "timesteps": 256,
    "ppo.n_steps": 128,
    "ppo.n_epochs": 1,
    "eval_every": 128,
    "eval_episodes": 2,
    "checkpoint_every": 128,
}


@pytest.fixture
def sleeper() -> Iterator[subprocess.Popen[bytes]]:
    """A live process that is neither a training nor a reproduce run."""
    process = subprocess.Popen(["sleep", "60"])
    yield process
    process.kill()
    process.wait()


def _lock_for(path: Path, pid: int, start: str | None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"host": socket.gethostname(), "pid": pid, "start": start}))


@pytest.mark.parametrize(
    ("env_class", "action", "message"),
    [
        (InsertionEnv, [np.nan, 0, 0, 0, 0, 0], r"action must be finite, got \[nan"),
        (InsertionEnv, [0, 0, np.inf, 0, 0, 0], "action must be finite"),
        (InsertionEnv, [0.0, 0.0, 0.0], r"action must have shape \(6,\), got \(3,\)"),
        (SearchEnv, [np.nan, 0.0], "action must be finite"),
        (SearchEnv, [0.0, 0.0, 0.0], r"action must have shape \(2,\), got \(3,\)"),
        (SearchEnv, [[0.0, 0.0], [0.0, 0.0]], r"action must have shape \(2,\), got \(2, 2\)"),
    ],
)
def test_an_action_that_is_not_finite_or_of_the_wrong_shape_never_reaches_the_controller(
    env_class: type, action: list[float], message: str
) -> None:
    env = env_class(**({} if env_class is InsertionEnv else {"task.observation": "force"}))
    env.reset(seed=0)
    time_before = env.data.time
    with pytest.raises(ValueError, match=message):
        env.step(np.array(action))
    assert env.data.time == time_before  # nothing was simulated
    env.close()


@pytest.mark.parametrize("loop", ["", "python"])
def test_a_non_finite_joint_target_is_a_diverged_simulation(
    loop: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # MuJoCo answers a NaN control with a warning and a reset of the control: the step must
    # say the simulation diverged, never hand on the reset state as a result.
    monkeypatch.setenv("PEG_IN_HOLE_TICKLOOP", loop)
    env = InsertionEnv()
    env.reset(seed=0)
    log = env.controller.step(np.array([np.nan, 0, 0, 0, 0, 0]))
    assert log.unstable
    assert env.data.warning[int(mujoco.mjtWarning.mjWARN_BADCTRL)].number > 0


def test_an_unknown_tick_loop_setting_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PEG_IN_HOLE_TICKLOOP", "bogus")
    with pytest.raises(
        ValueError, match=r"PEG_IN_HOLE_TICKLOOP must be one of \('compiled', 'python'\)"
    ):
        InsertionEnv()


def test_a_model_without_its_normalizer_is_refused_unless_asked(tmp_path: Path) -> None:
    shutil.copyfile(task("insertion").bundled_model, tmp_path / "model.zip")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl is missing.*--unnormalized"):
        ModelPolicy.load(tmp_path / "model.zip")
    assert ModelPolicy.load(tmp_path / "model.zip", unnormalized=True).normalizer is None
    code = main(["evaluate", "insertion", "--policy", str(tmp_path / "model.zip"), "--trials", "1"])
    assert code == 2


def test_a_resume_that_changes_the_config_is_refused_and_a_resume_is_recorded(
    tmp_path: Path,
) -> None:
    cfg = override(TrainConfig(), TINY)
    train(cfg, tmp_path, progress=False)
    changed = override(cfg, {"env.scene.hole.clearance_mm": 0.3, "seed": 4})
    with pytest.raises(ValueError, match=r"other values of seed, env\.scene\.hole\.clearance_mm"):
        train(changed, tmp_path, resume=True, progress=False)
    train(override(cfg, {"timesteps": 384}), tmp_path, resume=True, progress=False, command="x")
    record = json.loads((tmp_path / "config.json").read_text())
    assert record["config"]["env"]["scene"]["hole"]["clearance_mm"] == 1.0
    refused, resumed = record["resumes"]  # the refused resume is recorded too
    assert "other values of seed" in refused["refused"]
    assert resumed == {"timesteps": 384, "command": "x"}
    assert main(["train", "insertion", "--resume", str(tmp_path), "--seed", "9"]) == 2
    assert main(["train", "insertion", "--resume", str(tmp_path), "--system", "paper"]) == 2
    assert not (tmp_path / "lock").exists()


def test_a_run_killed_before_its_first_checkpoint_resumes_from_the_start(tmp_path: Path) -> None:
    cfg = override(TrainConfig(), TINY)
    (tmp_path / "monitor").mkdir(parents=True)
    (tmp_path / "monitor" / "train.monitor.csv").write_text('#{"t_start": 0}\nr,l,t\n1,2,3\n')
    (tmp_path / "config.json").write_text(json.dumps({"task": "insertion", "config": as_dict(cfg)}))
    result = train(cfg, tmp_path, resume=True, progress=False)
    assert result["num_timesteps"] >= 256
    assert len(list((tmp_path / "monitor").glob("*.monitor.csv"))) == 1  # the stale one is gone


def test_a_run_folder_held_by_a_live_process_is_refused(
    tmp_path: Path, sleeper: subprocess.Popen[bytes]
) -> None:
    _lock_for(tmp_path / "lock", sleeper.pid, process_start(sleeper.pid))
    with pytest.raises(LockBusyError, match=f"process {sleeper.pid}"):
        train(override(TrainConfig(), TINY), tmp_path, progress=False)
    assert not (tmp_path / "config.json").exists()


def test_a_lock_naming_a_reused_process_id_is_stale(
    tmp_path: Path, sleeper: subprocess.Popen[bytes]
) -> None:
    start = process_start(sleeper.pid)
    if start is None:
        pytest.skip("no /proc here: only a process's existence can be checked")
    _lock_for(tmp_path / "lock", sleeper.pid, str(int(start) + 1))  # another process, same id
    assert holder(tmp_path / "lock") is None
    acquire(tmp_path / "lock", "test")
    assert json.loads((tmp_path / "lock").read_text())["pid"] == os.getpid()


def test_reproduce_takes_over_a_cell_lock_of_a_reused_id_and_waits_no_longer_than_its_limit(
    tmp_path: Path, sleeper: subprocess.Popen[bytes]
) -> None:
    cell = Cell("B", None, policy="zero", groups=1, trials=1)
    start = process_start(sleeper.pid)
    if start is not None:  # pid 1 is alive but is not the cell's holder: its start time differs
        _lock_for(tmp_path / "cells" / cell.key / "lock", 1, str(int(start) + 12345))
        assert run_cell(cell, tmp_path, progress=False)["label"] == "B"
    other = Cell("C", None, policy="zero", groups=1, trials=2)
    _lock_for(tmp_path / "cells" / other.key / "lock", sleeper.pid, start)
    with pytest.raises(CellBusyError, match="gave up after waiting"):
        reproduce(
            Spec("s", "t", (other,)),
            tmp_path / "o",
            progress=False,
            cells_root=tmp_path,
            poll_s=0.05,
            max_wait_s=0.2,
        )


def _shipped_copy(tmp_path: Path, name: str = "insertion") -> Path:
    folder = tmp_path / name
    folder.mkdir()
    for file in ("model.zip", "vecnormalize.pkl"):
        shutil.copyfile(task(name).bundled_model.with_name(file), folder / file)
    return folder / "model.zip"


def test_broken_files_get_one_line_naming_the_file(tmp_path: Path) -> None:
    model = _shipped_copy(tmp_path)
    model.write_bytes(model.read_bytes()[:1000])  # truncated
    with pytest.raises(ValueError, match=r"model\.zip is not a readable ppo model"):
        ModelPolicy.load(model)
    (tmp_path / "b").mkdir()
    model = _shipped_copy(tmp_path / "b")
    pkl = model.with_name("vecnormalize.pkl")
    pkl.write_bytes(pkl.read_bytes()[:50])
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl is not a readable normalizer"):
        ModelPolicy.load(model)
    weights = tmp_path / "unet.pt"
    weights.write_text("not weights")
    with pytest.raises(ValueError, match=r"unet\.pt is not a U-Net weights file"):
        load_weights(weights)
    bad = tmp_path / "bad.json"
    bad.write_text("{ timesteps: 5")
    assert main(["train", "insertion", "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    with pytest.raises(ValueError, match=r"config file .*bad\.json is not valid JSON"):
        load_train_config(bad, {})


def test_a_model_of_another_task_is_refused(tmp_path: Path) -> None:
    model = _shipped_copy(tmp_path, "insertion")
    code = main(
        [
            "evaluate",
            "search",
            "--policy",
            str(model),
            "--trials",
            "1",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert code == 2
    env = SearchEnv(**{"task.observation": "force-position"})
    with pytest.raises(ValueError, match="trained on another action space"):
        make_policy(task("search"), str(model), env)
    env.close()


def test_a_corrupt_cell_result_names_the_cell(tmp_path: Path) -> None:
    cell = Cell("B", None, policy="zero", groups=1, trials=1)
    (tmp_path / "cells" / cell.key).mkdir(parents=True)
    (tmp_path / "cells" / cell.key / "result.json").write_text('{"label": "B", "summ')
    with pytest.raises(
        ValueError, match=rf"cell record .*{cell.key}/result\.json is not valid JSON"
    ):
        run_cell(cell, tmp_path, progress=False)


def test_an_output_that_cannot_be_written_is_refused_before_the_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocked = tmp_path / "file"
    blocked.write_text("")
    args = ["evaluate", "insertion", "--policy", "zero", "--groups", "1", "--trials", "1"]
    assert main([*args, "--out", str(blocked / "sub")]) == 2
    assert "cannot write to" in capsys.readouterr().err
    assert main([*args, "--out", str(tmp_path / "o"), "--json", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert not (tmp_path / "o" / "summary.json").exists()  # nothing ran


def test_bundle_refuses_a_worse_model_unless_forced(
    tmp_path: Path,
) -> None:
    shipped = task("insertion").bundled_model.parent
    dest = tmp_path / "ship"
    shutil.copytree(shipped, dest)
    old = json.loads((dest / "manifest.json").read_text())["evaluation"]
    worse = {**old, "success_rate": old["success_rate"] - 0.1}
    with pytest.raises(ValueError, match=r"evaluates worse.*--force"):
        _check_not_worse(dest, worse, force=False)
    _check_not_worse(dest, worse, force=True)
    _check_not_worse(dest, old, force=False)  # as good: fine


def test_bundle_refuses_a_run_of_the_time_feature_before_evaluating_it(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    config = as_dict(override(TrainConfig(), {"time_feature": True}))
    (run / "config.json").write_text(json.dumps({"task": "insertion", "config": config}))
    with pytest.raises(ValueError, match=r"time_feature=true: only policies of the 12-entry"):
        bundle_run(run, seed=0, command="test", dest=tmp_path / "ship")
    assert not (tmp_path / "ship").exists()


def test_bundle_of_an_assembly_run_is_refused_before_the_shipped_folder_is_touched(
    tmp_path: Path,
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    config = as_dict(default_train_config("assembly"))
    (run / "config.json").write_text(json.dumps({"task": "assembly", "config": config}))
    with pytest.raises(ValueError, match=r"ships no policy of its own"):
        bundle_run(run, seed=0, command="test")


def test_the_time_feature_outside_the_insertion_task_is_refused_in_one_line() -> None:
    cfg = override(default_train_config("assembly-insertion"), {"time_feature": True})
    with pytest.raises(ValueError, match=r"time_feature is for the insertion task alone"):
        cfg.validate()
    with pytest.raises(ValueError, match=r"time_feature: the assembly-insertion task keeps"):
        make_env(cfg.env, time_feature=True)


def test_the_time_feature_is_the_training_config_s_and_the_env_config_has_none() -> None:
    from peg_in_hole.envs.insertion import InsertionEnvConfig

    with pytest.raises(ValueError, match=r"unknown config key 'task\.time_feature'"):
        override(InsertionEnvConfig(), {"task.time_feature": True})
    cfg = override(default_train_config("insertion"), {"time_feature": True})
    cfg.validate()
    env = make_env(cfg.env, time_feature=cfg.time_feature)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (13,) and obs[-1] == 1.0
    env.close()


def test_a_cell_without_its_training_record_says_so_instead_of_never(tmp_path: Path) -> None:
    assert steps_to_success(tmp_path / "missing") == NO_RECORD
    (tmp_path / "empty").mkdir()
    assert steps_to_success(tmp_path / "empty") == NO_RECORD


def test_a_copied_or_pickled_search_env_steps_like_the_original() -> None:
    env = SearchEnv()  # tri-modal: the cameras' GL context is made again in the copy
    env.reset(seed=0)
    action = np.array([0.1, 0.0], dtype=np.float32)
    copies = [copy.deepcopy(env), pickle.loads(pickle.dumps(env))]
    first = env.step(action)
    for other in copies:
        again = other.step(action)
        np.testing.assert_array_equal(again[0]["masks"], first[0]["masks"])
        np.testing.assert_array_equal(again[0]["features"], first[0]["features"])
        assert again[1] == first[1]
        other.close()
    env.close()


@pytest.mark.parametrize(
    "args",
    [
        ["train", "insertion", "--timesteps", "64", "--out", "{blocked}/run"],
        ["reproduce", "table4", "--quick", "--out", "{blocked}/out"],
        ["vision", "dataset", "--n", "2", "--out", "{blocked}/data"],
        ["evaluate", "search", "--policy", "zero", "--trials", "1", "--out", "{blocked}/o"],
    ],
)
def test_every_command_refuses_an_output_it_cannot_write_before_it_starts(
    args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    assert main([a.format(blocked=blocked) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot write to"), err
