"""Bad input and faults of the experiment records (issue 36): cell records, locks, tuning
studies, bundles, ``reproduce`` outside the repository, the README's checks."""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import re
import shutil
import socket
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from peg_in_hole import locks
from peg_in_hole.agents.bundle import bundle_policy
from peg_in_hole.agents.study import STUDY_FILE, TuneConfig, check_study
from peg_in_hole.agents.training import TrainConfig
from peg_in_hole.config import as_dict
from peg_in_hole.envs.registry import task
from peg_in_hole.experiments import archive
from peg_in_hole.experiments.bundling import bundle_run
from peg_in_hole.experiments.cells import Cell
from peg_in_hole.experiments.records import read_record
from peg_in_hole.experiments.runner import run_cell
from peg_in_hole.locks import LockBusyError, process_start
from peg_in_hole.logs import route_mujoco_warnings

ROOT = Path(__file__).resolve().parent.parent

ROUNDS, RACERS = 30, 4
TINY_TUNE = {"n_envs": 1, "torch_threads": 1, "ppo.n_steps": 64, "ppo.batch_size": 32}


def _race(lock: Path, start: Any, done: Any, wins: Any, slot: int, rounds: int) -> None:
    """One racer: each round, take the stale ``lock`` as the others do; count a win."""
    for round_ in range(rounds):
        start.wait()
        try:
            locks.acquire(lock, "raced")
            wins[round_ * RACERS + slot] = 1
        except LockBusyError:
            pass
        done.wait()  # the winner keeps its lock until every racer has tried


def test_of_several_processes_taking_one_stale_lock_at_once_exactly_one_wins(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    lock = tmp_path / "lock"
    read = locks.holder

    def slow_holder(path: Path) -> dict[str, object] | None:
        found = read(path)
        time.sleep(0.01)  # widen the window between finding the lock stale and replacing it
        return found

    monkeypatch.setattr(locks, "holder", slow_holder)  # the forked racers inherit it
    context = multiprocessing.get_context("fork")
    start, done = context.Barrier(RACERS + 1), context.Barrier(RACERS + 1)
    wins = context.Array("i", ROUNDS * RACERS)
    racers = [
        context.Process(target=_race, args=(lock, start, done, wins, k, ROUNDS))
        for k in range(RACERS)
    ]
    for racer in racers:
        racer.start()
    # stale: this process's id with another start time (an id reused by another process)
    stale = {"host": socket.gethostname(), "pid": os.getpid(), "start": "0"}
    if process_start(os.getpid()) is None:
        stale = {"host": socket.gethostname(), "pid": 2**22 + 1, "start": None}  # no process
    try:
        for _ in range(ROUNDS):
            lock.write_text(json.dumps(stale))
            start.wait(timeout=30)
            done.wait(timeout=30)
    finally:
        for racer in racers:
            racer.join(timeout=30)
            if racer.is_alive():
                racer.kill()
    per_round = [sum(wins[r * RACERS : (r + 1) * RACERS]) for r in range(ROUNDS)]
    assert per_round == [1] * ROUNDS


def _record(key: str, **summary: Any) -> dict[str, Any]:
    base = {
        "n_trials": 10,
        "success_rate": 0.7,
        "groups": [0.6, 0.8],
        "steps": {"mean": 8.0, "median": 8.0, "p95": 12.0},
        "time_s": {"mean": 1.0, "median": 1.0},
        "max_force_n": {"median": 40.0, "p95": 60.0, "max": 70.0},
        "force_limit_trials": 0,
        "sim_unstable_trials": 0,
    }
    return {"label": "B", "key": key, "summary": {**base, **summary}}


BAD_RECORDS = [
    ({"success_rate": 7.5}, r"summary\.success_rate must be a number in \[0, 1\], got 7\.5"),
    ({"n_trials": 0, "success_rate": 1.0}, r"summary\.n_trials must be a whole number >= 1"),
    ({"success_rate": 0.75}, r"summary\.success_rate must be a whole number of the 10 trials"),
    ({"success_rate": 0.6}, r"summary\.success_rate must be the mean of groups"),
    ({"groups": [0.7, 0.7, 0.7]}, r"summary\.groups must be a list .* dividing the 10 trials"),
    ({"groups": [1.4, 0.0]}, r"summary\.groups\[0\] must be a number in \[0, 1\]"),
    ({"max_force_n": {"p95": float("nan")}}, r"summary\.max_force_n\.p95 must be a finite number"),
    ({"steps": {"median": -1.0}}, r"summary\.steps\.median must be a number >= 0 or null"),
    ({"time_s": 3.0}, r"summary\.time_s must be an object of statistics"),
    ({"sim_unstable_trials": 11}, r"summary\.sim_unstable_trials must be a whole number of trials"),
    ({"search_success_rate": -0.1}, r"summary\.search_success_rate must be a number in \[0, 1\]"),
    ({"table6": {"search_success": [1.0, 2.0]}}, r"summary\.table6\.search_success\[1\] must be"),
]


@pytest.mark.parametrize(("change", "message"), BAD_RECORDS)
def test_a_cell_record_that_does_not_hold_up_is_refused_naming_the_file_and_the_field(
    tmp_path: Path, change: dict[str, Any], message: str
) -> None:
    cell = Cell("B", None, policy="zero", groups=2, trials=5)
    done = tmp_path / "cells" / cell.key / "result.json"
    done.parent.mkdir(parents=True)
    done.write_text(json.dumps(_record(cell.key)))
    assert run_cell(cell, tmp_path, progress=False)["summary"]["success_rate"] == 0.7
    done.write_text(json.dumps(_record(cell.key, **change)))
    with pytest.raises(ValueError, match=f"cell record {re.escape(str(done))}: {message}"):
        run_cell(cell, tmp_path, progress=False)


def test_a_cell_record_without_its_summary_or_of_another_cell_is_refused(tmp_path: Path) -> None:
    cell = Cell("B", None, policy="zero", groups=2, trials=5)
    done = tmp_path / "cells" / cell.key / "result.json"
    done.parent.mkdir(parents=True)
    done.write_text(json.dumps({"label": "B", "key": cell.key}))
    with pytest.raises(ValueError, match=r"result\.json: its 'summary' entry is missing"):
        run_cell(cell, tmp_path, progress=False)
    done.write_text(json.dumps(_record("0123456789abcdef")))
    with pytest.raises(ValueError, match=f"key must be its cell's '{cell.key}'.*another cell"):
        run_cell(cell, tmp_path, progress=False)
    done.write_text("[1, 2")
    with pytest.raises(ValueError, match=r"cell record .*result\.json is not valid JSON"):
        run_cell(cell, tmp_path, progress=False)


def test_an_archived_record_that_does_not_hold_up_is_refused_before_it_is_restored(
    tmp_path: Path,
) -> None:
    cell = Cell("B", None, policy="zero", groups=2, trials=5)
    archived = tmp_path / "archive" / cell.key / "result.json"
    archived.parent.mkdir(parents=True)
    archived.write_text(json.dumps(_record(cell.key, n_trials=0)))
    with pytest.raises(ValueError, match=f"{re.escape(str(archived))}: summary\\.n_trials"):
        run_cell(cell, tmp_path / "run", progress=False, archive=tmp_path / "archive")
    assert not (tmp_path / "run" / "cells" / cell.key / "result.json").exists()
    assert not (tmp_path / "run" / "cells" / cell.key / "lock").exists()


def test_every_committed_cell_record_holds_up() -> None:
    records = sorted((ROOT / "results" / "cells").glob("*/result.json"))
    assert records
    for path in records:
        read_record(path, path.parent.name)


def test_a_study_resumes_only_under_its_own_settings(tmp_path: Path) -> None:
    cfg = TuneConfig(trials=1, timesteps=64, eval_episodes=2, base=TINY_TUNE, library_trial=False)
    check_study(cfg, tmp_path)
    assert json.loads((tmp_path / STUDY_FILE).read_text())["timesteps"] == 64
    check_study(replace(cfg, trials=5), tmp_path)  # a larger count of the same trials resumes
    for change, named in (
        ({"timesteps": 128}, "timesteps 64 (now 128)"),
        ({"base": {**TINY_TUNE, "env.scene.hole.clearance_mm": 0.5}}, "base {"),
        ({"eval_episodes": 4}, "eval_episodes 2 (now 4)"),
        ({"algo": "sac"}, 'algo "ppo" (now "sac")'),
    ):
        with pytest.raises(ValueError, match=re.escape(named)):
            check_study(replace(cfg, **change), tmp_path)
    # a study made before the record was kept: its tuning.json says how it was made
    older = tmp_path / "older"
    older.mkdir()
    (older / "tuning.json").write_text(
        json.dumps({"task": "insertion", "algo": "ppo", "timesteps": 64, "base": TINY_TUNE})
    )
    with pytest.raises(ValueError, match=re.escape("timesteps 64 (now 128)")):
        check_study(replace(cfg, timesteps=128), older)
    check_study(cfg, older)
    assert (older / STUDY_FILE).is_file()


def test_tune_into_a_study_of_another_budget_is_refused_in_one_line_before_any_trial(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.cli import main

    out = tmp_path / "study"
    sets = [a for k, v in TINY_TUNE.items() for a in ("--set", f"{k}={v}")]
    check_study(TuneConfig(trials=1, timesteps=64, base=TINY_TUNE), out)
    assert (
        main(["tune", "insertion", "--trials", "1", "--timesteps", "96", *sets, "--out", str(out)])
        == 2
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "timesteps 64 (now 96)" in err[0]
    assert not (out / "study.db").exists()


@pytest.mark.parametrize(
    ("sets", "named"),
    [
        (["foo=1"], "--set: unknown config key 'foo'; valid keys: algo, seed, timesteps"),
        (["ppo.n_steps=-1"], "--set: ppo.n_steps must be an integer >= 2"),
        (["seed=3"], "--set seed: the study sets algo, seed, timesteps"),
    ],
)
def test_tune_with_an_unknown_or_overridden_set_key_gets_one_line_and_no_study(
    sets: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.cli import main

    args = ["tune", "insertion", *(a for s in sets for a in ("--set", s))]
    assert main([*args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and named in err[0]
    assert not (tmp_path / "o" / "study.db").exists()


def _finished_run(tmp_path: Path, result: bool = True, best: bool = True) -> Path:
    """A training run folder around the shipped insertion model (no training)."""
    run = tmp_path / "run"
    shipped = task("insertion").bundled_model.parent
    if best:
        (run / "best").mkdir(parents=True)
        for name in ("model.zip", "vecnormalize.pkl"):
            shutil.copyfile(shipped / name, run / "best" / name)
    run.mkdir(exist_ok=True)
    config = {"command": "t", "git": "g", "versions": {}, "config": as_dict(TrainConfig())}
    (run / "config.json").write_text(json.dumps({"task": "insertion", **config}))
    if result:
        done = {"num_timesteps": 64, "wall_time_s": 1.0, "best_selection": {"success_rate": 1.0}}
        (run / "result.json").write_text(json.dumps(done))
    return run


def _contents(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.mark.parametrize(
    ("result", "best", "named"),
    [
        (False, True, r"run/result\.json is missing: .* is not a finished training run"),
        (True, False, r"has no selected model \(.*best/model\.zip is missing\)"),
    ],
)
def test_bundle_of_an_unfinished_run_is_refused_before_the_shipped_folder_is_touched(
    tmp_path: Path, result: bool, best: bool, named: str
) -> None:
    run = _finished_run(tmp_path, result=result, best=best)
    dest = tmp_path / "ship"
    shutil.copytree(task("insertion").bundled_model.parent, dest)
    before = _contents(dest)
    with pytest.raises(ValueError, match=named):
        bundle_run(run, seed=0, command="t", groups=1, trials=1, dest=dest, force=True)
    assert _contents(dest) == before
    assert not list(run.glob("bundle_*"))  # refused before any evaluation ran
    with pytest.raises(ValueError, match=named):
        bundle_policy(run, dest, {"config": {"env": {}}, "success_rate": 0.2}, "t")
    assert _contents(dest) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "ship"]  # no staging left


def test_a_bundle_replaces_every_shipped_file_or_none(tmp_path: Path) -> None:
    run = _finished_run(tmp_path)
    dest = tmp_path / "ship"
    shutil.copytree(task("insertion").bundled_model.parent, dest)
    (dest / "notes.txt").write_text("kept")
    before = _contents(dest)
    evaluation = {"config": {"env": {}}, "success_rate": 0.2, "n_trials": 5}
    (run / "best" / "model.zip").write_bytes(b"not a model")  # fails while it is being shipped
    with pytest.raises(ValueError, match=r"best/model\.zip is not a readable ppo model"):
        bundle_policy(run, dest, evaluation, "t")
    assert _contents(dest) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "ship"]
    shutil.copyfile(task("insertion").bundled_model, run / "best" / "model.zip")
    manifest = bundle_policy(run, dest, evaluation, "t")
    assert json.loads(manifest.read_text())["evaluation"]["success_rate"] == 0.2
    for name in ("model.zip", "vecnormalize.pkl", "manifest.json"):
        assert (dest / "previous" / name).read_bytes() == before[name]
    assert (dest / "notes.txt").read_text() == "kept"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run", "ship"]


def test_reproduce_from_another_folder_uses_the_repository_s_record_or_refuses(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.cli import commands, main

    seen: list[Path | None] = []

    def recorded(spec: Any, out: Path, **kwargs: Any) -> dict[str, Any]:
        seen.append(kwargs["archive"])
        raise KeyboardInterrupt  # stop before any cell: only the archive it was given counts

    monkeypatch.setattr(commands, "reproduce", recorded)
    monkeypatch.chdir(tmp_path)  # not the repository root: results/cells is not here
    assert main(["reproduce", "table4", "--cells", "c", "--out", "o"]) == 130
    assert seen == [ROOT / "results" / "cells"]
    capsys.readouterr()
    for args, named in (
        (["--archive", "results/cells"], "--archive results/cells: no such folder (from "),
        ([], "no record of finished cells at "),
    ):
        if not args:  # an installed package: no results/ beside it
            monkeypatch.setattr(archive, "REPOSITORY", tmp_path / "site-packages")
        assert main(["reproduce", "table4", "--cells", "c", "--out", "o", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and named in err[0] and "--archive none" in err[0]
    assert len(seen) == 1  # refused before any cell
    assert main(["reproduce", "table4", "--cells", "c", "--out", "o", "--archive", "none"]) == 130
    assert seen[-1] is None


UNSTABLE = """<mujoco><worldbody><body><joint name="j" type="hinge"/><geom size="0.1"/></body>
</worldbody><actuator><motor joint="j"/></actuator></mujoco>"""


def _unstable_steps() -> None:
    model = mujoco.MjModel.from_xml_string(UNSTABLE)
    data = mujoco.MjData(model)
    data.ctrl[0] = np.nan  # MuJoCo warns: "Nan, Inf or huge value in CTRL"
    for _ in range(3):
        mujoco.mj_step(model, data)


def test_mujoco_s_warnings_go_to_logging_not_to_a_log_file_in_the_working_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.chdir(tmp_path)
    with caplog.at_level(logging.WARNING, logger="peg_in_hole.mujoco"):
        _unstable_steps()  # the package's import installed the route
    assert list(tmp_path.iterdir()) == []
    assert any("Nan, Inf or huge value in CTRL" in r.getMessage() for r in caplog.records)
    try:  # without the route MuJoCo writes the file: the check above can fail
        mujoco.set_mju_user_warning(None)
        _unstable_steps()
        assert (tmp_path / "MUJOCO_LOG.TXT").is_file()
    finally:
        route_mujoco_warnings()


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ('{"task": "insertion"}', "holds no 'keys' object"),
        ('{"keys": ', "is not valid JSON"),
    ],
)
def test_a_broken_tuned_configuration_is_refused_naming_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str, named: str
) -> None:
    from peg_in_hole.experiments import specs

    monkeypatch.setattr(specs, "TUNED_DIR", tmp_path)
    (tmp_path / "insertion_sac.json").write_text(text)
    with pytest.raises(ValueError, match=f"tuned configuration .*insertion_sac.json.* {named}"):
        specs.tuned("insertion", "sac")
