"""Test-time augmentation: the mean reward over the input as given and fixed zoom-and-shift views of it."""

import numpy as np
import pytest

from vidreward.eval.baselines import PixelDistance
from vidreward.models.tta import AugmentedReward


def clip(t: int = 6, size: int = 32) -> np.ndarray:
    """A bright square moving right on a gradient: every pixel view of it differs from the next."""
    rng = np.random.default_rng(0)
    base = np.linspace(0, 200, size, dtype=np.float32)[None, :, None] + rng.uniform(0, 20, (size, size, 3))
    frames = np.repeat(base[None], t, 0)
    for i in range(t):
        frames[i, 10:18, 4 + 3 * i : 12 + 3 * i] = 255
    return frames.clip(0, 255).astype(np.uint8)


def test_one_draw_is_the_member_itself_and_views_are_fixed():
    frames, pixel = clip(), PixelDistance(32)
    np.testing.assert_array_equal(
        AugmentedReward(pixel, draws=1).reward(frames, frames[-1]), pixel.reward(frames, frames[-1])
    )
    a, b = AugmentedReward(pixel, draws=4, seed=3), AugmentedReward(pixel, draws=4, seed=3)
    np.testing.assert_array_equal(a.reward(frames, frames[-1]), b.reward(frames, frames[-1]))  # deterministic
    np.testing.assert_array_equal(a.reward(frames, frames[-1]), a.reward(frames, frames[-1]))
    assert a.view(frames, 0) is frames
    moved = a.view(frames, 1)
    assert moved.shape == frames.shape and moved.dtype == np.uint8 and np.abs(moved.astype(int) - frames).max() > 0
    assert a.view(frames[0], 1).shape == frames[0].shape  # a single goal image
    np.testing.assert_array_equal(a.view(frames[0], 1), moved[0])
    c = AugmentedReward(pixel, draws=4, seed=4)
    assert not np.array_equal(c.view(frames, 1), moved)  # another seed, other views


def test_frames_and_goal_share_each_view_and_the_mean_is_over_views():
    frames, pixel = clip(), PixelDistance(32)
    tta = AugmentedReward(pixel, draws=5, crop_scale=0.7, shift_pad=3)
    # the goal seen through the same view as the frames: a frame equal to its goal stays at distance 0
    assert tta.reward(frames, frames[-1])[-1] == 0.0
    expected = np.mean([pixel.reward(tta.view(frames, k), tta.view(frames[-1], k)) for k in range(5)], axis=0)
    np.testing.assert_allclose(tta.reward(frames, frames[-1]), expected, rtol=1e-6)
    goals = frames[[2, 5]]
    matrix = tta.reward_matrix(frames, goals)
    assert matrix.shape == (2, len(frames))
    np.testing.assert_allclose(matrix[1], tta.reward(frames, frames[5]), rtol=1e-5, atol=1e-6)
    assert not np.allclose(matrix, pixel.reward_matrix(frames, goals))  # the views change the scores


@pytest.mark.parametrize(("kw", "match"), [({"draws": 0}, "draws"), ({"draws": 2.5}, "draws"),
                                           ({"crop_scale": 0}, "crop_scale"), ({"shift_pad": -1}, "shift_pad"),
                                           ({"crop_scale": "0.8"}, "must be numbers"), ({"resolution": 0}, "resolution")])  # fmt: skip
def test_bad_settings_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        AugmentedReward(PixelDistance(32), **kw)
