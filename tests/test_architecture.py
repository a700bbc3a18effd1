"""The structure the design promises: imports run down the layers, no cycles, no hidden
imports, small files (``../shared/DESIGN.md``, "The three layers")."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "peg_in_hole"

FORBIDDEN = {
    "sim": {"control", "rewards", "envs", "agents", "vision", "experiments", "deploy", "cli"},
    "control": {"envs", "agents", "vision", "experiments", "deploy", "cli"},
    "rewards": {"envs", "agents", "vision", "experiments", "deploy", "cli"},
    "vision": {"envs", "agents", "experiments", "deploy", "cli"},
    "envs": {"agents", "experiments", "deploy", "cli"},
    "agents": {"experiments", "deploy", "cli"},
    "experiments": {"deploy", "cli"},
    "": {"sim", "control", "rewards", "envs", "agents", "vision", "experiments", "deploy", "cli"},
}
"""What each part of the package may not import (``""``: the root modules config, io and
provenance, which everything uses)."""

LAZY = {
    ("peg_in_hole.envs.search_views", "peg_in_hole.vision.unet"): "torch, only for masks='unet'",
    ("peg_in_hole.envs.search_views", "peg_in_hole.vision.unet_onnx"): "the same",
    ("peg_in_hole.control.tickloop", "peg_in_hole.control._tickloop"): "the optional C loop",
}
"""Function-level imports of the package's own modules that keep an optional heavy import
out of start-up, with the reason."""


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _part(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and not (PACKAGE / parts[1]).is_dir()):
        return "" if parts[-1] != "cli" else "cli"
    return parts[1]


def _resolve(node: ast.ImportFrom | ast.Import, here: str) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        base = ".".join(here.split(".")[: -node.level] + ([base] if base else []))
    known = modules()
    out = []
    for alias in node.names:
        full = f"{base}.{alias.name}"
        extension = ROOT.joinpath(*full.split(".")).with_suffix(".c").is_file()
        out.append(full if full in known or extension else base)
    return out


def imports(name: str, path: Path) -> tuple[set[str], set[str]]:
    """The package modules ``name`` imports at module level, and inside functions (imports
    under ``if TYPE_CHECKING:`` are annotations only and left out)."""
    tree = ast.parse(path.read_text())
    top, inner = set(), set()

    def visit(node: ast.AST, in_function: bool) -> None:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            return
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            for target in _resolve(node, name):
                if target.startswith("peg_in_hole"):
                    (inner if in_function else top).add(target)
        function = in_function or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
        for child in ast.iter_child_nodes(node):
            visit(child, function)

    visit(tree, False)
    return top, inner


@pytest.mark.parametrize("name", sorted(modules()))
def test_imports_run_down_the_layers(name: str) -> None:
    if name == "peg_in_hole":
        return  # the package's __init__ registers the envs: it sits above everything
    top, inner = imports(name, modules()[name])
    bad = sorted(t for t in top | inner if _part(t) in FORBIDDEN.get(_part(name), set()))
    assert not bad, f"{name} ({_part(name) or 'root'}) imports up the layers: {bad}"


@pytest.mark.parametrize("name", sorted(modules()))
def test_no_hidden_function_level_imports(name: str) -> None:
    _, inner = imports(name, modules()[name])
    hidden = sorted(t for t in inner if (name, t) not in LAZY)
    assert not hidden, f"{name} imports {hidden} inside a function; import them at the top"


def test_no_import_cycles() -> None:
    known = modules()
    graph = {
        name: {t for t in imports(name, path)[0] if t in known and t != name}
        for name, path in known.items()
    }
    # A package's __init__ re-exports its modules; importing a module runs its parents'
    # __init__ first, so only edges between modules count (not module -> own package).
    for name in graph:
        graph[name] = {t for t in graph[name] if not name.startswith(t + ".")}
    cycles = []
    state: dict[str, int] = {}

    def walk(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                walk(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            walk(node, [])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_files_are_at_most_400_lines() -> None:
    files = [
        *PACKAGE.rglob("*.py"),
        *PACKAGE.rglob("*.c"),
        *(ROOT / "tests").glob("*.py"),
        *(ROOT / "benchmarks").glob("*.py"),
    ]
    long = {
        str(p.relative_to(ROOT)): n for p in files if (n := len(p.read_text().splitlines())) > 400
    }
    assert not long, f"files over 400 lines: {long}"


def test_the_checks_see_an_upward_import() -> None:
    # The layer test itself: a made-up module of control/ importing envs/ is caught.
    fake = ast.parse("from peg_in_hole.envs.search import SearchEnv\n")
    node = fake.body[0]
    assert isinstance(node, ast.ImportFrom)
    (target,) = _resolve(node, "peg_in_hole.control.fake")
    assert _part(target) in FORBIDDEN[_part("peg_in_hole.control.fake")]
