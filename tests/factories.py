"""Factories for tiny videos and datasets written on disk in their real layouts."""

from __future__ import annotations

import os
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
os.environ.setdefault("HF_HUB_OFFLINE", "1")

GRAY_STEP = 4  # frame i is a uniform gray image of value GRAY_STEP * i, so decoded frames name their index


def gray_index(frame: np.ndarray) -> int:
    return int(round(float(frame.mean()) / GRAY_STEP))


def write_video(
    path: Path,
    n_frames: int = 30,
    fps: float = 30.0,
    size: tuple[int, int] = (64, 48),
    pts_sec: list[float] | None = None,
    codec: str = "libx264",
    frames: list[np.ndarray] | None = None,
) -> Path:
    """Write a video whose frame i is gray level GRAY_STEP*i (or ``frames``), at ``fps`` or at ``pts_sec``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    w, h = size
    rate = Fraction(fps).limit_denominator(1001)
    with av.open(str(path), "w") as c:
        s = c.add_stream(codec, rate=rate)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        if codec == "libx264":
            s.options = {"crf": "0", "preset": "ultrafast"}
        elif codec == "libvpx-vp9":
            s.options = {"lossless": "1", "deadline": "realtime", "cpu-used": "8"}
        if pts_sec is not None:
            s.codec_context.time_base = Fraction(1, 1000)
        n = len(frames) if frames is not None else (len(pts_sec) if pts_sec is not None else n_frames)
        for i in range(n):
            img = frames[i] if frames is not None else np.full((h, w, 3), (GRAY_STEP * i) % 256, np.uint8)
            vf = av.VideoFrame.from_ndarray(img, format="rgb24")
            if pts_sec is not None:
                vf.pts = int(round(pts_sec[i] * 1000))
                vf.time_base = Fraction(1, 1000)
            for p in s.encode(vf):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def rotate_metadata(src: Path, dst: Path, degrees: int) -> Path:
    """Copy ``src`` to ``dst`` with a container display rotation (as phones write it)."""
    subprocess.run(
        ["ffmpeg", "-v", "error", "-y", "-i", str(src), "-c", "copy", "-metadata:s:v:0", f"rotate={degrees}", str(dst)],
        check=True,
    )
    return dst


def write_frame_shards(
    root: Path,
    clips: dict,
    labels: dict | None = None,
    splits: dict | None = None,
    fps: float = 10.0,
    columns: dict | None = None,
) -> Path:
    """Write ``clips`` ({clip_id: (T, H, W, 3) uint8}) as a shard directory, as ``vidreward shards`` would.
    ``columns``: extra manifest columns, ``{name: {clip_id: value}}`` (e.g. ``source_video``, ``camera``)."""
    from vidreward.datasets.shards import ShardWriter, encode_jpeg, write_manifest, write_rejects

    (root / "shards").mkdir(parents=True, exist_ok=True)
    rows = []
    with ShardWriter(root / "shards" / "shard-00000.mcap") as w:
        for cid, frames in clips.items():
            w.add_clip(cid, [encode_jpeg(f, 95) for f in frames], np.arange(len(frames)) / fps)
            label = (labels or {}).get(cid, "task")
            rows.append({"clip_id": cid, "source": "test", "split": (splits or {}).get(cid, "train"), "label": label,
                         "task": label, "num_frames": len(frames), "fps": fps, "height": frames.shape[1],
                         "width": frames.shape[2], "duration_s": len(frames) / fps, "shard": "shard-00000.mcap",
                         "source_path": "", "start_sec": 0.0, "end_sec": None,
                         **{k: v[cid] for k, v in (columns or {}).items() if cid in v}})  # fmt: skip
    write_manifest(root, rows)
    write_rejects(root, [])
    return root


def brightness_clips(n_clips: int = 8, n_frames: int = 12, size: int = 16, seed: int = 0) -> dict:
    """Clips whose brightness rises with time (and a per-clip colour), so order is learnable."""
    rng = np.random.default_rng(seed)
    clips = {}
    for c in range(n_clips):
        tint = rng.uniform(0.6, 1.0, 3)
        noise = rng.normal(0, 4, (n_frames, size, size, 3))
        ramp = np.linspace(30, 220, n_frames)[:, None, None, None] * tint
        clips[f"clip{c:02d}"] = np.clip(ramp + noise, 0, 255).astype(np.uint8)
    return clips
