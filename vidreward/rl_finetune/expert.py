"""What the RL stage takes from the video data: the task's expert frames, its goal image, VICE's goal states."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def expert_clips(shard_dirs: list[Path], task: str, camera: str, size: int) -> tuple[list[np.ndarray], int]:
    """The task's expert clips seen from ``camera``, each (T, size, size, 3), in manifest order, and the index of
    the goal's clip: the first clip not trained on, un-jittered where there is one. Where un-jittered clips exist,
    only they are returned: the policy is rendered from the named camera, and an expert-vs-policy discriminator must
    not be able to tell them apart by the viewpoint."""
    from vidreward.datasets.image import resize_frames
    from vidreward.datasets.shards import FrameShards

    clips = []  # (jitter, not-held-out, clip_id, frames)
    for d in shard_dirs:
        shards = FrameShards(d)
        df = shards.clips
        if "task" not in df:
            raise ValueError(f"{d}/manifest.parquet has no task column; cannot select expert clips of {task}")
        sel = df[(df["task"] == task) & ((df["camera"] == camera) if "camera" in df else True)]
        for _, row in sel.iterrows():
            jitter = float(row["jitter"]) if "jitter" in row and row["jitter"] == row["jitter"] else 0.0
            held_out = row["split"] in ("validation", "val", "test")  # not trained on
            clips.append(
                (jitter, 0 if held_out else 1, row["clip_id"], resize_frames(shards.frames(row["clip_id"]), size))
            )
    if not clips:
        raise ValueError(f"no expert clips of task {task} from camera {camera} in {', '.join(map(str, shard_dirs))}")
    clips = [c for c in clips if c[0] == 0] or clips
    goal = min(range(len(clips)), key=lambda i: clips[i][:3])
    return [c[3] for c in clips], goal


def expert_frames(
    shard_dirs: list[Path], task: str, camera: str, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``expert_clips``' frames, all together; the goal frame (the last frame of the goal's clip); and each clip's
    last two frames (VICE's goal states)."""
    clips, goal = expert_clips(shard_dirs, task, camera, size)
    return np.concatenate(clips), clips[goal][-1], np.concatenate([c[-2:] for c in clips])


class ExpertPositives:
    """The online discriminator's positives: expert frames drawn uniformly, except a share ``hold`` of every batch
    drawn from the clips' goal states (``ends``, each clip's last two frames).

    Video clips end at the task's success; a policy that succeeds stays at its goal for the rest of a fixed-horizon
    episode, so most of its replay shows the goal reached. Against uniform clip frames (about one goal frame in a clip
    of 10-60) ``D`` learns that a reached goal is the policy's, and its term pays the policy to stop short. ``hold``
    stands for the expert resting at its goal after the clip, as a rollout of the whole horizon would show it
    (the absorbing state of Kostrikov et al.'s DAC). ``hold = 0``: clip frames only."""

    def __init__(self, frames: np.ndarray, ends: np.ndarray, hold: float = 0.0):
        check_hold(hold)
        self.frames, self.ends, self.hold = frames, ends, hold

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        k = int(round(n * self.hold))
        idx = rng.integers(0, len(self.frames), n - k)
        if not k:
            return self.frames[idx]
        return np.concatenate([self.frames[idx], self.ends[rng.integers(0, len(self.ends), k)]])


def check_hold(hold: float) -> None:
    if not (0.0 <= hold < 1.0):
        raise ValueError(f"--expert-hold is a share of D's positives in [0, 1), got {hold}")


def goal_image(path: Path, size: int) -> np.ndarray:
    """A user's goal image file, through the shards' resize + JPEG like every frame the reward sees."""
    import cv2

    from vidreward.datasets.image import resize_frames, shard_frame

    img = cv2.imread(str(path))
    if img is None:
        raise ValueError(f"cannot read --goal-image {path}")
    return resize_frames(shard_frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), size)[None], size)[0]
