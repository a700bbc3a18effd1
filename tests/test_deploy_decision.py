"""The decision side of the deployment (deploy/onnxpolicy.py, deploy/decision.py): the exported
policies and U-Net equal to the SB3 models and the torch U-Net, and the decision loop's answers,
its refusal of other observation bounds and its observations equal to the env's."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from peg_in_hole.agents.policies import ModelPolicy, make_policy
from peg_in_hole.config import override
from peg_in_hole.deploy.artifacts import STAGE_TASKS, load_assembly, stage_model
from peg_in_hole.deploy.decision import ObservationBuilder, serve
from peg_in_hole.deploy.messages import Channel, ConnectionClosedError, ProtocolError
from peg_in_hole.deploy.onnxpolicy import OnnxPolicy, OnnxSegmenter
from peg_in_hole.envs.assembly import AssemblyEnv
from peg_in_hole.envs.registry import task
from peg_in_hole.vision.unet import Segmenter


def test_onnx_actions_equal_the_sb3_models_within_1e5(onnx_dir: Path) -> None:
    rng = np.random.default_rng(0)
    for stage in STAGE_TASKS:  # what the deployed system ships for each stage
        reference = ModelPolicy.load(stage_model(stage))
        exported = OnnxPolicy(onnx_dir / f"{stage}.onnx")
        for _ in range(20):
            features = rng.uniform(-1.5, 1.5, 12).astype(np.float32)  # past the clip too
            obs: Any = features
            if stage == "search":
                obs = {
                    "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
                    "features": features,
                }
            np.testing.assert_allclose(exported.act(obs), reference.act(obs), atol=1e-5)


def test_the_onnx_unet_segments_as_the_torch_one(onnx_dir: Path, deployed: Any) -> None:
    env, _ = deployed
    env.reset(seed=3)
    frames = env.search.cameras.rgb(env.data)
    torch_labels = Segmenter.load().predict(frames)
    onnx_labels = OnnxSegmenter(onnx_dir / "unet.onnx").predict(frames)
    assert (torch_labels == onnx_labels).mean() > 0.999
    assert set(np.unique(torch_labels)) == {0, 1, 2}  # peg, hole and background in view


def test_the_real_decision_loop_answers_with_the_tick_it_was_given(onnx_dir: Path) -> None:
    a, b = socket.socketpair()
    control, decision = Channel(a), Channel(b)
    done: dict[str, Any] = {}
    builder = ObservationBuilder.load(onnx_dir)
    thread = threading.Thread(
        target=lambda: done.update(serve(decision, load_assembly(onnx_dir), builder))
    )
    thread.start()
    assert control.receive(timeout_s=5.0).kind == "hello"
    control.send("welcome", {"tick_s": 0.005, "ticks_per_step": 25, "features": builder.as_dict()})
    before = time.perf_counter()
    control.send(
        "observation",
        {
            "tick": 40,
            "apply_tick": 41,
            "episode": 0,
            "step": 0,
            "reset": True,
            "stage": "insertion",  # no frames needed
            "raw": [0.0] * 12,
        },
    )
    action = control.receive(timeout_s=5.0)
    after = time.perf_counter()
    assert action["apply_tick"] == 41 and action["obs_seq"] == 1 and len(action["action"]) == 6
    # the answer's stamps are on the clock this process reads, in the order they were taken
    assert before < action["t_received"] <= action["t_replied"] < after
    assert action["t_replied"] - action["t_received"] >= action["decide_s"]
    control.send("bye", {"reason": "done"})
    thread.join(timeout=5)
    assert done["answered"] == 1


def test_a_control_process_with_other_observation_bounds_is_refused(onnx_dir: Path) -> None:
    a, b = socket.socketpair()
    control, decision = Channel(a), Channel(b)
    builder = ObservationBuilder.load(onnx_dir)
    other = builder.as_dict()
    other["insertion"] = {**other["insertion"], "high": [2 * v for v in other["insertion"]["high"]]}
    errors: list[Exception] = []

    def answer() -> None:
        try:
            serve(decision, load_assembly(onnx_dir), builder)
        except ConnectionClosedError as err:
            errors.append(err)

    thread = threading.Thread(target=answer)
    thread.start()
    assert control.receive(timeout_s=5.0).kind == "hello"
    control.send("welcome", {"tick_s": 0.005, "ticks_per_step": 25, "features": other})
    thread.join(timeout=5)
    assert len(errors) == 1 and "feature maps" in str(errors[0])


def test_the_decision_side_builds_the_observations_the_env_builds(onnx_dir: Path) -> None:
    # a whole assembly with the shipped policies (on the simulator's masks): at every step the
    # decision process's features of the control process's measurement are the env's, bit for bit
    spec = task("assembly")
    env = AssemblyEnv(
        override(
            spec.config_class(), {**dict(spec.bundled_env), "search.task.masks": "ground-truth"}
        )
    )
    policy = make_policy(spec, "bundled", env)
    builder = ObservationBuilder.load(onnx_dir)
    assert builder.as_dict() == {s: m.to_dict() for s, m in env.feature_maps.items()}
    stages = set()
    for seed in (5, 6):
        obs, _ = env.reset(seed=seed)
        policy.reset()
        done = False
        while not done:
            stages.add(env.stage)
            assert np.array_equal(builder(env.stage, env.last_raw.tolist()), obs["features"])
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            done = terminated or truncated
    assert stages == {"search", "insertion"}
    with pytest.raises(ProtocolError, match="12 values"):
        builder("insertion", [0.0] * 11)
    with pytest.raises(ProtocolError, match="stage must be one of"):
        builder("approach", [0.0] * 12)


def test_a_tilted_hole_s_views_reach_the_decision_side_rectified_as_the_env_sees_them(
    onnx_dir: Path,
) -> None:
    from peg_in_hole.deploy.backends import deployed_env
    from peg_in_hole.deploy.cameras import pack_view, unpack_view
    from peg_in_hole.vision.rectify import level_masks
    from peg_in_hole.vision.render import PEG

    tilt = (("randomize.hole_tilt_deg", (5.0, 8.0)),)  # unknown to the robot
    env = deployed_env(tilt)  # robust: the face touched off, the views rectified onto it
    env.reset(seed=3)
    views = env.search.views
    level = views.level_view(env.data)
    assert level is not None and (level[0] < 0).any()  # some level pixels fall outside a frame
    frames = env.search.cameras.rgb(env.data)
    blob = pack_view(frames, *level)
    assert blob.dtype == np.uint8 and blob.shape == (*frames.shape[:3], 8)
    back, maps, peg = unpack_view(blob)
    assert np.array_equal(back, frames) and np.array_equal(maps, level[0])
    assert np.array_equal(peg, level[1])
    # the decision side: the exported U-Net on the frames, rectified with what came with them
    seen = OnnxSegmenter(onnx_dir / "unet.onnx").predict(back)
    decided = level_masks(seen, maps, peg, PEG)
    expected = views.masks(env.data)  # what `evaluate` gives the policy (the torch U-Net)
    assert (decided == expected).mean() > 0.995  # the two runtimes' float rounding only
    assert (decided != seen).mean() > 0.01  # and the rectification did something
    env.close()
    with pytest.raises(ValueError, match="a view blob is"):
        unpack_view(blob[..., :7])
    bad = blob.copy()
    bad[0, 0, 0, 4:] = 0xFE  # a source pixel far outside the frame
    with pytest.raises(ValueError, match="outside its frame"):
        unpack_view(bad)
