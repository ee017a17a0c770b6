"""Image encoders and the preprocessing that travels with every model.

Models see tensors, never files: ``Preprocess`` turns raw ``(B, H, W, 3) uint8`` frames into normalised
``(B, 3, S, S)`` floats at the model's resolution, with optional training augmentation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class EncoderConfig:
    kind: str = "conv"  # conv (small, from scratch) | resnet18 | resnet50 (weights from a local file)
    resolution: int = 64  # input side in pixels
    feature_dim: int = 128  # output feature size
    channels: int = 32  # conv width (conv only)
    pretrained_path: str | None = None  # local torchvision state_dict for resnet*; never downloaded
    augment: bool = True  # random resized crop + shift and colour jitter while training (--no-augment: off)
    shift_pad: int = 4  # max random shift in pixels at the model's resolution (DrQ-style)
    crop_scale: float = 0.8  # random resized crop keeps a side fraction in [crop_scale, 1]
    color_jitter: float = 0.2  # max relative brightness / contrast / saturation change, and per-channel gain / 2

    def __post_init__(self) -> None:
        if self.kind not in ("conv", "resnet18", "resnet50"):
            raise ValueError(f"encoder kind must be conv, resnet18 or resnet50, got {self.kind!r}")
        if self.resolution < 16:
            raise ValueError(f"encoder resolution must be at least 16, got {self.resolution}")
        if self.pretrained_path and not Path(self.pretrained_path).exists():
            raise ValueError(f"pretrained weights file not found: {self.pretrained_path}")


class Preprocess(nn.Module):
    """``(B, H, W, 3) uint8`` -> ``(B, 3, S, S)`` float, resized, normalised, augmented when training."""

    def __init__(self, cfg: EncoderConfig):
        super().__init__()
        self.cfg = cfg
        imagenet = cfg.kind.startswith("resnet")
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN if imagenet else (0.5,) * 3).view(1, 3, 1, 1))
        self.register_buffer("std", torch.tensor(IMAGENET_STD if imagenet else (0.5,) * 3).view(1, 3, 1, 1))

    def forward(self, frames: torch.Tensor, augment: bool = False) -> torch.Tensor:
        x = frames.permute(0, 3, 1, 2).float().div_(255.0)
        s = self.cfg.resolution
        if x.shape[-2:] != (s, s):
            x = F.interpolate(x, size=(s, s), mode="bilinear", antialias=True, align_corners=False)
        if augment and self.cfg.augment:
            x = self._augment(x)
        return (x - self.mean) / self.std

    def _augment(self, x: torch.Tensor) -> torch.Tensor:
        """Per-sample random resized crop + shift and colour jitter, vectorised over the batch (one
        ``grid_sample`` call; torchvision's ``transforms.v2`` would draw one set of parameters per batch)."""
        b, _, _, s = x.shape
        dev = x.device
        zoom = self.cfg.crop_scale + (1 - self.cfg.crop_scale) * torch.rand(b, device=dev)  # side kept
        room = 1 - zoom + 2 * self.cfg.shift_pad / s  # how far the crop centre may move (normalised units)
        tx, ty = [(torch.rand(b, device=dev) * 2 - 1) * room for _ in range(2)]
        theta = torch.zeros(b, 2, 3, device=dev)
        theta[:, 0, 0], theta[:, 1, 1], theta[:, 0, 2], theta[:, 1, 2] = zoom, zoom, tx, ty
        grid = F.affine_grid(theta, list(x.shape), align_corners=False)
        x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
        j = self.cfg.color_jitter
        if j > 0:
            u = lambda *shape: (torch.rand(b, *shape, device=dev) * 2 - 1) * j
            gray = x.mean(dim=1, keepdim=True)
            x = gray + (x - gray) * (1 + u(1, 1, 1))  # saturation
            mean = x.mean(dim=(1, 2, 3), keepdim=True)
            x = (x - mean) * (1 + u(1, 1, 1)) + mean  # contrast
            x = x * (1 + u(1, 1, 1)) * (1 + 0.5 * u(3, 1, 1))  # brightness, per-channel gain (white balance)
            x = x.clamp(0, 1)
        return x


class ConvEncoder(nn.Module):
    """Four stride-2 3x3 convolutions (64x64 -> 4x4), a linear layer and LayerNorm: small enough to train
    and serve at thousands of frames/s on a 2-core CPU."""

    def __init__(self, cfg: EncoderConfig):
        super().__init__()
        c = cfg.channels
        self.convs = nn.Sequential(
            nn.Conv2d(3, c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(c, c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(c, 2 * c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.Conv2d(2 * c, 2 * c, 3, 2, 1), nn.ReLU(inplace=True),
            nn.AdaptiveAvgPool2d(4),
        )  # fmt: skip
        self.proj = nn.Sequential(nn.Flatten(), nn.Linear(2 * c * 16, cfg.feature_dim), nn.LayerNorm(cfg.feature_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.convs(x))


class ResNetEncoder(nn.Module):
    """torchvision ResNet-18/50 trunk; weights only from ``pretrained_path`` (a local state_dict file)."""

    def __init__(self, cfg: EncoderConfig):
        super().__init__()
        import torchvision

        net = getattr(torchvision.models, cfg.kind)(weights=None)
        if cfg.pretrained_path:
            state = torch.load(cfg.pretrained_path, map_location="cpu", weights_only=True)
            state = {k: v for k, v in state.items() if not k.startswith("fc.")}
            missing, _ = net.load_state_dict(state, strict=False)
            if [k for k in missing if not k.startswith("fc.")]:
                raise ValueError(f"{cfg.pretrained_path} is not a torchvision {cfg.kind} state_dict")
        width = net.fc.in_features
        net.fc = nn.Identity()
        self.net = net
        self.proj = nn.Sequential(nn.Linear(width, cfg.feature_dim), nn.LayerNorm(cfg.feature_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.net(x))


def build_encoder(cfg: EncoderConfig) -> nn.Module:
    return ConvEncoder(cfg) if cfg.kind == "conv" else ResNetEncoder(cfg)


def mlp(inp: int, hidden: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inp, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, hidden), nn.ReLU(inplace=True),
                         nn.Linear(hidden, out))  # fmt: skip
