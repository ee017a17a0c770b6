"""A DINOv2 ViT (Oquab et al. 2023) that loads the released checkpoints from a local file, offline.

The released ``dinov2_vit{s,b,l}14[_reg4]_pretrain.pth`` files are plain state_dicts; the architecture is read
from them (width from ``cls_token``, depth from ``blocks.<i>``, patch size from ``patch_embed.proj``, register
tokens when present; 64 channels per attention head as in every released size). ViT-g's SwiGLU feed-forward
is not implemented. Features: the final-norm class token next to the mean of the patch tokens.
"""

from __future__ import annotations

import math
import re

import torch
import torch.nn.functional as F
from torch import nn


class LayerScale(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.gamma = nn.Parameter(torch.ones(dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.gamma


class Attention(nn.Module):
    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        return self.proj(F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(b, n, d))


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(dim, hidden), nn.Linear(hidden, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(F.gelu(self.fc1(x)))


class Block(nn.Module):
    def __init__(self, dim: int, heads: int, hidden: int):
        super().__init__()
        self.norm1, self.attn, self.ls1 = nn.LayerNorm(dim, eps=1e-6), Attention(dim, heads), LayerScale(dim)
        self.norm2, self.mlp, self.ls2 = nn.LayerNorm(dim, eps=1e-6), Mlp(dim, hidden), LayerScale(dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class _PatchEmbed(nn.Module):
    def __init__(self, dim: int, patch: int):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, patch, patch)


class DinoViT(nn.Module):
    def __init__(self, dim: int, depth: int, patch: int, n_pos: int, registers: int = 0, hidden: int | None = None):
        super().__init__()
        self.patch = patch
        self.patch_embed = _PatchEmbed(dim, patch)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, n_pos, dim))
        self.register_tokens = nn.Parameter(torch.zeros(1, registers, dim)) if registers else None
        self.mask_token = nn.Parameter(torch.zeros(1, dim))  # in the checkpoints (masked training); unused here
        self.blocks = nn.ModuleList([Block(dim, dim // 64 or 1, hidden or 4 * dim) for _ in range(depth)])
        self.norm = nn.LayerNorm(dim, eps=1e-6)
        self.width = 2 * dim

    def _pos(self, h: int, w: int) -> torch.Tensor:
        cls, grid = self.pos_embed[:, :1], self.pos_embed[:, 1:]
        side = int(math.isqrt(grid.shape[1]))
        if (h, w) != (side, side):
            grid = grid.reshape(1, side, side, -1).permute(0, 3, 1, 2)
            grid = F.interpolate(grid, size=(h, w), mode="bicubic", align_corners=False)
            grid = grid.permute(0, 2, 3, 1).reshape(1, h * w, -1)
        return torch.cat([cls, grid], 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = (math.ceil(s / self.patch) * self.patch for s in x.shape[-2:])
        if (h, w) != tuple(x.shape[-2:]):  # a whole number of patches
            x = F.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)
        t = self.patch_embed.proj(x).flatten(2).transpose(1, 2)
        t = torch.cat([self.cls_token.expand(len(t), -1, -1), t], 1) + self._pos(h // self.patch, w // self.patch)
        r = 0
        if self.register_tokens is not None:  # registers join after the position embedding, as in DINOv2
            r = self.register_tokens.shape[1]
            t = torch.cat([t[:, :1], self.register_tokens.expand(len(t), -1, -1), t[:, 1:]], 1)
        for blk in self.blocks:
            t = blk(t)
        t = self.norm(t)
        return torch.cat([t[:, 0], t[:, 1 + r :].mean(1)], 1)


def dinov2_from_state(state: dict, source: str = "state_dict") -> DinoViT:
    """Build the ViT a DINOv2 state_dict describes and load it strictly."""
    state = {k.removeprefix("module.").removeprefix("backbone."): v for k, v in state.items()}
    if "cls_token" not in state or "patch_embed.proj.weight" not in state:
        raise ValueError(f"{source} is not a DINOv2 ViT state_dict (no cls_token / patch_embed.proj.weight)")
    if any(".mlp.w12." in k for k in state):
        raise ValueError(f"{source}: ViT-g's SwiGLU feed-forward is not supported; use a ViT-S/B/L checkpoint")
    dim = state["cls_token"].shape[-1]
    depth = 1 + max(int(m.group(1)) for k in state if (m := re.match(r"blocks\.(\d+)\.", k)))
    registers = state["register_tokens"].shape[1] if "register_tokens" in state else 0
    net = DinoViT(dim, depth, state["patch_embed.proj.weight"].shape[-1], state["pos_embed"].shape[1], registers,
                  state["blocks.0.mlp.fc1.weight"].shape[0])  # fmt: skip
    missing, unexpected = net.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise ValueError(f"{source} does not match a DINOv2 ViT: missing {missing[:3]}, unexpected {unexpected[:3]}")
    return net
