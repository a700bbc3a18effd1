"""The experiment runner: specs build, cache keys track configs, finished cells are not redone."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

import peg_in_hole.experiments.runner as runner
from peg_in_hole.agents import TrainConfig
from peg_in_hole.config import override
from peg_in_hole.experiments.runner import SPECS, Cell, Spec, reproduce, run_cell

TINY = {
    "n_envs": 1,
    "timesteps": 256,
    "ppo.n_steps": 128,
    "ppo.n_epochs": 1,
    "eval_every": 128,
    "eval_episodes": 2,
    "checkpoint_every": 128,
}


def tiny_cell(label: str = "PPO", seed: int = 0, algo: str = "ppo") -> Cell:
    changes = {**TINY, "seed": seed, "algo": algo, "off_policy.learning_starts": 64}
    return Cell(label, override(TrainConfig(), changes), groups=1, trials=2)


@pytest.mark.parametrize("name", sorted(SPECS))
@pytest.mark.parametrize("quick", [False, True])
def test_every_spec_builds_with_distinct_cells(name: str, quick: bool) -> None:
    spec = SPECS[name](quick)
    keys = [c.key for c in spec.cells]
    assert len(set(keys)) == len(keys)
    assert spec.paper and set(spec.paper) <= {c.label for c in spec.cells}
    trained = [c for c in spec.cells if c.train is not None]
    assert trained and all(c.train.timesteps == (12_000 if quick else 200_000) for c in trained)


def test_table4_has_two_seeds_per_algorithm_and_the_impedance_row() -> None:
    spec = SPECS["table4"](False)
    labels = [c.label for c in spec.cells]
    for algo in ("PPO", "DDPG", "SAC", "TD3"):
        assert labels.count(algo) == 2
    assert labels.count("Adaptive impedance control") == 1
    assert spec.paper["PPO"] == pytest.approx(0.992)


def test_cache_key_follows_the_config_and_nothing_else() -> None:
    cell = tiny_cell()
    assert cell.key == tiny_cell().key
    assert replace(cell, label="renamed").key == cell.key
    assert replace(cell, trials=3).key != cell.key
    assert tiny_cell(seed=1).key != cell.key
    assert cell.train is not None
    changed = override(cell.train, {"env.scene.hole.clearance_mm": 0.5})
    assert replace(cell, train=changed).key != cell.key


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_a_cell_runs_end_to_end_and_is_cached(
    algo: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cell = tiny_cell(algo=algo)
    result = run_cell(cell, tmp_path, progress=False)
    assert 0.0 <= result["summary"]["success_rate"] <= 1.0
    assert (tmp_path / "cells" / cell.key / "result.json").is_file()

    def no_training(*args: object, **kwargs: object) -> None:
        raise AssertionError("a finished cell was trained again")

    monkeypatch.setattr(runner, "train", no_training)
    assert run_cell(cell, tmp_path, progress=False) == result


def test_a_killed_run_resumes_without_redoing_finished_cells(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = Spec(
        "demo",
        "two cells",
        (tiny_cell("A", 0), Cell("B", None, policy="scripted", groups=1, trials=2)),
        {"A": 0.5},
    )

    def killed(done: int, total: int) -> None:
        if done == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reproduce(spec, tmp_path, progress=False, on_cell=killed)
    assert (tmp_path / "cells" / spec.cells[0].key / "result.json").is_file()
    assert not (tmp_path / "cells" / spec.cells[1].key / "result.json").exists()

    calls = []
    real = runner.train
    monkeypatch.setattr(runner, "train", lambda *a, **k: calls.append(a) or real(*a, **k))
    report = reproduce(spec, tmp_path, progress=False)
    assert calls == []  # cell A came from its cache, cell B needs no training
    assert [r["label"] for r in report["rows"]] == ["A", "B"]
    table = (tmp_path / "demo.md").read_text()
    assert "| A | 1 |" in table and "50.0%" in table
