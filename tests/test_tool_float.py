"""The ``tool_float`` skill: the insertion task runs on the tool float the search uses (the
whole assembly's insertion already does), and a tight bore that jams a rigid tool lets the
peg in on it."""

from __future__ import annotations

import pytest

from peg_in_hole.agents.policies import make_policy
from peg_in_hole.envs.insertion import InsertionEnv, InsertionEnvConfig
from peg_in_hole.envs.registry import paper_config, system_config, task

FLOAT = "scene.tool.stiffness_n_per_m"
# 0.1 mm of diametral clearance, the hole tilted 0.5° about x and y (no touch-off: the
# insertion task believes it level)
TIGHT = {"scene.hole.clearance_mm": 0.1, "randomize.hole_tilt_deg": [0.5, 0.5]}


def test_robust_inserts_on_the_float_and_paper_on_a_rigid_tool() -> None:
    assert InsertionEnvConfig().scene.tool.stiffness_n_per_m == 20_000.0
    assert paper_config("insertion").scene.tool.stiffness_n_per_m == 0.0
    for name in ("robust", "paper"):  # the assembly's scene is the search's, float and all
        scene = system_config("assembly", name).scene
        assert scene.tool.stiffness_n_per_m == 20_000.0


def _episodes(stiffness: float, seeds: range) -> tuple[list[float], int]:
    env = InsertionEnv(system_config("insertion", "robust", {**TIGHT, FLOAT: stiffness}))
    policy = make_policy(task("insertion"), "bundled", env)
    peaks, successes = [], 0
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        policy.reset()
        done, peak = False, 0.0
        while not done:
            obs, _, terminated, truncated, step = env.step(policy.act(obs))
            done = terminated or truncated
            peak = max(peak, step["max_force_n"])
        peaks.append(peak)
        successes += bool(step["is_success"])
    env.close()
    return peaks, successes


@pytest.mark.parametrize("seeds", [range(3)])
def test_a_tight_tilted_bore_jams_a_rigid_tool_and_not_the_float(seeds: range) -> None:
    rigid, rigid_in = _episodes(0.0, seeds)
    floated, floated_in = _episodes(20_000.0, seeds)
    assert floated_in == len(seeds) and max(floated) < 40.0  # about 17 N
    assert rigid_in < len(seeds) and min(rigid) > 2.0 * max(floated)  # jammed at about 105 N
