"""Video decoding with PyAV, resampled by presentation timestamp to a fixed frame rate.

The frame emitted for target time ``t_k = start + k / fps`` is the frame *shown* at ``t_k``: the last
decoded frame whose presentation timestamp is ``<= t_k``. This is correct for constant-rate sources at
any rate (12, 25, 30, 59.94, 60 ...), for variable-frame-rate files (phone video), and for clips cut
out of long videos (Ego4D, EPIC-KITCHENS), because only timestamps are used, never frame counts.
Container rotation (display matrix side data or the legacy ``rotate`` tag) is applied so frames come
out upright.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import cv2
import numpy as np

from vidreward.datasets.image import resize_short_side


class VideoError(Exception):
    """A video that cannot be used; ``str(err)`` is a human-readable reason for ``rejects.jsonl``."""


@dataclass(frozen=True)
class Resampled:
    """Frames resampled to ``fps``: ``frames`` (T, H, W, 3) uint8 RGB, ``times`` (T,) seconds from start."""

    frames: np.ndarray
    times: np.ndarray
    fps: float
    source_fps: float | None
    rotation: int


def _rotation_of(stream: av.video.stream.VideoStream, first: av.VideoFrame | None) -> int:
    """Clockwise display rotation in degrees (0, 90, 180, 270)."""
    deg = 0.0
    if first is not None and getattr(first, "rotation", None) is not None:
        # PyAV >= 14 reads the display matrix: counter-clockwise degrees.
        deg = -float(first.rotation)
    if deg == 0.0:
        tag = stream.metadata.get("rotate")
        if tag:
            try:
                deg = float(tag)
            except ValueError:
                deg = 0.0
    return int(round(deg / 90.0)) % 4 * 90


def _rotate(img: np.ndarray, clockwise_deg: int) -> np.ndarray:
    if clockwise_deg == 90:
        return cv2.rotate(img, cv2.ROTATE_90_CLOCKWISE)
    if clockwise_deg == 180:
        return cv2.rotate(img, cv2.ROTATE_180)
    if clockwise_deg == 270:
        return cv2.rotate(img, cv2.ROTATE_90_COUNTERCLOCKWISE)
    return img


def _frames_with_pts(
    container: av.container.InputContainer, stream, start: float
) -> Iterator[tuple[float, av.VideoFrame]]:
    """Yield (pts seconds relative to the stream start, frame) in presentation order."""
    t0 = float(stream.start_time * stream.time_base) if stream.start_time is not None else 0.0
    if start > 1.0:
        # Seek to the keyframe before the clip start; decoding resumes from there.
        container.seek(int((t0 + start - 1.0) / stream.time_base), stream=stream, backward=True, any_frame=False)
    last = -math.inf
    for frame in container.decode(stream):
        if frame.pts is None:
            continue
        t = float(frame.pts * stream.time_base) - t0
        if t <= last:  # duplicate or out-of-order timestamps: keep the first frame shown
            continue
        last = t
        yield t, frame


def decode_resampled(
    path: str | Path,
    fps: float = 10.0,
    size: int | None = 128,
    start_sec: float = 0.0,
    end_sec: float | None = None,
    threads: int = 0,
) -> Resampled:
    """Decode ``path`` and return the frames shown at ``start_sec + k / fps`` for ``t < end``.

    ``end`` is ``end_sec`` or the end of the video (last pts plus one frame duration), whichever comes
    first. ``threads``: decoder threads (0: FFmpeg's choice). Raises ``VideoError`` for a missing, empty, non-video, undecodable or truncated file, or when
    fewer than 2 frames fall in the window.
    """
    path = Path(path)
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if not path.exists():
        raise VideoError(f"missing file: {path}")
    if path.stat().st_size == 0:
        raise VideoError(f"empty file: {path}")
    try:
        container = av.open(str(path))
    except av.error.FFmpegError as err:
        raise VideoError(f"not a video or unreadable container: {err}") from None
    with container:
        if not container.streams.video:
            raise VideoError("no video stream in file")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        if threads:
            stream.codec_context.thread_count = threads
        source_fps = float(stream.average_rate) if stream.average_rate else None
        out: list[np.ndarray] = []
        times: list[float] = []
        rotation = 0
        stop = math.inf if end_sec is None else end_sec
        prev: av.VideoFrame | None = None  # the frame on screen, converted only when emitted
        prev_img: np.ndarray | None = None
        prev_t = -math.inf
        gaps: list[float] = []
        k = 0

        def emit(k: int) -> None:
            nonlocal prev_img
            if prev_img is None:
                prev_img = resize_short_side(_rotate(prev.to_ndarray(format="rgb24"), rotation), size)
            out.append(prev_img)
            times.append(k / fps)

        try:
            for t, frame in _frames_with_pts(container, stream, start_sec):
                if prev is None:
                    rotation = _rotation_of(stream, frame)
                else:
                    gaps.append(t - prev_t)
                    # Every target before this frame's pts is shown by the previous frame (the first
                    # decoded frame also covers targets before it).
                    while start_sec + k / fps < t and start_sec + k / fps < stop:
                        emit(k)
                        k += 1
                if t >= stop:
                    break
                prev, prev_img, prev_t = frame, None, t
        except av.error.FFmpegError as err:
            if prev is None:
                raise VideoError(f"undecodable: {err}") from None
            # Truncated or corrupt tail: keep what decoded; counts reflect only real frames.
        if prev is None:
            raise VideoError("no decodable frames")
        if prev_t < stop:
            # The last frame stays on screen for one frame duration.
            dur = float(np.median(gaps)) if gaps else (1.0 / source_fps if source_fps else 1.0 / fps)
            while start_sec + k / fps < min(stop, prev_t + dur) - 1e-9:
                emit(k)
                k += 1
    if len(out) < 2:
        raise VideoError(f"fewer than 2 frames at {fps:g} fps ({len(out)} decoded in the window)")
    return Resampled(np.stack(out), np.asarray(times, dtype=np.float64), fps, source_fps, rotation)
