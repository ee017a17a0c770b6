"""Small pieces the agents share."""

from __future__ import annotations

import torch
from torch import nn

from vidreward.nn import mlp


def soft_update(net: nn.Module, target: nn.Module, tau: float) -> None:
    with torch.no_grad():
        for p, tp in zip(net.parameters(), target.parameters()):
            tp.lerp_(p, tau)


class TwinQ(nn.Module):
    """Clipped double-Q critics ``Q1, Q2`` over ``[features, action]``; ``layer_norm`` puts a LayerNorm in each
    hidden layer (Ball et al. 2023, RLPD: it bounds the critics' extrapolation)."""

    def __init__(self, inp: int, action_dim: int, hidden: int, layer_norm: bool = False):
        super().__init__()
        self.Q1 = mlp(inp + action_dim, hidden, 1, layer_norm=layer_norm)
        self.Q2 = mlp(inp + action_dim, hidden, 1, layer_norm=layer_norm)

    def forward(self, h: torch.Tensor, a: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = torch.cat([h, a], -1)
        return self.Q1(x).squeeze(-1), self.Q2(x).squeeze(-1)
