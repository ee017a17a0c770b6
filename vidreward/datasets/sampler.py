"""Training batches from frame shards: groups of frames per clip, deterministic in (seed, step, rank).

Each DataLoader worker decodes a clip's JPEGs once and keeps the frames (``ClipCache``), then samples
many frames per loaded clip. Because batch ``step`` depends only on ``(seed, step, rank)``, a resumed
run sees exactly the batches an uninterrupted one would, whatever the number of workers.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info

from vidreward.datasets.image import resize_frames
from vidreward.datasets.shards import FrameShards, clip_classes, clip_sources, clip_views, same_view_first


class ClipCache:
    """Decoded frames per clip (``(T, H, W, 3) uint8``), least-recently-used eviction past ``max_clips``.

    With ``size``, frames are resized to ``(T, size, size, 3)`` (``resize_frames``) so clips of different
    resolutions and aspect ratios can share one batch."""

    def __init__(self, shards: FrameShards, max_clips: int = 100_000, size: int | None = None):
        self.shards, self.max_clips, self.size = shards, max_clips, size
        self._cache: OrderedDict[str, np.ndarray] = OrderedDict()
        self.decoded = 0

    def __call__(self, clip_id: str) -> np.ndarray:
        if clip_id in self._cache:
            self._cache.move_to_end(clip_id)
            return self._cache[clip_id]
        frames = self.shards.frames(clip_id)
        if self.size is not None:
            frames = resize_frames(frames, self.size)
        self.decoded += 1
        self._cache[clip_id] = frames
        if len(self._cache) > self.max_clips:
            self._cache.popitem(last=False)
        return frames


class ClipGroupSampler(IterableDataset):
    """Yields batches in the layout documented in ``vidreward.models.base`` (G groups x K frames).

    ``hard_fraction`` of partner pairs share a class (different source video, same task): the counterfactual
    goals that only object placement tells apart. Partners never share a source video (two views of one
    episode, overlapping windows of one Ego4D video): those would be negatives that show the same event. They
    share the anchor's view (``clip_views``: pose, else camera) wherever such a clip exists, so a
    discriminator cannot tell positives from negatives by the viewpoint.

    Multi-view (``cross_view_prob``, where the data has several synchronized views of an episode: clips of
    one source video seen from different views): a group's goal becomes the last frame of the same episode
    seen from another view (cross-view goals for ranking, HOLD-R and the discriminator's positives), and its
    positives become that view's frames at the anchors' own time indices (multi-view TCN, Sermanet et al.:
    same moment, other camera). ``cross_view`` in the batch says which groups were built so.

    Future goals (``future_goal_prob``, HOLD Eq. 2's augmentation: "any future time step in the video to be considered
    the goal rather than only the last"): a group's clip, and the sibling view it reads, end at a frame ``e`` drawn
    with probability proportional to ``e`` (as Eq. 2 counts the (frame, goal) pairs each goal ends), which becomes
    the goal; its frames come from before it. A goal that is always the clip's last frame can be ignored by a model
    that learns each trained task's progress from the scene alone; a goal anywhere in the clip cannot.
    ``goal_end`` in the batch says where each group's clip was cut (its frame count, the full length if not).
    """

    def __init__(self, shards_root, clip_ids: list[str], groups: int = 16, frames_per_group: int = 8,
                 seed: int = 0, start_step: int = 0, rank: int = 0, hard_fraction: float = 0.5,
                 pos_window_s: float = 0.2, max_cached_clips: int = 100_000, size: int | None = None,
                 cross_view_prob: float = 0.0, future_goal_prob: float = 0.0):  # fmt: skip
        if groups < 2 or groups % 2:
            raise ValueError(f"groups per batch must be even and >= 2, got {groups}")
        if frames_per_group < 2 or frames_per_group % 2:
            raise ValueError(f"frames per group must be even and >= 2, got {frames_per_group}")
        if len(clip_ids) < 2:
            raise ValueError(f"need at least 2 training clips, got {len(clip_ids)}")
        self.root, self.clip_ids = shards_root, list(clip_ids)
        self.groups, self.k, self.seed, self.start_step, self.rank = groups, frames_per_group, seed, start_step, rank
        self.hard_fraction, self.pos_window_s, self.max_cached = hard_fraction, pos_window_s, max_cached_clips
        self.size = size  # frames resized to size x size (the model's resolution) so any clips can batch
        if not 0.0 <= cross_view_prob <= 1.0:
            raise ValueError(f"cross-view probability must be in [0, 1], got {cross_view_prob}")
        self.cross_view_prob = cross_view_prob
        if not 0.0 <= future_goal_prob <= 1.0:
            raise ValueError(f"future-goal probability must be in [0, 1], got {future_goal_prob}")
        self.future_goal_prob = future_goal_prob
        shards = FrameShards(shards_root)
        rows = shards.clips.set_index("clip_id").loc[self.clip_ids]
        self.labels = clip_classes(rows)
        self.sources = clip_sources(rows.reset_index())
        views = clip_views(rows)
        self.fps = rows["fps"].to_numpy(float)
        if len(set(self.sources)) < 2:
            raise ValueError("all training clips come from one source video; need at least 2 for negatives")
        # Per clip: partner candidates from other source videos, all of them and those of the same class.
        by_source = {src: np.flatnonzero(self.sources == src) for src in set(self.sources)}
        idx = np.arange(len(self.clip_ids))
        self.others, self.peers = [], []
        for i in idx:
            other = np.setdiff1d(idx, by_source[self.sources[i]], assume_unique=True)
            peers = other[self.labels[other] == self.labels[i]] if self.labels[i] != "" else other[:0]
            self.others.append(same_view_first(other, views, views[i]))
            self.peers.append(same_view_first(peers, views, views[i]))
        # Other views of the same episode (synchronized clips of one source video).
        self.siblings = [by_source[self.sources[i]][views[by_source[self.sources[i]]] != views[i]] for i in idx]
        self.multi_view = any(len(sib) for sib in self.siblings)
        self._cache: ClipCache | None = None

    def cache(self) -> ClipCache:
        if self._cache is None:  # created lazily inside each worker process
            self._cache = ClipCache(FrameShards(self.root), self.max_cached, self.size)
        return self._cache

    def choose_clips(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Clip indices for G groups in partner pairs, and whether each pair shares a label."""
        n = len(self.clip_ids)
        idx, same = [], []
        for _ in range(self.groups // 2):
            a = int(rng.integers(n))
            peers = self.peers[a]
            pool = peers if rng.random() < self.hard_fraction and len(peers) else self.others[a]
            b = int(pool[rng.integers(len(pool))])
            idx += [a, b]
            same += [self.labels[a] == self.labels[b] != ""] * 2
        return np.array(idx), np.array(same)

    def batch(self, step: int) -> dict:
        rng = np.random.default_rng([self.seed, step, self.rank])
        idx, same = self.choose_clips(rng)
        h = self.k // 2
        frames, times, goals, goal_times, starts, cross, ends = [], [], [], [], [], [], []
        for i in idx:
            clip = self.cache()(self.clip_ids[i])
            starts.append(clip[0])
            # drawn only when asked for, so that runs without future goals keep their random stream
            end = self.future_end(len(clip), rng) if self.future_goal_prob > 0 else len(clip)
            clip = clip[:end]
            ends.append(end)
            n, fps = len(clip), self.fps[i]
            w = max(1, int(round(self.pos_window_s * fps)))
            anchors = rng.integers(0, n, size=h)
            offsets = rng.integers(1, w + 1, size=h) * rng.choice([-1, 1], size=h)
            pos = anchors + offsets
            pos = np.where((pos < 0) | (pos >= n), anchors - offsets, pos).clip(0, n - 1)
            sibs = self.siblings[i]
            if len(sibs) and rng.random() < self.cross_view_prob:
                other = self.cache()(self.clip_ids[int(sibs[rng.integers(len(sibs))])])[:end]
                same_t = anchors.clip(0, len(other) - 1)  # the same moments, seen from the other view
                frames.append(np.concatenate([clip[anchors], other[same_t]]))
                times.append(np.concatenate([anchors, same_t]) / fps)
                goal, goal_t = other[-1], (len(other) - 1) / fps
                cross.append(True)
            else:
                sel = np.concatenate([anchors, pos])
                frames.append(clip[sel])
                times.append(sel / fps)
                goal, goal_t = clip[-1], (n - 1) / fps
                cross.append(False)
            goals.append(goal)
            goal_times.append(goal_t)
        return {
            "frames": torch.from_numpy(np.stack(frames)),
            "times": torch.from_numpy(np.stack(times).astype(np.float32)),
            "goal": torch.from_numpy(np.stack(goals)),
            "goal_time": torch.tensor(goal_times, dtype=torch.float32),
            "start": torch.from_numpy(np.stack(starts)),
            "same_label": torch.from_numpy(same),
            "cross_view": torch.tensor(cross),
            "goal_end": torch.tensor(ends),
            "step": torch.tensor(step),
        }

    def future_end(self, n: int, rng: np.random.Generator) -> int:
        """How many frames of an ``n``-frame clip a group keeps: ``n``, or with ``future_goal_prob`` a cut after frame
        ``e`` in 1..n-1 drawn with probability proportional to ``e``."""
        if n < 3 or rng.random() >= self.future_goal_prob:
            return n
        e = np.arange(1, n)
        return int(rng.choice(e, p=e / e.sum())) + 1

    def __iter__(self):
        info = get_worker_info()
        wid, nw = (info.id, info.num_workers) if info else (0, 1)
        step = self.start_step + wid
        while True:
            yield self.batch(step)
            step += nw
