"""Worker processes start only from a script whose work is under its ``__main__`` guard."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from peg_in_hole.processes import _guarded

ROOT = Path(__file__).resolve().parent.parent

UNGUARDED = """
from peg_in_hole.agents.training import TrainConfig, make_vec_env
from peg_in_hole.config import override
make_vec_env(override(TrainConfig(), {"n_envs": 2}), None)
print("started")
"""


def _run(tmp_path: Path, source: str) -> subprocess.CompletedProcess[str]:
    script = tmp_path / "driver.py"
    script.write_text(source)
    return subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120
    )


def test_subprocess_envs_from_an_unguarded_script_are_refused_in_one_line(
    tmp_path: Path,
) -> None:
    done = _run(tmp_path, UNGUARDED)
    assert done.returncode != 0 and "started" not in done.stdout
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: 2 subprocess envs (n_envs > 1) import driver.py")
    assert 'if __name__ == "__main__":' in last


def test_a_guarded_script_passes_the_check(tmp_path: Path) -> None:
    source = (
        "from peg_in_hole.processes import unguarded_main\n"
        'if __name__ == "__main__":\n'
        "    print(unguarded_main())\n"
    )
    done = _run(tmp_path, source)
    assert done.returncode == 0 and done.stdout.strip() == "None"


@pytest.mark.parametrize("script", sorted((ROOT / "benchmarks").glob("*.py")), ids=lambda p: p.name)
def test_every_benchmark_script_guards_its_work(script: Path) -> None:
    assert _guarded(ast.parse(script.read_text()))
