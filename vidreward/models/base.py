"""The interface every reward model implements, and the batch layout they all train on.

A training batch (from ``vidreward.datasets.sampler.ClipGroupSampler``) holds ``G`` groups of ``K`` frames,
each group drawn from one clip:

- ``frames``: (G, K, H, W, 3) uint8; the first K/2 are anchors, the last K/2 their positives (each within
  the HOLD-C positive window of its anchor)
- ``times``: (G, K) float seconds from the clip start
- ``goal``: (G, H, W, 3) uint8, the clip's last frame; ``goal_time``: (G,) its time in seconds. With future goals
  (the sampler's ``future_goal_prob``) a group's clip is cut first: ``goal_end``: (G,) the frames it kept, and the
  goal is the last of them
- ``start``: (G, H, W, 3) uint8, the clip's first frame (Rank2Reward's anchor ``s_0``)
- ``same_label``: (G,) bool, whether group ``g ^ 1`` (its partner) comes from a clip with the same label

Groups come in partner pairs ``(2m, 2m+1)`` from different clips, so ``frames[g ^ 1]`` are counterfactual
frames for ``goal[g]``: part of them from the same label/task (hard counterfactuals).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace

import torch
import torch.nn.functional as F
from torch import nn

from vidreward.models.encoder import MAP_SIDES, EncoderConfig, Preprocess, build_encoder


@dataclass
class ModelConfig:
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    hidden: int = 256  # MLP head width
    goal_conditioned: bool = True  # ranking only: False gives Rank2Reward's goal-free u(s)
    reward_scale: float = 1.0  # T in HOLD's -max(0, d(s, g) - d(g, g)) / T
    margin: float = 0.2  # HOLD-C triplet margin
    pos_window_s: float = 0.2  # HOLD-C positives within this many seconds of the anchor
    neg_window_s: float = 0.4  # HOLD-C negatives beyond this many seconds
    embed_dim: int = 32  # HOLD-C embedding size
    anchor_weight: float = 1.0  # ranking: weight of u(s_0, g)^2 (Rank2Reward's u(s_0) = 0)
    # goal-conditioned heads' input: concat [f(s), f(g), f(s)f(g)] | relational [f(s)-f(g), |f(s)-f(g)|]
    # | early (the frame and its goal stacked as one 6-channel image into the conv encoder) | early_concat (both)
    # | spatial (per-location differences of the conv encoder's feature maps, averaged over the image: LPIPS-like)
    pairing: str = "concat"

    def __post_init__(self) -> None:
        if self.pairing not in PAIRINGS:
            raise ValueError(f"pairing must be one of {', '.join(PAIRINGS)}, got {self.pairing!r}")
        if self.pairing.startswith("early") and self.encoder.kind != "conv":
            raise ValueError(
                f"--pairing {self.pairing} needs --encoder conv (a pretrained {self.encoder.kind} trunk takes 3-channel frames)"
            )
        if self.pairing == "spatial" and self.encoder.kind != "conv":
            raise ValueError(
                f"--pairing spatial needs --encoder conv (it compares the conv encoder's feature maps, not {self.encoder.kind}'s)"
            )

    def to_dict(self) -> dict:
        d = asdict(replace(self, encoder=replace(self.encoder, weights=None)))
        d["encoder"].pop("weights")
        return d

    @staticmethod
    def from_dict(d: dict) -> ModelConfig:
        d = dict(d)
        enc = EncoderConfig(**d.pop("encoder", {}))
        return ModelConfig(encoder=enc, **d)


class RewardModel(nn.Module):
    """Base class: owns preprocessing and an encoder; subclasses define ``forward`` (the training loss)
    and ``reward`` (a differentiable-free scoring of frames against goals)."""

    name = "base"
    needs_goal = True
    pairs_goal = True  # a goal-conditioned head on (frame, goal) pairs (HOLD-C and the goal-free ranking: False)
    val_metric = "voc"  # what best.pt is chosen by
    anchored = False  # reward_from_features takes the features of the episode's start frame s_0 too

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        self.pre = Preprocess(cfg.encoder)
        # Early fusion: "features" are the frame's pixels, and the encoder sees a frame and its goal together
        # (``pair``); only the goal-conditioned heads do it, HOLD-C keeps a per-frame encoder.
        self.early = cfg.pairing.startswith("early") and self.pairs_goal and cfg.goal_conditioned
        # Spatial pairing: "features" are the frame's feature maps, compared with the goal's location by location.
        self.spatial = cfg.pairing == "spatial" and self.pairs_goal and cfg.goal_conditioned
        self.encoder = build_encoder(cfg.encoder, in_channels=6 if self.early else 3)
        # Training batches augmented with one draw per partner pair of clips (``encode_aligned``)
        self.aligned = self.spatial or (cfg.encoder.shared_draw and self.pairs_goal and cfg.goal_conditioned
                                        and not self.early and not self.encoder.frozen)  # fmt: skip
        # early_concat: a second, per-frame encoder whose features are paired by concatenation beside the pair's
        self.frame_encoder = build_encoder(cfg.encoder) if self.early and cfg.pairing == "early_concat" else None
        self.feature_cache = None  # a FeatureCache of the frozen trunk's features (attach_feature_cache)
        self.train_bf16 = False  # training only: the image encoder under bfloat16 autocast (`train --precision`)

    def encode(self, frames: torch.Tensor, augment: bool = False) -> torch.Tensor:
        """(N, H, W, 3) uint8 -> (N, F) features. A frozen pretrained trunk is never augmented (its features
        are per frame, cacheable); only its head trains."""
        if self.early:  # pixels in [0, 1], flat; normalised, augmented and encoded with their goal in ``pair``
            img = self.pre.resize(frames)
            if self.frame_encoder is None:
                return img.flatten(1)
            f = self._conv(self.frame_encoder, self.pre.normalise(img, augment))
            return torch.cat([img.flatten(1), f], dim=1)  # early_concat: pixels, then f(s)
        if self.spatial:
            return self._spatial_features(self.pre(frames, augment))
        if self.encoder.frozen:
            feats = self.feature_cache.get(frames, self.trunk_features) if self.feature_cache is not None else None
            return self.encoder.head(feats if feats is not None else self.trunk_features(frames))
        return self._conv(self.encoder, self.pre(frames, augment))

    def _spatial_features(self, x: torch.Tensor) -> torch.Tensor:
        """``--pairing spatial``'s features of normalised images (B, 3, S, S): the encoder's feature maps with a
        unit-length vector per location, flattened and concatenated (B, 2c * sum of MAP_SIDES squared)."""
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.training and self.train_bf16):
            maps = self.encoder.maps(x)
        return torch.cat([F.normalize(m.float(), dim=1).flatten(1) for m in maps], dim=1)

    def _conv(self, encoder: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """A trained encoder's forward, under bfloat16 autocast while training with ``train_bf16``; heads and
        losses stay fp32."""
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.training and self.train_bf16):
            return encoder(x).float()

    @torch.no_grad()
    def trunk_features(self, frames: torch.Tensor) -> torch.Tensor:
        """Features of the frozen trunk, rounded to float16 like the cache holds them."""
        return self.encoder.trunk(self.pre(frames)).half().float()

    def encode_batch(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Encode a batch's frames (G, K, F) and goals (G, F) in one pass, augmented when training."""
        if self.aligned:
            fs, fg, _ = self.encode_aligned(batch)
            return fs, fg
        g, k = batch["frames"].shape[:2]
        flat = torch.cat([batch["frames"].flatten(0, 1), batch["goal"]])
        feats = self.encode(flat, augment=self.training)
        return feats[: g * k].view(g, k, -1), feats[g * k :]

    def encode_aligned(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """``--pairing spatial`` or ``--shared-draw``: frames (G, K, F), goals (G, F) and, where the batch has them,
        start frames (G, F), with one augmentation draw per partner pair of groups (``2m``, ``2m + 1``): every image a
        head compares (a frame and its goal, a later frame as HOLD-R's goal, the start frame, the partner's
        counterfactual frames) stays pixel-aligned, as one camera's frames are in RL, and alignment cannot tell a
        true goal's clip from its partner's."""
        frames = batch["frames"]
        g, k = frames.shape[:2]
        parts = [frames, batch["goal"][:, None]] + ([batch["start"][:, None]] if "start" in batch else [])
        stack = torch.cat(parts, 1)  # (G, n, H, W, 3)
        n = stack.shape[1]
        x = self.pre.resize(stack.flatten(0, 1))  # (G n, 3, S, S) in [0, 1]
        s = x.shape[-1]
        shared = 2 * n if g % 2 == 0 else g * n  # images per draw: a partner pair (else the whole batch)
        x = self.pre.normalise(x.reshape(-1, 3 * shared, s, s), augment=self.training).reshape(g * n, 3, s, s)
        feats = (self._spatial_features(x) if self.spatial else self._conv(self.encoder, x)).view(g, n, -1)
        return feats[:, :k], feats[:, k], (feats[:, k + 1] if n > k + 1 else None)

    def pair(self, fs: torch.Tensor, fg: torch.Tensor) -> torch.Tensor:
        """A goal-conditioned head's input for frame features ``fs`` and goal features ``fg`` (..., F).

        ``concat`` and ``relational`` pair per-frame features (``pair_features``). ``early`` stacks the frame
        and its goal as one 6-channel image and encodes the pair: the first convolution sees both, so the model
        can compute where and how the frame differs from its goal (the pixel baseline's cue, which carries to a
        new camera since both images share it) and learn which differences are progress. Training augments
        the two halves with the same crop, shift and colour draws, so they stay pixel-aligned as in RL (the
        policy's frames and goal come from one fixed camera). Each (frame, goal) pair costs an encoder pass.
        ``early_concat`` feeds the head both: the pair's encoding and ``concat``'s per-frame features from a second
        encoder, for goals that are not pixel-aligned with the frame (another camera, another episode's view).
        """
        if self.spatial:
            return spatial_pair(fs, fg, 2 * self.cfg.encoder.channels)
        if not self.early:
            return pair_features(fs, fg, self.cfg.pairing)
        s, lead = self.cfg.encoder.resolution, fs.shape[:-1]
        n = 3 * s * s
        x = torch.cat([fs[..., :n].reshape(-1, 3, s, s), fg[..., :n].reshape(-1, 3, s, s)], dim=1)
        out = self._conv(self.encoder, self.pre.normalise(x, augment=self.training)).view(*lead, -1)
        if self.frame_encoder is None:
            return out
        return torch.cat([out, pair_features(fs[..., n:], fg[..., n:], "concat")], dim=-1)

    def forward(self, batch: dict) -> tuple[torch.Tensor, dict]:
        raise NotImplementedError

    def reward_from_features(self, fs: torch.Tensor, fg: torch.Tensor | None) -> torch.Tensor:
        """Reward for frame features ``fs`` (B, F) against goal features ``fg`` (B, F) or None."""
        raise NotImplementedError

    @torch.no_grad()
    def reward(self, frames: torch.Tensor, goal: torch.Tensor | None) -> torch.Tensor:
        """(B, H, W, 3) uint8 frames against goals (B, H, W, 3) uint8 (or None) -> (B,) rewards."""
        fs = self.encode(frames)
        fg = self.encode(goal) if goal is not None and self.needs_goal else None
        return self.reward_from_features(fs, fg)


PAIRINGS = ("concat", "relational", "early", "early_concat", "spatial")


def pair_dim(cfg: ModelConfig) -> int:
    """Input size of a goal-conditioned head."""
    if cfg.pairing == "spatial":  # one squared difference per channel of each map (ConvEncoder.maps: 2c channels)
        return len(MAP_SIDES) * 2 * cfg.encoder.channels
    return {"concat": 3, "relational": 2, "early": 1, "early_concat": 4}[cfg.pairing] * cfg.encoder.feature_dim


def spatial_pair(fs: torch.Tensor, fg: torch.Tensor, channels: int) -> torch.Tensor:
    """``--pairing spatial``: frame and goal feature maps (flattened (C, H, W), unit length per location, the maps
    of ``MAP_SIDES`` one after another) -> per channel, the squared difference averaged over locations (times C),
    (..., C * len(MAP_SIDES)). The comparison is the pixel baseline's, location by location and then summed over
    the image, in a learned feature space: it never sees a frame or a goal alone (what a camera or a scene looks
    like), and, being averaged over locations, not where on screen a difference is either, only which features
    differ and how much. So the head's input at s = g is 0 for every goal; goals from another camera (cross-view)
    are not pixel-aligned and get no meaning."""
    out, start = [], 0
    sizes = [side * side for side in MAP_SIDES]
    for n in sizes:
        end = start + channels * n
        a = fs[..., start:end].unflatten(-1, (channels, n))
        b = fg[..., start:end].unflatten(-1, (channels, n))
        out.append(((a - b) ** 2).mean(-1) * channels)  # x C: a channel's typical value about 1, not 1 / C
        start = end
    if start != fs.shape[-1]:
        raise ValueError(f"spatial features of {fs.shape[-1]} values do not hold maps of {sizes} x {channels}")
    return torch.cat(out, dim=-1)


def pair_features(fs: torch.Tensor, fg: torch.Tensor, pairing: str = "concat") -> torch.Tensor:
    """Goal conditioning of a head on frame features ``fs`` and goal features ``fg``.

    ``concat``: ``[f(s), f(g), f(s) * f(g)]``. Concatenation (rather than FiLM) lets every frame and goal be
    encoded once and paired cheaply in the head, so a batch of G x K frames yields G x K x K training pairs for
    one encoder pass; FiLM would run the encoder once per (frame, goal) pair. The product term gives the head a
    direct similarity cue.

    ``relational``: ``[f(s) - f(g), |f(s) - f(g)|]``: the head sees only how the frame differs from the goal,
    never either one alone, so it cannot key its output on what a view or a scene looks like (what changes with
    a new camera) rather than on how far the frame is from the goal (what the pixel baseline measures, and what
    transfers). Every goal gets the same head input at ``s = g``, so ``d(g, g)`` is one constant.
    """
    if pairing == "relational":
        diff = fs - fg
        return torch.cat([diff, diff.abs()], dim=-1)
    return torch.cat([fs, fg, fs * fg], dim=-1)
