"""A study's chosen configuration tried once more with a change the search space did not hold.

A change found after a study has run (issue 16: the time feature, :class:`~peg_in_hole.agents.
environments.TimeFeature`) is given to every algorithm on the same terms: its study's chosen
trial is trained again with the change added, on that trial's seed and budget, and scored by the
study's own objective. The amended trial replaces the chosen one only if it ranks higher (the
study's order: best selection success, then the last evaluation, then the training peak), so an
amendment can never cost an algorithm its score, and a tie keeps what the search found.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from peg_in_hole.agents.study import TuneConfig, trial_config
from peg_in_hole.agents.training import train
from peg_in_hole.agents.tuning import rank, run_scores, training_peak
from peg_in_hole.io import read_json


def amend(
    cfg: TuneConfig,
    out: str | Path,
    report: dict[str, Any],
    changes: Mapping[str, Any],
    progress: bool = False,
) -> dict[str, Any]:
    """``report`` (what :func:`~peg_in_hole.agents.tuning.tune` returned) with the chosen trial
    trained again with ``changes`` as one more entry of ``all``, and as ``best`` if it ranks
    higher. The run goes to ``out/trial_NNN_amended`` and resumes there."""
    best = report["best"]
    if best is None:
        raise ValueError(f"{report['algo']} on {report['task']}: no finished trial to amend")
    if not changes:
        raise ValueError("amend needs at least one KEY=VALUE change")
    run = Path(out) / f"trial_{best['number']:03d}_amended"
    merged = {**(best["changes"] or {}), **changes}
    if not (run / "result.json").is_file():
        train(
            trial_config(cfg, best["number"], merged),
            run,
            resume=(run / "last" / "model.zip").is_file(),
            progress=progress,
            command=f"tune {cfg.algo} trial {best['number']} amended",
        )
    wall = float(read_json(run / "result.json", "amended run")["wall_time_s"])
    scores = run_scores(run)
    entry = {
        **best,
        "changes": merged,
        "success": scores["success"],
        "selected_at": scores["selected_at"],
        "final_success": scores["final_success"],
        "wall_s": wall,
        "library_defaults": False,
        "training_peak": training_peak(run),
        "amended": dict(changes),
    }
    all_trials = [t for t in report["all"] if not t.get("amended")] + [entry]
    chosen = entry if rank(entry) > rank(best) else best
    return {
        **report,
        "best": chosen,
        "all": all_trials,
        "wall_s": float(report["wall_s"]) + wall,
        "amendment": {
            "changes": dict(changes),
            "of_trial": best["number"],
            "kept": chosen is entry,
        },
    }


__all__ = ["amend"]
