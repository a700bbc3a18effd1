"""The U-Net's ONNX graph, which the search env runs, against the torch network it is made of."""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import pytest
import torch

from peg_in_hole.envs import SearchEnv
from peg_in_hole.vision.unet import SHIPPED, SHIPPED_REALISM, Segmenter, load_weights, to_input
from peg_in_hole.vision.unet_onnx import OnnxSegmenter, segmenter_graph


def _frames(seeds: range) -> np.ndarray:
    env = SearchEnv(**{"scene.hole.tilt_deg": (4.0, -3.0)})
    out = []
    for seed in seeds:
        env.reset(seed=seed)
        out.append(env.views.cameras.rgb(env.data))
    env.close()
    return np.stack(out)


@pytest.mark.parametrize("weights", [SHIPPED, SHIPPED_REALISM], ids=["shipped", "realism"])
def test_the_graph_gives_the_networks_classes(weights: Path) -> None:
    frames = _frames(range(4))  # (4, 2, H, W, 3)
    graph = OnnxSegmenter.load(weights).predict(frames)
    torch_labels = Segmenter.load(weights).predict(frames)
    assert graph.shape == torch_labels.shape == frames.shape[:-1]
    net, _ = load_weights(weights)
    with torch.inference_mode():
        scores = np.moveaxis(net(to_input(frames)).numpy(), 1, -1)  # (N, H, W, classes)
    scores = scores.reshape(*frames.shape[:-1], -1)
    top2 = np.sort(scores, axis=-1)[..., -2:]
    clear = top2[..., 1] - top2[..., 0] > 1e-4  # not a tie within float rounding
    assert np.array_equal(graph[clear], torch_labels[clear])
    assert clear.mean() > 0.999
    assert (graph == 1).any() and (graph == 2).any()  # the peg and the hole are seen


def test_the_graph_is_built_once_a_process_and_copies_with_the_env() -> None:
    assert segmenter_graph() is segmenter_graph()
    env = SearchEnv(**{"task.masks": "unet"})
    env.reset(seed=1)
    twin = copy.deepcopy(env)
    action = np.array([0.3, -0.2])
    assert np.array_equal(env.step(action)[0]["masks"], twin.step(action)[0]["masks"])
    env.close()
    twin.close()


def test_missing_weights_are_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no U-Net weights at"):
        segmenter_graph(tmp_path / "absent.pt")
