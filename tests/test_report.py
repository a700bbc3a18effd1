"""The results site and the README's headline table, both made from the committed results/.

The site is checked in a real headless browser: Playwright driving Debian's ``chromium``
through ``executable_path`` (``.ci/run`` installs it; without it these tests skip and say so).
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import threading
import time
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import urljoin, urlparse

import pytest

from peg_in_hole.cli import main
from peg_in_hole.experiments import headline, site

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "results"
README = ROOT / "README.md"
CHROMIUM = os.environ.get("PEG_IN_HOLE_CHROMIUM") or shutil.which("chromium")
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
"""Chromium's flags for a machine with no network: without the background-networking ones it
keeps trying to reach Google's hosts."""


def test_readme_table_is_what_the_command_writes() -> None:
    assert main(["report", "--readme", str(README), "--check"]) == 0


def test_readme_check_fails_on_a_stale_number(tmp_path: Path) -> None:
    made = headline.table(ROOT)
    stale = README.read_text().replace(
        made.splitlines()[2], made.splitlines()[2].replace("%", "‰", 1)
    )
    copy = tmp_path / "README.md"
    copy.write_text(stale)
    assert main(["report", "--readme", str(copy), "--check", "--results", str(RESULTS)]) == 1
    assert main(["report", "--readme", str(copy), "--results", str(RESULTS)]) == 0
    assert copy.read_text() == README.read_text()


def test_readme_is_a_landing_page() -> None:
    text = README.read_text()
    assert len(text.splitlines()) <= 120
    rows = headline.table(ROOT).splitlines()[2:]
    assert 0 < len(rows) <= 10
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            assert all(len(c) <= headline.MAX_CELL for c in cells), line


def test_a_cell_over_the_limit_is_refused() -> None:
    long = headline.Headline("x" * 300, headline.ROWS[0].source, "p", lambda d: "1", "–", "c")
    with pytest.raises(ValueError, match="characters"):
        headline.table(ROOT, rows=(long,))


def test_report_refuses_check_without_readme(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", "--check"]) == 2
    assert "--check needs --readme" in capsys.readouterr().err


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path], float]:
    out = tmp_path_factory.mktemp("site")
    start = time.perf_counter()
    pages = site.build(RESULTS, out)
    return out, pages, time.perf_counter() - start


def test_site_builds_in_under_a_minute(built: tuple[Path, list[Path], float]) -> None:
    out, pages, seconds = built
    assert seconds < 60
    tables = sorted(p.parent.name for p in RESULTS.glob("*/*.json") if p.stem == p.parent.name)
    assert {p.parent.name for p in pages} >= set(tables)
    assert (out / "index.html").is_file() and (out / "style.css").is_file()


class _Quiet(SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: object) -> None:
        pass


@pytest.fixture(scope="module")
def server(built: tuple[Path, list[Path], float]):  # type: ignore[no-untyped-def]
    out = built[0]
    handler = functools.partial(_Quiet, directory=str(out))
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    httpd.shutdown()


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if CHROMIUM is None:
        pytest.skip("no chromium on this machine: apt-get install chromium (.ci/run does)")
    with sync_api.sync_playwright() as pw:
        launched = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield launched
        launched.close()


def _crawl(browser, base: str) -> dict[str, dict[str, Any]]:  # type: ignore[no-untyped-def]
    """Every page the index reaches: its console errors, broken images, videos, links."""
    seen: dict[str, dict[str, Any]] = {}
    todo = [urljoin(base, "index.html")]
    page = browser.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        errors.clear()
        response = page.goto(url, wait_until="load")
        assert response is not None and response.ok, url
        page.wait_for_function(
            "Array.from(document.querySelectorAll('video'))"
            ".every(v => v.readyState >= 1 || v.error)",
            timeout=20_000,
        )
        info = page.evaluate(
            """() => ({
              broken: Array.from(document.images)
                .filter(i => !i.complete || i.naturalWidth === 0).map(i => i.src),
              images: document.images.length,
              videos: Array.from(document.querySelectorAll('video'))
                .map(v => ({src: v.currentSrc, ok: v.readyState >= 1 && !v.error,
                            duration: v.duration})),
              links: Array.from(document.querySelectorAll('a[href]')).map(a => a.href),
            })"""
        )
        info["errors"] = list(errors)
        seen[url] = info
        for link in info["links"]:
            target = link.split("#")[0]
            if urlparse(target).netloc == urlparse(base).netloc and target.endswith(".html"):
                todo.append(target)
    page.close()
    return seen


def test_every_page_loads_with_its_images_and_videos(browser, server) -> None:  # type: ignore[no-untyped-def]
    pages = _crawl(browser, server)
    tables = [p.stem for p in RESULTS.glob("*/*.json") if p.stem == p.parent.name]
    assert len(pages) >= len(tables) + 1
    for url, info in pages.items():
        assert info["errors"] == [], (url, info["errors"])
        assert info["broken"] == [], (url, info["broken"])
        assert all(v["ok"] for v in info["videos"]), (url, info["videos"])
    assert sum(info["images"] for info in pages.values()) > 30
    for url, info in pages.items():
        for link in info["links"]:
            if urlparse(link).netloc == urlparse(server).netloc:
                status = browser.new_context().request.get(link.split("#")[0]).status
                assert status == 200, (url, link)


def _value(text: str) -> float:
    return float(text.replace("%", "").replace("pt", "").strip())


def test_each_table_shows_its_json(browser, server) -> None:  # type: ignore[no-untyped-def]
    page = browser.new_page()
    for path in sorted(RESULTS.glob("*/*.json")):
        if path.stem != path.parent.name:
            continue
        rows = json.loads(path.read_text())["rows"]
        page.goto(urljoin(server, f"{path.stem}/index.html"))
        shown = page.evaluate(
            """() => Array.from(document.querySelectorAll('table.rows tr[data-row]')).map(tr => ({
              label: tr.cells[0].textContent,
              cells: Array.from(tr.querySelectorAll('[data-value]'))
                .map(c => [c.dataset.field, JSON.parse(c.dataset.value), c.textContent]),
            }))"""
        )
        assert len(shown) == len(rows), path
        for row, got in zip(rows, shown, strict=True):
            assert got["label"] == row["label"]
            seeds = [v for field, v, _ in got["cells"] if field == "success_per_seed"]
            assert seeds == row["success_per_seed"], (path, row["label"])
            for field, value, text in got["cells"]:
                if field == "success_per_seed":
                    continue
                assert value == row[field], (path, row["label"], field)
                percent = field in ("success", "paper_success", "difference")
                expected = 100 * value if percent else value
                assert _value(text) == pytest.approx(expected, abs=0.051 if percent else 0.006)
    page.close()


def test_index_shows_the_headline_table(browser, server) -> None:  # type: ignore[no-untyped-def]
    page = browser.new_page()
    page.goto(urljoin(server, "index.html"))
    shown = page.evaluate(
        """() => Array.from(document.querySelectorAll('table.headline tr')).slice(1)
             .map(tr => Array.from(tr.cells).map(c => c.textContent))"""
    )
    made = headline.table(ROOT).splitlines()[2:]
    assert len(shown) == len(made) == len(headline.ROWS)
    for cells, line in zip(shown, made, strict=True):
        expected = [c.strip() for c in line.strip("|").split(" | ")]
        assert cells[1] == expected[1] and cells[2] == expected[2]
    page.close()


def _lookup(data: dict[str, Any], key: str) -> object:
    value: object = data
    for part in key.split("."):
        value = value[part] if isinstance(value, dict) else None
    return value


def test_systems_and_deploy_pages_show_their_json(browser, server) -> None:  # type: ignore[no-untyped-def]
    page = browser.new_page()
    sources = {
        "systems": {p.parent.name: p for p in (RESULTS / "systems").glob("*/summary.json")},
        "deploy": {p.name: p for p in (RESULTS / "deploy" / "robust").glob("*.json")},
        "evaluations": {
            str(p.relative_to(RESULTS).with_suffix("")): p
            for sub in ("search", "assembly", "camera_realism")
            for p in (RESULTS / sub).glob("*.json")
        },
    }
    for name, files in sources.items():
        page.goto(urljoin(server, f"{name}/index.html"))
        shown = page.evaluate(
            """() => Array.from(document.querySelectorAll('table.summary')).map(t => ({
              source: t.dataset.source,
              cells: Array.from(t.querySelectorAll('[data-value]'))
                .map(c => [c.dataset.field, JSON.parse(c.dataset.value)]),
            }))"""
        )
        assert sorted(t["source"] for t in shown) == sorted(files), name
        for table in shown:
            data = json.loads(files[table["source"]].read_text())
            assert len(table["cells"]) >= 5
            for field, value in table["cells"]:
                assert value == _lookup(data, field), (name, table["source"], field)
    page.close()
