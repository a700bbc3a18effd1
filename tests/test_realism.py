"""Camera realism: drawn within its ranges, applied to frames as a camera would, off by default."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from peg_in_hole.sim import build_model
from peg_in_hole.vision.realism import REALISTIC, CameraRealism, CameraRealismConfig


def _frames() -> np.ndarray:
    rng = np.random.default_rng(0)
    frames = np.zeros((2, 32, 32, 3), dtype=np.uint8)
    frames[:, 8:24, 8:24] = 200  # a bright square on black: edges to blur
    frames[..., 1] = rng.integers(0, 60, (2, 32, 32))
    return frames


def test_a_draw_stays_in_its_ranges_and_the_same_seed_draws_the_same_camera() -> None:
    model = build_model()
    camera = CameraRealism(model, REALISTIC)
    for seed in range(20):
        drawn = camera.draw(np.random.default_rng(seed))
        assert REALISTIC.exposure[0] <= drawn["exposure"] <= REALISTIC.exposure[1]
        assert REALISTIC.noise_std[0] <= drawn["noise_std"] <= REALISTIC.noise_std[1]
        assert REALISTIC.blur_sigma_px[0] <= drawn["blur_sigma_px"] <= REALISTIC.blur_sigma_px[1]
        for ch in "rgb":
            assert (
                REALISTIC.colour_gain[0] <= drawn[f"colour_gain_{ch}"] <= REALISTIC.colour_gain[1]
            )
    again = CameraRealism(build_model(), REALISTIC)
    assert again.draw(np.random.default_rng(7)) == camera.draw(np.random.default_rng(7))
    np.testing.assert_array_equal(again.model.cam_pos, camera.model.cam_pos)
    moved = np.linalg.norm(camera.model.cam_pos - build_model().cam_pos, axis=1)
    assert (moved > 0).all() and (moved < 0.02).all()  # mm-sized mounting errors
    camera.restore()
    np.testing.assert_array_equal(camera.model.cam_pos, build_model().cam_pos)


def test_exposure_blur_and_noise_act_on_the_frames_as_a_camera_would() -> None:
    frames = _frames()
    model = build_model()
    bright = CameraRealism(model, replace(CameraRealismConfig(), exposure=(1.2, 1.2)))
    bright.draw(np.random.default_rng(0))
    out = bright.apply(frames)
    assert out.dtype == np.uint8 and out.shape == frames.shape
    np.testing.assert_array_equal(out, np.clip(np.rint(frames * 1.2), 0, 255))
    blurred = CameraRealism(model, replace(CameraRealismConfig(), blur_sigma_px=(1.0, 1.0)))
    blurred.draw(np.random.default_rng(0))
    soft = blurred.apply(frames).astype(float)
    edge = np.abs(np.diff(frames[..., 0].astype(float), axis=-1)).max()
    assert np.abs(np.diff(soft[..., 0], axis=-1)).max() < 0.6 * edge  # the edges soften
    assert abs(soft[..., 0].mean() - frames[..., 0].mean()) < 1.0  # and keep their light
    noisy = CameraRealism(model, replace(CameraRealismConfig(), noise_std=(5.0, 5.0)))
    noisy.draw(np.random.default_rng(0))
    a, b = noisy.apply(frames), noisy.apply(frames)
    assert (a != b).any()  # fresh noise every frame
    assert 3.5 < float(np.std(a[:, 10:20, 10:20, 0].astype(float))) < 6.5


def test_a_clean_camera_changes_nothing_and_bad_ranges_are_refused() -> None:
    assert not CameraRealismConfig().active() and REALISTIC.active()
    frames = _frames()
    clean = CameraRealism(build_model(), CameraRealismConfig())
    clean.draw(np.random.default_rng(0))
    np.testing.assert_array_equal(clean.apply(frames), frames)
    with pytest.raises(ValueError, match=r"camera_realism\.noise_std must be finite"):
        CameraRealism(build_model(), replace(REALISTIC, noise_std=(5.0, 1.0)))
