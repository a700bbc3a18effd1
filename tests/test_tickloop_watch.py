"""The compiled tick loop with a step's watch (safety.py's SafetyMonitor) against the Python loop.

The search's steps, the touch-off's descents and the walk by feel's moves halt their motion on
the F/T readings; the C loop checks those rules tick by tick. Whole episodes of the search and
of the assembly must give the same bits in either loop, and the rules must have fired in them
(a halt, a yield, a touch), or the comparison proves nothing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from peg_in_hole.control.controller import ComplianceController
from peg_in_hole.control.safety import SafetyMonitor
from peg_in_hole.envs import SearchEnv
from peg_in_hole.envs.assembly import AssemblyEnv
from peg_in_hole.sim.randomize import randomize_keys

TILTED = {**randomize_keys(), "randomize.hole_tilt_deg": (-10.0, 10.0)}


class _Counted:
    """Counts the steps each kind of watch halted, on every controller of one env."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.halts: dict[str, int] = {"search": 0, "touch": 0, "unload": 0}
        step = ComplianceController.step

        def counted(ctl: ComplianceController, action: Any, halt: Any = None, **kw: Any) -> Any:
            log = step(ctl, action, halt, **kw)
            if isinstance(halt, SafetyMonitor) and halt.halted:
                kind = (
                    "touch"
                    if halt._above < np.inf
                    else "search"
                    if halt.config.lateral_n
                    else "unload"
                )
                self.halts[kind] += 1
            return log

        monkeypatch.setattr(ComplianceController, "step", counted)


def _episodes(env: Any, loop: str, episodes: int, scale: float) -> tuple[bytes, dict[str, int]]:
    rows = []
    loops = env.controller.loop_steps
    for ep in range(episodes):
        obs, _ = env.reset(seed=300 + ep)
        rng = np.random.default_rng(ep)
        for _ in range(60):
            action = scale * rng.uniform(-1.0, 1.0, env.action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            parts = obs.values() if isinstance(obs, dict) else [obs]
            rows.append(np.concatenate([np.ravel(np.asarray(p, dtype=np.float64)) for p in parts]))
            rows.append(np.array([reward, terminated, truncated, info.get("peak_force_n", 0.0)]))
            if terminated or truncated:
                break
    assert loops["python" if loop == "compiled" else "compiled"] == 0, loops
    return np.concatenate(rows).tobytes(), dict(loops)


def _both(
    monkeypatch: pytest.MonkeyPatch, make: Any, episodes: int, scale: float
) -> dict[str, int]:
    out = {}
    counted = _Counted(monkeypatch)
    for loop in ("compiled", "python"):
        monkeypatch.setenv("PEG_IN_HOLE_TICKLOOP", loop)
        counted.halts = dict.fromkeys(counted.halts, 0)
        env = make()
        out[loop] = (*_episodes(env, loop, episodes, scale), counted.halts)
        env.close()
    fast, slow = out["compiled"], out["python"]
    assert fast[1]["compiled"] == slow[1]["python"] > 0  # the same steps, every one in its loop
    assert fast[2] == slow[2]
    assert fast[0] == slow[0]
    return fast[2]


def test_search_episodes_give_the_same_bits_in_both_loops(monkeypatch: pytest.MonkeyPatch) -> None:
    # The robust search under randomization and ±10° tilts: the touch-off measures the face,
    # the guards halt and yield, and the walk by feel's moves halt as the peg unloads.
    halts = _both(
        monkeypatch,
        lambda: SearchEnv(**{"task.observation": "force-position", **TILTED}),
        episodes=4,
        scale=0.3,
    )
    assert halts["touch"] > 0 and halts["search"] > 0 and halts["unload"] > 0, halts


def test_assembly_episodes_give_the_same_bits_in_both_loops(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    halts = _both(monkeypatch, lambda: AssemblyEnv(**TILTED), episodes=2, scale=0.3)
    assert halts["touch"] > 0 and halts["search"] > 0, halts


def test_an_averaged_trip_is_the_same_in_both_loops(monkeypatch: pytest.MonkeyPatch) -> None:
    # A low limit on the averaged wrench: the watch's mean trips and ends the episode.
    trips = {}
    for loop in ("compiled", "python"):
        monkeypatch.setenv("PEG_IN_HOLE_TICKLOOP", loop)
        env = SearchEnv(
            **{
                "task.observation": "force-position",
                "task.feel_after": None,
                "control.guard.average_max_force_n": 12.0,
            }
        )
        env.reset(seed=0)
        for step in range(40):
            *_, terminated, truncated, _ = env.step(np.array([1.0, 0.5]))
            if env.monitor.tripped:
                trips[loop] = (step, env.data.qpos.tobytes())
                break
            if terminated or truncated:
                break
        env.close()
    assert "compiled" in trips and trips["compiled"] == trips.get("python")


def test_a_window_longer_than_the_c_loop_holds_runs_in_python() -> None:
    env = SearchEnv(**{"task.observation": "force-position", "control.guard.average_samples": 65})
    env.reset(seed=0)
    before = dict(env.controller.loop_steps)
    env.step(np.zeros(2))
    after = env.controller.loop_steps
    assert after["python"] > before["python"]
    assert after["compiled"] == before["compiled"]
    env.close()


def test_the_watch_array_holds_each_rule_where_the_layout_puts_it() -> None:
    from peg_in_hole.control import tickloop
    from peg_in_hole.control.safety import GuardConfig

    ext = tickloop._extension()
    assert ext is not None
    layout = tickloop.layout_slices(ext.WATCH_LAYOUT, tickloop.WATCH_FIELDS, "watch")
    guard = GuardConfig(average_samples=3, average_max_force_n=40.0, lateral_n=20.0)
    monitor = SafetyMonitor(
        guard,
        np.array([0.0, 0.6, 0.8]),
        threshold_n=2.0,
        halt_samples=4,
        floor_n=-1.0,
        above_n=7.0,
        bias=(0.5, -0.5, 1.5),
    )
    values = monitor.watch_values(layout, ext.WATCH)
    expected = {
        "axis": [0.0, 0.6, 0.8],
        "bias": [0.5, -0.5, 1.5],
        "below": [2.0],
        "need": [4.0],
        "floor": [-1.0],
        "above": [7.0],
        "guard_sq": [400.0],
        "window": [3.0],
        "average_force_sq": [1600.0],
        "average_torque_sq": [9.0],
    }
    assert {name: values[place].tolist() for name, place in layout.items()} == expected
