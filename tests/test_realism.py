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


def test_a_shifted_view_is_found_from_the_peg_and_moved_back() -> None:
    from peg_in_hole.vision.registration import peg_shift, shift_masks
    from peg_in_hole.vision.render import HOLE, PEG

    expected = np.zeros((2, 32, 32), dtype=np.uint8)
    expected[:, 10:16, 12:18] = PEG
    expected[:, 20:26, 4:12] = HOLE
    seen = shift_masks(expected, np.array([[2, -3], [-1, 0]]))
    assert (seen[0, 12:18, 9:15] == PEG).all()  # moved 2 rows down, 3 columns left
    shifts = peg_shift(seen, expected)
    np.testing.assert_array_equal(shifts, [[-2, 3], [1, 0]])
    np.testing.assert_array_equal(shift_masks(seen, shifts)[:, 2:30, 3:29], expected[:, 2:30, 3:29])
    no_peg = np.zeros_like(expected)
    np.testing.assert_array_equal(peg_shift(no_peg, expected), 0)  # nothing to register on


def test_registration_takes_back_the_cameras_mounting_error() -> None:
    from peg_in_hole.envs.search import SearchEnv
    from peg_in_hole.vision.render import PEG

    def peg_at(masks: np.ndarray) -> np.ndarray:
        return np.array([np.argwhere(view == PEG).mean(axis=0) for view in masks])

    env = SearchEnv(task__camera_realism=True, task__camera_registration=True)
    for seed in range(4):
        _, info = env.reset(seed=seed)
        assert np.abs(info["image_shift_px"]).sum() > 0  # a 0.5° error is pixels in these views
        with env.views.realism.calibrated(env.data):  # what a calibrated camera shows
            truth = env.cameras.labels(env.data)
        raw, registered = env.views.seen(env.data), env.masks()
        before = np.linalg.norm(peg_at(raw) - peg_at(truth), axis=1)
        after = np.linalg.norm(peg_at(registered) - peg_at(truth), axis=1)
        assert (after < 0.75).all() and after.sum() < before.sum()  # to within the rounding
    env.close()
    plain = SearchEnv(task__camera_registration=True)  # calibrated cameras: nothing to take back
    _, info = plain.reset(seed=0)
    assert info["image_shift_px"] == [[0, 0], [0, 0]]
    plain.close()
