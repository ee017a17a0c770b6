import numpy as np
import pytest
from factories import brightness_clips, write_frame_shards

from vidreward.datasets.sampler import ClipGroupSampler


def test_partners_never_share_a_source_video(tmp_path):
    """Two views of each episode share a source video: never each other's negatives, hard or not."""
    clips = brightness_clips(12, 6, seed=4)
    ids = list(clips)
    labels = {c: "ab"[(i // 2) % 2] for i, c in enumerate(ids)}
    sources = {c: f"ep{i // 2}" for i, c in enumerate(ids)}  # clips 2k and 2k+1: one episode, two views
    shards = write_frame_shards(tmp_path, clips, labels, columns={"source_video": sources})
    sampler = ClipGroupSampler(shards, ids, groups=8, frames_per_group=2, hard_fraction=0.5)
    hard = 0
    for step in range(200):
        idx, same = sampler.choose_clips(np.random.default_rng(step))
        for a, b, s in zip(idx[0::2], idx[1::2], same[0::2]):
            assert sources[ids[a]] != sources[ids[b]]
            assert s == (labels[ids[a]] == labels[ids[b]])
            hard += int(s)
    assert 0.4 < hard / (200 * 4) < 0.85  # about half hard (plus chance matches of the random half)


def test_mixed_sizes_batch_at_the_model_resolution(tmp_path):
    clips = {"a": np.zeros((4, 16, 28, 3), np.uint8), "b": np.full((4, 30, 18, 3), 200, np.uint8)}
    shards = write_frame_shards(tmp_path, clips, {"a": "x", "b": "y"})
    batch = ClipGroupSampler(shards, ["a", "b"], groups=2, frames_per_group=2, size=16).batch(0)
    assert batch["frames"].shape == (2, 2, 16, 16, 3) and batch["goal"].shape == (2, 16, 16, 3)


def test_one_source_video_is_an_error(tmp_path):
    clips = brightness_clips(2, 4)
    shards = write_frame_shards(tmp_path, clips, columns={"source_video": {c: "same" for c in clips}})
    with pytest.raises(ValueError, match="one source video"):
        ClipGroupSampler(shards, list(clips), groups=2, frames_per_group=2)
