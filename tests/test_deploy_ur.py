"""The ``ur`` backend without a robot: the dry run's command stream, the pose conversions, and
the run command's one-line errors (deploy/ur.py, cli/deploy.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from peg_in_hole.cli import main
from peg_in_hole.control.ik import quat_from_rotvec
from peg_in_hole.deploy.backends import ur_env
from peg_in_hole.deploy.run import RunConfig
from peg_in_hole.deploy.ur import _base_pose, _world_pose


def test_base_and_world_poses_are_inverse() -> None:
    rng = np.random.default_rng(1)
    angle = 0.7
    rot = np.array(
        [[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0, 0, 1]]
    )
    base = (np.array([0.1, -0.2, 0.8]), rot)
    for _ in range(10):
        pos = rng.uniform(-0.5, 0.5, 3)
        quat = quat_from_rotvec(rng.uniform(-1.0, 1.0, 3))
        back_pos, back_quat = _world_pose(base, _base_pose(base, pos, quat))
        np.testing.assert_allclose(back_pos, pos, atol=1e-12)
        assert abs(abs(float(back_quat @ quat)) - 1.0) < 1e-12


def test_the_dry_run_logs_movej_zeroing_and_one_servol_a_tick(tmp_path: Path) -> None:
    log = tmp_path / "stream.jsonl"
    # the paper system: its reset is the settling alone (robust touches the face off first)
    config = RunConfig(backend="ur", dry_run=True, dry_run_log=str(log), system="paper")
    env, arm = ur_env(config.env, config.system, config.ur, config.dry_run_log)
    try:
        env.reset(seed=5)
        start = np.array(arm.joints())
        action = np.zeros(6)
        action[:2] = 0.5  # the search moves the peg in the plane
        env.step(action)
        moved = np.array(arm.joints())
    finally:
        arm.inner.close()
        env.close()
    calls = [json.loads(line) for line in log.read_text().splitlines()]
    names = [c["call"] for c in calls]
    assert names[:2] == ["moveJ", "zeroFtSensor"] and names[-2:] == ["servoStop", "stopScript"]
    servo = [c for c in calls if c["call"] == "servoL"]
    settle = env.search.config.task.settle_steps * env.search.controller.config.ticks_per_step
    assert len(servo) == settle + 25  # one a tick: the settling, then one policy step
    pose, speed, accel, dt, lookahead, gain = servo[-1]["args"]
    assert len(pose) == 6 and dt == 0.005 and (speed, accel) == (0.0, 0.0)
    assert 0.03 <= lookahead <= 0.2 and 100 <= gain <= 2000
    assert np.abs(moved - start).max() > 1e-4  # the twin follows the streamed poses


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--host", "0.0.0.0"], "non-local bind needs a shared token"),
        (["run", "--drop", "1.5"], "--drop must be in [0, 1), got 1.5"),
        (["run", "--trials", "0"], "--trials must be an integer in [1, 1000000], got 0"),
        (["run", "--backend", "ur"], "backend 'ur' needs ur_rtde"),
    ],
)
def test_the_run_command_refuses_bad_input_in_one_line(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
