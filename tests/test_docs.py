"""The docs are reference pages: none over 400 lines, no commit hash in them, and every relative
link in them and in the README resolves to a file (and an ``#anchor`` to one of its headings,
by GitHub's slug rules)."""

from __future__ import annotations

import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
LINKED = [*PAGES, ROOT / "README.md"]
CELLS = ROOT / "results" / "cells"
MAX_LINES = 400

HEX = re.compile(r"(?<![0-9A-Za-z_])[0-9a-f]{7,40}(?![0-9A-Za-z_])")
"""A run of 7-40 lowercase hex digits standing alone: a commit hash if it holds both a digit
and a letter (a number or a word of a-f alone is not one)."""
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.MULTILINE | re.DOTALL)
CODE = re.compile(r"`[^`\n]*`")
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$")
SCHEME = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)


def commit_hashes(text: str, cell_keys: set[str]) -> list[str]:
    """The tokens of ``text`` that read as commit hashes: 7-40 hex digits with a digit and a
    letter among them. A 16-digit cell key is a folder name, not a commit, where the
    repository's record holds that cell (``results/cells/<key>/``): a path a user can open."""
    found = []
    for token in HEX.findall(text):
        if not (re.search(r"\d", token) and re.search(r"[a-f]", token)):
            continue
        if len(token) == 16 and token in cell_keys:
            continue
        found.append(token)
    return found


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: its text (a link's text, not its target) lower-cased, every
    character but letters, marks, digits, ``_``, spaces and hyphens dropped, spaces made
    hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading).lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LMN")
    return kept.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading anchor of a Markdown page, with GitHub's -1, -2 … for repeats."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for line in FENCE.sub("", text).splitlines():
        match = HEADING.match(line)
        if not match:
            continue
        base = slug(match.group(1))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def links(text: str) -> list[str]:
    """The link and image targets of a Markdown page, outside code blocks and code spans."""
    return LINK.findall(CODE.sub("``", FENCE.sub("", text)))


def broken_links(page: Path) -> list[str]:
    """Each relative link of ``page`` whose file is missing, or whose ``#anchor`` is not a
    heading of it, with the reason."""
    text = page.read_text(encoding="utf-8")
    out = []
    for target in links(text):
        if SCHEME.match(target):
            continue
        path, _, anchor = target.partition("#")
        where = (page.parent / path).resolve() if path else page
        if not where.exists():
            out.append(f"{target}: no such file")
        elif (
            anchor
            and where.suffix == ".md"
            and where.is_file()
            and anchor not in anchors(where.read_text(encoding="utf-8"))
        ):
            out.append(f"{target}: no heading #{anchor} in {where.name}")
    return out


def _cell_keys() -> set[str]:
    return {p.name for p in CELLS.iterdir() if p.is_dir()} if CELLS.is_dir() else set()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_is_over_400_lines(page: Path) -> None:
    lines = len(page.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{page.relative_to(ROOT)} has {lines} lines (at most {MAX_LINES})"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_page_holds_a_commit_hash(page: Path) -> None:
    found = commit_hashes(page.read_text(encoding="utf-8"), _cell_keys())
    assert not found, f"{page.relative_to(ROOT)} names commits: {found}"


@pytest.mark.parametrize("page", LINKED, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path) -> None:
    broken = broken_links(page)
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("made at 7efc748 on the Intel class", ["7efc748"]),
        ("the git history (commit 9847eb7 and before)", ["9847eb7"]),
        (
            "at 67ae90cb4104168ee05a421438d083b84df5f2d6-dirty",
            ["67ae90cb4104168ee05a421438d083b84df5f2d6"],
        ),
        ("`runs/reproduce/cells/fa21aa90f8a3bfb8/train`", ["fa21aa90f8a3bfb8"]),
        ("`results/cells/00a625e29d6e35c7/`", []),
        ("1,234,567 steps, 2024 and 20000000, a decade, 1e-10 m", []),
        ("float32 weights, `deadbeef`, ccd_tolerance", []),
    ],
)
def test_commit_hashes_are_found_and_cell_keys_are_not(text: str, expected: list[str]) -> None:
    assert commit_hashes(text, {"00a625e29d6e35c7"}) == expected


@pytest.mark.parametrize(
    ("heading", "expected"),
    [
        ("Finding the hole by feel", "finding-the-hole-by-feel"),
        (
            "The search's peaks, read again: the rim's edge",
            "the-searchs-peaks-read-again-the-rims-edge",
        ),
        (
            "Table 11 (top rows): search by observation mode",
            "table-11-top-rows-search-by-observation-mode",
        ),
        (
            "The skills of `robust`, in the order they act",
            "the-skills-of-robust-in-the-order-they-act",
        ),
        ("Tables 8–10: 5×50, ±10°", "tables-810-550-10"),
        ("A [linked](x.md) heading", "a-linked-heading"),
    ],
)
def test_slugs_follow_github(heading: str, expected: str) -> None:
    assert slug(heading) == expected


def test_a_broken_link_and_a_missing_anchor_are_found(tmp_path: Path) -> None:
    (tmp_path / "other.md").write_text("# Other\n\n## A section\n\n## A section\n")
    page = tmp_path / "page.md"
    page.write_text(
        "[ok](other.md#a-section) [repeat](other.md#a-section-1) [self](#page)\n"
        "[gone](missing.md) [anchor](other.md#nowhere) [web](https://example.org/x.md)\n"
        "`[in code](missing.md)`\n\n# Page\n"
    )
    assert broken_links(page) == [
        "missing.md: no such file",
        "other.md#nowhere: no heading #nowhere in other.md",
    ]


def test_the_old_diary_would_fail() -> None:
    diary = (
        "On seed 2024 (`peg-in-hole reproduce table9 --out results/table9`, at b15077a):\n"
        + "a line of the lab diary\n" * MAX_LINES
    )
    assert commit_hashes(diary, _cell_keys()) == ["b15077a"]
    assert len(diary.splitlines()) > MAX_LINES
