"""The Ray backend of reproduce: the same cells, keys and results as the local one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from peg_in_hole.experiments.backends import check_backend, compute_on_ray, dependencies
from peg_in_hole.experiments.cells import CELL_REF, Cell
from peg_in_hole.experiments.runner import run_cell
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.io import read_json

# Two quick cells: built-in policies, nothing to train, 1 group of 2 trials each.
CELLS = (
    Cell("force control alone", None, policy="zero", groups=1, trials=2),
    Cell("adaptive impedance", None, policy="impedance", groups=1, trials=2),
)
# What differs between two computations of the same cell: the machine's clock.
CLOCK = {"figures", "trials_file", "git", "versions", "wall_s"}


def _result(root: Path, cell: Cell) -> dict[str, Any]:
    out: dict[str, Any] = read_json(root / "cells" / cell.key / "result.json")
    return {k: v for k, v in out["summary"].items() if k not in CLOCK}


def test_two_cells_on_a_local_ray_cluster_equal_the_local_backends(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    for cell in CELLS:
        run_cell(cell, local, progress=False)
    seen: list[str] = []
    left = compute_on_ray(CELLS, on_ray, run_cell, num_cpus=2, on_cell=seen.append)
    assert left == []
    assert sorted(seen) == sorted(c.key for c in CELLS)  # one task a cell, same keys
    for cell in CELLS:
        assert _result(on_ray, cell) == _result(local, cell)
    # cached cells are not computed again
    assert compute_on_ray(CELLS, on_ray, run_cell, num_cpus=2, on_cell=seen.append) == []
    assert len(seen) == len(CELLS)


def test_a_cell_that_fails_on_ray_is_named_in_one_line(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    broken = Cell("broken", None, policy=str(tmp_path / "missing.zip"), groups=1, trials=1)
    with pytest.raises(
        ValueError, match=f"cell {broken.key} \\('broken'\\) failed on Ray: ValueError: policy"
    ):
        compute_on_ray([broken], tmp_path, run_cell, num_cpus=1)


def test_a_cell_that_trains_on_another_cells_policy_depends_on_it() -> None:
    spec = SPECS["phased"](True)
    search, insertion, staged = spec.cells[:3]
    assert dependencies(search) == set()
    assert dependencies(insertion) == {search.key}
    assert dependencies(staged) == {search.key, insertion.key}


def test_a_dependency_neither_cached_nor_in_the_run_is_refused(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    orphan = Cell("orphan", None, policy=f"{CELL_REF}{'0' * 16}", groups=1, trials=1)
    with pytest.raises(ValueError, match="neither cached nor part of this run"):
        compute_on_ray([orphan], tmp_path, run_cell)


@pytest.mark.parametrize(
    ("backend", "address", "match"),
    [("dask", None, "--backend must be one of"), ("local", "auto", "needs --backend ray")],
)
def test_bad_backend_options_get_one_clear_line(
    backend: str, address: str | None, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        check_backend(backend, address)
