"""An equal hyperparameter-tuning budget for every algorithm, searched with Optuna.

Each algorithm gets the same number of configurations (``trials``), each trained for the same
number of environment steps (``timesteps``) and scored on the same selection episodes, as the
RL Baselines3 Zoo tunes its agents (a TPE sampler over a search space per algorithm), and each
study also tries its algorithm's standard configuration once (``LIBRARY_DEFAULTS``). A trial
scores what a table would keep of its run: the success of its best model-selection evaluation
(the model its ``best/`` holds), not of its last, because the tables evaluate each cell's best
model and the off-policy agents often learn the task and then lose it. Of trials with the same
score the best is the one whose last evaluation kept more of it, then the one whose training
episodes reached the higher moving success (``training_peak``: a run that learned the task
between two evaluations), then the earlier one. The
seeds never meet the tables' (a table trains on seeds 1–5, selects its models on episodes from
900,000 and evaluates on 2024): trial ``k`` trains on seed ``100 + k`` and is scored on 40
episodes from 800,000.

A study lives in ``<out>/study.db`` (SQLite), its defining settings (budget, base keys,
scoring, sampler seed) in ``<out>/study.json``: a rerun into the same folder with other settings
is refused, naming what differs, since its trials would not be comparable (what defines a study
and each trial's run: :mod:`peg_in_hole.agents.study`). The database lets
a killed tuning resume where it stopped: the trials it finished are kept, and the budget
counts finished trials only (``trials`` may grow on a resume). A trial it was
running is marked failed once its heartbeat is three minutes old, and it is tried again with
the same configuration. Each trial's
training run is ``<out>/trial_<kkk>/`` (three digits); ``<out>/tuning.json`` records every trial and the best
configuration as dotted ``TrainConfig`` keys (``--set`` them, or give them to a spec).

A study of the first objective (the last evaluation's success, study name ``TASK_ALGO``) is
carried into the current one (``TASK_ALGO_selected``) on its first resume: every finished trial
is rescored from its run folder, its last score kept as ``final_success``, and the trial numbers
stay those of the run folders (an unfinished trial is carried as failed).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback
from optuna.trial import TrialState

from peg_in_hole.agents.curves import load_monitor
from peg_in_hole.agents.selection import selection_history
from peg_in_hole.agents.spaces import LIBRARY_DEFAULTS, SPACES
from peg_in_hole.agents.study import (
    TUNING_EVAL_SEED,
    TUNING_SEED_BASE,
    TuneConfig,
    check_study,
    trial_config,
)
from peg_in_hole.agents.training import train
from peg_in_hole.io import write_json

OBJECTIVE = "selected"
"""The objective's name, the suffix of the study's: the best selection success of a run."""


def run_scores(run: Path) -> dict[str, float]:
    """A trial run's scores from its model-selection log: ``success`` (the best evaluation's,
    the objective), ``selected_at`` (its steps, the earliest of equal ones) and
    ``final_success`` (the last evaluation's)."""
    history = selection_history(run)
    if not history:
        raise ValueError(f"{run}: no model-selection evaluation was logged")
    best = max(history, key=lambda row: float(row["success_rate"]))
    return {
        "success": float(best["success_rate"]),
        "selected_at": float(best["num_timesteps"]),
        "final_success": float(history[-1]["success_rate"]),
    }


TRAINING_WINDOW = 100
"""Training episodes in the moving success rate of :func:`training_peak`."""


def training_peak(run: Path) -> float:
    """The highest moving success rate over ``TRAINING_WINDOW`` training episodes of a run
    (its exploring policy, from the episode monitor; 0 without one): whether it ever learned
    the task, even where no model-selection evaluation caught it."""
    success = np.array([e.get("is_success", 0.0) for e in load_monitor(run / "monitor")])
    if success.size == 0:
        return 0.0
    window = min(TRAINING_WINDOW, success.size)
    return float(np.convolve(success, np.ones(window) / window, mode="valid").max())


def _carry_over(storage: RDBStorage, legacy: str, name: str, out: Path) -> None:
    """Copy the study ``legacy`` (last-evaluation objective) into ``name``, every finished trial
    rescored from its run folder, in order, so that trial numbers still name the run folders."""
    previous = optuna.load_study(study_name=legacy, storage=storage)
    study = optuna.create_study(study_name=name, storage=storage, direction="maximize")
    for t in previous.get_trials(deepcopy=False):
        attrs = {**t.user_attrs, "carried_from": legacy}
        if t.state == TrialState.COMPLETE:
            scores = run_scores(out / f"trial_{t.number:03d}")
            attrs.update(selected_at=scores["selected_at"], final_success=scores["final_success"])
            value: float | None = scores["success"]
            state = TrialState.COMPLETE
        else:
            value, state = None, TrialState.FAIL
        study.add_trial(
            optuna.trial.create_trial(
                params=t.params,
                distributions=t.distributions,
                value=value,
                state=state,
                user_attrs=attrs,
            )
        )


def tune(cfg: TuneConfig, out: str | Path, progress: bool = False) -> dict[str, Any]:
    """Run (or resume) the study into ``out``; returns what ``tuning.json`` holds."""
    cfg.validate()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    check_study(cfg, out)
    with warnings.catch_warnings():  # the heartbeat is an experimental feature of Optuna
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = RDBStorage(
            f"sqlite:///{(out / 'study.db').resolve()}",
            heartbeat_interval=60,
            grace_period=180,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1),
        )
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    legacy, name = f"{cfg.task}_{cfg.algo}", f"{cfg.task}_{cfg.algo}_{OBJECTIVE}"
    studies = optuna.get_all_study_names(storage)
    if legacy in studies and name not in studies:
        _carry_over(storage, legacy, name, out)
    study = optuna.create_study(
        study_name=name,
        storage=storage,
        direction="maximize",
        sampler=_sampler(cfg, 0),
        load_if_exists=True,
    )
    marked = any("library_defaults" in t.user_attrs for t in study.get_trials(deepcopy=False))
    if cfg.library_trial and not marked:
        study.enqueue_trial(LIBRARY_DEFAULTS[cfg.algo], user_attrs={"library_defaults": True})
    existing = len(study.get_trials(deepcopy=False))
    if existing:  # a resumed study draws on from where it was, not its first draws again
        study = optuna.load_study(study_name=name, storage=storage, sampler=_sampler(cfg, existing))
    space = SPACES[cfg.algo]

    def objective(trial: optuna.Trial) -> float:
        changes = space(trial)
        run = out / f"trial_{trial.number:03d}"
        start = time.perf_counter()
        train(
            trial_config(cfg, trial.number, changes),
            run,
            progress=progress,
            command=f"tune {cfg.algo} trial {trial.number}",
        )
        trial.set_user_attr("wall_s", time.perf_counter() - start)
        trial.set_user_attr(
            "changes", {k: list(v) if isinstance(v, tuple) else v for k, v in changes.items()}
        )
        scores = run_scores(run)
        trial.set_user_attr("selected_at", scores["selected_at"])
        trial.set_user_attr("final_success", scores["final_success"])
        return scores["success"]

    finished = sum(t.state == TrialState.COMPLETE for t in study.get_trials(deepcopy=False))
    budget = cfg.trials + int(cfg.library_trial)  # the sampled ones and the library's
    if finished < budget:
        study.optimize(objective, n_trials=budget - finished)
    report = _report(cfg, study, out)
    write_json(out / "tuning.json", report)
    return report


def save_best(report: Mapping[str, Any], path: str | Path, command: str) -> Path:
    """Write a study's chosen configuration where a spec reads it: every dotted key its
    trials trained with (the study's ``base`` and the best trial's sampled ``changes``), the
    trial, its scores, the study's budget and wall time, and ``command``, which made it."""
    best = report["best"]
    if best is None:
        raise ValueError(f"{report['algo']} on {report['task']}: no finished trial to save")
    return write_json(
        Path(path),
        {
            "task": report["task"],
            "algo": report["algo"],
            "keys": {**report["base"], **(best["changes"] or {})},
            "trial": best["number"],
            "success": best["success"],
            "selected_at": best["selected_at"],
            "final_success": best["final_success"],
            "score": report["score"],
            "budget": {"trials": report["trials"], "timesteps": report["timesteps"]},
            "wall_s": report["wall_s"],
            "every_trial": [
                {
                    k: t[k]
                    for k in (
                        "number",
                        "state",
                        "success",
                        "final_success",
                        "wall_s",
                        "training_peak",
                        "library_defaults",
                    )
                }
                | ({"amended": t["amended"]} if t.get("amended") else {})
                for t in report["all"]
            ],
            "command": command,
        },
    )


def format_study(report: Mapping[str, Any], command: str) -> str:
    """Markdown of a study: every trial's scores and sampled settings, the chosen one first."""
    best = report["best"]
    finished = sum(t["state"] == "COMPLETE" for t in report["all"])
    lines = [
        f"## {report['algo'].upper()} on {report['task']}: {finished} trials of "
        f"{report['timesteps']:,} steps ({len(report['all']) - finished} more killed), "
        f"{report['wall_s'] / 60:.0f} min of training\n",
        f"Command: `{command}`. Score: {report['score']}. Every trial trains with "
        + ", ".join(f"`{k}={v}`" for k, v in report["base"].items())
        + ".\n",
        f"Chosen: trial {best['number']}." if best else "No trial finished.",
        "",
        "| trial | kind | score | last evaluation | training peak | wall s | sampled settings |",
        "|---|---|---|---|---|---|---|",
    ]
    for t in report["all"]:
        if t["state"] != "COMPLETE":
            lines.append(f"| {t['number']} | {t['state'].lower()} | – | – | – | – | – |")
            continue
        kind = "standard" if t["library_defaults"] else "sampled"
        if t.get("amended"):
            kind = "chosen, amended: " + ", ".join(f"`{k}={v}`" for k, v in t["amended"].items())
        changes = ", ".join(
            f"`{k.split('.')[-1]}={f'{v:.3g}' if isinstance(v, float) else v}`"
            for k, v in (t["changes"] or {}).items()
        )
        chosen = best and t["number"] == best["number"] and t.get("amended") == best.get("amended")
        mark = " **(chosen)**" if chosen else ""
        lines.append(
            f"| {t['number']}{mark} | {kind} | {100 * t['success']:.1f}% "
            f"| {100 * (t['final_success'] or 0):.1f}% | {100 * (t['training_peak'] or 0):.0f}% "
            f"| {t['wall_s'] or 0:.0f} | {changes} |"
        )
    return "\n".join(lines) + "\n"


def _sampler(cfg: TuneConfig, existing: int) -> optuna.samplers.TPESampler:
    """TPE (multivariate, as the RL Zoo runs it) after ``trials // 3`` random configurations,
    seeded past the ``existing`` trials of a resumed study: seeded with ``cfg.seed`` alone, a
    resumed sampler would draw the study's first configurations again."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.samplers.TPESampler(
            seed=cfg.seed + existing, n_startup_trials=max(1, cfg.trials // 3), multivariate=True
        )


def rank(trial: Mapping[str, Any]) -> tuple[float, float, float, int]:
    final = trial.get("final_success")
    return (
        float(trial["success"]),
        -1.0 if final is None else float(final),
        float(trial.get("training_peak") or 0.0),
        -int(trial["number"]),
    )


def _report(cfg: TuneConfig, study: optuna.Study, out: Path) -> dict[str, Any]:
    trials: list[dict[str, Any]] = [
        {
            "number": t.number,
            "state": t.state.name,
            "success": t.value,
            "params": t.params,
            "changes": t.user_attrs.get("changes"),
            "selected_at": t.user_attrs.get("selected_at"),
            "final_success": t.user_attrs.get("final_success"),
            "wall_s": t.user_attrs.get("wall_s"),
            "library_defaults": bool(t.user_attrs.get("library_defaults", False)),
            "training_peak": training_peak(out / f"trial_{t.number:03d}")
            if t.state == TrialState.COMPLETE
            else None,
        }
        for t in study.get_trials(deepcopy=False)
    ]
    done = [t for t in trials if t["state"] == "COMPLETE" and t["success"] is not None]
    # equal scores: the configuration that kept more of it at its last evaluation, then the
    # one whose training episodes came nearer to the task, then the earlier trial
    best = max(done, key=rank) if done else None
    return {
        "task": cfg.task,
        "algo": cfg.algo,
        "trials": cfg.trials,
        "timesteps": cfg.timesteps,
        "sampler_seed": cfg.seed,
        "training_seeds": f"{TUNING_SEED_BASE} + trial number",
        "score": f"success on {cfg.eval_episodes} selection episodes from {TUNING_EVAL_SEED} "
        "of the run's best model-selection evaluation (one every half of its steps; "
        "final_success: its last)",
        "base": dict(cfg.base),
        "best": best,
        "wall_s": math.fsum(float(t["wall_s"] or 0.0) for t in trials),
        "all": trials,
    }


__all__ = [
    "LIBRARY_DEFAULTS",
    "OBJECTIVE",
    "SPACES",
    "TuneConfig",
    "format_study",
    "rank",
    "run_scores",
    "save_best",
    "training_peak",
    "tune",
]
