"""Reference rewards evaluated exactly like the learned models, so every number has a baseline."""

from __future__ import annotations

import numpy as np
import torch

from vidreward.models.encoder import ConvEncoder, EncoderConfig, Preprocess


class PixelDistance:
    """``-||s - g||`` on frames resized to ``resolution`` and normalised as the conv encoder's input ([-1, 1]),
    per pixel (RMS)."""

    name = "pixel"
    needs_goal = True

    def __init__(self, resolution: int = 64):
        self.pre = Preprocess(EncoderConfig(resolution=resolution, augment=False))

    @torch.no_grad()
    def reward(self, frames, goal) -> np.ndarray:
        fs = self.pre(torch.from_numpy(np.ascontiguousarray(frames))).flatten(1)
        g = np.asarray(goal)
        fg = self.pre(torch.from_numpy(np.ascontiguousarray(g[None] if g.ndim == 3 else g))).flatten(1)
        return (-torch.sqrt(((fs - fg) ** 2).mean(1))).numpy().astype(np.float32)


class RandomEncoderDistance:
    """``-||f(s) - f(g)||`` in the features of a randomly initialised encoder of the models' architecture
    (tells how much of a learned model's score the architecture alone gives)."""

    name = "random_encoder"
    needs_goal = True

    def __init__(self, resolution: int = 64, seed: int = 0):
        cfg = EncoderConfig(resolution=resolution, augment=False)
        with torch.random.fork_rng(devices=[]):  # the same weights for a seed, and the caller's RNG left alone
            torch.manual_seed(seed)
            self.pre, self.enc = Preprocess(cfg), ConvEncoder(cfg).eval()

    @torch.no_grad()
    def reward(self, frames, goal) -> np.ndarray:
        fs = self.enc(self.pre(torch.from_numpy(np.ascontiguousarray(frames))))
        g = np.asarray(goal)
        fg = self.enc(self.pre(torch.from_numpy(np.ascontiguousarray(g[None] if g.ndim == 3 else g))))
        return (-torch.linalg.vector_norm(fs - fg, dim=-1)).numpy().astype(np.float32)


BASELINES = {"pixel": PixelDistance, "random_encoder": RandomEncoderDistance}
