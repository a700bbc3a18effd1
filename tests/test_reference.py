"""The configuration reference in docs/configuration/ is what `peg-in-hole config-reference`
writes from the config dataclasses today."""

from __future__ import annotations

from pathlib import Path

import pytest

from peg_in_hole.cli import main
from peg_in_hole.config import as_dict, flatten
from peg_in_hole.envs.reference import field_docs, pages
from peg_in_hole.envs.registry import TASKS
from peg_in_hole.sim.scene_config import ContactConfig

DOCS = Path(__file__).resolve().parent.parent / "docs" / "configuration"


def test_the_committed_pages_are_current() -> None:
    for name, text in pages().items():
        assert (DOCS / name).read_text() == text, (
            f"docs/configuration/{name} is stale: run peg-in-hole config-reference"
        )


def test_every_key_of_every_task_is_a_row_with_what_it_does() -> None:
    made = pages()
    for name, spec in TASKS.items():
        rows = [line for line in made[f"{name}.md"].splitlines() if line.startswith("| `")]
        keys = list(flatten(as_dict(spec.config_class())))
        assert [r.split("`")[1] for r in rows] == keys
        assert all(not r.rstrip().endswith("|  |") for r in rows), name  # each one documented
        assert len(made[f"{name}.md"].splitlines()) <= 400


def test_a_field_docstring_is_read_from_its_dataclass() -> None:
    docs = field_docs(ContactConfig)
    assert docs["timestep_s"] == "Physics time step, s."
    assert "ccd_tolerance" in docs


def test_the_paper_column_names_the_paper_systems_value() -> None:
    row = next(
        line
        for line in pages()["insertion.md"].splitlines()
        if line.startswith("| `scene.contact.ccd_tolerance`")
    )
    assert row.split(" | ")[1:3] == ["`1e-10`", "`1e-06`"]


def test_the_command_checks_and_writes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config-reference", "--out", str(tmp_path), "--check"]) == 1
    assert "is not current" in capsys.readouterr().out
    assert main(["config-reference", "--out", str(tmp_path)]) == 0
    assert main(["config-reference", "--out", str(tmp_path), "--check"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(pages())
