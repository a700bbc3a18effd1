"""Ship a trained run's selected model as package data, with a manifest of how it was made."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from peg_in_hole.io import write_json
from peg_in_hole.provenance import provenance


def bundle_policy(
    run: Path,
    dest: Path,
    evaluation: dict[str, Any],
    command: str,
    extra: dict[str, dict[str, Any]] | None = None,
) -> Path:
    """Copy ``run/best`` into ``dest`` and write ``dest/manifest.json``; returns the manifest.

    ``extra`` adds further evaluations of the same model, by name, without their configs.
    """
    best = run / "best"
    for name in ("model.zip", "vecnormalize.pkl"):
        if not (best / name).is_file():
            raise ValueError(f"{best / name} is missing: is {run} a finished training run?")
    dest.mkdir(parents=True, exist_ok=True)
    for name in ("model.zip", "vecnormalize.pkl"):
        shutil.copyfile(best / name, dest / name)
    config = json.loads((run / "config.json").read_text())
    result = json.loads((run / "result.json").read_text())
    manifest = {
        "training_command": config["command"],
        "bundle_command": command,
        "algo": config["config"]["algo"],
        "seed": config["config"]["seed"],
        "timesteps": result["num_timesteps"],
        "wall_time_s": result["wall_time_s"],
        "selected": result["best_selection"],
        "training_git": config["git"],
        "training_versions": config["versions"],
        "train_config": config["config"],
        "evaluation": {k: v for k, v in evaluation.items() if k not in ("config", "figures")},
        "evaluation_env": evaluation["config"]["env"],
        **{
            name: {k: v for k, v in e.items() if k not in ("config", "figures")}
            for name, e in (extra or {}).items()
        },
        **{f"bundle_{k}": v for k, v in provenance().items()},
    }
    return write_json(dest / "manifest.json", manifest)
