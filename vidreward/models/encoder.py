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
    augment: bool = True  # random shift and colour jitter while training
    shift_pad: int = 4  # random-shift padding in pixels (DrQ-style)
    color_jitter: float = 0.1  # max relative brightness/contrast change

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
        b = x.shape[0]
        pad = self.cfg.shift_pad
        if pad > 0:  # random shift: replicate-pad then crop back at a random offset (DrQ-v2)
            s = x.shape[-1]
            xp = F.pad(x, (pad,) * 4, mode="replicate")
            ox = torch.randint(0, 2 * pad + 1, (b,), device=x.device)
            oy = torch.randint(0, 2 * pad + 1, (b,), device=x.device)
            ox, oy = ox.tolist(), oy.tolist()
            x = torch.stack([xp[i, :, oy[i] : oy[i] + s, ox[i] : ox[i] + s] for i in range(b)])
        j = self.cfg.color_jitter
        if j > 0:
            bright = 1 + (torch.rand(b, 1, 1, 1, device=x.device) * 2 - 1) * j
            contrast = 1 + (torch.rand(b, 1, 1, 1, device=x.device) * 2 - 1) * j
            mean = x.mean(dim=(1, 2, 3), keepdim=True)
            x = ((x - mean) * contrast + mean) * bright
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
