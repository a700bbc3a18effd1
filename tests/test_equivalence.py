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
