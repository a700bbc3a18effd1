"""Same behaviour before and after a change of structure: compiled models, rollouts, evaluations.

Four checks against ``benchmarks/reference/equivalence.json`` (captured from the tree before
the redesign of issue 12, with the pinned versions of ``constraints.txt``):

- ``models``: every numeric array of the compiled MuJoCo model, per scene case, hashed field by
  field (a mismatch names the field);
- ``rollouts``: same-seed episodes of both envs under seeded random actions, in both tick loops:
  observations, rewards, flags, every info entry the reference recorded, the final joint state;
- ``evaluations`` (``--evaluations``, about two minutes): the shipped insertion and search
  policies, 5 groups × 50 trials on seed 2024 through ``peg-in-hole evaluate``, summary key by
  key, against the reference and against the policies' manifests;
- ``cells`` (``--cells``): the committed tables' untrained cells (adaptive impedance, force
  control alone) recomputed, against the committed rows.

    python benchmarks/equivalence.py                  # models and rollouts
    python benchmarks/equivalence.py --evaluations    # and the two 5×50 evaluations
    python benchmarks/equivalence.py --cells          # and the tables' untrained cells
    python benchmarks/equivalence.py --capture FILE   # write a new reference

Same-seed rollouts are bit-identical only on one class of processor (architecture, vendor,
widest vector extension: ``peg_in_hole.provenance.machine``): a class with its own reference,
``benchmarks/reference/equivalence-<class>.json``, is checked against that one, captured from a
later tree on such a machine, and every other class against the pre-redesign reference.

A committed table made on another processor class (its ``machine``) is compared within
tolerance, not bit for bit, and reported so; a cell that cannot be recomputed without training
(it runs another cell's trained model) is reported as not checked, with why
(:mod:`peg_in_hole.experiments.equivalence`).

Exit status 1 when anything differs (across classes: anything outside tolerance).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless, before mujoco is imported

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import peg_in_hole
from peg_in_hole import provenance
from peg_in_hole.config import override
from peg_in_hole.envs.registry import paper_config
from peg_in_hole.experiments.equivalence import SIGMAS, rates_apart, untrained_cells
from peg_in_hole.sim import build_model

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT / "benchmarks" / "reference" / "equivalence.json"
"""The reference captured from the tree before the redesign of issue 12 (on the machine class
CI ran on then; the file records none)."""


def machine_reference(machine: str | None = None) -> Path:
    """The reference for this machine class (:func:`peg_in_hole.provenance.machine`):
    ``equivalence-<class>.json`` beside :data:`REFERENCE` where one was captured, else
    :data:`REFERENCE`. Same-seed rollouts are bit-identical only within a class: on an AVX2
    machine MuJoCo's results differ in their last bits from an AVX-512 machine's
    (google-deepmind/mujoco#2659)."""
    own = REFERENCE.with_name(f"equivalence-{machine or provenance.machine()}.json")
    return own if own.is_file() else REFERENCE


SCENES: dict[str, dict[str, Any]] = {
    "default": {},
    "square 0.5 mm": {"peg.shape": "square", "hole.clearance_mm": 0.5},
    "triangle chamfer": {"peg.shape": "triangle", "hole.chamfer_mm": 1.0},
    "tilted 12 pieces": {"hole.tilt_deg": [5.0, -3.0], "hole.pieces": 12},
    "nylon pyramidal": {"contact.material": "nylon", "contact.cone": "pyramidal"},
}
"""Scene cases of the model check (dotted keys of the scene config)."""

INSERTION = "PegInHole-Insertion-v0"
SEARCH = "PegInHole-Search-v0"
ROLLOUTS: dict[str, tuple[str, dict[str, Any]]] = {
    "insertion": (INSERTION, {}),
    "insertion square 0.3 mm": (
        INSERTION,
        {"scene.peg.shape": "square", "scene.hole.clearance_mm": 0.3},
    ),
    "insertion triangle chamfer": (
        INSERTION,
        {"scene.peg.shape": "triangle", "scene.hole.chamfer_mm": 1.0},
    ),
    "insertion ramp noise": (
        INSERTION,
        {"control.ramp": True, "control.sensor.noise_std": [0.5, 0.5, 0.5, 0.01, 0.01, 0.01]},
    ),
    "insertion tilted": (INSERTION, {"scene.hole.tilt_deg": [3.0, 0.0]}),
    "search force-position": (SEARCH, {"task.observation": "force-position"}),
    "search tri-modal": (SEARCH, {}),
    "search rigid tool": (
        SEARCH,
        {"task.observation": "position", "scene.tool.stiffness_n_per_m": 0.0},
    ),
    "search yield": (
        SEARCH,
        {"task.observation": "force", "control.guard.yield_at_halt": True},
    ),
}
"""Rollout cases: env id and dotted config keys (today's layout)."""

LEGACY_KEYS = {
    "scene.tool.stiffness_n_per_m": "tool.stiffness_n_per_m",
    "scene.tool.damping_ratio": "tool.damping_ratio",
    "control.guard.yield_at_halt": "safety.yield_at_halt",
}
"""Where the keys above lived before the redesign (for capturing the reference)."""

EPISODES, STEPS = 3, 12


def _digest(*parts: bytes) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part)
    return h.hexdigest()[:16]


def model_fields(model: mujoco.MjModel) -> dict[str, str]:
    """A hash of every numeric array of a compiled model, by field name."""
    out = {}
    for name in sorted(dir(model)):
        if name.startswith("_"):
            continue
        try:
            value = getattr(model, name)
        except Exception:
            continue
        if isinstance(value, np.ndarray) and value.dtype != object:
            out[name] = _digest(np.ascontiguousarray(value).tobytes(), str(value.shape).encode())
    for group in ("opt",):
        struct = getattr(model, group)
        for name in sorted(dir(struct)):
            value = getattr(struct, name)
            if not name.startswith("_") and isinstance(value, (int, float, np.ndarray)):
                out[f"{group}.{name}"] = _digest(np.asarray(value).tobytes())
    return out


def _scene(changes: dict[str, Any]) -> Any:
    """The model of the paper system's insertion scene with ``changes`` (the reference's
    scenes: MuJoCo's default contact tolerance)."""
    return build_model(override(paper_config("insertion").scene, changes))


def _make(env_id: str, changes: dict[str, Any]) -> gym.Env[Any, Any]:
    try:
        return gym.make(env_id, **changes)
    except ValueError as err:
        if "unknown config key" not in str(err):
            raise
        return gym.make(env_id, **{LEGACY_KEYS.get(k, k): v for k, v in changes.items()})


def _plain(value: Any) -> Any:
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def rollout(env_id: str, changes: dict[str, Any], keys: list[str] | None) -> dict[str, Any]:
    """Seeded episodes: a hash of what the agent sees, of the info entries, of the end state."""
    env = _make(env_id, changes)
    rng = np.random.default_rng(7)
    seen, infos = hashlib.sha256(), hashlib.sha256()
    steps = 0
    last_info: dict[str, Any] = {}
    for episode in range(EPISODES):
        obs, info = env.reset(seed=100 + episode)
        for _ in range(STEPS):
            parts = [obs[k] for k in sorted(obs)] if isinstance(obs, dict) else [obs]
            for part in parts:
                seen.update(np.ascontiguousarray(part).tobytes())
            action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            seen.update(np.float64(reward).tobytes() + bytes([terminated, truncated]))
            if keys is None:
                keys = sorted(k for k in info if not isinstance(info[k], dict))
            infos.update(json.dumps({k: _plain(info.get(k)) for k in keys}).encode())
            last_info = info
            if terminated or truncated:
                break
    data = env.unwrapped.data  # type: ignore[attr-defined]
    end = _digest(data.qpos.tobytes(), data.qvel.tobytes(), np.float64(data.time).tobytes())
    env.close()
    return {
        "observations": seen.hexdigest()[:16],
        "info": infos.hexdigest()[:16],
        "end_state": end,
        "steps": steps,
        "info_keys": keys,
        "last_info": {k: _plain(last_info.get(k)) for k in keys or []},
    }


SUMMARY_KEYS = (
    "success_rate",
    "groups",
    "steps",
    "steps_all_trials",
    "time_s",
    "max_force_n",
    "max_torque_nm",
    "force_limit_trials",
    "sim_unstable_trials",
    "range_violations",
    "detector",
    "observation",
    "masks",
    "n_trials",
    "seed",
)
"""The result entries of an evaluation summary (not its config or provenance)."""


def evaluation(task: str) -> dict[str, Any]:
    """``peg-in-hole evaluate TASK`` on the shipped policy, 5×50 on seed 2024."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        command = [sys.executable, "-m", "peg_in_hole.cli", "evaluate", task, "--seed", "2024"]
        command += ["--json", str(out), "--out", str(Path(tmp) / "eval")]
        subprocess.run(
            command,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=os.environ.copy(),
        )
        summary = json.loads(out.read_text())
    return {k: summary[k] for k in SUMMARY_KEYS if k in summary}


def measure(evaluations: bool, reference: dict[str, Any] | None) -> dict[str, Any]:
    ref_rollouts = (reference or {}).get("rollouts", {})
    result: dict[str, Any] = {
        "models": {name: model_fields(_scene(c)) for name, c in SCENES.items()},
        "rollouts": {},
    }
    for loop in ("compiled", "python"):
        os.environ["PEG_IN_HOLE_TICKLOOP"] = "" if loop == "compiled" else "python"
        for name, (env_id, changes) in ROLLOUTS.items():
            keys = ref_rollouts.get(f"{name} / compiled", {}).get("info_keys")
            result["rollouts"][f"{name} / {loop}"] = rollout(env_id, changes, keys)
    os.environ.pop("PEG_IN_HOLE_TICKLOOP", None)
    if evaluations:
        result["evaluations"] = {task: evaluation(task) for task in ("insertion", "search")}
    result["versions"] = {
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "peg_in_hole": peg_in_hole.__version__,
    }
    result["machine"] = provenance.machine()
    return result


def _manifest(task: str) -> tuple[dict[str, Any], str | None]:
    """The shipped policy's evaluation and the processor class it was bundled on (None where
    the manifest records none)."""
    folder = "insertion_ppo" if task == "insertion" else "search_ppo"
    path = ROOT / "peg_in_hole" / "policies" / folder / "manifest.json"
    manifest = json.loads(path.read_text())
    evaluation: dict[str, Any] = manifest["evaluation"]
    return evaluation, manifest.get("bundle_machine")


def compare(now: dict[str, Any], ref: dict[str, Any]) -> list[str]:
    """Every difference between two measurements, one line each."""
    diffs = []
    for case, fields in ref["models"].items():
        bad = [k for k, v in fields.items() if now["models"][case].get(k) != v]
        print(f"model {case:<22} {'same' if not bad else 'DIFFERENT: ' + ', '.join(bad)}")
        diffs += [f"model {case}: {k}" for k in bad]
    for case, r in ref["rollouts"].items():
        n = now["rollouts"][case]
        bad = [k for k in ("observations", "info", "end_state", "steps") if n[k] != r[k]]
        print(f"rollout {case:<40} {'same' if not bad else 'DIFFERENT: ' + ', '.join(bad)}")
        if "info" in bad:
            for k, v in r["last_info"].items():
                if n["last_info"].get(k) != v:
                    print(f"    last info {k}: {v} -> {n['last_info'].get(k)}")
        diffs += [f"rollout {case}: {k}" for k in bad]
    here = provenance.machine()
    for task, summary in now.get("evaluations", {}).items():
        manifest, bundled_on = _manifest(task)
        for label, other, made_on in (
            ("reference", ref.get("evaluations", {}).get(task), ref.get("machine")),
            ("manifest", manifest, bundled_on),
        ):
            if other is None:
                continue
            bad = [k for k in SUMMARY_KEYS if k in other and summary.get(k) != other[k]]
            where = f"evaluation {task:<10} vs {label:<9}"
            if made_on == here or not bad:
                print(
                    f"{where} {'same, key by key' if not bad else 'DIFFERENT: ' + ', '.join(bad)}"
                )
                diffs += [f"evaluation {task} vs {label}: {k}" for k in bad]
                continue
            # another class (or one not recorded): same-seed trials may end otherwise there
            apart = rates_apart(summary["success_rate"], other["success_rate"], other["n_trials"])
            success = f"success {other['success_rate']} -> {summary['success_rate']}"
            print(
                f"{where} made on {made_on or 'an unrecorded processor class'}, not comparable "
                f"bit for bit ({', '.join(bad)} differ): {success}, "
                + ("OUTSIDE TOLERANCE" if apart else f"within {SIGMAS:g} standard errors")
            )
            diffs += [f"evaluation {task} vs {label} (across classes): success"] if apart else []
    return diffs


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluations", action="store_true", help="also the two 5x50 runs")
    parser.add_argument(
        "--cells", action="store_true", help="also the untrained cells of the committed tables"
    )
    parser.add_argument("--capture", help="write the measurement here as a new reference")
    args = parser.parse_args()
    path = machine_reference()
    reference = None if args.capture else json.loads(path.read_text())
    now = measure(args.evaluations, reference)
    if args.capture:
        Path(args.capture).parent.mkdir(parents=True, exist_ok=True)
        Path(args.capture).write_text(json.dumps(now, indent=1) + "\n")
        print(f"reference written to {args.capture}")
        return 0
    assert reference is not None
    print(
        f"reference {path.name}: versions {reference['versions']}, machine "
        f"{reference.get('machine', 'not recorded')}; now {now['versions']}, {now['machine']}"
    )
    diffs = compare(now, reference)
    unchecked: list[str] = []
    if args.cells:
        found, unchecked = untrained_cells()
        diffs += found
    print("no difference" if not diffs else f"{len(diffs)} differences")
    if unchecked:
        print(f"{len(unchecked)} not checked:")
        for line in unchecked:
            print(f"  {line}")
    return 0 if not diffs else 1


if __name__ == "__main__":
    sys.exit(main())
