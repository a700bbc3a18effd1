"""The deployment path's pieces that need no control loop: the round trip's legs, the decision
process's spin, and exported folders (the shipped models, other model files, the small search)."""

from __future__ import annotations

import json
import shutil
import socket
import threading
import time
from pathlib import Path

import numpy as np
import torch

from peg_in_hole.agents.policies import ModelPolicy
from peg_in_hole.deploy.artifacts import ensure_onnx, export_assembly
from peg_in_hole.deploy.decision import _await
from peg_in_hole.deploy.onnxpolicy import GRAPH_FORMAT, OnnxPolicy, export_policy
from peg_in_hole.deploy.report import LEGS, trip_legs
from peg_in_hole.envs.registry import task


def test_a_round_trip_splits_into_its_legs_from_the_answers_stamps() -> None:
    stamps = {"t_received": 10.25, "decide_s": 0.5, "t_replied": 11.0, "t_arrived": 11.5}
    legs = trip_legs(stamps, sent=10.0, usable=12.0)
    assert legs == {"to_decision": 0.25, "decide": 0.5, "to_control": 0.5, "held": 0.5}
    assert tuple(legs) == LEGS
    assert sum(legs.values()) <= 12.0 - 10.0  # what is left is the decision's own bookkeeping
    assert trip_legs({"decide_s": 0.5, "t_arrived": 11.5}, sent=10.0, usable=12.0) == {}


def test_a_folder_exported_from_other_model_files_keeps_them(tmp_path: Path) -> None:
    shipped = task("search").bundled_model
    mine = tmp_path / "mine"
    shutil.copytree(shipped.parent, mine)  # the model and its normalizer, elsewhere
    out = tmp_path / "onnx"
    export_assembly(out, {"search": str(mine / shipped.name)})
    graph = out / "search.onnx"
    written = graph.stat().st_mtime_ns
    assert ensure_onnx(out) == out
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["stages"]["search"]["source"] == str(mine / shipped.name)
    assert graph.stat().st_mtime_ns == written  # not exported again from the shipped model
    # a folder written before the graphs gathered (format 1) is exported again, from its files
    manifest["format"] = 1
    (out / "manifest.json").write_text(json.dumps(manifest))
    ensure_onnx(out)
    again = json.loads((out / "manifest.json").read_text())
    assert graph.stat().st_mtime_ns != written and again["format"] == GRAPH_FORMAT
    assert again["stages"]["search"]["source"] == str(mine / shipped.name)


def test_the_decision_side_spins_only_in_its_window_and_returns_on_data() -> None:
    a, b = socket.socketpair()
    now = time.perf_counter()
    _await(a, now - 1.0, now - 0.5)  # a window in the past: back at once
    assert time.perf_counter() - now < 0.01
    start = time.perf_counter()
    _await(a, start + 0.01, start + 0.03)  # nothing comes: back at the window's end
    assert 0.03 <= time.perf_counter() - start < 0.1
    threading.Timer(0.02, lambda: b.sendall(b"x")).start()
    start = time.perf_counter()
    _await(a, start + 0.005, start + 1.0)  # data in the window: back when it is readable
    assert 0.015 <= time.perf_counter() - start < 0.5 and a.recv(1) == b"x"
    a.close()
    b.close()


def test_the_small_search_policy_exports_with_equal_actions(tmp_path: Path) -> None:
    spec = task("search")
    source = spec.shipped_model("small")
    reference = ModelPolicy.load(source)
    assert reference.model.policy.features_extractor.conv[0].out_channels == 4
    exported = OnnxPolicy(export_policy(reference, tmp_path / "search_small.onnx"))
    rng = np.random.default_rng(1)
    for _ in range(20):
        obs = {
            "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
            "features": rng.uniform(-1.5, 1.5, 12).astype(np.float32),
        }
        np.testing.assert_allclose(exported.act(obs), reference.act(obs), atol=1e-5)


def test_an_int8_search_graph_acts_near_the_float_one_and_stays_int8(tmp_path: Path) -> None:
    import onnx
    import pytest

    out = tmp_path / "onnx"
    manifest = export_assembly(out, int8=("search",))
    assert manifest["stages"]["search"]["int8"] and not manifest["stages"]["insertion"]["int8"]
    ops = {n.op_type for n in onnx.load(str(out / "search.onnx")).graph.node}
    assert "DynamicQuantizeMatMul" in ops or "MatMulInteger" in ops
    assert "Gemm" not in ops and "Conv" in ops  # every matrix product int8, the convolution not
    # u8 weights, whose products no processor's kernel saturates (U8S8 without VNNI can: s8
    # weights moved an action by 0.17 on an AVX2 machine, benchmarks/onnx_int8.py)
    weights = [
        t for t in onnx.load(str(out / "search.onnx")).graph.initializer if "quantized" in t.name
    ]
    assert weights and {t.data_type for t in weights} == {onnx.TensorProto.UINT8}
    reference = ModelPolicy.load(Path(manifest["stages"]["search"]["source"]))  # what it ships
    quantized = OnnxPolicy(out / "search.onnx")
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(20):
        obs = {
            "masks": rng.integers(0, 3, (2, 64, 64)).astype(np.uint8),
            "features": rng.uniform(-1.5, 1.5, 12).astype(np.float32),
        }
        worst = max(worst, float(np.abs(quantized.act(obs) - reference.act(obs)).max()))
    assert 0.0 < worst < 0.05  # quantized, and near the float actions (of a [-1, 1] range)
    # exported again (the feature maps changed): its int8 stage stays int8
    high = (30.0, 10.0, 5.0, 5.0, 5.0, 5.0, 50.0, 50.0, 80.0, 2.0, 2.0, 2.0)  # y's bound: 15 → 10
    before = (out / "search.onnx").stat().st_mtime_ns
    changed = ensure_onnx(out, (("search.task.obs_high", high),))
    assert (out / "search.onnx").stat().st_mtime_ns != before  # exported again
    assert json.loads((changed / "manifest.json").read_text())["stages"]["search"]["int8"]
    with pytest.raises(ValueError, match="int8 stages must be among"):
        export_assembly(tmp_path / "bad", int8=("unet",))


def test_the_search_graph_reads_only_the_weights_of_its_nonzero_inputs(tmp_path: Path) -> None:
    import onnx

    reference = ModelPolicy.load(task("search").bundled_model)
    path = export_policy(reference, tmp_path / "search.onnx")
    ops = [n.op_type for n in onnx.load(str(path)).graph.node]
    assert "NonZero" in ops and "Gather" in ops
    exported = OnnxPolicy(path)
    extractor = reference.model.policy.features_extractor
    assert isinstance(extractor.fc[1], torch.nn.Linear)  # the loaded policy is left as it was
    rng = np.random.default_rng(3)
    masks = np.zeros((2, 64, 64), np.uint8)
    masks[0, 20:40, 10:30], masks[1, 30:50, 25:45] = 1, 2  # a peg and a hole, as in a frame
    cases = [masks, np.zeros_like(masks), np.full_like(masks, 2)]  # sparse, emptiest, densest
    for case in cases:
        for _ in range(3):
            obs = {"masks": case, "features": rng.uniform(-1.5, 1.5, 12).astype(np.float32)}
            np.testing.assert_allclose(exported.act(obs), reference.act(obs), atol=1e-5)


def test_the_deployment_runs_the_system_evaluate_measures() -> None:
    from peg_in_hole.deploy.artifacts import deployed_config
    from peg_in_hole.deploy.backends import deployed_env
    from peg_in_hole.envs.registry import system_config

    tilt = (("randomize.hole_tilt_deg", (-10.0, 10.0)),)
    for name in ("robust", "paper"):
        assert deployed_config(system=name) == system_config("assembly", name)
        assert deployed_config(tilt, name) == system_config("assembly", name, dict(tilt))
    assert deployed_config() == system_config("assembly", "robust")  # the default
    env = deployed_env()
    assert env.model.opt.ccd_tolerance == 1e-10  # robust's accurate contacts
    assert env.config.search.task.touch_off and env.config.search.task.view_rectification
    env.close()
