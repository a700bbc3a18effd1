"""What a task adds to the evaluation protocol: per-trial fields from the step infos, summary
fields from the trials, and which evaluations a bundled model's manifest records.

The registry (:mod:`peg_in_hole.envs.registry`) names these per task; they read only the
task's ``info`` entries and config, so the one protocol stays task-blind.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from peg_in_hole.envs.search import SearchEnvConfig


def _felt(infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The search by feel's outcome (``task.feel_after``) when it ran, as ``feel_search``."""
    felt = [i["feel_search"] for i in infos if "feel_search" in i]
    return {"feel_search": dict(felt[-1])} if felt else {}


def _felt_summary(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """How often the search went on by feel, and how often that found the mouth."""
    felt = [r["feel_search"] for r in records if "feel_search" in r]
    if not felt:
        return {}
    return {"feel_search": {"episodes": len(felt), "found": sum(bool(f["found"]) for f in felt)}}


def search_trial_fields(infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """A search trial's own fields, from its step infos: whether it ended out of range, whether
    the detector fired with the peg in the mouth (ground truth), whether the peg was ever in,
    and the search by feel's outcome when it ran."""
    return {
        "out_of_range": bool(infos[-1]["out_of_range"]),
        "fired_in_mouth": any(bool(i["is_success"] and i["in_mouth"]) for i in infos),
        "ever_in_mouth": any(bool(i["in_mouth"]) for i in infos),
        **_felt(infos),
    }


def search_summary_fields(
    records: Sequence[Mapping[str, Any]], env: SearchEnvConfig
) -> dict[str, Any]:
    """The search summary's own fields: observation mode and mask source, range violations,
    and the drop detector's episode-level precision and recall against ``in_mouth``: a
    detection is true when the peg was in the mouth at the step it fired; an episode counts
    for recall when the peg was in the mouth at any step."""
    fired = [r for r in records if r["success"]]
    true_pos = sum(bool(r["fired_in_mouth"]) for r in fired)
    in_mouth = [r for r in records if r["ever_in_mouth"]]
    caught = sum(bool(r["success"] and r["fired_in_mouth"]) for r in in_mouth)
    return {
        "observation": env.task.observation,
        "masks": env.task.masks,
        "range_violations": sum(bool(r["out_of_range"]) for r in records),
        "detector": {
            "episodes": len(records),
            "fired": len(fired),
            "true_positives": true_pos,
            "in_mouth_episodes": len(in_mouth),
            "precision": true_pos / len(fired) if fired else None,
            "recall": caught / len(in_mouth) if in_mouth else None,
        },
        **_felt_summary(records),
    }


def search_bundle_evaluations(env: SearchEnvConfig) -> dict[str, dict[str, Any]]:
    """What a bundled search model's manifest records: a tri-modal model with the U-Net's
    masks on the rendered frames (how it ships) and with the simulator's masks."""
    if env.task.observation != "tri-modal":
        return {"evaluation": {}}
    return {
        "evaluation": {"task.masks": "unet"},
        "evaluation_ground_truth_masks": {"task.masks": "ground-truth"},
    }


def _peaks(infos: Sequence[Mapping[str, Any]], stage: str) -> tuple[float | None, float | None]:
    steps = [i for i in infos if i["stage"] == stage]
    if not steps:
        return None, None
    return max(float(i["max_force_n"]) for i in steps), max(
        float(i["max_torque_nm"]) for i in steps
    )


def assembly_trial_fields(infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """An assembly trial's own fields: each stage's outcome, steps and peaks, the hand-off (its
    step, tick, time and the state handed over; None if it never fired), and whether it was
    false (the detector fired with the peg not in the mouth)."""
    last = infos[-1]
    handoff = last["handoff"]
    search = [i for i in infos if i["stage"] == "search"]
    search_f, search_m = _peaks(infos, "search")
    insert_f, insert_m = _peaks(infos, "insertion")
    return {
        "search_success": bool(handoff is not None and handoff["in_mouth"]),
        "insertion_success": bool(last["is_success"]),
        "search_steps": int(last["search_steps"]),
        "insertion_steps": int(last["insertion_steps"]),
        "search_ticks": sum(int(i["ticks"]) for i in search),
        "handoff": handoff,
        "false_handoff": bool(last["false_handoff"]),
        "fired_in_mouth": bool(handoff is not None and handoff["in_mouth"]),
        "ever_in_mouth": any(bool(i["in_mouth"]) for i in search),
        "out_of_range": any(bool(i.get("out_of_range", False)) for i in search),
        "search_peak_force_n": search_f,
        "search_peak_torque_nm": search_m,
        "insertion_peak_force_n": insert_f,
        "insertion_peak_torque_nm": insert_m,
        **_felt(search),
    }


def _spread(values: Sequence[float | None]) -> dict[str, float | None]:
    kept = [float(v) for v in values if v is not None]
    if not kept:
        return {"median": None, "p95": None, "max": None}
    a = np.asarray(kept)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
    }


def assembly_summary_fields(records: Sequence[Mapping[str, Any]], env: Any) -> dict[str, Any]:
    """The assembly summary's own fields: each stage's success (the insertion's over the trials
    handed over), per-group stage success and time (Table 6), steps per stage, per-stage
    peaks, the hand-off's precision and recall (as the search's detector: against the peg
    being in the mouth) and the false hand-offs, and the state the insertion started from."""
    n_groups = 1 + max((int(r["group"]) for r in records), default=0)
    handed = [r for r in records if r["handoff"] is not None]
    fired_true = [r for r in handed if r["fired_in_mouth"]]
    ok = [r for r in records if r["success"]]

    def rate(rows: Sequence[Mapping[str, Any]], key: str) -> float | None:
        return float(np.mean([bool(r[key]) for r in rows])) if rows else None

    def per_group(fn: Any) -> list[float | None]:
        return [fn([r for r in records if int(r["group"]) == g]) for g in range(n_groups)]

    in_mouth = [r for r in records if r["ever_in_mouth"]]
    caught = sum(bool(r["fired_in_mouth"]) for r in in_mouth)
    states = [r["handoff"] for r in fired_true]
    return {
        "masks": env.search.task.masks,
        "search_success_rate": rate(records, "search_success"),
        "insertion_success_rate": rate(fired_true, "insertion_success"),
        "table6": {
            "search_success": per_group(lambda rows: rate(rows, "search_success")),
            "insertion_success": per_group(
                lambda rows: rate([r for r in rows if r["fired_in_mouth"]], "insertion_success")
            ),
            "assembly_time_s": per_group(
                lambda rows: (
                    float(np.mean([r["time_s"] for r in rows if r["success"]]))
                    if any(r["success"] for r in rows)
                    else None
                )
            ),
        },
        "stage_steps": {
            stage: {
                "mean": float(np.mean([r[f"{stage}_steps"] for r in ok])) if ok else None,
                "median": float(np.median([r[f"{stage}_steps"] for r in ok])) if ok else None,
            }
            for stage in ("search", "insertion")
        },
        "stage_peaks": {
            stage: {
                "force_n": _spread([r[f"{stage}_peak_force_n"] for r in records]),
                "torque_nm": _spread([r[f"{stage}_peak_torque_nm"] for r in records]),
            }
            for stage in ("search", "insertion")
        },
        "handoff": {
            "episodes": len(records),
            "fired": len(handed),
            "true_positives": len(fired_true),
            "in_mouth_episodes": len(in_mouth),
            "precision": len(fired_true) / len(handed) if handed else None,
            "recall": caught / len(in_mouth) if in_mouth else None,
            "false_handoffs": sum(bool(r["false_handoff"]) for r in records),
            "state": {
                "lateral_mm": _spread([s["lateral_mm"] for s in states]),
                "tilt_deg": _spread([s["tilt_deg"] for s in states]),
                "depth_mm": _spread([-s["offset_mm"][2] for s in states]),
                "float_compression_mm": _spread([s["float_compression_mm"] for s in states]),
            },
        },
        "range_violations": sum(bool(r["out_of_range"]) for r in records),
        **_felt_summary(records),
    }
