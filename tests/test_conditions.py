"""The conditions table (``peg-in-hole reproduce conditions``): its cells, its writer and its
refused cells."""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from peg_in_hole.config import as_dict, override
from peg_in_hole.envs.registry import system_config, system_of, task
from peg_in_hole.experiments.cells import Spec
from peg_in_hole.experiments.conditions import (
    CLEARANCES_MM,
    MATERIALS,
    SHAPES,
    TASKS,
    condition_rows,
    conditions,
    label,
    refusal,
    reproduce_conditions,
    scenario,
    target_force_n,
    unmatched_paper_cases,
    write_conditions,
)
from peg_in_hole.experiments.paper import TABLE_8, TABLE_10
from peg_in_hole.experiments.robustness import TABLE_8_CASES
from peg_in_hole.experiments.specs import SPECS
from peg_in_hole.systems import system

NARROW_WALL = (("scene.hole.wall_mm", 2.0),)
"""A wall no peg's touch-off fits beside the mouth: the assembly's env refuses it."""


@pytest.mark.parametrize("quick", [False, True])
def test_the_spec_holds_every_condition_for_both_tasks_under_the_robust_system(
    quick: bool,
) -> None:
    spec = SPECS["conditions"](quick)
    assert len(spec.cells) == 72 and len({c.key for c in spec.cells}) == 72
    wanted = itertools.product(TASKS, SHAPES, CLEARANCES_MM, MATERIALS)
    assert [c.label for c in spec.cells] == [label(*where) for where in wanted]
    for cell, (name, shape, clearance, material) in zip(
        spec.cells, itertools.product(TASKS, SHAPES, CLEARANCES_MM, MATERIALS), strict=True
    ):
        assert cell.train is None and cell.policy == "bundled" and cell.task == name
        assert (cell.groups, cell.trials) == (1, 10 if quick else 50)
        env = dict(cell.env)
        for skill in system("robust").skills:  # every skill of the default system is on
            assert all(env[k] == v for k, v in skill.keys_in(name).items()), skill.name
        config = override(task(name).config_class(), env)
        # what `evaluate NAME --randomize --set ...` runs
        assert config == system_config(name, "robust", scenario(shape, clearance, material))
        assert system_of(config) == "robust"
        assert config.scene.peg.shape == shape
        assert config.scene.hole.clearance_mm == clearance
        assert config.scene.contact.material == MATERIALS[material]
        assert as_dict(config.randomize)["friction_scale"] != (1.0, 1.0)  # randomized


def test_tables_8_and_10_sit_beside_their_cells_in_both_tasks() -> None:
    spec = conditions()
    for name in TASKS:
        for case in TABLE_8_CASES:  # "triangle, 0.5 mm, aluminium": the same words
            assert spec.paper[f"{name}: {case}"] == TABLE_8[case]
        assert spec.paper[label(name, "square", 1.0, "aluminium")] == TABLE_10["square, 1.0 mm"]
    assert len(spec.paper) == 2 * (len(TABLE_8) + 2)
    assert len(unmatched_paper_cases()) == 2  # Table 10's cylinders at 0.204 and 0.44 mm


def test_the_force_target_is_looser_at_the_tightest_fit() -> None:
    assert [target_force_n(c) for c in CLEARANCES_MM] == [30.0, 30.0, 30.0, 50.0]


def _summary(success: float, force: float, assembly: bool) -> dict[str, Any]:
    stages = {"search_success_rate": 1.0, "insertion_success_rate": success} if assembly else {}
    return {
        "n_trials": 10,
        "system": "robust",
        "success_rate": success,
        "time_s": {"mean": 4.2},
        "max_force_n": {"p95": force},
        "max_torque_nm": {"p95": 1.5},
        **stages,
    }


def test_the_writer_makes_the_table_then_the_heat_map_from_a_few_results(tmp_path: Path) -> None:
    spec = conditions(quick=True)
    by = {c.label: c for c in spec.cells}
    met = by["assembly: triangle, 0.5 mm, aluminium"]
    tight = by["assembly: cylinder, 0.1 mm, nylon"]
    forced = by["insertion: cylinder, 1 mm, steel"]
    refused = by["assembly: square, 1 mm, steel"]
    summaries = {
        met.key: _summary(1.0, 25.0, assembly=True),
        tight.key: _summary(1.0, 45.0, assembly=True),  # under 50 N at 0.1 mm
        forced.key: _summary(0.9, 45.0, assembly=False),
    }
    rows = condition_rows(spec, summaries, {refused.key: "task.touch_off: does not fit"})
    assert [r["label"] for r in rows] == [
        "assembly: cylinder, 0.1 mm, nylon",
        "assembly: square, 1 mm, steel",
        "assembly: triangle, 0.5 mm, aluminium",
        "insertion: cylinder, 1 mm, steel",
    ]
    report = {"git": "abc123", "machine": "here", "versions": {}, "rows": [], "cells": []}
    data = write_conditions(spec, rows, tmp_path, True, report)
    text = (tmp_path / "conditions.md").read_text()
    assert "| triangle | 0.5 mm | aluminium | 10 | 100.0% | 100.0% | 100.0% |" in text
    assert "99.0% (Table 8) | yes |" in text
    assert "| cylinder | 0.1 mm | nylon |" in text and "| – | yes |" in text
    assert "| no: success, force |" in text
    assert "| refused: task.touch_off: does not fit |" in text
    assert "2 of 2 cells run meet the targets; 1 refused." in text
    assert "Made by `peg-in-hole reproduce conditions --quick" in text
    assert json.loads((tmp_path / "conditions.json").read_text()) == json.loads(json.dumps(data))
    assert data["conditions"][1]["refused"] == "task.touch_off: does not fit"
    assert (tmp_path / "conditions.png").stat().st_size > 10_000


def test_a_refused_cell_is_reported_with_its_reason_and_the_others_run(tmp_path: Path) -> None:
    spec = conditions(quick=True)
    by = {c.label: c for c in spec.cells}
    narrow = by["assembly: cylinder, 1 mm, aluminium"]
    narrow = replace(narrow, env=narrow.env + NARROW_WALL)
    ran = replace(by["insertion: cylinder, 1 mm, aluminium"], trials=2)
    assert refusal(ran) is None
    why = refusal(narrow)
    assert why is not None and "\n" not in why and "wall" in why
    small = Spec("conditions", spec.title, (narrow, ran), {})
    data = reproduce_conditions(
        small, tmp_path / "out", quick=True, cells_root=tmp_path, progress=False
    )
    assert [c["refused"] for c in data["cells"]] == [why, None]
    assert [r["refused"] for r in data["conditions"]] == [why, None]
    assert data["conditions"][1]["trials"] == 2 and data["conditions"][1]["system"] == "robust"
    assert not (tmp_path / "cells" / narrow.key).exists()  # never started
    assert f"refused: {why}" in (tmp_path / "out" / "conditions.md").read_text()
    assert (tmp_path / "out" / "conditions.png").is_file()


def test_reproduce_conditions_runs_the_conditions_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.cli import commands, main

    seen: list[str] = []

    def recorded(spec: Spec, out: Path, **kwargs: Any) -> dict[str, Any]:
        seen.append(spec.name)
        (out / f"{spec.name}.md").parent.mkdir(parents=True, exist_ok=True)
        (out / f"{spec.name}.md").write_text("the table\n")
        return {"cells": []}

    monkeypatch.setattr(commands, "reproduce_conditions", recorded)
    args = ["--quick", "--out", str(tmp_path / "o"), "--cells", str(tmp_path), "--archive", "none"]
    assert main(["reproduce", "conditions", *args]) == 0
    assert seen == ["conditions"] and "the table" in capsys.readouterr().out
