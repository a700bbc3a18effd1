"""The paper's evaluation protocol (§5): groups × trials from seeded starts, per-group success,
steps, simulated assembly time, peak force and torque; tables, JSON and figures."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from peg_in_hole.config import as_dict
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig
from peg_in_hole.experiments.policies import make_policy
from peg_in_hole.io import write_json
from peg_in_hole.provenance import provenance


@dataclass(frozen=True)
class EvalConfig:
    """One evaluation run."""

    policy: str = "bundled"
    """``bundled`` (the shipped PPO policy), ``zero``, ``scripted`` or a trained model's path."""
    algo: str = "ppo"
    """Algorithm of a model file: ppo, sac, td3 or ddpg."""
    groups: int = 5
    """Groups of trials (paper: 5)."""
    trials: int = 50
    """Trials per group (paper: 50)."""
    seed: int = 0
    """Seed of the trials' start states; never one used in training or model selection."""
    env: InsertionEnvConfig = field(default_factory=InsertionEnvConfig)
    """The environment evaluated."""

    def validate(self) -> None:
        """Raise one clear ``ValueError`` naming the first field out of range."""
        check_protocol(self.groups, self.trials, self.seed)


def check_protocol(groups: object, trials: object, seed: object) -> None:
    """The protocol's groups and trials are integers >= 1 and its seed an integer >= 0."""
    for name, value in (("groups", groups), ("trials", trials)):
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")


@dataclass
class Trial:
    """One trial's outcome and its tick-level record."""

    group: int
    index: int
    seed: int
    start_offset_mm: tuple[float, float]
    success: bool
    steps: int
    time_s: float
    max_force_n: float
    max_torque_nm: float
    force_limit: bool
    sim_unstable: bool
    time: np.ndarray = field(repr=False)
    """Simulated time of each tick, s (n,)."""
    position_mm: np.ndarray = field(repr=False)
    """Tip position relative to the mouth, hole frame, mm (n, 3)."""
    wrench: np.ndarray = field(repr=False)
    """F/T reading, N and N·m (n, 6)."""


def trial_seeds(seed: int, count: int) -> list[int]:
    """The start seeds of ``count`` trials, drawn from ``seed``."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(count)]


def run_trial(
    env: Any,
    policy: Any,
    seed: int,
    group: int,
    index: int,
    on_step: Callable[[dict[str, Any]], None] | None = None,
) -> Trial:
    """One episode from the start drawn by ``seed``; ``on_step`` sees every step's info.

    ``env`` is an insertion or a search env (both keep ``last_log`` and ``to_hole``).
    """
    obs, info = env.reset(seed=seed)
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()  # a stateful policy starts its episode
    offset = info["start_offset_mm"]
    times, positions, wrenches = [], [], []
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        if on_step is not None:
            on_step(info)
        log = env.last_log
        assert log is not None
        times.append(log.time_s)
        positions.append(env.to_hole(log.tcp_pos) * 1e3)
        wrenches.append(log.wrench)
    wrench = np.concatenate(wrenches)
    finite = np.isfinite(wrench).all(axis=1)
    peak = np.abs(wrench[finite]).max(axis=0) if finite.any() else np.zeros(6)
    return Trial(
        group=group,
        index=index,
        seed=seed,
        start_offset_mm=(float(offset[0]), float(offset[1])),
        success=bool(info["is_success"]),
        steps=int(info["steps"]),
        time_s=float(info["time_s"]),
        max_force_n=float(peak[:3].max()),
        max_torque_nm=float(peak[3:].max()),
        force_limit=bool(info["force_limit"]),
        sim_unstable=bool(info["sim_unstable"]),
        time=np.concatenate(times) - times[0][0],
        position_mm=np.concatenate(positions),
        wrench=wrench,
    )


def run_trials(cfg: EvalConfig, progress: bool = True) -> list[Trial]:
    """Every trial of the protocol, with a progress bar on stderr."""
    from tqdm import tqdm

    cfg.validate()
    env = InsertionEnv(cfg.env)
    policy = make_policy(cfg.policy, env, cfg.algo)
    seeds = trial_seeds(cfg.seed, cfg.groups * cfg.trials)
    trials = []
    bar = tqdm(total=len(seeds), desc=f"evaluate {cfg.policy}", unit="trial", disable=not progress)
    for n, seed in enumerate(seeds):
        trials.append(run_trial(env, policy, seed, n // cfg.trials, n % cfg.trials))
        bar.update()
    bar.close()
    env.close()
    return trials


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


def summarize(trials: list[Trial], cfg: Any, task: str = "insertion") -> dict[str, Any]:
    """The JSON summary of a run (see the README for the fields); ``cfg`` is the run's
    evaluation config (insertion or search: its policy, groups and seed)."""
    ok = [t for t in trials if t.success]
    groups = [
        float(np.mean([t.success for t in trials if t.group == g])) for g in range(cfg.groups)
    ]
    return {
        "task": task,
        "policy": cfg.policy,
        "seed": cfg.seed,
        "n_trials": len(trials),
        "success_rate": float(np.mean([t.success for t in trials])),
        "groups": groups,
        "steps": _stats([t.steps for t in ok], ("mean", "median", "p95")),
        "steps_all_trials": _stats([t.steps for t in trials], ("mean", "median", "p95")),
        "time_s": _stats([t.time_s for t in ok], ("mean", "median")),
        "max_force_n": _stats([t.max_force_n for t in trials], ("median", "p95", "max")),
        "max_torque_nm": _stats([t.max_torque_nm for t in trials], ("median", "p95", "max")),
        "force_limit_trials": sum(t.force_limit for t in trials),
        "sim_unstable_trials": sum(t.sim_unstable for t in trials),
        "config": {**as_dict(cfg)},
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
    for label, s in rows:
        cells = [label] + [f"{100 * g:.1f}%" for g in s["groups"]]
        cells.append(f"{100 * s['success_rate']:.1f}%")
        med, tm = s["steps"]["median"], s["time_s"]["mean"]
        cells.append("–" if med is None else f"{med:g}")
        cells.append("–" if tm is None else f"{tm:.3f}")
        cells.append(f"{s['max_force_n']['p95']:.2f}")
        cells.append(f"{s['max_torque_nm']['p95']:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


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

    Scalars are one array per field; the tick records are concatenated with their lengths.
    """
    from peg_in_hole.io import atomic_path

    data: dict[str, np.ndarray] = {k: np.array([getattr(t, k) for t in trials]) for k in _SCALARS}
    data["start_offset_mm"] = np.array([t.start_offset_mm for t in trials], dtype=float).reshape(
        -1, 2
    )
    data["ticks"] = np.array([len(t.time) for t in trials], dtype=np.int64)
    for name in ("time", "position_mm", "wrench"):
        data[name] = np.concatenate([getattr(t, name) for t in trials]) if trials else np.empty(0)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **data)  # type: ignore[arg-type]
    return Path(path)


def load_trials(path: str | Path) -> list[Trial]:
    """The trials written by save_trials, in their order."""
    with np.load(path) as z:
        d = {k: z[k] for k in z.files}
    bounds = np.concatenate([[0], np.cumsum(d["ticks"])])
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
            )
        )
    return out


def evaluate(
    cfg: EvalConfig,
    out: str | Path | None = None,
    json_path: str | Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the protocol; write the JSON summary and the figures when asked; return the summary."""
    trials = run_trials(cfg, progress=progress)
    summary = summarize(trials, cfg)
    if out is not None:
        from peg_in_hole.experiments.figures import write_figures

        summary["figures"] = [str(p) for p in write_figures(trials, Path(out), cfg.policy)]
        summary["trials_file"] = str(save_trials(trials, Path(out) / "trials.npz"))
        write_json(Path(out) / "summary.json", summary)
    if json_path is not None:
        write_json(json_path, summary)
    return summary
