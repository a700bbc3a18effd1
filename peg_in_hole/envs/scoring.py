"""What a task adds to the evaluation protocol: per-trial fields from the step infos, summary
fields from the trials, and which evaluations a bundled model's manifest records.

The registry (:mod:`peg_in_hole.envs.registry`) names these per task; they read only the
task's ``info`` entries and config, so the one protocol stays task-blind.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from peg_in_hole.envs.search import SearchEnvConfig


def search_trial_fields(infos: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """A search trial's own fields, from its step infos: whether it ended out of range, whether
    the detector fired with the peg in the mouth (ground truth), whether the peg was ever in."""
    return {
        "out_of_range": bool(infos[-1]["out_of_range"]),
        "fired_in_mouth": any(bool(i["is_success"] and i["in_mouth"]) for i in infos),
        "ever_in_mouth": any(bool(i["in_mouth"]) for i in infos),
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
