"""The online discriminator shared by Rank2Reward (Eq. 5), GAIL, AIRL and VICE.

``D(s)`` tells expert-video frames (positives) from the policy's replay frames (negatives) with binary
cross-entropy, updated every ``--disc-every`` env steps. VICE uses the same code with only the expert
clips' goal (last) frames as positives.

``grad_penalty`` (``--disc-grad-penalty``) adds WGAN-GP's penalty ``lambda * (||grad_x logit(x)|| - 1)^2`` on random
interpolates of the (augmented) expert and policy images, as DAC (Kostrikov et al. 2019) does for adversarial
imitation and Orsini et al. 2021 recommend: it keeps ``D`` from carving a sharp boundary around the few expert frames,
so states near them (a policy's goal states that differ from the clips' in the arm's pose) keep a similar score.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vidreward.models.encoder import ConvEncoder, EncoderConfig, Preprocess
from vidreward.nn import adam


def check_grad_penalty(weight: float) -> None:
    """The gradient penalty's weight, or a ValueError: finite and >= 0 (0: none)."""
    if not (math.isfinite(weight) and weight >= 0):
        raise ValueError(f"--disc-grad-penalty must be a finite weight >= 0, got {weight}")


class OnlineDiscriminator(nn.Module):
    def __init__(self, resolution: int = 64, lr: float = 3e-4, device: str = "cpu", grad_penalty: float = 0.0):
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
        check_grad_penalty(grad_penalty)
        self.grad_penalty = grad_penalty

    def logits(self, frames: torch.Tensor, augment: bool = False) -> torch.Tensor:
        return self.score(self.pre(frames, augment))

    def score(self, images: torch.Tensor) -> torch.Tensor:
        """Logits of preprocessed ``(B, 3, S, S)`` images."""
        return self.head(self.enc(images)).squeeze(-1)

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
        images = self.pre(x, True)
        logits = self.score(images)
        loss = F.binary_cross_entropy_with_logits(logits, y)
        out = {}
        if self.grad_penalty > 0:
            n = min(len(expert), len(policy))
            mix = torch.rand(n, 1, 1, 1, device=images.device)
            between = (mix * images[:n] + (1 - mix) * images[len(expert) : len(expert) + n]).requires_grad_(True)
            (grad,) = torch.autograd.grad(self.score(between).sum(), between, create_graph=True)
            gp = (grad.flatten(1).norm(dim=1) - 1).pow(2).mean()
            loss = loss + self.grad_penalty * gp
            out["disc/grad_penalty"] = gp.item()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        self.updates += 1
        acc = ((logits > 0).float() == y).float().mean()
        return {"disc/loss": loss.item(), "disc/acc": acc.item(), **out}
