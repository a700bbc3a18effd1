"""Perception: labels from the segmentation render, the dataset writer, the U-Net, the scores,
the search policy's features extractor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from peg_in_hole.envs.search import SearchEnv
from peg_in_hole.sim import names
from peg_in_hole.vision.render import BACKGROUND, HOLE, PEG, SegmentedCameras, project


@pytest.fixture(scope="module")
def env() -> SearchEnv:
    e = SearchEnv()
    e.reset(seed=0, options={"offset_mm": (12.0, -3.0)})
    return e


def test_labels_match_the_geometry_at_known_points(env: SearchEnv) -> None:
    cams = SegmentedCameras(env.model)
    labels = cams.labels(env.data)
    m, d = env.model, env.data
    tip = d.site_xpos[m.site(names.PEG_TIP_SITE).id]
    axis = d.site_xmat[m.site(names.PEG_TIP_SITE).id].reshape(3, 3)[:, 2]
    peg_point = tip - 0.004 * axis  # on the axis, 4 mm above the end face (below the wrist)
    face_point = env.mouth + env.hole_rot @ np.array(
        [-0.028, 0.025, 0.0]
    )  # the top face, clear of the peg
    table_point = np.array([env.mouth[0] + 0.25, env.mouth[1] + 0.4, 0.0])
    for k, cam in enumerate(cams.cameras):
        for point, expected in ((peg_point, PEG), (face_point, HOLE)):
            r, c = np.round(project(m, d, cam, point)[0]).astype(int)
            assert labels[k, r, c] == expected, (cam, expected)
        r, c = project(m, d, cam, table_point)[0]
        if 0 <= r < cams.height and 0 <= c < cams.width:
            assert labels[k, int(r), int(c)] == BACKGROUND
    assert set(np.unique(labels)) == {BACKGROUND, PEG, HOLE}


def test_rgb_and_labels_have_the_configured_shape(env: SearchEnv) -> None:
    cams = SegmentedCameras(env.model)
    assert cams.rgb(env.data).shape == (2, 64, 64, 3)
    assert cams.labels(env.data).dtype == np.uint8


def test_frames_and_labels_equal_mujoco_renderers() -> None:
    import mujoco

    from peg_in_hole.vision.render import geom_classes

    env = SearchEnv()
    cams = env.cameras
    renderer = mujoco.Renderer(env.model, *cams.shape)
    classes = np.append(geom_classes(env.model), BACKGROUND)  # id -1: background
    for seed in range(3):
        env.reset(seed=seed)
        env.step(env.action_space.sample())
        frames, labels = cams.rgb(env.data), cams.labels(env.data)
        for k, camera in enumerate(cams.cameras):
            renderer.disable_segmentation_rendering()
            renderer.update_scene(env.data, camera=camera)
            assert np.array_equal(frames[k], renderer.render())
            renderer.enable_segmentation_rendering()
            renderer.update_scene(env.data, camera=camera)
            seg = renderer.render()
            ids = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
            assert np.array_equal(labels[k], classes[ids])
    renderer.close()
    env.close()


def dataset_env() -> SearchEnv:
    return SearchEnv(**{"task.observation": "force-position"})


def test_dataset_round_trips_and_repeats_with_its_seed(tmp_path: Path) -> None:
    from peg_in_hole.vision.dataset import load_dataset, make_dataset

    env = dataset_env()
    make_dataset(env, 3, tmp_path / "a", seed=4, progress=False)
    make_dataset(env, 3, tmp_path / "b", seed=4, progress=False)  # the same env, used again
    fresh = dataset_env()
    make_dataset(fresh, 3, tmp_path / "c", seed=4, progress=False)
    fresh.close()
    rgb, labels = load_dataset(tmp_path / "a")
    assert rgb.shape == (3, 2, 64, 64, 3) and rgb.dtype == np.uint8
    assert labels.shape == (3, 2, 64, 64) and labels.max() <= 2
    for other in ("b", "c"):
        rgb_b, labels_b = load_dataset(tmp_path / other)
        assert np.array_equal(rgb, rgb_b) and np.array_equal(labels, labels_b)
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert manifest["n"] == 3 and manifest["classes"] == ["background", "peg", "hole"]
    assert "git" in manifest
    with pytest.raises(ValueError, match="--n must be"):
        make_dataset(env, 0, tmp_path / "d")
    env.close()


def test_randomized_looks_differ_and_the_nominal_look_comes_back(env: SearchEnv) -> None:
    from peg_in_hole.sim.randomize import SceneRandomizer, VisualRandomizationConfig

    cams = SegmentedCameras(env.model)
    nominal = cams.rgb(env.data)
    look = SceneRandomizer(env.model, VisualRandomizationConfig())
    look.draw(np.random.default_rng(0))
    assert not np.array_equal(cams.rgb(env.data), nominal)
    look.restore()
    assert np.array_equal(cams.rgb(env.data), nominal)


@pytest.mark.parametrize("size", [32, 64])
def test_unet_keeps_the_image_size(size: int) -> None:
    from peg_in_hole.vision.unet import UNet, UNetConfig

    net = UNet(UNetConfig(width=4, depth=3))
    assert net(torch.zeros(2, 3, size, size)).shape == (2, 3, size, size)


def test_weights_round_trip_and_the_segmenter_predicts_classes(tmp_path: Path) -> None:
    from peg_in_hole.vision.unet import (
        Segmenter,
        UNet,
        UNetConfig,
        load_weights,
        save_weights,
        to_input,
    )

    net = UNet(UNetConfig(width=4)).eval()
    save_weights(net, tmp_path / "w.pt", {"note": "test"})
    back, extra = load_weights(tmp_path / "w.pt")
    x = np.random.default_rng(0).integers(0, 255, (2, 32, 32, 3), dtype=np.uint8)
    with torch.no_grad():
        assert torch.equal(net(to_input(x)), back(to_input(x)))
    assert extra == {"note": "test"}
    labels = Segmenter(back).predict(x)
    assert labels.shape == (2, 32, 32) and labels.dtype == np.uint8
    with pytest.raises(ValueError, match="no U-Net weights"):
        load_weights(tmp_path / "missing.pt")


def test_scores_of_a_known_confusion() -> None:
    from peg_in_hole.vision.training import confusion, scores

    truth = np.array([0, 0, 1, 1, 2, 2, 2, 2])
    guess = np.array([0, 1, 1, 1, 2, 2, 2, 0])
    m = confusion(truth, guess)
    assert m.tolist() == [[1, 1, 0], [0, 2, 0], [1, 0, 3]]
    s = scores(m)
    assert s["accuracy"] == pytest.approx(6 / 8)
    peg, hole = s["per_class"]["peg"], s["per_class"]["hole"]
    assert peg["iou"] == pytest.approx(2 / 3) and peg["precision"] == pytest.approx(2 / 3)
    assert hole["recall"] == pytest.approx(3 / 4) and hole["precision"] == pytest.approx(1.0)
    assert hole["f1"] == hole["dice"] == pytest.approx(6 / 7)
    assert s["iou"] == pytest.approx((2 / 3 + 3 / 4) / 2)


def test_a_short_unet_training_writes_scored_weights(tmp_path: Path) -> None:
    from peg_in_hole.vision.dataset import make_dataset
    from peg_in_hole.vision.training import VisionTrainConfig, evaluate_unet, train_unet

    env = dataset_env()
    make_dataset(env, 6, tmp_path / "d", seed=1, progress=False)
    env.close()
    result = train_unet(
        tmp_path / "d", tmp_path / "w.pt", VisionTrainConfig(epochs=1, width=4), progress=False
    )
    assert result["val_samples"] == 1 and 0.0 <= result["validation"]["iou"] <= 1.0
    scored = evaluate_unet(tmp_path / "w.pt", tmp_path / "d")
    assert scored["frames"] == 12 and 0.0 <= scored["accuracy"] <= 1.0


@pytest.mark.parametrize("size", [32, 64])
def test_extractor_output_shape_at_two_resolutions(size: int) -> None:
    from peg_in_hole.agents.extractors import SearchExtractor

    env = SearchEnv(**{"scene.camera.width": size, "scene.camera.height": size})
    space = env.observation_space
    extractor = SearchExtractor(space, features_dim=64)
    obs, _ = env.reset(seed=0)
    batch = {k: torch.as_tensor(np.stack([v, v])).float() for k, v in obs.items()}
    assert extractor(batch).shape == (2, 64)


def test_the_extractor_sizes_reach_the_model_and_bad_sizes_name_the_field() -> None:
    from peg_in_hole.agents.algorithms import OffPolicyConfig, PPOConfig, make_model
    from peg_in_hole.agents.extractors import ExtractorConfig

    env = SearchEnv()
    sizes = ExtractorConfig(channels=4, hidden=32, features_dim=16)
    model = make_model("ppo", env, PPOConfig(), OffPolicyConfig(), seed=0, extractor=sizes)
    extractor = model.policy.features_extractor
    assert extractor.conv[0].out_channels == 4
    assert extractor.fc[1].out_features == 32 and extractor.features_dim == 16
    default = make_model("ppo", env, PPOConfig(), OffPolicyConfig(), seed=0)
    assert default.policy.features_extractor.conv[0].out_channels == 16
    with pytest.raises(ValueError, match=r"extractor\.hidden must be an integer >= 1"):
        ExtractorConfig(hidden=0).validate()
    env.close()
