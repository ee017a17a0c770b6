"""Rank2Reward's ranking model (Yang et al.): a utility ``u(s, g)`` trained with the Bradley-Terry
cross-entropy (Eq. 1) on frame pairs from the same clip, the later frame preferred.

``p_RF(s, g) = sigmoid(u(s, g))``; reward ``log p_RF`` (Sec. IV-A). With ``goal_conditioned=False`` it is
the paper's single-task, goal-free ``u(s)``.

The anchor ``u(s_0, g) = 0`` (Sec. IV-A): the Bradley-Terry loss is unchanged when ``u(., g)`` shifts by any
constant that depends on ``g``, so without it how far ``log p_RF`` saturates, and its weight against
``alpha * logit D`` in Eq. 5, would be arbitrary per goal. We add ``anchor_weight * u(s_0, g)^2`` on each
clip's first frame ``s_0``, so ``log p_RF(s_0, g) = log 1/2`` and the reward reads "progress over the start".
Where the caller knows the episode's own first frame (RL: the reset frame), ``reward(frames, goal, start)``
anchors exactly: ``log sigmoid(u(s, g) - u(s_0, g))``.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from vidreward.models.base import ModelConfig, RewardModel, pair_dim
from vidreward.nn import mlp


class Ranking(RewardModel):
    name = "ranking"
    anchored = True

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        self.needs_goal = cfg.goal_conditioned
        self.head = mlp(pair_dim(cfg) if cfg.goal_conditioned else cfg.encoder.feature_dim, cfg.hidden, 1)

    def utility(self, fs: torch.Tensor, fg: torch.Tensor | None) -> torch.Tensor:
        """u(s, g): (..., F) features -> (...) utilities."""
        x = self.pair(fs, fg) if self.needs_goal else fs
        return self.head(x).squeeze(-1)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        if self.aligned:  # the start frame shares its clip's augmentation draw (RewardModel.encode_aligned)
            fs, fg, f0 = self.encode_aligned(batch)
        else:
            fs, fg = self.encode_batch(batch)  # (G, K, F), (G, F)
        g, k, _ = fs.shape
        u = self.utility(fs, fg[:, None].expand(-1, k, -1) if self.needs_goal else None)  # (G, K)
        t = batch["times"]
        # Bradley-Terry over every ordered pair of distinct times in a clip: P(j > i) = sigmoid(u_j - u_i).
        diff = u[:, None, :] - u[:, :, None]  # [g, i, j] = u_j - u_i
        later = (t[:, None, :] > t[:, :, None]).float()
        mask = (t[:, None, :] != t[:, :, None]).float()
        loss = (F.binary_cross_entropy_with_logits(diff, later, reduction="none") * mask).sum() / mask.sum().clamp(
            min=1
        )
        acc = (((diff > 0).float() == later).float() * mask).sum() / mask.sum().clamp(min=1)
        metrics = {"pair_acc": acc.detach()}
        if "start" in batch and self.cfg.anchor_weight > 0:  # u(s_0, g) = 0
            if not self.aligned:
                f0 = self.encode(batch["start"], augment=self.training)
            u0 = self.utility(f0, fg if self.needs_goal else None)
            anchor = (u0**2).mean()
            loss = loss + self.cfg.anchor_weight * anchor
            metrics["u_start"] = u0.abs().mean().detach()
        return loss, metrics

    def reward_from_features(self, fs, fg, f0=None):
        """``log p_RF(s, g)``; with start features ``f0`` (B, F), anchored on them: ``log sigmoid(u(s,g) - u(s_0,g))``."""
        u = self.utility(fs, fg)
        if f0 is not None:
            u = u - self.utility(f0, fg)
        return F.logsigmoid(u)
