"""The untrained reference rewards: every distance encodes each frame and goal once and scores like
per-pair calls; the ImageNet one is EfficientNet-Lite0's frozen trunk, loaded offline from its wheel."""

import numpy as np
import pytest
import torch

from vidreward.eval.baselines import BASELINES, ImageNetDistance, PixelDistance, RandomEncoderDistance
from vidreward.models.encoder import EncoderConfig, Preprocess, build_encoder


@pytest.fixture(scope="module")
def frames():
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (6, 32, 32, 3), dtype=np.uint8), rng.integers(0, 256, (3, 32, 32, 3), dtype=np.uint8)


@pytest.mark.parametrize("cls", [PixelDistance, RandomEncoderDistance, ImageNetDistance])
def test_reward_matrix_is_every_frame_against_every_goal(cls, frames):
    fr, goals = frames
    b = cls(resolution=32)
    m = b.reward_matrix(fr, goals)
    assert m.shape == (3, 6) and m.dtype == np.float32
    pairs = b.reward(np.concatenate([fr] * 3), np.repeat(goals, 6, axis=0)).reshape(3, 6)
    np.testing.assert_allclose(m, pairs, rtol=1e-5, atol=1e-5)
    assert (m < 0).all()
    np.testing.assert_allclose(b.reward(goals, goals), 0.0, atol=1e-5)  # the goal itself: distance 0


def test_imagenet_distance_is_the_pretrained_trunk_the_lite0_heads_start_from(frames):
    fr, goals = frames
    enc = build_encoder(EncoderConfig(kind="efficientnet_lite0", resolution=32, augment=False)).eval()
    pre = Preprocess(EncoderConfig(kind="efficientnet_lite0", resolution=32))
    with torch.no_grad():
        fs, fg = enc.trunk(pre(torch.from_numpy(fr))), enc.trunk(pre(torch.from_numpy(goals[:1])))
    expected = -torch.linalg.vector_norm(fs - fg, dim=-1).numpy()
    np.testing.assert_allclose(ImageNetDistance(32).reward(fr, goals[0]), expected, rtol=1e-4)
    assert fs.shape[1] == 4 * 1280  # the 2x2 grid of the last feature map


def test_every_baseline_is_in_the_default_eval():
    from vidreward.eval.evaluate import EvalConfig

    assert EvalConfig(run="r", shards="s", output="o").baselines == list(BASELINES)
    assert set(BASELINES) == {"pixel", "random_encoder", "imagenet_lite0"}


def test_imagenet_distance_scores_small_frames_upsampled():
    rng = np.random.default_rng(1)
    small = rng.integers(0, 256, (4, 16, 16, 3), dtype=np.uint8)
    r = ImageNetDistance(16).reward(small, small[-1])
    assert r.shape == (4,) and r[-1] == pytest.approx(0.0, abs=1e-3) and (r[:-1] < -1).all()
