"""The shipped search policy on a tilted hole, one search at a time: where it fails, and why.

    python benchmarks/search_tilt.py SEED N [--x-range LO HI] [--masks unet|ground-truth]
        [--set KEY=VALUE ...] [--spikes TRIAL] [--policy bundled|zero] [--top K]

The search stage alone (not the whole assembly) under a hole tilted within ±10° about x and y,
after a touch-off, with the views rectified onto the measured face (Table 9's search). N
searches of development seed SEED (never 2024): start offsets drawn uniformly, x within
``--x-range`` (the task's ±20 mm by default) and y within ±5 mm. ``--set`` adds env keys
(``task.feel_after=4`` goes on by feel after four steps). Prints each failed search (start,
end, path, tilt) and, at the end, the K highest peaks (``--top``), the searches found, the force-limit ends and the per-search
peak |F| (median, p95, max). ``--policy zero --set
task.feel_after=1`` searches by feel alone. ``--spikes TRIAL`` instead runs only that trial and logs, at each
tick whose |F| passes 40 N, the contacts at the tick's end that carry force (geom pair,
normal, penetration, force, and the contact's place and normal in the true hole frame).
docs/robust-skills.md ("Finding the hole by feel", "Contacts from the wrong side") describes both.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import mujoco
import numpy as np

from peg_in_hole.agents.policies import make_policy
from peg_in_hole.config import override, parse_assignments
from peg_in_hole.envs.registry import task
from peg_in_hole.envs.search import SearchEnv, SearchEnvConfig


def build(masks: str, extra: dict[str, Any]) -> SearchEnv:
    """Table 9's search stage with ``extra`` env keys."""
    keys = {
        "randomize.hole_tilt_deg": (-10.0, 10.0),
        "task.touch_off": True,
        "task.view_rectification": True,
        "task.masks": masks,
        **extra,
    }
    return SearchEnv(override(SearchEnvConfig(), keys))


def starts(seed: int, n: int, x_range: tuple[float, float]) -> list[tuple[float, float, int]]:
    """Each search's start offset (x, y mm) and reset seed."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        dx, dy = float(rng.uniform(*x_range)), float(rng.uniform(-5.0, 5.0))
        out.append((dx, dy, int(rng.integers(2**31))))
    return out


def log_contacts(env: SearchEnv, tick: int, w: tuple[float, ...]) -> None:
    """The contacts at the end of this tick that carry force: pair, normal (world), depth,
    force, and where the contact lies in the true hole frame (x, y, z from the mouth: its
    radius from the axis, its height over the face) with its normal in that frame."""
    m, d = env.model, env.data
    rot, mouth = env.true_rot, env.true_mouth
    print(f"tick {tick}: F = ({w[0]:.1f}, {w[1]:.1f}, {w[2]:.1f}) N, {d.ncon} contacts")
    for k in range(d.ncon):
        c = d.contact[k]
        f = np.zeros(6)
        mujoco.mj_contactForce(m, d, k, f)
        if f[0] < 0.05:
            continue
        g1 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, c.geom1)
        g2 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, c.geom2)
        at = rot.T @ (c.pos - mouth) * 1e3
        print(
            f"  {g1}-{g2} normal {np.round(c.frame[:3], 3)} depth {-c.dist * 1e3:.3f} mm "
            f"force normal {f[0]:.1f} N, tangential ({f[1]:.1f}, {f[2]:.1f}) N; hole frame: "
            f"at r = {np.hypot(at[0], at[1]):.2f} mm, z = {at[2]:+.3f} mm, "
            f"normal {np.round(rot.T @ c.frame[:3], 3)}"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("seed", type=int)
    p.add_argument("n", type=int)
    p.add_argument("--x-range", type=float, nargs=2, default=(-20.0, 20.0))
    p.add_argument("--masks", default="unet", choices=("unet", "ground-truth"))
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--spikes", type=int, default=None, metavar="TRIAL")
    p.add_argument("--policy", default="bundled", help="the search policy (zero: feel only)")
    p.add_argument("--top", type=int, default=0, metavar="K", help="print the K highest peaks")
    args = p.parse_args()
    if args.seed == 2024:
        p.error("seed 2024 is the evaluation seed; choose a development seed")
    try:
        extra: dict[str, Any] = dict(parse_assignments(args.set))
    except ValueError as err:
        p.error(str(err))
    env = build(args.masks, extra)
    policy = make_policy(task("search"), args.policy, env)
    chosen = starts(args.seed, args.n, tuple(args.x_range))
    trials = range(args.n) if args.spikes is None else [args.spikes]
    t0, found, limits, peaks = time.perf_counter(), 0, 0, []
    for i in trials:
        dx, dy, reset_seed = chosen[i]
        obs, info = env.reset(seed=reset_seed, options={"offset_mm": (dx, dy)})
        policy.reset()
        if args.spikes is not None:
            watch, ticks = env.monitor.watch, [0]

            def spy(w: tuple[float, ...], watch: Any = watch, ticks: list[int] = ticks) -> bool:
                ticks[0] += 1
                if np.linalg.norm(w[:3]) > 40.0:
                    log_contacts(env, ticks[0], w)
                return bool(watch(w))

            env.monitor.watch = spy  # type: ignore[method-assign]
        path, peak = [info["offset_mm"][:2]], 0.0
        while True:
            obs, _, terminated, truncated, step = env.step(policy.act(obs))
            path.append(step["offset_mm"][:2])
            peak = max(peak, float(step["max_force_n"]))
            if terminated or truncated:
                break
        found += bool(step["is_success"])
        limits += bool(step["force_limit"])
        peaks.append(peak)
        if not step["is_success"]:
            ends = (
                "force limit"
                if step["force_limit"]
                else "out of range"
                if step["out_of_range"]
                else "step limit"
            )
            print(
                f"trial {i}: start ({dx:.1f}, {dy:.1f}) mm, {ends} after {step['steps']} steps, "
                f"path {np.round(path, 1).tolist()}, tilt {info.get('randomization')}, "
                f"walk {step.get('feel_search')}"
            )
    a = np.asarray(peaks)
    for k in np.argsort(a)[::-1][: args.top]:
        print(f"peak {a[k]:.1f} N in trial {trials[k]}, start {np.round(chosen[trials[k]][:2], 1)}")
    print(
        f"seed {args.seed}: {found} of {len(peaks)} found, {limits} force-limit ends; peak |F| "
        f"median {np.median(a):.1f}, p95 {np.percentile(a, 95):.1f}, max {a.max():.1f} N "
        f"({time.perf_counter() - t0:.0f} s)"
    )
    env.close()


if __name__ == "__main__":
    main()
