"""Same behaviour as before the redesign of issue 12: the compiled models field by field and
same-seed rollouts of both envs in both tick loops equal the reference captured from the tree
before it (``benchmarks/equivalence.py``; its ``--evaluations`` adds the shipped policies'
5×50 runs, about two minutes). A processor class with a reference of its own
(``benchmarks/reference/equivalence-<class>.json``, captured from a later tree on such a
machine) is checked against that one: same-seed rollouts are bit-identical only within a
class."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import ModuleType
from typing import Any

import mujoco
import pytest

from peg_in_hole.experiments import equivalence

ROOT = Path(__file__).resolve().parent.parent


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "equivalence", ROOT / "benchmarks" / "equivalence.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


EQ = _load()
REFERENCE: dict[str, Any] = json.loads(EQ.machine_reference().read_text())
PINNED = mujoco.__version__ == REFERENCE["versions"]["mujoco"]
pytestmark = pytest.mark.skipif(
    not PINNED, reason=f"the reference was made with mujoco {REFERENCE['versions']['mujoco']}"
)


@pytest.mark.parametrize("case", sorted(EQ.SCENES))
def test_the_compiled_model_is_the_one_before_the_redesign(case: str) -> None:
    now = EQ.model_fields(EQ._scene(EQ.SCENES[case]))
    ref = REFERENCE["models"][case]
    assert [k for k, v in ref.items() if now.get(k) != v] == []


@pytest.mark.parametrize("loop", ["compiled", "python"])
@pytest.mark.parametrize("case", sorted(EQ.ROLLOUTS))
def test_same_seed_rollouts_are_the_ones_before_the_redesign(
    case: str, loop: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PEG_IN_HOLE_TICKLOOP", "" if loop == "compiled" else "python")
    ref = REFERENCE["rollouts"][f"{case} / {loop}"]
    env_id, changes = EQ.ROLLOUTS[case]
    now = EQ.rollout(env_id, changes, ref["info_keys"])
    assert {k: now[k] for k in ("observations", "info", "end_state", "steps")} == {
        k: ref[k] for k in ("observations", "info", "end_state", "steps")
    }, {
        k: (now["last_info"].get(k), v)
        for k, v in ref["last_info"].items()
        if now["last_info"].get(k) != v
    }


def test_the_cells_check_finishes_and_says_what_it_compared_across_classes_or_could_not_check(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from peg_in_hole.experiments.cells import Cell, Spec
    from peg_in_hole.experiments.runner import _rows, run_cell

    zero = Cell("zero", None, policy="zero", groups=1, trials=2)
    chained = Cell("chained", None, policy="cell:0123456789abcdef", task="assembly")
    spec = Spec("tiny", "t", (zero, chained))
    (row,) = _rows(spec, [{**run_cell(zero, tmp_path / "c", progress=False), "label": "zero"}])
    table = tmp_path / "results" / "tiny" / "tiny.json"
    table.parent.mkdir(parents=True)
    for machine, shift, verdict in (
        ("another-class", 0.0, "made on another-class, not comparable bit for bit: the same"),
        ("another-class", 0.5, "OUTSIDE TOLERANCE: p95_peak_force_n"),
        (EQ.provenance.machine(), 0.5, "DIFFERENT: p95_peak_force_n"),
    ):
        committed = {**row, "p95_peak_force_n": row["p95_peak_force_n"] * (1 + shift) + shift}
        chain_row = {**row, "label": "chained"}
        table.write_text(json.dumps({"machine": machine, "rows": [committed, chain_row]}))
        monkeypatch.setattr(equivalence, "REPOSITORY", tmp_path)
        monkeypatch.setattr(equivalence, "SPECS", {"tiny": lambda quick: spec})
        diffs, unchecked = equivalence.untrained_cells()
        out = capsys.readouterr().out
        assert verdict in out
        assert len(diffs) == (0 if shift == 0.0 else 1)
        assert unchecked == [
            "cell tiny / chained: its policy runs the trained model of cell:0123456789abcdef"
        ]


@pytest.mark.parametrize(
    ("then", "now", "outside"),
    [
        ([1.0], [0.996], []),  # one trial of 250: within chance
        ([0.616], [0.58], []),
        ([0.616], [0.4], ["success_per_seed"]),
        ([1.0], [0.9], ["success_per_seed"]),
        ([1.0, 1.0], [1.0], ["success_per_seed"]),
    ],
)
def test_success_across_classes_is_compared_within_its_standard_errors(
    then: list[float], now: list[float], outside: list[str]
) -> None:
    row = {"median_steps": 8.0, "mean_time_s": 1.4, "p95_peak_force_n": 100.0}
    found = equivalence.within_tolerance(
        {**row, "success_per_seed": now}, {**row, "success_per_seed": then}, 250
    )
    assert [f.split()[0] for f in found] == outside
    steps = equivalence.within_tolerance(
        {**row, "success_per_seed": now, "median_steps": 9.0}, {**row, "success_per_seed": now}, 250
    )
    assert [f.split()[0] for f in steps] == ["median_steps"]  # 12.5% > 10%
