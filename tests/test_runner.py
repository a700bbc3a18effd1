"""The experiment runner: specs build, cache keys track configs, finished cells are not redone."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import peg_in_hole.experiments.runner as runner
from peg_in_hole.agents import TrainConfig
from peg_in_hole.agents.training import default_train_config
from peg_in_hole.config import override
from peg_in_hole.experiments.cells import row_settings
from peg_in_hole.experiments.comparison import seed_curves, trials_by_row, write_comparison
from peg_in_hole.experiments.protocol import EvalConfig, run_trials
from peg_in_hole.experiments.runner import Cell, Spec, reproduce, run_cell
from peg_in_hole.experiments.specs import SPECS, TUNED_DIR
from peg_in_hole.experiments.trials import load_trials, save_trials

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
    # the grid, the ablation and the tuning study's check go beyond the paper
    assert spec.paper or name in ("grid", "ablation", "ddpg_study")
    assert set(spec.paper) <= {c.label for c in spec.cells}
    budgets = {  # training steps per row: (full, --quick)
        "phased: search skill": (10_000, 2_000),
        "phased: insertion skill": (15_000, 3_000),
        "unphased learning (assembly)": (25_000, 5_000),
    }
    default = (20_000, 6_000) if name == "table11" else (30_000, 12_000)
    trained = [c for c in spec.cells if c.train is not None]
    # Tables 6, 8, 9, 10, the grid, the conditions table and the ablation run shipped policies
    untrained = ("table6", "table8", "table9", "table10", "grid", "conditions", "ablation")
    assert bool(trained) == (name not in untrained)
    for c in trained:
        full, short = budgets.get(c.label, default)
        assert c.train is not None and c.train.timesteps == (short if quick else full), c.label


def test_table4_has_five_tuned_seeds_per_algorithm_and_the_impedance_row() -> None:
    spec = SPECS["table4"](False)
    labels = [c.label for c in spec.cells]
    for algo in ("PPO", "DDPG", "SAC", "TD3"):
        assert labels.count(algo) == 5
        cells = [c for c in spec.cells if c.label == algo and c.train is not None]
        assert [c.train.seed for c in cells] == [1, 2, 3, 4, 5]
        tuned = json.loads((TUNED_DIR / f"insertion_{algo.lower()}.json").read_text())["keys"]
        for cell in cells:  # the tuned keys are set already: setting them again changes nothing
            assert cell.train is not None and override(cell.train, tuned) == cell.train
            assert (cell.train.timesteps, cell.train.eval_every) == (30_000, 1_000)
        assert row_settings(spec)[algo]["timesteps"] == 30_000  # shown under the table
    assert labels.count("Adaptive impedance control") == 1
    assert labels.count("Force control alone (zero action)") == 1  # the floor, not a paper row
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
    # the table names the command that made it, the checkout and the machine class
    made = f"Made by `peg-in-hole reproduce demo --out {tmp_path}` at {report['git']} on "
    assert made + f"{report['machine']}." in table


def test_a_cell_locked_by_a_live_process_is_left_to_it_and_a_dead_ones_lock_is_taken_over(
    tmp_path: Path,
) -> None:
    import socket
    import subprocess

    cell = Cell("B", None, policy="scripted", groups=1, trials=2)
    folder = tmp_path / "cells" / cell.key
    folder.mkdir(parents=True)
    holder = subprocess.Popen(["sleep", "30"])
    try:
        (folder / "lock").write_text(f"{socket.gethostname()} {holder.pid}")
        with pytest.raises(runner.CellBusyError, match=str(holder.pid)):
            run_cell(cell, tmp_path, progress=False)
    finally:
        holder.kill()
        holder.wait()
    result = run_cell(cell, tmp_path, progress=False)  # its holder is gone: the lock is stale
    assert result["label"] == "B"
    assert not (folder / "lock").exists()


def test_two_reproduce_runs_share_cells_and_the_second_waits_for_the_first(
    tmp_path: Path,
) -> None:
    import socket
    import subprocess
    import threading

    cells = (
        Cell("A", None, policy="zero", groups=1, trials=2),
        Cell("B", None, policy="scripted", groups=1, trials=2),
    )
    spec = Spec("demo", "two cells", cells)
    first = tmp_path / "cells" / cells[0].key
    first.mkdir(parents=True)
    holder = subprocess.Popen(["sleep", "30"])
    (first / "lock").write_text(f"{socket.gethostname()} {holder.pid}")

    def other_process_finishes() -> None:  # what the lock's holder would do
        run_cell(cells[0], tmp_path / "elsewhere", progress=False)
        done = (tmp_path / "elsewhere" / "cells" / cells[0].key / "result.json").read_text()
        partial = first / "result.json.tmp"
        partial.write_text(done)
        partial.replace(first / "result.json")  # atomically, as run_cell writes it
        holder.kill()
        holder.wait()

    worker = threading.Timer(0.5, other_process_finishes)
    worker.start()
    report = reproduce(spec, tmp_path / "out", progress=False, cells_root=tmp_path, poll_s=0.2)
    worker.join()
    assert [r["label"] for r in report["rows"]] == ["A", "B"]
    assert (tmp_path / "cells" / cells[1].key / "result.json").is_file()


def test_saved_trials_read_back_equal(tmp_path: Path) -> None:
    trials = run_trials(EvalConfig(policy="scripted", groups=2, trials=2, seed=5), progress=False)
    back = load_trials(save_trials(trials, tmp_path / "trials.npz"))
    assert len(back) == len(trials) == 4
    for a, b in zip(trials, back, strict=True):
        for name in (
            "group",
            "index",
            "seed",
            "success",
            "steps",
            "max_force_n",
            "start_offset_mm",
        ):
            assert getattr(a, name) == getattr(b, name)
        for name in ("time", "position_mm", "wrench"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_cell_killed_before_its_first_checkpoint_starts_over(tmp_path: Path) -> None:
    cell = tiny_cell()
    partial = tmp_path / "cells" / cell.key / "train"
    partial.mkdir(parents=True)
    (partial / "config.json").write_text("{}")  # what a run killed in its first minutes leaves
    (partial / "stale.txt").write_text("")
    result = run_cell(cell, tmp_path, progress=False)
    assert 0.0 <= result["summary"]["success_rate"] <= 1.0
    assert not (partial / "stale.txt").exists()


def test_comparison_figures_come_from_the_cells_records(tmp_path: Path) -> None:
    spec = Spec(
        "demo",
        "two rows",
        (tiny_cell("A", 0), Cell("B", None, policy="scripted", groups=1, trials=2)),
    )
    reproduce(spec, tmp_path, progress=False)
    rows = trials_by_row(spec, tmp_path)
    assert [len(rows[k]) for k in ("A", "B")] == [2, 2]
    written = write_comparison(spec, tmp_path, tmp_path / "figs", curves=("A",))
    assert [p.name for p in written] == [
        "demo_fig13_steps_force.png",
        "demo_fig14_trajectories.png",
        "demo_fig12_curves.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in written)
    table = (tmp_path / "demo.md").read_text()  # the trained row's settings under the table
    assert "### Training settings" in table and "| A | " in table and "`n_envs=1`" in table
    assert "| B |" not in table.split("### Training settings")[1]  # B is not trained


def test_a_seed_curve_is_the_moving_rate_against_environment_steps() -> None:
    episodes = [
        {"l": 10.0, "r": 1.0, "is_success": 0.0},
        {"l": 10.0, "r": 3.0, "is_success": 1.0},
        {"l": 5.0, "r": 5.0, "is_success": 1.0},
        {"l": 20.0, "r": 7.0, "is_success": 0.0},
    ]
    x, curves = seed_curves(episodes, step_s=0.1, window=2)
    assert x.tolist() == [20, 25, 45]
    assert curves["success"].tolist() == [0.5, 1.0, 0.5]
    assert curves["reward"].tolist() == [2.0, 4.0, 6.0]
    assert np.allclose(curves["time"], [1.0, 0.75, 1.25])


def test_a_search_cell_trains_and_runs_the_search_protocol(tmp_path: Path) -> None:
    changes = {**TINY, "env.task.observation": "force-position", "env.task.max_steps": 5}
    cell = Cell("search", override(default_train_config("search"), changes), groups=1, trials=2)
    result = run_cell(cell, tmp_path, progress=False)
    summary = result["summary"]
    assert summary["task"] == "search" and summary["n_trials"] == 2
    assert (tmp_path / "cells" / cell.key / "eval" / "trials.npz").is_file()


@pytest.fixture(scope="module")
def quick_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("quick")  # shared: Fig. 15's first cell is Table 4's


def shrunk(cell: Cell) -> Cell:
    """``cell`` with its training cut to ``TINY``'s budget and its evaluation to 1×2 trials,
    every other key (task, observation, algorithm, reward, scene) as the spec has it."""
    if cell.train is None:
        return replace(cell, groups=1, trials=2)
    changes: dict[str, object] = {k: v for k, v in TINY.items() if not k.startswith("ppo.")}
    if cell.train.algo == "ppo":
        changes.update({k: v for k, v in TINY.items() if k.startswith("ppo.")})
    else:
        changes["off_policy.learning_starts"] = 64
    return replace(cell, train=override(cell.train, changes), groups=1, trials=2)


@pytest.mark.parametrize("whole", [False, pytest.param(True, marks=pytest.mark.slow)])
@pytest.mark.parametrize("name", sorted(SPECS))
def test_the_quick_variant_runs_a_cell_end_to_end(name: str, whole: bool, quick_root: Path) -> None:
    # the quick variant's first cell on a tiny budget (in CI) or on its whole one (slow): the
    # spec's configuration runs through training, selection and the evaluation protocol
    cell = SPECS[name](True).cells[0]
    cell = cell if whole else shrunk(cell)
    result = run_cell(cell, quick_root, progress=False)
    summary = result["summary"]
    assert summary["n_trials"] == cell.groups * cell.trials and 0 <= summary["success_rate"] <= 1
    if cell.train is not None:
        assert (quick_root / "cells" / cell.key / "train" / "best" / "model.zip").is_file()


def test_a_cell_shared_with_another_spec_takes_this_specs_label(tmp_path: Path) -> None:
    cell = Cell("scripted in spec A", None, policy="scripted", groups=1, trials=2)
    reproduce(Spec("a", "first", (cell,)), tmp_path / "a", progress=False, cells_root=tmp_path)
    renamed = replace(cell, label="scripted in spec B")
    report = reproduce(
        Spec("b", "second", (renamed,), {"scripted in spec B": 1.0}),
        tmp_path / "b",
        progress=False,
        cells_root=tmp_path,
    )
    assert [r["label"] for r in report["rows"]] == ["scripted in spec B"]
    assert report["rows"][0]["paper_success"] == 1.0


RESULTS = Path(__file__).resolve().parent.parent / "results"
RESPECIFIED: set[str] = set()
"""Specs changed on purpose since their committed tables were made (tuned algorithms, five
seeds a row, the paper's 30,000-step budget: issue 16): their committed cells are not today's
until the tables are made again, and then they leave this set."""


@pytest.mark.parametrize("name", sorted(SPECS))
def test_the_committed_results_cells_keep_their_cache_keys(name: str) -> None:
    # The cells the committed tables were made from are today's cells, under today's keys.
    path = RESULTS / name / f"{name}.json"
    if not path.is_file():
        pytest.skip(f"no committed {name} table yet")
    if name in RESPECIFIED:
        pytest.skip(f"{name}'s spec changed on purpose; its committed table is not remade yet")
    committed = [
        {"label": c["label"], "key": c["key"]} for c in json.loads(path.read_text())["cells"]
    ]
    now = [{"label": c.label, "key": c.key} for c in SPECS[name](False).cells]
    assert now[: len(committed)] == committed  # rows added later come after the committed ones
