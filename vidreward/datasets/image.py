"""The image pipeline every frame takes, from a decoded or rendered image to a model's input.

1. ``resize_short_side``: the shard stage's resize of a decoded frame (short side to ``--size``).
2. JPEG at ``SHARD_JPEG_QUALITY``: how shards store frames (``encode_jpeg`` / ``decode_jpeg``).
   ``shard_frame`` applies 1 and 2 to any image, so frames the RL env renders go through the same lossy round
   trip as the video the reward models were trained on (a discriminator cannot tell expert from policy frames
   by compression artefacts, and a frozen reward sees the input distribution it was trained on).
3. ``resize_frames``: the square model resolution, before frames of different clips meet in one array.

Real datasets mix resolutions and aspect ratios (a 128x227 robot clip beside a 128x228 egocentric one, a
portrait phone video). Models see square ``S x S`` inputs; ``resize_frames`` produces them with exactly the
filter the models' ``Preprocess`` uses (bilinear, antialiased, aspect ratio squashed rather than cropped so
no part of the scene is cut away), so resizing first and preprocessing later gives the model the same input.
"""

from __future__ import annotations

import cv2
import numpy as np

SHARD_JPEG_QUALITY = 90  # `vidreward shards` default


def resize_short_side(img: np.ndarray, size: int | None) -> np.ndarray:
    """Resize ``img`` (H, W, 3) so its short side is ``size`` pixels, keeping the aspect ratio (area filter
    when shrinking)."""
    if not size:
        return img
    h, w = img.shape[:2]
    if min(h, w) == size:
        return img
    scale = size / min(h, w)
    nh, nw = max(size, round(h * scale)), max(size, round(w * scale))
    interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    return cv2.resize(img, (nw, nh), interpolation=interp)


def encode_jpeg(rgb: np.ndarray, quality: int = SHARD_JPEG_QUALITY) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("corrupt JPEG frame")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def shard_frame(img: np.ndarray, size: int, quality: int = SHARD_JPEG_QUALITY) -> np.ndarray:
    """What a frame of ``img`` looks like once read back from shards: short side resized to ``size``, JPEG
    round trip at ``quality`` (0: no round trip). Used by the RL env on every rendered frame."""
    out = resize_short_side(np.ascontiguousarray(img), size)
    return decode_jpeg(encode_jpeg(out, quality)) if quality else out


def resize_frames(frames: np.ndarray, size: int) -> np.ndarray:
    """``(T, H, W, 3) uint8`` -> ``(T, size, size, 3) uint8`` (a no-op when already that size)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (T, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    if frames.shape[1:3] == (size, size) or len(frames) == 0:
        return frames
    import torch  # here, not at import: the shard stage uses this module and must start without torch
    import torch.nn.functional as F

    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float()
    x = F.interpolate(x, size=(size, size), mode="bilinear", antialias=True, align_corners=False)
    return x.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous().numpy()
