"""The committed record of finished cells: a grid is remade on a machine that never trained it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_runner import TINY  # the tiny training budget the runner's tests use

import peg_in_hole.experiments.runner as runner
from peg_in_hole.agents import TrainConfig
from peg_in_hole.config import override
from peg_in_hole.experiments.archive import MARK, TICK_STRIDE, restore, store, thin_trials
from peg_in_hole.experiments.cells import resolve
from peg_in_hole.experiments.protocol import EvalConfig, run_trials
from peg_in_hole.experiments.runner import Cell, Spec, reproduce, run_cell
from peg_in_hole.experiments.trials import load_trials, save_trials


def two_rows() -> Spec:
    trained = Cell("A", override(TrainConfig(), {**TINY, "seed": 3}), groups=1, trials=2)
    return Spec(
        "demo", "two rows", (trained, Cell("B", None, policy="scripted", groups=1, trials=2))
    )


def test_a_grid_is_remade_from_the_archive_alone_on_a_machine_that_never_ran_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec, archive = two_rows(), tmp_path / "archive"
    first = reproduce(spec, tmp_path / "one", progress=False, archive=archive)
    kept = sorted(p.name for p in archive.iterdir())
    assert kept == sorted(c.key for c in spec.cells)
    trained = archive / spec.cells[0].key
    assert (trained / "train" / "monitor" / "train.monitor.csv").is_file()
    assert not list(trained.rglob("*.zip")) and not list(trained.rglob("*.pkl"))  # no models

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("an archived cell was computed again")

    monkeypatch.setattr(runner, "train", never)
    monkeypatch.setattr(runner, "evaluate", never)
    again = reproduce(spec, tmp_path / "two", progress=False, archive=archive)
    assert again["rows"] == first["rows"]  # success, steps, forces, steps to 90% alike
    assert [c["restored"] for c in first["cells"]] == [False, False]
    assert [c["restored"] for c in again["cells"]] == [True, True]  # the table says so
    figures = sorted(p.name for p in (tmp_path / "two").glob("*.png"))
    assert figures == sorted(p.name for p in (tmp_path / "one").glob("*.png"))
    assert (tmp_path / "two" / "cells" / spec.cells[0].key / MARK).is_file()
    with pytest.raises(ValueError, match="restored from the archive without its model"):
        resolve(f"cell:{spec.cells[0].key}", tmp_path / "two")


def test_a_cell_is_archived_once_and_only_when_finished(tmp_path: Path) -> None:
    cells, archive = tmp_path / "cells", tmp_path / "archive"
    unfinished = cells / "0123456789abcdef"
    (unfinished / "train").mkdir(parents=True)
    assert store(unfinished, archive) is None and not archive.exists()
    cell = Cell("B", None, policy="scripted", groups=1, trials=2)
    run_cell(cell, tmp_path, progress=False, archive=archive)
    record = archive / cell.key / "result.json"
    before = record.read_text()
    (cells / cell.key / "result.json").write_text(json.dumps({"changed": True}))
    assert store(cells / cell.key, archive) is None and record.read_text() == before
    # a restored cell is never archived back, and a finished one is never overwritten
    assert not restore(cell.key, archive, cells)
    (cells / cell.key / "result.json").unlink()
    assert restore(cell.key, archive, cells)
    assert (cells / cell.key / "result.json").read_text() == before


def test_thinned_trials_keep_every_outcome_and_each_trials_last_tick(tmp_path: Path) -> None:
    trials = run_trials(EvalConfig(policy="scripted", groups=1, trials=3, seed=8), progress=False)
    full = save_trials(trials, tmp_path / "full.npz")
    thin = load_trials(thin_trials(full, tmp_path / "thin.npz"))
    for a, b in zip(trials, thin, strict=True):
        assert (a.success, a.steps, a.max_force_n, a.start_offset_mm) == (
            b.success,
            b.steps,
            b.max_force_n,
            b.start_offset_mm,
        )
        n = len(a.time)
        assert len(b.time) == len(range(0, n, TICK_STRIDE)) + ((n - 1) % TICK_STRIDE != 0)
        np.testing.assert_allclose(b.position_mm[-1], a.position_mm[-1], rtol=1e-6)
        np.testing.assert_allclose(b.position_mm[1], a.position_mm[TICK_STRIDE], rtol=1e-6)
    assert (tmp_path / "thin.npz").stat().st_size < (tmp_path / "full.npz").stat().st_size / 5


def test_the_ray_backend_gets_only_the_cells_the_record_lacks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec, archive = two_rows(), tmp_path / "archive"
    run_cell(spec.cells[1], tmp_path / "one", progress=False, archive=archive)  # B is recorded
    seen: list[list[bool]] = []

    def fake_ray(cells: tuple[Cell, ...], root: Path, run: object, address: str | None) -> None:
        # what the Ray tasks would skip: every cell already finished in the cache
        seen.append([(root / "cells" / c.key / "result.json").is_file() for c in cells])
        for cell in cells:
            run_cell(cell, root, progress=False)

    monkeypatch.setattr(runner, "compute_on_ray", fake_ray)
    reproduce(spec, tmp_path / "two", progress=False, backend="ray", archive=archive)
    assert seen == [[False, True]]  # A is computed, B was restored before the tasks were made
