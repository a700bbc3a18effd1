"""The paper's evaluation protocol (§5) for any task of the registry: groups × trials from
seeded starts; per-group success, steps, simulated assembly time, peak force and torque, and
the task's own fields; one JSON summary, one trials file, one set of figures and, when asked,
a video of chosen trials (:mod:`~peg_in_hole.experiments.video`; :func:`record_trial` records
one trial alone).

The summary's fields: ``task``, ``policy``, ``seed``, ``n_trials``, ``success_rate``,
``groups`` (success per group), ``steps`` and ``time_s`` over the successful trials,
``steps_all_trials``, ``max_force_n`` and ``max_torque_nm`` {median, p95, max} over every
trial whose simulation did not diverge, ``force_limit_trials``, ``sim_unstable_trials`` (the
diverged ones, flagged in the table), then the task's fields (the search:
``observation``, ``masks``, ``range_violations``, ``detector``), the run's ``config`` and its
provenance (git revision, package versions).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from peg_in_hole.agents.environments import make_env
from peg_in_hole.agents.episodes import Trial, run_episode, trial_seeds
from peg_in_hole.agents.policies import StagedPolicy, make_policy
from peg_in_hole.config import as_dict
from peg_in_hole.control.impedance import ImpedanceConfig
from peg_in_hole.control.spiral import SpiralConfig
from peg_in_hole.envs.registry import system_of, task, task_of
from peg_in_hole.experiments.figures import write_figures
from peg_in_hole.experiments.trials import save_trials
from peg_in_hole.experiments.video import VideoRecorder
from peg_in_hole.io import write_json
from peg_in_hole.provenance import provenance


@dataclass(frozen=True)
class EvalConfig:
    """One evaluation run."""

    task: str = "insertion"
    """A task of the registry: ``insertion`` or ``search``."""
    policy: str = "bundled"
    """A built-in policy of the task (``bundled``, the shipped PPO policy; insertion: ``zero``,
    ``scripted``, ``impedance``; search: ``spiral``, ``zero``) or a trained model's path."""
    algo: str = "ppo"
    """Algorithm of a model file: ppo, sac, td3 or ddpg."""
    groups: int = 5
    """Groups of trials (paper: 5)."""
    trials: int = 50
    """Trials per group (paper: 50)."""
    seed: int = 0
    """Seed of the trials' start states; never one used in training or model selection."""
    env: Any = None
    """The evaluated env's config (None: the task's defaults)."""
    spiral: SpiralConfig = field(default_factory=SpiralConfig)
    """The spiral search baseline's geometry (policy ``spiral``)."""
    impedance: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    """The adaptive impedance baseline's gains (policy ``impedance``)."""
    unnormalized: bool = False
    """Run a model file whose ``vecnormalize.pkl`` is missing on raw observations, on purpose
    (without it a missing normalizer is an error)."""
    time_feature: bool = False
    """The insertion's observation with the time feature, for a model trained with it
    (``TrainConfig.time_feature``)."""

    def __post_init__(self) -> None:
        spec = task(self.task)
        if self.env is None:
            object.__setattr__(self, "env", spec.config_class())
        elif task_of(self.env) is not spec:
            raise ValueError(f"env is not a {self.task} config ({type(self.env).__name__})")

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        check_protocol(self.groups, self.trials, self.seed)
        self.spiral.validate()
        self.impedance.validate()


def check_protocol(groups: object, trials: object, seed: object) -> None:
    """The protocol's groups and trials are integers >= 1 and its seed an integer >= 0."""
    for name, value in (("groups", groups), ("trials", trials)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")


def run_trials(
    cfg: EvalConfig,
    progress: bool = True,
    video: str | Path | None = None,
    video_trials: tuple[int, ...] = (0,),
) -> list[Trial]:
    """Every trial of the protocol, with a progress bar on stderr; with ``video``, the trials
    numbered ``video_trials`` (0-based, in protocol order) recorded into that MP4 file."""
    trials, recorder = _record_trials(cfg, progress, video, video_trials)
    if recorder is not None:
        recorder.write()
    return trials


def record_trial(cfg: EvalConfig, video: str | Path, trial: int = 0) -> Trial:
    """Trial number ``trial`` of the protocol alone (0-based, its start drawn as in the whole
    run), recorded into the MP4 file ``video``."""
    trials, recorder = _record_trials(cfg, False, video, (trial,), only=True)
    assert recorder is not None
    recorder.write()
    return trials[0]


def _record_trials(
    cfg: EvalConfig,
    progress: bool,
    video: str | Path | None,
    video_trials: tuple[int, ...],
    only: bool = False,
) -> tuple[list[Trial], VideoRecorder | None]:
    """:func:`run_trials`' trials (``only``: the ``video_trials`` alone) and, with ``video``,
    the recorder holding the chosen trials' tick records, not rendered yet."""
    cfg.validate()
    total = cfg.groups * cfg.trials
    if video is not None and not all(0 <= k < total for k in video_trials):
        raise ValueError(f"video trials must be in 0..{total - 1}, got {list(video_trials)}")
    spec = task(cfg.task)
    env = make_env(cfg.env, time_feature=cfg.time_feature)
    configs = {"spiral": cfg.spiral, "impedance": cfg.impedance}
    policy = make_policy(spec, cfg.policy, env, cfg.algo, configs, cfg.unnormalized)
    if isinstance(policy, StagedPolicy):  # its insertion policy never looks at the cameras
        env.render_masks = False
    seeds = trial_seeds(cfg.seed, total)
    desc = f"{spec.name} {cfg.policy}"
    recorder = None
    if video is not None:
        randomize = getattr(cfg.env, "randomize", None)
        scene = "randomized" if randomize is not None and randomize.active() else "nominal"
        label = f"{spec.name} {system_of(cfg.env)} {cfg.policy}, {scene}"
        recorder = VideoRecorder(env, video, label=label, stage=spec.name)
    trials = []
    try:
        for n, seed in enumerate(tqdm(seeds, desc=desc, unit="trial", disable=not progress)):
            if only and n not in video_trials:
                continue
            trial = run_episode(
                env,
                policy,
                seed,
                n // cfg.trials,
                n % cfg.trials,
                trial_fields=spec.trial_fields,
                recorder=recorder if n in video_trials else None,
            )
            trials.append(trial)
    finally:
        if recorder is not None:
            recorder.close()
    env.close()
    return trials, recorder


LOOPS = ("compiled", "python", "both")
"""How a trial's steps ran: all in the C tick loop, all in Python, or some of each (the
search's steps halt per tick, so they run in Python; its settle steps in C)."""


def _stats(values: list[float], keys: tuple[str, ...]) -> dict[str, float | None]:
    if not values:
        return {k: None for k in keys}
    a = np.asarray(values, dtype=np.float64)
    table = {
        "mean": float(a.mean()),
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
    }
    return {k: table[k] for k in keys}


def summarize(trials: list[Trial], cfg: EvalConfig) -> dict[str, Any]:
    """The JSON summary of a run (fields in the module's docstring)."""
    spec = task(cfg.task)
    ok = [t for t in trials if t.success]
    stable = [t for t in trials if not t.sim_unstable]
    groups = [
        float(np.mean([t.success for t in trials if t.group == g])) for g in range(cfg.groups)
    ]
    records = [
        {"success": t.success, "group": t.group, "time_s": t.time_s, **t.fields} for t in trials
    ]
    return {
        "task": cfg.task,
        "system": system_of(cfg.env),
        "policy": cfg.policy,
        "seed": cfg.seed,
        "n_trials": len(trials),
        "success_rate": float(np.mean([t.success for t in trials])),
        "groups": groups,
        "steps": _stats([t.steps for t in ok], ("mean", "median", "p95")),
        "steps_all_trials": _stats([t.steps for t in trials], ("mean", "median", "p95")),
        "time_s": _stats([t.time_s for t in ok], ("mean", "median")),
        # a diverged simulation's readings are not forces: its trials are counted, not scored
        "max_force_n": _stats([t.max_force_n for t in stable], ("median", "p95", "max")),
        "max_torque_nm": _stats([t.max_torque_nm for t in stable], ("median", "p95", "max")),
        "force_limit_trials": sum(t.force_limit for t in trials),
        "sim_unstable_trials": sum(t.sim_unstable for t in trials),
        "tick_loop_trials": {k: sum(t.tick_loop == k for t in trials) for k in LOOPS},
        **spec.summary_fields(records, cfg.env),
        "config": as_dict(cfg),
        **provenance(),
    }


def format_table(rows: list[tuple[str, dict[str, Any]]]) -> str:
    """Per-group success like the paper's Table 4, one row per labelled summary."""
    if not rows:
        return ""
    n_groups = len(rows[0][1]["groups"])
    head = (
        ["run"]
        + [f"exp {g + 1}" for g in range(n_groups)]
        + ["average", "steps med", "time s", "F p95 N", "M p95 N·m"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    notes: list[str] = []
    for label, s in rows:
        cells = [label] + [f"{100 * g:.1f}%" for g in s["groups"]]
        cells.append(f"{100 * s['success_rate']:.1f}%")
        med, tm = s["steps"]["median"], s["time_s"]["mean"]
        cells.append("–" if med is None else f"{med:g}")
        cells.append("–" if tm is None else f"{tm:.3f}")
        unstable = s.get("sim_unstable_trials", 0)
        mark = "*" if unstable else ""
        f95, m95 = s["max_force_n"]["p95"], s["max_torque_nm"]["p95"]
        cells.append(("–" if f95 is None else f"{f95:.2f}") + mark)
        cells.append(("–" if m95 is None else f"{m95:.3f}") + mark)
        lines.append("| " + " | ".join(cells) + " |")
        if unstable:
            notes.append(
                f"* {label}: {unstable} of {s['n_trials']} trials diverged (sim_unstable); "
                "their readings are left out of F and M"
            )
    return "\n".join(lines + notes)


def evaluate(
    cfg: EvalConfig,
    out: str | Path | None = None,
    json_path: str | Path | None = None,
    progress: bool = True,
    video: str | Path | None = None,
    video_trials: tuple[int, ...] = (0,),
) -> dict[str, Any]:
    """Run the protocol; write the trials and the summary, then the figures, then a video of
    chosen trials when asked; return the summary. Each file is written atomically, the results
    first: a figure or the video that cannot be written (a full disk) loses none of them."""
    trials, recorder = _record_trials(cfg, progress, video, video_trials)
    summary = summarize(trials, cfg)
    results = [] if json_path is None else [Path(json_path)]
    if out is not None:
        summary["trials_file"] = str(save_trials(trials, Path(out) / "trials.npz"))
        results.insert(0, Path(out) / "summary.json")
    for path in results:
        write_json(path, summary)
    if out is not None:
        label = f"{task(cfg.task).label_prefix}{cfg.policy}"
        summary["figures"] = [str(p) for p in write_figures(trials, Path(out), label)]
        for path in results:  # now naming the figures
            write_json(path, summary)
    if recorder is not None:
        recorder.write()
    return summary


__all__ = [
    "EvalConfig",
    "check_protocol",
    "evaluate",
    "format_table",
    "record_trial",
    "run_trials",
    "summarize",
]
