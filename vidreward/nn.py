"""Network pieces shared by the reward models and the RL agents: one MLP, one Adam, one weight average, one random
crop-and-shift."""

from __future__ import annotations

from contextlib import contextmanager

import torch
import torch.nn.functional as F
from torch import nn


def mlp(inp: int, hidden: int, out: int, depth: int = 2, layer_norm: bool = False) -> nn.Sequential:
    """``depth`` hidden layers of ``hidden`` units with ReLU (LayerNorm before each ReLU if ``layer_norm``), then a
    linear output."""
    layers, d = [], inp
    for _ in range(depth):
        layers += [nn.Linear(d, hidden), *([nn.LayerNorm(hidden)] if layer_norm else []), nn.ReLU(inplace=True)]
        d = hidden
    layers.append(nn.Linear(d, out))
    return nn.Sequential(*layers)


def adam(params, lr: float) -> torch.optim.Adam:
    """The RL learners' Adam: ``foreach=True`` updates all of a network's tensors with one kernel per operation
    instead of a loop over them (a CPU's default). The same parameters to the bit (tests/rl_finetune/test_sac.py);
    one SAC update 1.0-1.1x faster on this 2-core CPU, a whole run within noise (docs/BENCHMARKS.md, "Where an RL
    step's time goes")."""
    return torch.optim.Adam(params, lr=lr, foreach=True)


class WeightEMA:
    """An exponential moving average of a model's trainable weights (Polyak averaging; Izmailov et al.'s point that
    averaged weights sit in a wider, flatter part of the loss surface than the last iterate): after every optimiser
    step ``shadow <- d * shadow + (1 - d) * weights`` with ``d = min(decay, (1 + n) / (10 + n))`` at update ``n``
    (TensorFlow's ``ExponentialMovingAverage`` warm-up, so the random initialisation is forgotten within the first
    steps). ``applied()`` swaps the averaged weights into the model (for validation and saving) and back, without a
    second copy of the model or of any frozen trunk and its feature cache."""

    def __init__(self, params, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"EMA decay must be in (0, 1), got {decay}")
        self.params = [p for p in params if p.requires_grad]
        self.shadow = [p.detach().clone() for p in self.params]
        self.decay, self.updates = decay, 0

    @torch.no_grad()
    def update(self) -> None:
        self.updates += 1
        d = min(self.decay, (1 + self.updates) / (10 + self.updates))
        for s, p in zip(self.shadow, self.params):
            s.lerp_(p.detach(), 1.0 - d)

    def _swap(self) -> None:
        for i, p in enumerate(self.params):
            p.data, self.shadow[i] = self.shadow[i], p.data

    @contextmanager
    def applied(self):
        """The model holds the averaged weights inside the block, its own again after it (also on an error)."""
        self._swap()
        try:
            yield
        finally:
            self._swap()

    def state_dict(self) -> dict:
        return {"decay": self.decay, "updates": self.updates, "shadow": [s.clone() for s in self.shadow]}

    def load_state_dict(self, state: dict) -> None:
        if len(state["shadow"]) != len(self.shadow):
            raise ValueError(f"EMA state holds {len(state['shadow'])} tensors, the model {len(self.shadow)}")
        self.decay, self.updates = state["decay"], state["updates"]
        for s, v in zip(self.shadow, state["shadow"]):
            s.copy_(v)


def random_crop_shift(
    x: torch.Tensor, crop_scale: float = 1.0, shift_pad: int = 4, whole_pixels: bool = False, max_rotation: float = 0.0
) -> torch.Tensor:
    """Per-sample random resized crop (side fraction in ``[crop_scale, 1]``), shift (up to ``shift_pad`` pixels
    beyond the crop) and in-plane rotation (uniform in ``[-max_rotation, max_rotation]`` degrees about the crop's
    centre), borders replicated, in one ``grid_sample`` over the batch (B, C, H, W) float.

    ``crop_scale=1, whole_pixels=True`` is DrQ's random shift (replicate-pad by ``shift_pad``, crop back at a
    random integer offset); torchvision's ``transforms.v2`` would draw one set of parameters per batch.
    """
    b, _, h, w = x.shape
    dev = x.device
    if whole_pixels:  # DrQ: integer pixel offsets, no zoom (the same random draws as DrQ-v2's random_shift)
        if crop_scale != 1.0 or max_rotation:
            raise ValueError("whole-pixel shifts neither zoom nor rotate: use crop_scale=1, max_rotation=0")
        zoom = torch.ones(b, device=dev)
        k = torch.randint(0, 2 * shift_pad + 1, size=(b, 1, 1, 2), device=dev, dtype=x.dtype) - shift_pad
        tx, ty = k[:, 0, 0, 0] * 2 / w, k[:, 0, 0, 1] * 2 / h
    else:
        zoom = crop_scale + (1 - crop_scale) * torch.rand(b, device=dev)  # side kept
        tx, ty = [(torch.rand(b, device=dev) * 2 - 1) * shift_reach(zoom, shift_pad, s) for s in (w, h)]
    theta = torch.zeros(b, 2, 3, device=dev, dtype=x.dtype)
    theta[:, 0, 0], theta[:, 1, 1], theta[:, 0, 2], theta[:, 1, 2] = zoom, zoom, tx, ty
    if max_rotation:  # output pixel -> input pixel: zoom * R(a) in pixels (grid units are half-sides), then the shift
        a = torch.deg2rad((torch.rand(b, device=dev, dtype=x.dtype) * 2 - 1) * max_rotation)
        cos, sin = torch.cos(a) * zoom, torch.sin(a) * zoom
        theta[:, 0, 0], theta[:, 0, 1], theta[:, 1, 0], theta[:, 1, 1] = cos, -sin * h / w, sin * w / h, cos
    return F.grid_sample(x, affine_grid(theta, h, w), mode="bilinear", padding_mode="border", align_corners=False)


def shift_reach(zoom, shift_pad: float, size: int):
    """How far (in grid half-sides) a crop keeping side fraction ``zoom`` may move: to the border, plus ``shift_pad``
    pixels of ``size`` beyond it. ``random_crop_shift`` draws an offset in [-1, 1] times this per sample; test-time
    views (``vidreward.models.tta``) draw theirs once from the same range."""
    return 1 - zoom + 2 * shift_pad / size


def affine_grid(theta: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """``F.affine_grid(theta, (B, C, h, w), align_corners=False)`` by broadcasting: the same sampling grid within
    float rounding (tests/models/test_encoder.py); on a CPU the library's version costs more than the
    ``grid_sample`` that reads it (docs/BENCHMARKS.md, "Augmentation and allocator settings")."""
    xs = ((2 * torch.arange(w, device=theta.device, dtype=theta.dtype) + 1) / w - 1)[None, None, :]
    ys = ((2 * torch.arange(h, device=theta.device, dtype=theta.dtype) + 1) / h - 1)[None, :, None]
    t = theta[:, :, :, None, None]  # (B, 2, 3, 1, 1)
    return torch.stack([t[:, i, 0] * xs + t[:, i, 1] * ys + t[:, i, 2] for i in (0, 1)], dim=-1)
