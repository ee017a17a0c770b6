"""The online discriminator shared by Rank2Reward (Eq. 5), GAIL, AIRL and VICE.

``D(s)`` tells expert-video frames (positives) from the policy's replay frames (negatives) with binary
cross-entropy, updated every ``--disc-every`` env steps. VICE uses the same code with only the expert
clips' goal (last) frames as positives.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vidreward.models.encoder import ConvEncoder, EncoderConfig, Preprocess
from vidreward.nn import adam


class OnlineDiscriminator(nn.Module):
    def __init__(self, resolution: int = 64, lr: float = 3e-4, device: str = "cpu"):
        super().__init__()
        cfg = EncoderConfig(
            resolution=resolution, feature_dim=64, channels=16, augment=True, shift_pad=4, color_jitter=0.05
        )
        self.pre, self.enc = Preprocess(cfg), ConvEncoder(cfg)
        self.head = nn.Linear(64, 1)
        self.to(device)
        self.device = device
        self.opt = adam(self.parameters(), lr)
        self.updates = 0

    def logits(self, frames: torch.Tensor, augment: bool = False) -> torch.Tensor:
        return self.head(self.enc(self.pre(frames, augment))).squeeze(-1)

    @torch.no_grad()
    def logit(self, frames: np.ndarray) -> np.ndarray:
        """``log D - log(1 - D)`` for (B, H, W, 3) uint8 frames."""
        self.eval()
        out = self.logits(torch.from_numpy(np.ascontiguousarray(frames)).to(self.device)).cpu().numpy()
        return out.astype(np.float32)

    def update(self, expert: np.ndarray, policy: np.ndarray) -> dict:
        """One BCE step: ``expert`` frames labelled 1, ``policy`` frames labelled 0."""
        self.train()
        x = torch.from_numpy(np.concatenate([expert, policy])).to(self.device)
        y = torch.cat([torch.ones(len(expert)), torch.zeros(len(policy))]).to(self.device)
        logits = self.logits(x, augment=True)
        loss = F.binary_cross_entropy_with_logits(logits, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        acc = ((logits > 0).float() == y).float().mean()
        return {"disc/loss": loss.item(), "disc/acc": acc.item()}
