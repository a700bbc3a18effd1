"""The one episode loop: evaluation trials and training's model selection both run it.

:func:`run_episode` resets the env from a seed, starts the policy's episode, steps until the
episode ends and returns a :class:`Trial`: the outcome every task reports (success, steps,
simulated time, peak force and torque, safety and stability flags), the return, the task's
own fields (from its registry entry, computed from the step infos) and, when asked, the
tick-level record of the tip path and the F/T reading.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from peg_in_hole.envs.registry import TrialFields


@dataclass
class Trial:
    """One episode's outcome and, when recorded, its tick-level record."""

    group: int
    index: int
    seed: int
    start_offset_mm: tuple[float, float]
    success: bool
    steps: int
    time_s: float
    """Simulated time of the episode, s."""
    max_force_n: float
    """Peak |F| component over every finite tick reading, N."""
    max_torque_nm: float
    """Peak |M| component over every finite tick reading, N·m."""
    force_limit: bool
    sim_unstable: bool
    time: np.ndarray = field(repr=False)
    """Simulated time of each tick from the episode's first, s (n,); empty if not recorded."""
    position_mm: np.ndarray = field(repr=False)
    """Tip position relative to the mouth, hole frame, mm (n, 3)."""
    wrench: np.ndarray = field(repr=False)
    """F/T reading, N and N·m (n, 6)."""
    episode_return: float = 0.0
    """Sum of the rewards."""
    step_peak_force_n: float = 0.0
    """Largest per-step ``info["max_force_n"]`` (model selection's force figure), N."""
    fields: dict[str, Any] = field(default_factory=dict)
    """The task's own per-trial fields (the search: range violation, detector outcome)."""
    tick_loop: str = ""
    """Which control tick loop ran the episode's steps: ``compiled``, ``python`` or ``both``
    (``""``: not recorded)."""


def trial_seeds(seed: int, count: int) -> list[int]:
    """The start seeds of ``count`` trials, drawn from ``seed``."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(count)]


SETUP_RECORDS = ("touch_off", "feel_search")
"""Reset info entries of the moves before an episode's first step (a touch-off, a search by
feel) that a trial keeps as its own fields."""


def run_episode(
    env: Any,
    policy: Any,
    seed: int,
    group: int = 0,
    index: int = 0,
    record_ticks: bool = True,
    trial_fields: TrialFields | None = None,
    recorder: Any = None,
) -> Trial:
    """One episode from the start drawn by ``seed`` with ``policy`` (reset, act).

    ``env`` is an unwrapped task env (it keeps ``last_log``, the step's tick log, and
    ``to_hole``). Without ``record_ticks`` the peaks come from the step infos alone and the
    tick arrays stay empty (model selection needs no trajectory). A ``recorder`` (a video)
    is told of the episode before its reset (``start(title)``: it watches the ticks from
    there, the moves before step one too), after it (``reset(info)``), after every step
    (``step(info)``) and at its end (``finish()``).
    """
    before = dict(env.controller.loop_steps)
    if recorder is not None:
        recorder.start(f"trial {group + 1}.{index + 1}")
    obs, info = env.reset(seed=seed)
    if recorder is not None:
        recorder.reset(info)
    policy.reset()
    offset = info["start_offset_mm"]
    setup_force, setup_torque = info.get("setup_peak", (0.0, 0.0))  # moves before step one
    setup = {k: info[k] for k in SETUP_RECORDS if k in info}
    times, positions, wrenches = [], [], []
    infos: list[dict[str, Any]] = []
    total, step_peak = 0.0, 0.0
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        done = terminated or truncated
        total += reward
        step_peak = max(step_peak, info["max_force_n"])
        infos.append(info)
        if recorder is not None:
            recorder.step(info)
        log = env.last_log
        if record_ticks and log is not None:
            times.append(log.time_s)
            positions.append(env.to_hole(log.tcp_pos) * 1e3)
            wrenches.append(log.wrench)
    if recorder is not None:
        recorder.finish()
    if record_ticks:
        wrench = np.concatenate(wrenches)
        finite = np.isfinite(wrench).all(axis=1)
        peak = np.abs(wrench[finite]).max(axis=0) if finite.any() else np.zeros(6)
        # the steps' own peaks too: moves a step makes outside its tick log (a walk by feel)
        max_force = max(float(peak[:3].max()), step_peak)
        max_torque = max(float(peak[3:].max()), *(float(i["max_torque_nm"]) for i in infos))
        time = np.concatenate(times) - times[0][0]
        position = np.concatenate(positions)
    else:
        max_force = step_peak
        max_torque = max(float(i["max_torque_nm"]) for i in infos)
        time, position, wrench = np.empty(0), np.empty((0, 3)), np.empty((0, 6))
    max_force, max_torque = max(max_force, setup_force), max(max_torque, setup_torque)
    return Trial(
        group=group,
        index=index,
        seed=seed,
        start_offset_mm=(float(offset[0]), float(offset[1])),
        success=bool(info["is_success"]),
        steps=int(info["steps"]),
        time_s=float(info["time_s"]),
        max_force_n=max_force,
        max_torque_nm=max_torque,
        force_limit=bool(info["force_limit"]),
        sim_unstable=bool(info["sim_unstable"]),
        time=time,
        position_mm=position,
        wrench=wrench,
        episode_return=total,
        step_peak_force_n=step_peak,
        fields=_fields(env, infos, trial_fields, setup),
        tick_loop=_loop_used(before, env.controller.loop_steps),
    )


def _loop_used(before: dict[str, int], after: dict[str, int]) -> str:
    ran = [name for name in ("compiled", "python") if after[name] > before[name]]
    return "both" if len(ran) == 2 else (ran[0] if ran else "")


def selection_score(trials: list[Trial]) -> dict[str, float | int | None]:
    """Model selection's figures of a set of episodes: success rate, mean steps, p95 of the
    per-episode peak force, mean return, and the episodes whose simulation diverged. A diverged
    episode's readings are not forces: it counts as a failure and is left out of the p95,
    which is None when every episode diverged."""
    stable = [t.step_peak_force_n for t in trials if not t.sim_unstable]
    return {
        "success_rate": float(np.mean([t.success for t in trials])),
        "mean_steps": float(np.mean([t.steps for t in trials])),
        "p95_peak_force_n": float(np.percentile(stable, 95)) if stable else None,
        "mean_return": float(np.mean([t.episode_return for t in trials])),
        "sim_unstable": len(trials) - len(stable),
    }


__all__ = ["Trial", "run_episode", "selection_score", "trial_seeds"]


def _fields(
    env: Any,
    infos: list[dict[str, Any]],
    trial_fields: TrialFields | None,
    setup: dict[str, Any],
) -> dict[str, Any]:
    """The task's own fields of a trial, the episode's randomized values when drawn and the
    outcomes of the moves before its first step (:data:`SETUP_RECORDS`) when they ran."""
    out = {} if trial_fields is None else trial_fields(infos)
    out.update(setup)
    drawn = getattr(env, "drawn", None)
    if drawn:
        out["randomization"] = dict(drawn)
    return out
