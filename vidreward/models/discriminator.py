"""Rank2Reward's same-clip discriminator (Ego4D variant, Sec. IV-C): ``D(s, g)`` = probability that
frame ``s`` comes from the clip whose last frame is the goal ``g``.

Binary cross-entropy: positives are frames of the goal's clip, negatives frames of another clip with that
goal (counterfactual goals); the sampler draws part of the negatives from clips of the same label/task.
Reward ``log D - log(1 - D)`` (the logit), the term Rank2Reward Eq. 5 weighs by ``alpha``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from vidreward.models.base import ModelConfig, RewardModel, pair_dim
from vidreward.nn import mlp


class SameClipDiscriminator(RewardModel):
    name = "discriminator"
    val_metric = "auroc"

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        self.head = mlp(pair_dim(cfg), cfg.hidden, 1)

    def logit(self, fs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
        return self.head(self.pair(fs, fg)).squeeze(-1)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        fs, fg = self.encode_batch(batch)
        g, k, _ = fs.shape
        partner = torch.arange(g, device=fs.device) ^ 1
        goal = fg[:, None].expand(-1, k, -1)
        pos = self.logit(fs, goal)
        neg = self.logit(fs[partner], goal)
        loss = 0.5 * (F.binary_cross_entropy_with_logits(pos, torch.ones_like(pos))
                      + F.binary_cross_entropy_with_logits(neg, torch.zeros_like(neg)))  # fmt: skip
        acc = 0.5 * ((pos > 0).float().mean() + (neg < 0).float().mean())
        hard = batch["same_label"]
        hard_acc = (neg[hard] < 0).float().mean() if hard.any() else torch.tensor(float("nan"))
        return loss, {"acc": acc.detach(), "hard_neg_acc": hard_acc.detach()}

    def reward_from_features(self, fs, fg):
        return self.logit(fs, fg)
