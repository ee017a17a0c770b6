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


def goal_image(path: Path, size: int) -> np.ndarray:
    """A user's goal image file, through the shards' resize + JPEG like every frame the reward sees."""
    import cv2

    from vidreward.datasets.image import resize_frames, shard_frame

    img = cv2.imread(str(path))
    if img is None:
        raise ValueError(f"cannot read --goal-image {path}")
    return resize_frames(shard_frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), size)[None], size)[0]
