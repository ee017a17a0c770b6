"""The frozen reward API: ``load_reward(dir).reward(frames, goal) -> np.ndarray[B]``.

``dir`` is a model folder of a ``vidreward train`` run (``RUN/hold_r``) holding ``best.pt``/``last.pt``,
or a folder holding ``spec.yaml``: ``kind: rank2reward`` (``RUN/rank2reward``) names a ranking and a
discriminator checkpoint and ``alpha`` and serves Rank2Reward Eq. 5: ``log p_RF(s, g) + alpha * (log D - log(1 - D))``;
``kind: ensemble`` names ``members`` (model folders, relative to the spec's folder or absolute) and serves the mean
of their rewards (models of one kind trained with different seeds: the mean of their outputs, in their common units).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch
import yaml

from vidreward.models.base import ModelConfig, RewardModel
from vidreward.models.encoder import EncoderConfig


def _as_tensor(x, device) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        return x.to(device)
    arr = np.asarray(x)
    if arr.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 RGB, got {arr.dtype}")
    return torch.from_numpy(np.ascontiguousarray(arr)).to(device)


def _content_key(*arrays: np.ndarray) -> bytes:
    """A digest of the arrays' shapes, dtypes and bytes: the memo key of content passed again in a new array."""
    h = hashlib.blake2b(digest_size=16)
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(repr((a.shape, a.dtype.str)).encode())
        h.update(a.data)
    return h.digest()


class FrozenReward:
    """A trained reward model in eval mode, batched, without gradients, on ``device``."""

    def __init__(self, model: RewardModel, device: str = "cpu", batch_size: int = 256, name: str | None = None):
        self.model = model.to(device).eval()  # every call runs under torch.no_grad()
        self.device = device
        self.batch_size = batch_size
        self.name = name or model.name
        self.needs_goal = model.needs_goal
        self.anchored = model.anchored  # reward_from_features takes the episode start's features
        self._memo: dict = {}  # features of recently seen goal / start images (fixed for a whole RL episode)
        self._last_matrix: tuple | None = None  # (key, rewards) of the last reward_matrix call

    def _encode_memo(self, images) -> torch.Tensor:
        """Features of a small, repeatedly passed array (the RL goal image, the episodes' start frames), computed
        once: RL calls ``reward`` every env step with the same goal and starts, and re-encoding them cost two of
        every three encoder passes. Keyed by content, so a changed array is encoded anew."""
        arr = np.ascontiguousarray(images) if not isinstance(images, torch.Tensor) else None
        if arr is None or arr.nbytes > 1 << 20:
            return self.model.encode(_as_tensor(images, self.device))
        key = _content_key(arr)
        if key not in self._memo:
            if len(self._memo) >= 8:
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = self.model.encode(_as_tensor(arr, self.device))
        return self._memo[key]

    @torch.no_grad()
    def reward(self, frames, goal=None, start=None) -> np.ndarray:
        """``frames`` (B, H, W, 3) uint8; ``goal`` (H, W, 3), (B, H, W, 3) uint8 or None -> (B,) float32.
        ``start`` (B, H, W, 3): each frame's episode start ``s_0``, for models anchored on it (ranking: Rank2Reward
        ``u(s_0) = 0``), or (H, W, 3): one start for every frame (encoded once); ignored by the others."""
        frames = _as_tensor(frames, self.device)
        if frames.ndim != 4 or frames.shape[-1] != 3:
            raise ValueError(f"frames must be (B, H, W, 3), got {tuple(frames.shape)}")
        if self.needs_goal and goal is None:
            raise ValueError(f"model {self.name} is goal-conditioned: pass a goal frame")
        b = frames.shape[0]
        fg_single = None
        if goal is not None and self.needs_goal:
            goal = goal if isinstance(goal, torch.Tensor) else np.asarray(goal)
            if goal.ndim == 3:
                fg_single = self._encode_memo(goal[None])
            elif len(goal) != b:
                raise ValueError(f"{goal.shape[0]} goals for {b} frames")
        out = []
        for i in range(0, b, self.batch_size):
            fs = self.model.encode(frames[i : i + self.batch_size])
            if not self.needs_goal:
                fg = None
            elif fg_single is not None:
                fg = fg_single.expand(fs.shape[0], -1)
            else:
                fg = self.model.encode(_as_tensor(goal[i : i + self.batch_size], self.device))
            if start is not None and self.anchored:
                one = np.ndim(start) == 3
                f0 = self._encode_memo(start[None] if one else start[i : i + self.batch_size])
                f0 = f0.expand(fs.shape[0], -1) if one else f0
                out.append(self.model.reward_from_features(fs, fg, f0))
            else:
                out.append(self.model.reward_from_features(fs, fg))
        return torch.cat(out).float().cpu().numpy() if out else np.zeros(0, np.float32)

    def reward_matrix(self, frames, goals) -> np.ndarray:
        """Rewards of every frame against every goal: (T, H, W, 3) x (G, H, W, 3) -> (G, T). Each frame and
        each goal is encoded once (the eval stage scores a clip against 1 + 2K goals); an early-fused model encodes
        each (frame, goal) pair, a goal at a time.

        The last call's result is kept, keyed by the arrays' content: the eval stage scores a model on its own and
        again inside an ensemble or Rank2Reward's Eq. 5 that shares it (``load_reward(..., loaded=)``), and the
        second call on the same clip returns a copy instead of encoding it again."""
        key = None
        if isinstance(frames, np.ndarray) and isinstance(goals, np.ndarray):
            key = _content_key(frames, goals)
            if self._last_matrix is not None and self._last_matrix[0] == key:
                return self._last_matrix[1].copy()
        out = self._reward_matrix(frames, goals)
        if key is not None:
            self._last_matrix = (key, out.copy())
        return out

    @torch.no_grad()
    def _reward_matrix(self, frames, goals) -> np.ndarray:
        frames, goals = _as_tensor(frames, self.device), _as_tensor(goals, self.device)
        t, g = frames.shape[0], goals.shape[0]
        fs = torch.cat([self.model.encode(frames[i : i + self.batch_size]) for i in range(0, t, self.batch_size)])
        if not self.needs_goal:
            return self.model.reward_from_features(fs, None).float().cpu().numpy()[None].repeat(g, 0)
        fg = self.model.encode(goals)
        if self.model.early:  # every (frame, goal) pair is an encoder pass: per goal, in batches
            b, rows = self.batch_size, []
            for j in range(g):
                parts = [self.model.reward_from_features(fs[i : i + b], fg[j : j + 1].expand(len(fs[i : i + b]), -1))
                         for i in range(0, t, b)]  # fmt: skip
                rows.append(torch.cat(parts))
            return torch.stack(rows).float().cpu().numpy()
        r = self.model.reward_from_features(fs.repeat(g, 1), fg.repeat_interleave(t, 0))
        return r.view(g, t).float().cpu().numpy()


class Rank2RewardCombined:
    """Rank2Reward Eq. 5: ``log p_RF(s, g) + alpha * (log D(s, g) - log(1 - D(s, g)))``."""

    needs_goal = True

    def __init__(self, ranking: FrozenReward, discriminator: FrozenReward, alpha: float):
        self.ranking, self.discriminator, self.alpha = ranking, discriminator, float(alpha)
        self.name = "rank2reward"
        self.needs_goal = ranking.needs_goal or discriminator.needs_goal

    def reward(self, frames, goal=None, start=None) -> np.ndarray:
        return self.ranking.reward(frames, goal, start) + self.alpha * self.discriminator.reward(frames, goal)

    def reward_matrix(self, frames, goals) -> np.ndarray:
        return self.ranking.reward_matrix(frames, goals) + self.alpha * self.discriminator.reward_matrix(frames, goals)


class EnsembleReward:
    """The mean reward of several frozen models of one kind (e.g. HOLD-R trained with different seeds): one run's
    held-out numbers move by about 0.2 with the seed, and averaging the members' outputs averages that out."""

    def __init__(self, members: list, name: str = "ensemble"):
        kinds = {type(m.model).__name__ if hasattr(m, "model") else type(m).__name__ for m in members}
        if len(kinds) != 1:
            raise ValueError(f"ensemble members must be one kind of model, got {', '.join(sorted(kinds))}")
        self.members, self.name = members, name
        self.needs_goal = any(m.needs_goal for m in members)
        self.anchored = any(getattr(m, "anchored", False) for m in members)

    def reward(self, frames, goal=None, start=None) -> np.ndarray:
        return np.mean([m.reward(frames, goal, start) for m in self.members], axis=0).astype(np.float32)

    def reward_matrix(self, frames, goals) -> np.ndarray:
        return np.mean([m.reward_matrix(frames, goals) for m in self.members], axis=0).astype(np.float32)


def load_checkpoint(path: Path, device: str = "cpu") -> tuple[RewardModel, dict]:
    from vidreward.models import build_model

    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    d = dict(ckpt["model_config"])
    enc = dict(d.pop("encoder", {}))
    # Weights come from the checkpoint itself; a pretrained trunk is rebuilt from its own weights there (its
    # architecture is read from them, as from the file at training time), so the file need not exist any more.
    if enc.pop("pretrained_path", None) is not None and enc.get("kind") not in ("conv", "efficientnet_lite0"):
        trunk = {k: v for k, v in ckpt["model"].items() if k.startswith("encoder.net.")}
        enc["weights"] = {k.removeprefix("encoder.net."): v for k, v in trunk.items()}
    cfg = ModelConfig(encoder=EncoderConfig(**enc), **d)
    model = build_model(ckpt["model_name"], cfg)
    model.load_state_dict(ckpt["model"])
    return model, ckpt


def load_reward(
    path: str | Path, device: str = "cpu", which: str = "best", batch_size: int = 256, loaded: dict | None = None
):
    """Serve a trained reward model frozen. ``path``: a model folder of a run, or a checkpoint file.

    ``loaded``: a dict shared between calls (the eval stage passes one for a whole run): a folder loaded before,
    on its own or as a member of an ensemble or of Rank2Reward's Eq. 5, is returned as the same object, so its
    weights are in memory once and its last scores are reused (``FrozenReward.reward_matrix``)."""  # fmt: skip
    path = Path(path)
    key = (str(path.resolve()), device, which, batch_size)
    if loaded is not None and key in loaded:
        return loaded[key]
    sub = lambda p: load_reward(p, device, which, batch_size, loaded)  # noqa: E731
    if (path / "spec.yaml").exists():
        spec = yaml.safe_load((path / "spec.yaml").read_text()) or {}
        kind = spec.get("kind", "rank2reward")
        if kind == "ensemble":
            members = spec.get("members") or []
            if len(members) < 2:
                raise ValueError(f"{path / 'spec.yaml'}: an ensemble needs at least 2 members, got {len(members)}")
            out = EnsembleReward([sub(path / m) for m in members], path.name)
        elif kind == "tta":
            from vidreward.models.tta import AugmentedReward

            if not spec.get("member"):
                raise ValueError(f"{path / 'spec.yaml'}: a tta spec needs a member (a reward folder of the run)")
            try:
                out = AugmentedReward(sub(path / spec["member"]), spec.get("draws", 8), spec.get("crop_scale", 0.8),
                                      spec.get("shift_pad", 4), spec.get("seed", 0), path.name,
                                      spec.get("resolution"))  # fmt: skip
            except ValueError as e:
                raise ValueError(f"{path / 'spec.yaml'}: {e}") from None
        elif kind != "rank2reward":
            raise ValueError(f"{path / 'spec.yaml'}: unknown kind {kind!r} (rank2reward, ensemble or tta)")
        else:
            out = Rank2RewardCombined(sub(path / spec["ranking"]), sub(path / spec["discriminator"]), spec["alpha"])
    else:
        if path.is_dir():
            ckpt = path / f"{which}.pt"
            if not ckpt.exists():
                ckpt = path / "last.pt"
            if not ckpt.exists():
                raise FileNotFoundError(f"no {which}.pt or last.pt in {path} (is it a `vidreward train` model folder?)")
        else:
            ckpt = path
        if not ckpt.exists():
            raise FileNotFoundError(f"reward model not found: {path}")
        model, _ = load_checkpoint(ckpt, device)
        out = FrozenReward(model, device, batch_size)
    if loaded is not None:
        loaded[key] = out
    return out
