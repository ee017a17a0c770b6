"""What the RL stage takes from the video data: the task's expert frames, its goal image, VICE's goal states."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def expert_frames(
    shard_dirs: list[Path], task: str, camera: str, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The task's expert clips seen from ``camera``: all their frames, the goal frame (last frame of a clip
    not trained on, un-jittered where there is one), and each clip's last two frames (VICE's goal states).
    Where un-jittered clips exist, only they are returned: the policy is rendered from the named camera, and
    an expert-vs-policy discriminator must not be able to tell them apart by the viewpoint."""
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
            clips.append((jitter, 0 if held_out else 1, row["clip_id"], resize_frames(shards.frames(row["clip_id"]), size)))
    if not clips:
        raise ValueError(f"no expert clips of task {task} from camera {camera} in {', '.join(map(str, shard_dirs))}")
    canonical = [c for c in clips if c[0] == 0]
    clips = canonical or clips
    goal = sorted(clips, key=lambda c: c[:3])[0][3][-1]
    return np.concatenate([c[3] for c in clips]), goal, np.concatenate([c[3][-2:] for c in clips])


def goal_image(path: Path, size: int) -> np.ndarray:
    """A user's goal image file, through the shards' resize + JPEG like every frame the reward sees."""
    import cv2

    from vidreward.datasets.image import resize_frames, shard_frame

    img = cv2.imread(str(path))
    if img is None:
        raise ValueError(f"cannot read --goal-image {path}")
    return resize_frames(shard_frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), size)[None], size)[0]
