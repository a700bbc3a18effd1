"""``peg-in-hole report --out DIR``: a static results site made from the committed ``results/``.

Plain HTML, one stylesheet, the figures and videos copied beside the pages:

- ``index.html``: the headline table (:mod:`peg_in_hole.experiments.headline`) and a list of
  every page;
- one page per table (each ``results/NAME/NAME.json`` that ``reproduce`` wrote): its command,
  checkout and machine class, every row with every seed and the paper's figure, the intervals,
  the figures, and the Markdown ``reproduce`` wrote beside the JSON;
- ``systems/``: the default system's committed evaluations, their figures and videos;
- ``deploy/``: the deployed runs of ``results/deploy/robust``;
- ``evaluations/``: single evaluations (``results/search``, ``assembly``, ``camera_realism``);
- ``tuning/``: the tuning studies of ``results/tuning``.

Every number a page shows carries its JSON value in a ``data-value`` attribute, so the browser
test can check a page against its file.
"""

from __future__ import annotations

import json
import shutil
from html import escape
from pathlib import Path
from typing import Any

import markdown  # type: ignore[import-untyped]

from peg_in_hole.experiments import headline
from peg_in_hole.io import write_text

MEDIA = (".png", ".mp4")
STYLE = """
body { font: 15px/1.45 system-ui, sans-serif; margin: 2em auto; max-width: 76em; padding: 0 1em;
       color: #1d232a; }
table { border-collapse: collapse; margin: 1em 0; font-size: 13px; }
th, td { border: 1px solid #c9d1d9; padding: 3px 7px; text-align: left; vertical-align: top; }
th { background: #f1f4f7; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { display: inline-block; margin: 0.5em; max-width: 46%; vertical-align: top; }
figure img, figure video { max-width: 100%; border: 1px solid #c9d1d9; }
dl.provenance dt { font-weight: 600; float: left; width: 9em; }
dl.provenance dd { margin: 0 0 0.2em 9.5em; }
nav a { margin-right: 1em; }
code { background: #f1f4f7; padding: 0 3px; }
"""


def _number(value: Any, text: str, field: str) -> str:
    """A table cell showing ``text`` for the JSON ``value`` (kept exactly in ``data-value``)."""
    if value is None:
        return f'<td class="num" data-field="{field}">–</td>'
    return f'<td class="num" data-field="{field}" data-value="{json.dumps(value)}">{text}</td>'


def _pct(value: float | None) -> str:
    return "–" if value is None else f"{100 * value:.1f}%"


def _page(title: str, body: str, depth: int = 1) -> str:
    up = "../" * depth
    return (
        "<!doctype html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<title>{escape(title)} · peg_in_hole results</title>"
        "<link rel='icon' href='data:,'>"
        f"<link rel='stylesheet' href='{up}style.css'></head><body>"
        f"<nav><a href='{up}index.html'>peg_in_hole results</a></nav>"
        f"<h1>{escape(title)}</h1>\n{body}\n</body></html>\n"
    )


def _provenance(data: dict[str, Any], command: str) -> str:
    versions = data.get("versions") or {}
    shown = ", ".join(f"{k} {v}" for k, v in sorted(versions.items()) if isinstance(v, str))
    items = [
        ("command", f"<code>{escape(command)}</code>"),
        ("checkout", f"<code class='git'>{escape(str(data.get('git', 'unknown')))}</code>"),
        (
            "machine class",
            f"<code class='machine'>{escape(data.get('machine') or 'not recorded')}</code>",
        ),
        ("versions", escape(shown) or "–"),
    ]
    return (
        "<dl class='provenance'>" + "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"
    )


def rows_table(rows: list[dict[str, Any]]) -> str:
    """Every row of a table's JSON: each seed's success beside the paper's figure."""
    head = (
        "<tr><th>row</th><th>task</th><th>seeds</th><th>success, each seed</th><th>success</th>"
        "<th>paper</th><th>difference</th><th>median steps</th><th>mean time s</th>"
        "<th>p95 peak force N</th></tr>"
    )
    out = [f"<table class='rows'>{head}"]
    for i, row in enumerate(rows):
        seeds = ", ".join(
            f"<span data-field='success_per_seed' data-value='{json.dumps(s)}'>{_pct(s)}</span>"
            for s in row["success_per_seed"]
        )
        time_s, force = row.get("mean_time_s"), row.get("p95_peak_force_n")
        diff = row.get("difference")
        out.append(
            f"<tr data-row='{i}'><td>{escape(row['label'])}</td><td>{escape(row.get('task', '–'))}</td>"
            + _number(row["seeds"], str(row["seeds"]), "seeds")
            + f"<td class='num'>{seeds}</td>"
            + _number(row["success"], _pct(row["success"]), "success")
            + _number(row.get("paper_success"), _pct(row.get("paper_success")), "paper_success")
            + _number(diff, "" if diff is None else f"{100 * diff:+.1f} pt", "difference")
            + _number(row.get("median_steps"), f"{row.get('median_steps') or 0:g}", "median_steps")
            + _number(time_s, f"{time_s or 0:.3f}", "mean_time_s")
            + _number(force, f"{force or 0:.2f}", "p95_peak_force_n")
            + "</tr>"
        )
    return "\n".join(out) + "</table>"


def intervals_table(intervals: list[dict[str, Any]]) -> str:
    """rliable's IQM over seeds with its 95% interval, and the probability of improvement."""
    if not intervals:
        return ""
    out = [
        "<table class='intervals'><tr><th>row</th><th>seeds</th><th>IQM of success</th>"
        "<th>95% CI</th><th>probability of improvement [95% CI]</th></tr>"
    ]
    for i, row in enumerate(intervals):
        iqm = row["iqm"]
        better = next((v for k, v in row.items() if k.startswith("p_")), None)
        prob = (
            "–"
            if not better
            else f"{better['point']:.2f} [{better['low']:.2f}, {better['high']:.2f}]"
        )
        out.append(
            f"<tr data-interval='{i}'><td>{escape(row['label'])}</td>"
            + _number(row["seeds"], str(row["seeds"]), "seeds")
            + _number(iqm["point"], _pct(iqm["point"]), "iqm")
            + f"<td class='num'>{_pct(iqm['low'])}, {_pct(iqm['high'])}</td>"
            + f"<td class='num'>{prob}</td></tr>"
        )
    return "\n".join(out) + "</table>"


def _media(folder: Path, out: Path, prefix: str = "") -> str:
    """Copy a folder's figures and videos into ``out`` and show them (``prefix``: the path
    from the page to ``out``)."""
    out.mkdir(parents=True, exist_ok=True)
    shown = []
    for path in sorted(folder.iterdir()):
        if path.suffix not in MEDIA or not path.is_file():
            continue
        shutil.copyfile(path, out / path.name)
        name, src = escape(path.name), escape(prefix + path.name)
        if path.suffix == ".mp4":
            item = f"<video controls muted preload='metadata' src='{src}'></video>"
        else:
            item = f"<img src='{src}' alt='{escape(path.stem)}'>"
        shown.append(f"<figure>{item}<figcaption>{name}</figcaption></figure>")
    return "\n".join(shown)


def _markdown(text: str) -> tuple[str, str]:
    """A ``reproduce`` page's title, and its body as HTML without its images (the page's
    gallery shows every figure)."""
    lines = text.splitlines()
    title = lines[0].lstrip("# ").strip() if lines and lines[0].startswith("#") else ""
    body = "\n".join(line for line in lines[1 if title else 0 :] if not line.startswith("!["))
    return title, markdown.markdown(body, extensions=["tables"])


def _inline(text: str) -> str:
    """Escaped text with Markdown's `code` spans as HTML."""
    parts = escape(text).split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def table_page(folder: Path, out: Path) -> tuple[str, str]:
    """The page of one table; returns its title and its path relative to the site."""
    name = folder.name
    data = json.loads((folder / f"{name}.json").read_text())
    md = folder / f"{name}.md"
    title, written = _markdown(md.read_text()) if md.is_file() else (name, "")
    command = f"peg-in-hole reproduce {data.get('spec', name)}" + (
        " --quick" if data.get("quick") else ""
    )
    cells = len(data.get("cells") or [])
    body = (
        _provenance(data, command)
        + f"<p>{cells} cells, each with its record in <code>results/cells/</code>.</p>"
        + "<h2>Every row, every seed</h2>"
        + rows_table(data["rows"])
        + intervals_table(data.get("intervals") or [])
        + "<h2>Figures</h2>"
        + _media(folder, out / name)
        + f"<details><summary>As <code>{escape(command)}</code> wrote it: per group, settings, "
        + f"notes</summary>{written}</details>"
    )
    write_text(out / name / "index.html", _page(title or name, body))
    return title or name, f"{name}/index.html"


def _summary_table(name: str, s: dict[str, Any]) -> str:
    fields = (
        ("success_rate", "success", _pct(s["success_rate"])),
        ("search_success_rate", "search", _pct(s.get("search_success_rate"))),
        ("insertion_success_rate", "insertion", _pct(s.get("insertion_success_rate"))),
        ("time_s.mean", "mean time s", f"{s['time_s']['mean']:.3f}"),
        ("max_force_n.p95", "p95 peak force N", f"{s['max_force_n']['p95']:.2f}"),
        ("max_torque_nm.p95", "p95 peak torque N·m", f"{s['max_torque_nm']['p95']:.3f}"),
    )
    return (
        f"<h2 id='{escape(name)}'>{escape(name)}</h2>"
        f"<p>system <code>{escape(str(s.get('system')))}</code>, {s['n_trials']} trials on seed "
        f"{s['seed']}</p>" + _summary(name, s, fields)
    )


def _summary(source: str, data: dict[str, Any], fields: tuple[tuple[str, str, str], ...]) -> str:
    """A one-row table of ``fields`` (dotted key into ``data``, heading, text shown)."""
    head = "".join(f"<th>{label}</th>" for _, label, _ in fields)
    cells = ""
    for key, _, text in fields:
        value: Any = data
        for part in key.split("."):
            value = value.get(part) if isinstance(value, dict) else None
        cells += _number(value, text, key)
    return (
        f"<table class='summary' data-source='{escape(source)}'><tr>{head}</tr>"
        f"<tr>{cells}</tr></table>"
    )


def systems_page(folder: Path, out: Path) -> str:
    """The committed evaluations of the default system, with their figures and videos."""
    parts = []
    for sub in sorted(p for p in folder.iterdir() if (p / "summary.json").is_file()):
        s = json.loads((sub / "summary.json").read_text())
        flags = " --randomize --tilt-range 10" if "randomized" in sub.name else ""
        command = f"peg-in-hole evaluate assembly{flags} --seed {s['seed']}"
        parts.append(_summary_table(sub.name, s) + _provenance(s, command))
        parts.append(_media(sub, out / "systems" / sub.name, prefix=f"{sub.name}/"))
    videos = _media(folder, out / "systems")
    body = "".join(parts) + ("<h2>Videos</h2>" + videos if videos else "")
    write_text(out / "systems" / "index.html", _page("The robust system, evaluated", body))
    return "systems/index.html"


def deploy_page(folder: Path, out: Path) -> str:
    """The deployed runs: success, deadline misses, peak force, latency."""
    parts = []
    for path in sorted(folder.glob("*.json")):
        d = json.loads(path.read_text())
        fields = (
            ("success_rate", "success", _pct(d["success_rate"])),
            ("deadline_misses", "deadline misses", str(d["deadline_misses"])),
            ("p95_peak_force_n", "p95 peak force N", f"{d['p95_peak_force_n']:.2f}"),
            (
                "round_trip_ms.p99",
                "observation to action p99 ms",
                f"{d['round_trip_ms']['p99']:.2f}",
            ),
            ("tick_lateness.p99_ms", "tick lateness p99 ms", f"{d['tick_lateness']['p99_ms']:.3f}"),
        )
        command = f"peg-in-hole run --backend {d['backend']} --trials {d['trials']}"
        parts.append(
            f"<h2 id='{path.stem}'>{escape(path.stem)}</h2>"
            + _summary(path.name, d, fields)
            + _provenance(d, command)
        )
    write_text(out / "deploy" / "index.html", _page("The robust system, deployed", "".join(parts)))
    return "deploy/index.html"


def evaluations_page(files: list[Path], out: Path, root: Path) -> str:
    """Single evaluations kept as their summaries (``evaluate --json``): one table each."""
    parts = []
    for path in files:
        s = json.loads(path.read_text())
        name = str(path.relative_to(root).with_suffix(""))
        fields = (
            ("success_rate", "success", _pct(s["success_rate"])),
            ("n_trials", "trials", str(s["n_trials"])),
            ("seed", "seed", str(s["seed"])),
            ("time_s.mean", "mean time s", f"{s['time_s']['mean']:.3f}"),
            ("max_force_n.p95", "p95 peak force N", f"{s['max_force_n']['p95']:.2f}"),
        )
        task = s.get("task", "")
        parts.append(
            f"<h2 id='{escape(path.stem)}'>{escape(name)}</h2>"
            f"<p>task <code>{escape(task)}</code>, system "
            f"<code>{escape(str(s.get('system') or 'paper'))}</code>, policy "
            f"<code>{escape(str(s.get('policy')))}</code></p>"
            + _summary(name, s, fields)
            + _provenance(s, _evaluate_command(s))
        )
    write_text(out / "evaluations" / "index.html", _page("Single evaluations", "".join(parts)))
    return "evaluations/index.html"


def _evaluate_command(s: dict[str, Any]) -> str:
    cfg = s.get("config") or {}
    groups, trials = cfg.get("groups", len(s.get("groups") or [])), cfg.get("trials", "")
    return (
        f"peg-in-hole evaluate {s.get('task', '')} --policy {s.get('policy')} --groups {groups} "
        f"--trials {trials} --seed {s['seed']} (the env config as the JSON records it)"
    )


def tuning_page(folder: Path, out: Path) -> str:
    """The tuning studies as ``peg-in-hole tune`` reported them, and the diagnostics beside."""
    parts = []
    for path in sorted(folder.glob("*.md")):
        title, html = _markdown(path.read_text())
        parts.append(f"<h2 id='{escape(path.stem)}'>{escape(title or path.stem)}</h2>{html}")
    for path in sorted(folder.glob("*.txt")):
        parts.append(f"<h2 id='{escape(path.stem)}'>{escape(path.name)}</h2>")
        parts.append(f"<pre>{escape(path.read_text())}</pre>")
    write_text(out / "tuning" / "index.html", _page("The tuning studies", "".join(parts)))
    return "tuning/index.html"


def _site_link(page: str) -> str:
    """Where a headline row's results page is in the site."""
    parts = Path(page).parts
    if parts[1] == "systems":
        return f"systems/index.html#{Path(page).stem}"
    if parts[1] == "deploy":
        return f"deploy/index.html#{Path(page).stem}"
    return f"{parts[1]}/index.html"


def build(results: str | Path, out: str | Path) -> list[Path]:
    """Write the site from ``results`` into ``out``; returns the pages written."""
    results, out = Path(results), Path(out)
    if not results.is_dir():
        raise ValueError(f"--results must be a folder of results, got {str(results)!r}")
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "style.css", STYLE)
    listed = []
    for folder in sorted(p for p in results.iterdir() if (p / f"{p.name}.json").is_file()):
        listed.append(table_page(folder, out))
    if (results / "systems").is_dir():
        listed.append(("The robust system, evaluated", systems_page(results / "systems", out)))
    if (results / "deploy" / "robust").is_dir():
        listed.append(
            ("The robust system, deployed", deploy_page(results / "deploy" / "robust", out))
        )
    singles = sorted(
        p
        for sub in ("search", "assembly", "camera_realism")
        for p in (results / sub).glob("*.json")
        if (results / sub).is_dir()
    )
    if singles:
        listed.append(("Single evaluations", evaluations_page(singles, out, results)))
    if (results / "tuning").is_dir():
        listed.append(("The tuning studies", tuning_page(results / "tuning", out)))
    made = headline.table(results.parent)
    rows = []
    for row, line in zip(headline.ROWS, made.splitlines()[2:], strict=True):
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        ours, paper = _inline(cells[1]), _inline(cells[2])
        rows.append(
            f"<tr><td><a href='{_site_link(row.page)}'>{_inline(row.result)}</a></td>"
            f"<td>{ours}</td><td>{paper}</td><td><code>{escape(row.command.strip('`'))}</code></td></tr>"
        )
    index = (
        "<p>Every table below is remade by its command from the cell records committed under "
        "<code>results/cells/</code>.</p><h2>Headline results beside the paper</h2>"
        "<table class='headline'><tr><th>result</th><th>this project</th><th>paper</th>"
        "<th>made by</th></tr>"
        + "".join(rows)
        + "</table><h2>Pages</h2><ul>"
        + "".join(f"<li><a href='{href}'>{escape(title)}</a></li>" for title, href in listed)
        + "</ul>"
    )
    write_text(out / "index.html", _page("peg_in_hole results", index, depth=0))
    return [out / "index.html", *(out / href for _, href in listed)]
