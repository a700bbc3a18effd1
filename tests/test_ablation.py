"""The leave-one-out spec: each row is the robust system less exactly one part."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from peg_in_hole.config import as_dict, flatten
from peg_in_hole.envs.registry import TaskSpec, system_of
from peg_in_hole.experiments.ablation import (
    CONDITIONS,
    NEEDS,
    POLICY,
    SCENARIO,
    WHOLE,
    ablation,
    ablation_figure,
    condition_label,
)
from peg_in_hole.experiments.conditions import scenario
from peg_in_hole.systems import SYSTEMS


def _flat(cell: Any) -> dict[str, Any]:
    return flatten(as_dict(cell.evaluated_env()))


def test_each_row_leaves_out_one_part_of_the_whole() -> None:
    spec = replace(ablation(), cells=tuple(c for c in ablation().cells if " · " not in c.label))
    whole = next(c for c in spec.cells if c.label == WHOLE)
    assert system_of(whole.evaluated_env()) == "robust" and whole.policy == POLICY
    base = _flat(whole)
    skills = [s for s in SYSTEMS["robust"].skills if s.keys_in("assembly")]
    less = {c.label.split(" ")[1]: c for c in spec.cells if c.label.startswith("less ")}
    assert set(less) == {s.name for s in skills}
    for skill in skills:
        cell = less[skill.name]
        off = skill.keys_in("assembly", on=False)
        for other in NEEDS.get(skill.name, ()):
            off.update(SYSTEMS["robust"].skill(other).keys_in("assembly", on=False))
        mine = _flat(cell)
        changed = {k for k in mine if mine[k] != base[k]}
        assert changed == {k for k, v in off.items() if base[k] != v}, skill.name
        assert system_of(cell.evaluated_env()) != "robust" and cell.policy == POLICY
    replaced = {c.policy for c in spec.cells if not c.label.startswith("less ")}
    assert replaced == {POLICY, "spiral+conditions", "conditions+zero", "conditions+impedance"}
    for cell in spec.cells:  # one scenario for all
        assert all(dict(cell.env)[k] == v for k, v in SCENARIO.items())
        assert (cell.groups, cell.trials, cell.task) == (5, 50, "assembly")


def test_every_row_runs_again_in_each_condition() -> None:
    cells = ablation().cells
    tilted = [c for c in cells if " · " not in c.label]
    by_label = {c.label: c for c in cells}
    assert len(cells) == len(tilted) * (1 + len(CONDITIONS))
    for shape, clearance in CONDITIONS:
        world = scenario(shape, clearance, "aluminium")
        for row in tilted:
            cell = by_label[condition_label(row.label, shape, clearance)]
            assert (cell.policy, cell.groups, cell.trials) == (row.policy, 1, 50)
            env = dict(cell.env)
            assert all(env[k] == v for k, v in world.items())
            # the same method as the row's: only the scenario's keys differ
            mine = {k: v for k, v in env.items() if k not in world and k not in SCENARIO}
            assert mine == {k: v for k, v in row.env if k not in world and k not in SCENARIO}


def test_a_row_is_keyed_by_the_shipped_policies_it_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cell = ablation().cells[0]
    model = tmp_path / "model.zip"
    model.write_bytes(b"one")
    monkeypatch.setattr(TaskSpec, "shipped_model", lambda self, name: model)
    before = cell.key
    model.write_bytes(b"two")
    assert cell.key != before


def test_the_figure_sets_each_row_beside_the_whole(tmp_path: Path) -> None:
    spec = ablation(quick=True)
    rows: list[dict[str, Any]] = [
        {
            "label": c.label,
            "success": 1.0 - 0.01 * k,
            "mean_time_s": 2.0 + 0.1 * k if k != 3 else None,
            "p95_peak_force_n": 25.0 + k,
        }
        for k, c in enumerate(spec.cells)
    ]
    path = ablation_figure(spec, rows, tmp_path)
    assert path == tmp_path / "ablation.png" and path.stat().st_size > 10_000
