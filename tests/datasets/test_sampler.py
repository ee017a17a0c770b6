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


def test_multi_view_groups_share_time_and_differ_in_view(tmp_path):
    """Two synchronized views per episode: a cross-view group's positives are the other view's frames at the
    anchors' time indices, and its goal is the other view's last frame."""
    clips, cols = {}, {"source_video": {}, "camera": {}}
    for e in range(4):
        for v, shade in (("a", 0), ("b", 128)):  # view b: pixel value = 128 + frame index, view a: frame index
            cid = f"e{e}{v}"
            clips[cid] = np.stack([np.full((8, 8, 3), shade + t * 10 + e, np.uint8) for t in range(10)])
            cols["source_video"][cid], cols["camera"][cid] = f"e{e}", v
    shards = write_frame_shards(tmp_path, clips, {c: "t" for c in clips}, columns=cols)
    sampler = ClipGroupSampler(shards, list(clips), groups=8, frames_per_group=6, cross_view_prob=1.0)
    batch = sampler.batch(0)
    frames, times = batch["frames"].numpy()[..., 0, 0, 0].astype(int), batch["times"].numpy()
    assert batch["cross_view"].all()
    for g in range(8):
        anchors, positives = frames[g, :3], frames[g, 3:]
        assert ((anchors >= 128) != (positives >= 128)).all()  # the other view
        np.testing.assert_array_equal(anchors % 128 // 10, positives % 128 // 10)  # the same time index
        np.testing.assert_allclose(times[g, :3], times[g, 3:])
        goal = int(batch["goal"][g, 0, 0, 0])
        assert (goal >= 128) != (anchors[0] >= 128) and goal % 128 // 10 == 9  # other view's last frame
    single = ClipGroupSampler(shards, list(clips), groups=8, frames_per_group=6, cross_view_prob=0.0).batch(0)
    assert not single["cross_view"].any()
    with pytest.raises(ValueError, match="cross-view probability"):
        ClipGroupSampler(shards, list(clips), groups=8, frames_per_group=6, cross_view_prob=1.5)


def test_future_goals_cut_the_clip_at_its_goal(tmp_path):
    """HOLD Eq. 2's future goals: with probability 1 every group's clip is cut at a frame drawn proportional to its
    index, that frame is the goal (its time the goal time), every frame comes from before it, and a cross-view
    group's sibling view is cut at the same frame. With probability 0 the batches are those of the default sampler."""
    clips, cols = {}, {"source_video": {}, "camera": {}}
    for e in range(4):
        for v, shade in (("a", 0), ("b", 128)):  # view b: pixel value = 128 + 10 * frame index, view a: 10 * index
            cid = f"e{e}{v}"
            clips[cid] = np.stack([np.full((8, 8, 3), shade + t * 10 + e, np.uint8) for t in range(12)])
            cols["source_video"][cid], cols["camera"][cid] = f"e{e}", v
    shards = write_frame_shards(tmp_path, clips, {c: "t" for c in clips}, columns=cols)
    ids = list(clips)
    ends = []
    for cross in (0.0, 1.0):
        sampler = ClipGroupSampler(
            shards, ids, groups=8, frames_per_group=6, cross_view_prob=cross, future_goal_prob=1.0
        )
        for step in range(40):
            batch = sampler.batch(step)
            index = batch["frames"].numpy()[..., 0, 0, 0].astype(int) % 128 // 10
            goal = batch["goal"].numpy()[:, 0, 0, 0].astype(int) % 128 // 10
            end = batch["goal_end"].numpy()
            assert ((end >= 2) & (end <= 12)).all()
            np.testing.assert_array_equal(goal, end - 1)
            assert (index <= goal[:, None]).all()
            np.testing.assert_allclose(batch["goal_time"].numpy(), (end - 1) / sampler.fps[0])
            assert (batch["start"].numpy()[:, 0, 0, 0] % 128 // 10 == 0).all()  # s_0 stays the clip's first frame
            ends += list(end)
    # P(cut after frame e) = e / 66 for e = 1..11: mean end 1 + 506 / 66 = 8.67, and every cut point occurs
    assert 8.2 < np.mean(ends) < 9.1 and set(ends) == set(range(2, 13))
    plain = ClipGroupSampler(shards, ids, groups=8, frames_per_group=6, cross_view_prob=0.5)
    off = ClipGroupSampler(shards, ids, groups=8, frames_per_group=6, cross_view_prob=0.5, future_goal_prob=0.0)
    for step in range(3):
        a, b = plain.batch(step), off.batch(step)
        for k in a:
            np.testing.assert_array_equal(a[k].numpy(), b[k].numpy())
        assert (a["goal_end"] == 12).all()
    with pytest.raises(ValueError, match="future-goal probability"):
        ClipGroupSampler(shards, ids, groups=8, frames_per_group=6, future_goal_prob=-0.1)
