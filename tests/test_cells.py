"""A cell's cache key (the hash of its key schema and its whole config) and the committed records
filed under today's keys."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

import peg_in_hole.envs.registry as registry
import peg_in_hole.experiments.cells as cells
import peg_in_hole.experiments.runner as runner
from peg_in_hole.agents import TrainConfig
from peg_in_hole.config import as_dict, derived, flatten, override
from peg_in_hole.experiments.cells import Cell
from peg_in_hole.experiments.records import read_record
from peg_in_hole.experiments.runner import run_cell
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.systems import system

RESULTS = Path(__file__).resolve().parent.parent / "results"


def _other(value: Any) -> Any:
    """Another value of a config leaf's type (None: the leaf has no other to give)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float, str)):
        return value + (1 if not isinstance(value, str) else "x")
    if isinstance(value, (list, tuple)) and value:
        first = _other(value[0])
        return None if first is None else [first, *value[1:]]
    return 0.5 if value is None else None


def test_the_key_hashes_the_schema_and_the_whole_cell(monkeypatch: pytest.MonkeyPatch) -> None:
    cell = Cell("PPO", TrainConfig())
    data = {k: v for k, v in as_dict(cell).items() if k != "label"}
    data.update(schema=cells.CELL_KEY_SCHEMA, evaluated_env=as_dict(cell.evaluated_env()))
    blob = json.dumps(data, sort_keys=True, default=str).encode()
    assert cell.key == hashlib.sha256(blob).hexdigest()[:16]  # nothing left out at any value
    monkeypatch.setattr(cells, "CELL_KEY_SCHEMA", cells.CELL_KEY_SCHEMA + 1)
    assert cell.key != hashlib.sha256(blob).hexdigest()[:16]


def test_the_key_changes_with_every_field_of_the_config() -> None:
    cell = Cell("PPO", TrainConfig())
    assert cell.train is not None
    changed = [replace(cell, groups=4), replace(cell, trials=3), replace(cell, seed=1)]
    for key, value in flatten(as_dict(cell.train)).items():
        other = _other(value)
        if other is not None and derived(key) is None:  # a derived key follows its source
            changed.append(replace(cell, train=override(cell.train, {key: other})))
    assert len({cell.key, *(c.key for c in changed)}) == len(changed) + 1
    layout = cells.as_dict

    def with_an_option(obj: object) -> dict[str, Any]:
        data: dict[str, Any] = layout(obj)
        if obj is cell:  # an option added to the config, at whatever value
            data["train"]["env"]["task"]["new_option"] = False
        return data

    before = cell.key
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(cells, "as_dict", with_an_option)
        assert cell.key != before


def test_an_untrained_cells_key_holds_the_env_it_is_evaluated_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    cell = Cell("impedance", None, policy="impedance", env=(("scene.hole.clearance_mm", 0.3),))
    before = cell.key
    spec = registry.TASKS["insertion"]
    default = override(spec.config_class(), {"scene.hole.chamfer_mm": 1.0})
    monkeypatch.setitem(registry.TASKS, "insertion", replace(spec, config_class=lambda: default))
    paper = system("paper").keys("insertion")  # an untrained cell runs the paper's method
    expected = override(default, {**paper, "scene.hole.clearance_mm": 0.3})
    assert cell.evaluated_env() == expected
    assert cell.key != before  # a changed default is a new cell


@pytest.fixture(scope="module")
def spec_keys() -> set[str]:
    return {c.key for make in SPECS.values() for c in make(False).cells}


def test_every_committed_record_is_a_spec_cells_under_its_key(spec_keys: set[str]) -> None:
    # a config change makes new keys: the records are then re-filed (git mv results/cells/OLD
    # results/cells/NEW, the keys inside them replaced), or their tables would train again
    for folder in sorted((RESULTS / "cells").iterdir()):
        assert folder.name in spec_keys, f"{folder}: no cell of today's specs has this key"
        read_record(folder / "result.json", folder.name)


def test_a_refiled_record_is_found_without_computing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cell = SPECS["table6"](False).cells[0]

    def refuse(*args: object) -> None:
        raise AssertionError(f"cell {cell.key} computed: its record was not found")

    monkeypatch.setattr(runner, "_compute", refuse)
    result = run_cell(cell, tmp_path, progress=False, archive=RESULTS / "cells")
    committed = json.loads((RESULTS / "cells" / cell.key / "result.json").read_text())
    assert result == committed and result["key"] == cell.key
