"""What defines a tuning study, and the record that holds a rerun of it to the same settings.

A study is a :class:`TuneConfig`: a task, an algorithm, its budget (``trials`` of ``timesteps``
environment steps each, scored on ``eval_episodes`` selection episodes), the sampler's seed and
the dotted ``TrainConfig`` keys every trial starts from (``base``). Trial ``k`` trains the run
:func:`trial_config` makes: seed ``TUNING_SEED_BASE + k``, scored on episodes from
``TUNING_EVAL_SEED``, never a table's seeds. The ``base`` keys are checked before any trial
runs: an unknown or bad key, or one the study sets itself (:data:`STUDY_SETS`), is refused in
one line.

The settings that make a study's trials comparable (:data:`STUDY_SETTINGS`: budget, base keys,
scoring, sampler seed) are recorded in ``<out>/study.json`` (:func:`check_study`): a rerun into
the same folder with other settings is refused, naming what differs (``trials``, the budget's
count, may grow on a resume).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from peg_in_hole.agents.algorithms import ALGORITHMS
from peg_in_hole.agents.training import TrainConfig, default_train_config
from peg_in_hole.config import override
from peg_in_hole.envs.registry import task
from peg_in_hole.io import read_json, write_json
from peg_in_hole.systems import DEFAULT_SYSTEM, system

TUNING_SEED_BASE = 100
"""Trial ``k`` trains on seed ``TUNING_SEED_BASE + k`` (the tables train on seeds 1–5)."""
TUNING_EVAL_SEED = 800_000
"""First start seed of a trial's score (model selection uses 900,000, evaluation 2024)."""


@dataclass(frozen=True)
class TuneConfig:
    """One tuning study: an algorithm, its budget and the training it varies."""

    task: str = "insertion"
    """The task trained (its training defaults are every trial's start)."""
    system: str = DEFAULT_SYSTEM
    """The method every trial learns inside (:mod:`peg_in_hole.systems`; Table 4's studies:
    ``paper``)."""
    algo: str = "ppo"
    """The algorithm tuned (one of ``ALGORITHMS``)."""
    trials: int = 20
    """Sampled configurations tried (finished trials; a resumed study counts the earlier ones)."""
    library_trial: bool = True
    """Also try the algorithm's standard configuration (:data:`LIBRARY_DEFAULTS`), once."""
    timesteps: int = 20_000
    """Environment steps each configuration trains for."""
    seed: int = 0
    """The sampler's seed."""
    eval_episodes: int = 40
    """Selection episodes scoring each trial (from ``TUNING_EVAL_SEED``)."""
    base: Mapping[str, Any] = field(default_factory=dict)
    """Dotted ``TrainConfig`` keys every trial starts from (the task's env, ``n_envs``...)."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        task(self.task)  # one clear error for an unknown task
        system(self.system)
        if self.algo not in ALGORITHMS:
            raise ValueError(f"algo must be one of {ALGORITHMS}, got {self.algo!r}")
        for name in ("trials", "timesteps", "eval_episodes"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if fixed := sorted(set(self.base) & set(STUDY_SETS)):
            raise ValueError(
                f"--set {fixed[0]}: the study sets {', '.join(STUDY_SETS)} itself in every trial "
                "(choose the budget with --timesteps and the sampler with --seed)"
            )
        try:
            trial_config(self, 0, {}).validate()  # an unknown or bad key, before any trial runs
        except ValueError as why:
            raise ValueError(f"--set: {why}") from None

    def settings(self) -> dict[str, Any]:
        """What makes the trials of one study comparable (:data:`STUDY_SETTINGS`), as JSON
        reads it back: a study resumes only under the same settings."""
        values = {name: getattr(self, name) for name in STUDY_SETTINGS}
        values["base"] = dict(self.base)
        plain: dict[str, Any] = json.loads(json.dumps(values, default=str))
        return plain


STUDY_SETTINGS = ("task", "system", "algo", "timesteps", "eval_episodes", "seed", "base")
"""The fields of :class:`TuneConfig` that define a study: its trials are comparable only if
they trained on the same task and system, algorithm, budget and base keys and were scored alike
(``trials``, the budget's count, may grow on a resume)."""
STUDY_FILE = "study.json"
"""The file in a study's folder that records its :meth:`TuneConfig.settings`."""
STUDY_SETS = (
    "algo",
    "seed",
    "timesteps",
    "eval_every",
    "eval_episodes",
    "eval_seed",
    "checkpoint_every",
)
"""``TrainConfig`` keys every trial's run gets from the study (:func:`trial_config`), which a
``base`` key would be silently overridden on."""


def check_study(cfg: TuneConfig, out: Path) -> None:
    """Record ``cfg``'s settings in ``out/study.json``, or, where the folder holds a study
    already, refuse other settings with one line naming what differs. A study made before
    the record was kept is read from its ``tuning.json`` where it has one."""
    now = cfg.settings()
    record = out / STUDY_FILE
    if record.is_file():
        was = read_json(record, "the study's settings")
    elif (out / "tuning.json").is_file():
        old = read_json(out / "tuning.json", "the study's report")
        was = {k: old[k] for k in ("task", "algo", "timesteps", "base") if k in old}
        if "sampler_seed" in old:
            was["seed"] = old["sampler_seed"]
    else:
        write_json(record, now)
        return
    if not isinstance(was, dict):
        raise ValueError(f"{record} must hold the study's settings as a JSON object")
    differ = [k for k in STUDY_SETTINGS if k in was and was[k] != now[k]]
    if differ:
        what = "; ".join(f"{k} {json.dumps(was[k])} (now {json.dumps(now[k])})" for k in differ)
        raise ValueError(
            f"the study in {out} was made with other settings: {what}; its trials would not be "
            "comparable: rerun with its settings to resume it, or give another --out"
        )
    if not record.is_file():
        write_json(record, now)


def trial_config(cfg: TuneConfig, number: int, changes: Mapping[str, Any]) -> TrainConfig:
    """The training run of trial ``number`` with the sampled ``changes``."""
    return override(
        default_train_config(cfg.task, cfg.system),
        {
            **cfg.base,
            "algo": cfg.algo,
            "seed": TUNING_SEED_BASE + number,
            "timesteps": cfg.timesteps,
            # two evaluations a run: the trial is scored on the better (tuning.run_scores)
            "eval_every": max(1, cfg.timesteps // 2),
            "eval_episodes": cfg.eval_episodes,
            "eval_seed": TUNING_EVAL_SEED,
            "checkpoint_every": max(1, cfg.timesteps // 2),
            **changes,
        },
    )


__all__ = [
    "STUDY_FILE",
    "STUDY_SETS",
    "STUDY_SETTINGS",
    "TUNING_EVAL_SEED",
    "TUNING_SEED_BASE",
    "TuneConfig",
    "check_study",
    "trial_config",
]
