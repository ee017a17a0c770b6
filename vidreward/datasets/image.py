"""The one resize every frame takes before frames of different clips meet in one array.

Real datasets mix resolutions and aspect ratios (a 128x227 robot clip beside a 128x228 egocentric one, a
portrait phone video). Models see square ``S x S`` inputs; ``resize_frames`` produces them with exactly the
filter the models' ``Preprocess`` uses (bilinear, antialiased, aspect ratio squashed rather than cropped so
no part of the scene is cut away), so resizing first and preprocessing later gives the model the same input.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F


def resize_frames(frames: np.ndarray, size: int) -> np.ndarray:
    """``(T, H, W, 3) uint8`` -> ``(T, size, size, 3) uint8`` (a no-op when already that size)."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (T, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    if frames.shape[1:3] == (size, size) or len(frames) == 0:
        return frames
    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float()
    x = F.interpolate(x, size=(size, size), mode="bilinear", antialias=True, align_corners=False)
    return x.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous().numpy()
