"""The DDPG tuning study's choice, checked on the tables' own protocol.

The study (``peg-in-hole tune insertion --algo ddpg``, ``results/tuning/insertion_ddpg.md``)
scored each configuration by two evaluations of 40 episodes, 20,000 steps, one training seed.
Its choice (trial 9) reaches 8.1% in Table 4, where the library's standard configuration
reaches 99.9%: the study's objective is not the tables' model selection. ``reproduce
ddpg_study`` trains the study's chosen configuration, its standard one and the two sampled
ones that came nearest to learning (the highest training success: trials 2 and 1) as Table 4
trains a cell (30,000 steps, model selection every 1,000, 5×50), on development seeds only:
training seeds 11 and 12, evaluation seed 77. The best by mean success is the one Table 4's
DDPG row then trains with (``experiments/tuned/insertion_ddpg.json``).

Trials 1 and 2 are rebuilt from the study's report, which gives each sampled value to three
significant figures.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import optuna

from peg_in_hole.agents.spaces import LIBRARY_DEFAULTS, SPACES
from peg_in_hole.experiments.cells import Cell, Spec
from peg_in_hole.experiments.records import read_record

TRAIN_SEEDS = (11, 12)
"""Development training seeds (the tables train on 1-5)."""
EVAL_SEED = 77
"""Development evaluation seed (the tables evaluate on 2024)."""
SAMPLED: dict[str, dict[str, Any]] = {
    "trial 2": {
        "learning_rate": 7.77e-05,
        "batch_size": 128,
        "gamma": 0.98,
        "tau": 0.02,
        "learning_starts": 5000,
        "train_freq": 4,
        "net_arch": "256x256",
        "normalize_reward": False,
        "action_noise_std": 0.16,
    },
    "trial 1": {
        "learning_rate": 0.00266,
        "batch_size": 64,
        "gamma": 0.98,
        "tau": 0.005,
        "learning_starts": 1000,
        "train_freq": 1,
        "net_arch": "64x64",
        "normalize_reward": False,
        "action_noise_std": 0.357,
    },
}
"""The two sampled trials with the highest training success (53% and 51%), as reported."""


def keys(params: dict[str, Any]) -> dict[str, Any]:
    """A configuration's ``TrainConfig`` keys, as its study trained it."""
    return {"n_envs": 1, "torch_threads": 1, **SPACES["ddpg"](optuna.trial.FixedTrial(params))}


def candidates(tuned: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each candidate's keys: the study's choice (``tuned``), the standard one, trials 2, 1."""
    return {
        "trial 9 (the study's choice)": tuned,
        "trial 10 (the standard configuration)": keys(LIBRARY_DEFAULTS["ddpg"]),
        **{f"{name} (sampled)": keys(params) for name, params in SAMPLED.items()},
    }


def ddpg_study(
    tuned: dict[str, Any],
    trained: Callable[[str, str, int, bool, dict[str, Any] | None, dict[str, Any] | None], Cell],
    quick: bool = False,
) -> Spec:
    """Every candidate on each development seed, seed by seed (a stopped run has seen every
    candidate once before any twice)."""
    cells = [
        replace(trained(label, "ddpg", seed, quick, None, keys_), seed=EVAL_SEED)
        for seed in TRAIN_SEEDS
        for label, keys_ in candidates(tuned).items()
    ]
    return Spec(
        "ddpg_study",
        "DDPG's tuning study checked on Table 4's protocol (development seeds 11, 12; "
        "evaluation seed 77)",
        tuple(cells),
        {},
        reference="trial 10 (the standard configuration)",
        notes=study_notes,
    )


def best(spec: Spec, root: Path) -> tuple[str, dict[str, list[float]]]:
    """The candidate of highest mean success over the development seeds, and every
    candidate's success per seed (from the cells' records under ``root``)."""
    per: dict[str, list[float]] = {}
    for cell in spec.cells:
        record = read_record(root / "cells" / cell.key / "result.json", cell.key)
        per.setdefault(cell.label, []).append(float(record["summary"]["success_rate"]))
    return max(per, key=lambda label: sum(per[label]) / len(per[label])), per


def study_notes(spec: Spec, root: Path) -> str:
    """Markdown: each candidate's mean over the development seeds, and the one chosen."""
    chosen, per = best(spec, root)
    lines = [
        "### The choice\n",
        "| candidate | success, each development seed | mean |",
        "|---|---|---|",
    ]
    for label, values in per.items():
        seeds = ", ".join(f"{100 * v:.1f}%" for v in values)
        lines.append(f"| {label} | {seeds} | {100 * sum(values) / len(values):.1f}% |")
    lines.append(
        f"\nThe best by mean success on the development seeds: **{chosen}**. Table 4's DDPG row "
        "trains with it (`experiments/tuned/insertion_ddpg.json`).\n"
    )
    return "\n".join(lines)
