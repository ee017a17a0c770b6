"""HOLD-R (Alakuijala et al., Sec. 3.2): a functional distance ``d(s, g)`` regressed directly onto the
time in seconds from ``s`` to a strictly later frame ``g`` of the same clip (squared error, every goal at
least one frame ahead: a self-pair, target 0, would teach the offset away and make the ``d(g, g)`` term moot).

Reward (HOLD Eq. 4): ``-max(0, d(s, g) - d(g, g)) / T``; subtracting ``d(g, g)`` removes the model's
offset at the goal itself, ``T`` (``reward_scale``) normalises.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from vidreward.models.base import ModelConfig, RewardModel, pair_dim
from vidreward.nn import mlp


class HoldR(RewardModel):
    name = "hold_r"

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        self.head = mlp(pair_dim(cfg), cfg.hidden, 1)

    def distance(self, fs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
        """d(s, g) >= 0 in seconds."""
        return F.softplus(self.head(self.pair(fs, fg)).squeeze(-1))

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        fs, fg = self.encode_batch(batch)
        g, k, d = fs.shape
        t = batch["times"]
        # Candidate goals per clip: its K frames and its last frame.
        goals = torch.cat([fs, fg[:, None]], 1)  # (G, K+1, F)
        gt = torch.cat([t, batch["goal_time"][:, None]], 1)  # (G, K+1)
        delta = gt[:, None, :] - t[:, :, None]  # [g, i, j] = t_goal_j - t_i
        mask = (delta > 0).float()  # strictly later goals (times are whole frames apart)
        if self.early:  # a pass per pair: one strictly later goal per frame, drawn uniformly, not all K + 1
            pick = (torch.rand_like(mask) * mask).argmax(-1, keepdim=True)  # (G, K, 1)
            mask, delta = mask.gather(-1, pick)[..., 0], delta.gather(-1, pick)[..., 0]
            pred = self.distance(fs, goals.gather(1, pick.expand(-1, -1, d)))
        else:
            pred = self.distance(fs[:, :, None].expand(-1, -1, k + 1, -1), goals[:, None].expand(-1, k, -1, -1))
        loss = (((pred - delta) ** 2) * mask).sum() / mask.sum().clamp(min=1)
        mae = ((pred - delta).abs() * mask).sum() / mask.sum().clamp(min=1)
        return loss, {"mae_s": mae.detach()}

    def reward_from_features(self, fs, fg):
        return -torch.clamp(self.distance(fs, fg) - self.distance(fg, fg), min=0) / self.cfg.reward_scale
