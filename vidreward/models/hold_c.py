"""HOLD-C (Alakuijala et al., Sec. 3.2): a single-view time-contrastive embedding ``f`` (TCN, Sermanet
et al.) trained with the triplet loss: positives within ``pos_window_s`` (0.2 s) of the anchor, negatives
from the same clip beyond ``neg_window_s`` (0.4 s), margin 0.2, semi-hard negatives mined in the batch.

The embedding is L2-normalised, ``f(s) = e(s) / ||e(s)||`` (TCN, FaceNet): on the unit sphere the margin
has a fixed meaning, whereas an unnormalised embedding satisfies any margin by growing its scale (scaling a
toy embedding by 4 takes the loss from 0.13 to 0). HOLD Eq. 3 uses squared distances; we keep the plain
distance on the sphere (a monotone function of the squared one, so the same ordering of rewards).

Distance ``d(s, g) = ||f(s) - f(g)||`` in [0, 2]; reward ``-max(0, d(s, g) - d(g, g)) / T`` with
``d(g, g) = 0`` (HOLD Eq. 4).
"""

from __future__ import annotations

import torch
from torch import nn

from vidreward.models.base import ModelConfig, RewardModel


class HoldC(RewardModel):
    name = "hold_c"
    pairs_goal = False

    def __init__(self, cfg: ModelConfig):
        super().__init__(cfg)
        self.embed = nn.Linear(cfg.encoder.feature_dim, cfg.embed_dim)

    def embedding(self, feats: torch.Tensor) -> torch.Tensor:
        """(..., F) features -> (..., E) unit-norm embedding."""
        return torch.nn.functional.normalize(self.embed(feats), dim=-1)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        fs, _ = self.encode_batch(batch)
        z = self.embedding(fs)  # (G, K, E)
        t = batch["times"]
        return triplet_loss(z, t, self.cfg.margin, self.cfg.neg_window_s)

    def reward_from_features(self, fs, fg):
        d = torch.linalg.vector_norm(self.embedding(fs) - self.embedding(fg), dim=-1)
        return -d / self.cfg.reward_scale


def _dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Euclidean distance with a finite gradient at 0 (a frame compared with itself)."""
    return torch.sqrt(((a - b) ** 2).sum(-1) + 1e-8)


def triplet_loss(z: torch.Tensor, t: torch.Tensor, margin: float, neg_window: float) -> tuple[torch.Tensor, dict]:
    """Semi-hard triplet loss within each clip. ``z`` (G, K, E): first K/2 anchors, last K/2 positives.

    For anchor a with positive p, negatives are frames n of the same clip with ``|t_n - t_a| > neg_window``;
    the semi-hard one is the closest n farther than p (``d_an > d_ap``), else the farthest n (FaceNet).
    """
    g, k, _ = z.shape
    h = k // 2
    za, zp = z[:, :h], z[:, h : 2 * h]
    d_ap = _dist(za, zp)  # (G, h)
    d_an = _dist(za[:, :, None], z[:, None])  # (G, h, K)
    valid = (t[:, :h, None] - t[:, None, :]).abs() > neg_window  # (G, h, K)
    semi = valid & (d_an > d_ap[..., None])
    inf = torch.full_like(d_an, float("inf"))
    closest_semi = torch.where(semi, d_an, inf).min(-1).values
    farthest = torch.where(valid, d_an, -inf).max(-1).values
    d_neg = torch.where(torch.isfinite(closest_semi), closest_semi, farthest)
    has_neg = valid.any(-1)
    losses = torch.where(has_neg, torch.relu(d_ap - torch.where(has_neg, d_neg, d_ap) + margin), 0.0)
    n = has_neg.float().sum().clamp(min=1)
    loss = losses.sum() / n
    frac = (losses[has_neg] > 0).float().mean() if has_neg.any() else torch.tensor(0.0)
    return loss, {"active_triplets": frac.detach(), "triplets": has_neg.float().sum().detach()}
