"""Features of a frozen pretrained trunk, computed once per frame and kept beside the shards.

A frozen trunk maps the same pixels to the same features, so they are looked up by the frame's content (a
16-byte BLAKE2 digest of its uint8 pixels at the model's resolution): training, validation and eval fetch
them instead of running the trunk, and any frame not in the cache (an RL observation, an augmented crop) is
computed and added. On disk::

    SHARDS/features/<key>/digests.npy    (N, 16) uint8
    SHARDS/features/<key>/features.npy   (N, D) float16
    SHARDS/features/<key>/meta.json      encoder, weights sha256, resolution, preprocessing, frames

``key`` names the encoder, a hash of its weights, the resolution and the preprocessing, so a changed encoder,
weights file or resolution never reads a stale cache. Features are rounded to float16 whether they come from
the cache or from the trunk, so both paths give the same rewards.
"""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

log = logging.getLogger(__name__)


def frame_digests(frames: np.ndarray) -> list[bytes]:
    """One 16-byte digest per (H, W, 3) uint8 frame of ``frames`` (N, H, W, 3)."""
    frames = np.ascontiguousarray(frames)
    return [hashlib.blake2b(f.tobytes(), digest_size=16).digest() for f in frames]


def trunk_fingerprint(model) -> dict:
    """What the trunk's features depend on: encoder kind, a hash of its weights, resolution, preprocessing."""
    h = hashlib.sha256()
    for k, v in sorted(model.encoder.net.state_dict().items()):
        h.update(k.encode())
        h.update(v.detach().cpu().contiguous().numpy().tobytes())
    enc = model.cfg.encoder
    pre = {"mean": model.pre.mean.flatten().tolist(), "std": model.pre.std.flatten().tolist(),
           "resize": "bilinear-antialias", "spatial": bool(getattr(model.encoder, "spatial", False))}  # fmt: skip
    return {"encoder": enc.kind, "weights_sha256": h.hexdigest(), "resolution": enc.resolution, "preprocess": pre}


def cache_key(fp: dict) -> str:
    pre = hashlib.sha256(json.dumps(fp["preprocess"], sort_keys=True).encode()).hexdigest()[:8]
    return f"{fp['encoder']}-w{fp['weights_sha256'][:12]}-r{fp['resolution']}-p{pre}"


class FeatureCache:
    """Trunk features by frame content; ``get(frames, compute)`` returns (N, D) float32, computing misses."""

    def __init__(self, dim: int, meta: dict | None = None):
        self.dim, self.meta = dim, meta or {}
        self.index: dict[bytes, int] = {}
        self._buf, self._n = np.zeros((0, dim), np.float16), 0  # rows [0, _n) filled; grows by doubling
        self.computed = 0  # frames run through the trunk since construction or load

    def __len__(self) -> int:
        return len(self.index)

    @property
    def table(self) -> np.ndarray:
        return self._buf[: self._n]

    def add(self, digests: list[bytes], feats: np.ndarray) -> None:
        new: dict[bytes, np.ndarray] = {}
        for d, f in zip(digests, feats):  # a frame repeated within the batch (a pause) is one row
            if d not in self.index and d not in new:
                new[d] = f
        if not new:
            return
        need = self._n + len(new)
        if need > len(self._buf):  # amortised growth: filling a cache batch by batch stays linear
            grown = np.zeros((max(need, 2 * len(self._buf)), self.dim), np.float16)
            grown[: self._n] = self.table
            self._buf = grown
        self._buf[self._n : need] = np.stack(list(new.values()))
        for i, d in enumerate(new):
            self.index[d] = self._n + i
        self._n = need

    def get(self, frames: torch.Tensor, compute) -> torch.Tensor:
        digests = frame_digests(frames.cpu().numpy())
        miss = [i for i, d in enumerate(digests) if d not in self.index]
        if miss:
            feats = compute(frames[miss]).float().cpu().numpy()
            self.add([digests[i] for i in miss], feats)
            self.computed += len(miss)
        rows = np.fromiter((self.index[d] for d in digests), np.int64, len(digests))
        return torch.from_numpy(self.table[rows].astype(np.float32)).to(frames.device)

    def save(self, folder: Path) -> None:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        digests = np.zeros((len(self.index), 16), np.uint8)
        for d, i in self.index.items():
            digests[i] = np.frombuffer(d, np.uint8)
        for name, arr in (("digests", digests), ("features", self.table)):
            tmp = folder / f"{name}.tmp.npy"
            np.save(tmp, arr)
            tmp.replace(folder / f"{name}.npy")
        (folder / "meta.json").write_text(json.dumps({**self.meta, "frames": len(self.index)}, indent=1))

    @staticmethod
    def load(folder: Path, dim: int, meta: dict) -> FeatureCache:
        cache = FeatureCache(dim, meta)
        folder = Path(folder)
        if not (folder / "meta.json").exists():
            return cache
        stored = json.loads((folder / "meta.json").read_text())
        if {k: stored.get(k) for k in meta} != meta:  # a key collision or an edited folder: start afresh
            log.warning("feature cache %s does not match the encoder; recomputing it", folder)
            return cache
        digests, feats = np.load(folder / "digests.npy"), np.load(folder / "features.npy")
        cache._buf, cache._n = feats.astype(np.float16), len(feats)
        cache.index = {bytes(d): i for i, d in enumerate(digests)}
        return cache


def attach_feature_cache(models, shards, clip_ids, size: int, batch: int = 256):
    """Give every model in ``models`` (sharing one frozen trunk configuration) the feature cache of ``shards``
    (``SHARDS/features/<key>``), computing the features of any frame of ``clip_ids`` not yet in it, with a
    progress bar, and saving it. Returns the cache, or None when the models' trunks are not frozen."""
    from vidreward.datasets.sampler import ClipCache

    models = [m for m in models if getattr(m.encoder, "frozen", False)]
    if not models:
        return None
    ref = models[0]
    fp = trunk_fingerprint(ref)
    folder = Path(shards.root) / "features" / cache_key(fp)
    dim = ref.encoder.proj[0].in_features
    cache = FeatureCache.load(folder, dim, fp)
    before = len(cache)
    clips = ClipCache(shards, size=size)
    for cid in tqdm(list(clip_ids), desc=f"features {fp['encoder']}", unit="clip", disable=not clip_ids):
        frames = torch.from_numpy(np.ascontiguousarray(clips(cid)))
        for i in range(0, len(frames), batch):
            cache.get(frames[i : i + batch], ref.trunk_features)
    if len(cache) > before or not (folder / "meta.json").exists():
        cache.save(folder)
    log.info("feature cache %s: %d frames (%d computed now)", folder, len(cache), len(cache) - before)
    for m in models:
        m.feature_cache = cache
    return cache
