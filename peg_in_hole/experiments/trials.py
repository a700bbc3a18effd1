"""An evaluation's trials on disk: one ``trials.npz`` with every outcome and tick record."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from peg_in_hole.agents.episodes import Trial
from peg_in_hole.io import atomic_path

_SCALARS = (
    "group",
    "index",
    "seed",
    "success",
    "steps",
    "time_s",
    "max_force_n",
    "max_torque_nm",
    "force_limit",
    "sim_unstable",
)


def save_trials(trials: list[Trial], path: str | Path) -> Path:
    """Every trial's outcome and tick-level record in one ``.npz`` (read back by load_trials).

    Scalars are one array per field; the tick records are concatenated with their lengths;
    the task's own fields are one JSON string per trial.
    """
    data: dict[str, np.ndarray] = {k: np.array([getattr(t, k) for t in trials]) for k in _SCALARS}
    data["start_offset_mm"] = np.array([t.start_offset_mm for t in trials], dtype=float).reshape(
        -1, 2
    )
    data["ticks"] = np.array([len(t.time) for t in trials], dtype=np.int64)
    for name in ("time", "position_mm", "wrench"):
        data[name] = np.concatenate([getattr(t, name) for t in trials]) if trials else np.empty(0)
    data["fields"] = np.array([json.dumps(t.fields, sort_keys=True) for t in trials])
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **data)  # type: ignore[arg-type]
    return Path(path)


def load_trials(path: str | Path) -> list[Trial]:
    """The trials written by save_trials, in their order (files written before the task
    fields were recorded read back with none)."""
    with np.load(path) as z:
        d = {k: z[k] for k in z.files}
    bounds = np.concatenate([[0], np.cumsum(d["ticks"])])
    fields = d.get("fields")
    out = []
    for i in range(len(d["ticks"])):
        lo, hi = bounds[i], bounds[i + 1]
        out.append(
            Trial(
                group=int(d["group"][i]),
                index=int(d["index"][i]),
                seed=int(d["seed"][i]),
                start_offset_mm=(
                    float(d["start_offset_mm"][i, 0]),
                    float(d["start_offset_mm"][i, 1]),
                ),
                success=bool(d["success"][i]),
                steps=int(d["steps"][i]),
                time_s=float(d["time_s"][i]),
                max_force_n=float(d["max_force_n"][i]),
                max_torque_nm=float(d["max_torque_nm"][i]),
                force_limit=bool(d["force_limit"][i]),
                sim_unstable=bool(d["sim_unstable"][i]),
                time=d["time"][lo:hi],
                position_mm=d["position_mm"][lo:hi],
                wrench=d["wrench"][lo:hi],
                fields={} if fields is None else json.loads(str(fields[i])),
            )
        )
    return out
