"""Test-time augmentation: a frozen reward averaged over a few fixed views of its input.

The reward models train on randomly zoomed and shifted frames (``EncoderConfig.crop_scale``, ``shift_pad``) and
each model's score on a camera it never saw moves by about 0.2 with the seed and with the checkpoint
(docs/BENCHMARKS.md, "Twice the episodes and the viewpoints"). ``AugmentedReward`` scores the input as given and
through ``draws - 1`` zoom-and-shift views drawn once from the training augmentation's ranges, and returns the mean.
Within a call every image (frames, goal, episode start) goes through the same view, as a camera moved a little
would see them all, so a frame and its goal stay pixel-aligned; the views are fixed at construction (``seed``), so
the reward stays a deterministic function of its input, as RL's relabelling needs. It costs ``draws`` times the
member's encoder passes.

A run serves it from a folder with ``spec.yaml``::

    kind: tta
    member: ../hold_r-ens      # any reward folder of the run: a model, an ensemble, Rank2Reward's Eq. 5
    draws: 8                   # the input as given + 7 views
    crop_scale: 0.8            # side fraction kept, in [crop_scale, 1] (the encoder's training default)
    shift_pad: 4               # pixels of shift beyond the crop, at `resolution` (the model's input size)
    resolution: 64             # optional: without it, shift_pad is in pixels of the frames as passed
    seed: 0
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from vidreward.nn import affine_grid, shift_reach


def check_tta(draws: int, crop_scale: float, shift_pad: float, resolution: int | None = None) -> None:
    """The settings of a test-time augmentation, or a ValueError."""
    given = {"draws": draws, "crop_scale": crop_scale, "shift_pad": shift_pad, "resolution": resolution}
    odd = [
        f"{k}={v!r}"
        for k, v in given.items()
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)))
    ]
    if odd:
        raise ValueError(f"test-time augmentation settings must be numbers, got {', '.join(odd)}")
    if int(draws) != draws or draws < 1:
        raise ValueError(f"draws must be a whole number >= 1, got {draws}")
    if not 0 < crop_scale <= 1:
        raise ValueError(f"crop_scale must be in (0, 1], got {crop_scale}")
    if shift_pad < 0:
        raise ValueError(f"shift_pad must be >= 0, got {shift_pad}")
    if resolution is not None and resolution < 1:
        raise ValueError(f"resolution must be a positive number of pixels, got {resolution}")


class AugmentedReward:
    """The mean of ``member``'s rewards over the input as given and ``draws - 1`` fixed zoom-and-shift views."""

    def __init__(
        self,
        member,
        draws: int = 8,
        crop_scale: float = 0.8,
        shift_pad: float = 4,
        seed: int = 0,
        name: str = "tta",
        resolution: int | None = None,
    ):
        check_tta(draws, crop_scale, shift_pad, resolution)
        g = torch.Generator().manual_seed(int(seed))
        n = int(draws) - 1
        # draw 0 is the identity; the others as random_crop_shift draws them, once
        self.zoom = torch.cat([torch.ones(1), crop_scale + (1 - crop_scale) * torch.rand(n, generator=g)])
        self.offset = torch.cat([torch.zeros(1, 2), torch.rand(n, 2, generator=g) * 2 - 1])
        self.member, self.name, self.shift_pad, self.resolution = member, name, float(shift_pad), resolution
        self.needs_goal = member.needs_goal
        self.anchored = getattr(member, "anchored", False)

    @property
    def draws(self) -> int:
        return len(self.zoom)

    def view(self, images, k: int):
        """``images`` (B, H, W, 3) or (H, W, 3) uint8 seen through view ``k`` (0: unchanged), as uint8."""
        if k == 0 or images is None:
            return images
        x = images if isinstance(images, torch.Tensor) else torch.from_numpy(np.ascontiguousarray(images))
        single = x.ndim == 3
        x = (x[None] if single else x).permute(0, 3, 1, 2).float()
        b, _, h, w = x.shape
        z, (ux, uy) = self.zoom[k], self.offset[k]
        sx, sy = (self.resolution, self.resolution) if self.resolution else (w, h)  # shift_pad is pixels of these
        tx, ty = ux * shift_reach(z, self.shift_pad, sx), uy * shift_reach(z, self.shift_pad, sy)
        theta = torch.tensor([[z, 0.0, tx], [0.0, z, ty]])
        grid = affine_grid(theta.expand(b, 2, 3), h, w)
        out = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
        out = out.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous().numpy()
        return out[0] if single else out

    def reward(self, frames, goal=None, start=None) -> np.ndarray:
        def one(k: int) -> np.ndarray:
            f, g = self.view(frames, k), self.view(goal, k)
            return self.member.reward(f, g) if start is None else self.member.reward(f, g, self.view(start, k))

        return np.mean([one(k) for k in range(self.draws)], axis=0).astype(np.float32)

    def reward_matrix(self, frames, goals) -> np.ndarray:
        views = [self.member.reward_matrix(self.view(frames, k), self.view(goals, k)) for k in range(self.draws)]
        return np.mean(views, axis=0).astype(np.float32)
