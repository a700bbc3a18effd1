"""The evaluation videos (peg_in_hole/experiments/video.py, video_frames.py): frames at the
physics ticks, H.264, the contact in the close-up, the hand-off marked, and a recorded trial's
outcome equal to the unrecorded one's."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import imageio.v2 as imageio
import imageio_ffmpeg
import numpy as np
import pytest

from peg_in_hole.cli.commands import TILT10
from peg_in_hole.cli.flags import randomize_changes
from peg_in_hole.envs.registry import system_config
from peg_in_hole.experiments.protocol import EvalConfig, _record_trials, run_trials
from peg_in_hole.experiments.video_frames import BIG, COLOURS, HEADER
from peg_in_hole.sim.randomize import randomize_keys


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The robust system's first assembly of seed 2026, run plain and recorded."""
    cfg = EvalConfig(
        task="assembly", groups=1, trials=1, seed=2026, env=system_config("assembly", "robust")
    )
    plain = run_trials(cfg, progress=False)[0]
    clip = tmp_path_factory.mktemp("video") / "clip.mp4"
    trials, recorder = _record_trials(cfg, False, clip, (0,))
    assert recorder is not None
    recorder.write()
    reader = imageio.get_reader(str(clip))
    meta = reader.get_meta_data()
    frames = [frame for frame in reader]
    reader.close()
    return {
        "plain": plain,
        "trial": trials[0],
        "take": recorder.takes[0],
        "clip": clip,
        "meta": meta,
        "frames": frames,
        "tick_s": 0.005,
    }


def test_recording_a_trial_changes_none_of_its_outcome(recorded: dict[str, Any]) -> None:
    plain, trial = recorded["plain"], recorded["trial"]
    assert plain.tick_loop in ("compiled", "both") and trial.tick_loop == "python"
    for f in dataclasses.fields(plain):
        if f.name == "tick_loop":  # which loop ran: the observed steps run in Python
            continue
        a, b = getattr(plain, f.name), getattr(trial, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b, f.name


def test_the_recorder_sees_every_tick_of_the_assembly(recorded: dict[str, Any]) -> None:
    take, trial = recorded["take"], recorded["trial"]
    # the settle, touch-off and zeroing before step one, then every step's ticks
    assert take.time[-1] == pytest.approx(trial.time_s, abs=1e-9)
    assert np.all(np.diff(take.time) > 0) and len(take.stages) == len(take.time)
    assert {"set-up", "search", "insertion"} == set(take.stages)
    assert take.handoff is not None and take.stages[take.handoff] == "insertion"


def test_the_video_has_25_frames_a_simulated_second_in_h264(recorded: dict[str, Any]) -> None:
    clip, trial, frames = recorded["clip"], recorded["trial"], recorded["frames"]
    counted, _ = imageio_ffmpeg.count_frames_and_secs(str(clip))
    assert counted == len(frames) >= 25 * trial.time_s
    assert recorded["meta"]["codec"] == "h264" and recorded["meta"]["fps"] == 25
    assert frames[0].shape == (528, 960, 3)
    assert clip.stat().st_size < 600_000


def test_the_close_up_shows_the_contact_and_the_header_the_handoff(
    recorded: dict[str, Any],
) -> None:
    frames, take = recorded["frames"], recorded["take"]
    close_up = slice(HEADER, HEADER + BIG), slice(0, BIG)
    start = frames[0][close_up].astype(float)  # the peg in free air over the hole
    end = frames[-1][close_up].astype(float)  # the peg in the bore
    assert np.abs(start - end).mean() > 5.0
    # the frame on the hand-off's tick (frames are 10 ms of simulated time apart)
    at = round(take.time[take.handoff - 1] / take.frame_s) + 1
    orange = np.array([int(COLOURS["hand-off"][k : k + 2], 16) for k in (1, 3, 5)])
    assert np.abs(frames[at][HEADER // 2, 5].astype(int) - orange).max() < 20
    blue = np.array([int(COLOURS["search"][k : k + 2], 16) for k in (1, 3, 5)])
    assert np.abs(frames[at - 3][HEADER // 2, 5].astype(int) - blue).max() < 20


def test_the_tilted_scenario_is_the_evaluate_flags(tmp_path: Path) -> None:
    assert randomize_changes(TILT10) == {**randomize_keys(), "randomize.hole_tilt_deg": (-10, 10)}
    cfg = EvalConfig(task="assembly", policy="spiral+impedance", groups=1, trials=2, seed=3)
    with pytest.raises(ValueError, match="mp4"):
        run_trials(cfg, progress=False, video=tmp_path / "clip.gif")
