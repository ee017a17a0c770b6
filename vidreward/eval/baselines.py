"""Reference rewards evaluated exactly like the learned models, so every number has a baseline."""

from __future__ import annotations

import numpy as np
import torch

from vidreward.models.encoder import ConvEncoder, EncoderConfig, Preprocess, build_encoder


class FeatureDistance:
    """``-||f(s) - f(g)||`` in the features ``f`` of a fixed encoder (``features``), trained on nothing of ours.
    Every frame and every goal is encoded once per call."""

    name = "features"
    needs_goal = True
    batch_size = 256

    @torch.no_grad()
    def encode(self, frames) -> torch.Tensor:
        x = np.asarray(frames)
        x = torch.from_numpy(np.ascontiguousarray(x[None] if x.ndim == 3 else x))
        return torch.cat(
            [self.features(self.pre(x[i : i + self.batch_size])) for i in range(0, len(x), self.batch_size)]
        )

    def features(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    @staticmethod
    def distance(fs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
        return torch.linalg.vector_norm(fs - fg, dim=-1)

    def reward(self, frames, goal) -> np.ndarray:
        return (-self.distance(self.encode(frames), self.encode(goal))).numpy().astype(np.float32)

    def reward_matrix(self, frames, goals) -> np.ndarray:
        """(T, H, W, 3) frames x (G, H, W, 3) goals -> (G, T) rewards; a goal at a time, so the memory is one
        (T, D) difference, not (G, T, D) (D: 12,288 pixel values at 64x64)."""
        fs, fg = self.encode(frames), self.encode(goals)
        return (-torch.stack([self.distance(fs, g[None]) for g in fg])).numpy().astype(np.float32)


class PixelDistance(FeatureDistance):
    """``-||s - g||`` on frames resized to ``resolution`` and normalised as the conv encoder's input ([-1, 1]),
    per pixel (RMS)."""

    name = "pixel"

    def __init__(self, resolution: int = 64):
        self.pre = Preprocess(EncoderConfig(resolution=resolution, augment=False))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return x.flatten(1)

    @staticmethod
    def distance(fs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
        return torch.sqrt(((fs - fg) ** 2).mean(-1))


class RandomEncoderDistance(FeatureDistance):
    """In the features of a randomly initialised encoder of the models' architecture (tells how much of a learned
    model's score the architecture alone gives)."""

    name = "random_encoder"

    def __init__(self, resolution: int = 64, seed: int = 0):
        cfg = EncoderConfig(resolution=resolution, augment=False)
        with torch.random.fork_rng(devices=[]):  # the same weights for a seed, and the caller's RNG left alone
            torch.manual_seed(seed)
            self.pre, self.enc = Preprocess(cfg), ConvEncoder(cfg).eval()

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.enc(x)


class ImageNetDistance(FeatureDistance):
    """In the frozen ImageNet EfficientNet-Lite0 trunk features (the 2x2 grid of its last feature map, exactly
    what ``--encoder efficientnet_lite0`` heads start from): the pretrained-representation baseline, so a learned
    head on those features has to beat the plain distance in them. Frames below ``MIN_SIDE`` pixels are scored
    upsampled to it (the network's 5x5 kernels need at least that)."""

    name = "imagenet_lite0"
    MIN_SIDE = 32

    def __init__(self, resolution: int = 64):
        cfg = EncoderConfig(kind="efficientnet_lite0", resolution=max(resolution, self.MIN_SIDE), augment=False)
        self.pre, self.enc = Preprocess(cfg), build_encoder(cfg).eval()

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.enc.trunk(x)


BASELINES = {"pixel": PixelDistance, "random_encoder": RandomEncoderDistance, "imagenet_lite0": ImageNetDistance}
