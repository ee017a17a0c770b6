"""How often a trained ranking or HOLD-R model orders two frames of a training-style group correctly, by how far
apart in time they are, on clean frames and under the model's own training augmentation.

The groups are the ones training draws (``ClipGroupSampler``: anchors, TCN positives, cross-view frames) from the
training shards, minus the clips ``best.pt`` was selected on; a pair counts as ordered when the later frame gets
the higher utility (ranking: ``u(s, g)``; HOLD-R: ``-d(s, g)``) toward the group's goal. A model whose augmentation
moves frames by more than the task moves the arm cannot order near pairs under it, and learns from them slowly:

    .venv/bin/python bench/pair_order_by_gap.py runs/demo/ranking/best.pt runs/demo/hold_r/best.pt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
import yaml

from vidreward.datasets.sampler import ClipGroupSampler
from vidreward.datasets.shards import FrameShards
from vidreward.models.frozen import load_checkpoint

GAPS = (0.0, 0.15, 0.35, 0.75, 1.5, np.inf)  # seconds between the two frames


def load(path: Path):
    model, state = load_checkpoint(path)
    name = state["model_name"]
    if name not in ("ranking", "hold_r"):
        raise SystemExit(
            f"pair_order_by_gap: {path} is a {name} model; only ranking and hold_r order frames by a utility"
        )
    meta = yaml.safe_load((path.parent / "config.yaml").read_text())
    return name, model, set(meta.get("selection_clips", []))


def utility(name: str, model, batch: dict) -> torch.Tensor:
    fs, fg = model.encode_batch(batch)
    goals = fg[:, None].expand(-1, fs.shape[1], -1)
    return model.utility(fs, goals) if name == "ranking" else -model.distance(fs, goals)


def ordered_by_gap(name: str, model, sampler: ClipGroupSampler, batches: int, augment: bool) -> list[tuple[float, int]]:
    """Per gap bin: (share of pairs ordered correctly, pairs)."""
    model.train(augment)  # train mode: the model's own augmentation draws (no dropout or batch norm in these heads)
    hit, count = np.zeros(len(GAPS) - 1), np.zeros(len(GAPS) - 1)
    with torch.no_grad():
        for step in range(batches):
            batch = sampler.batch(step)
            u = utility(name, model, batch)
            t = batch["times"]
            du, dt = (u[:, None, :] - u[:, :, None]).numpy(), (t[:, None, :] - t[:, :, None]).numpy()
            later = dt > 0
            k = np.digitize(dt[later], GAPS) - 1
            ok = du[later] > 0
            for j in range(len(hit)):
                hit[j] += ok[k == j].sum()
                count[j] += (k == j).sum()
    return [(h / max(c, 1), int(c)) for h, c in zip(hit, count)]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoints", nargs="+", type=Path, help="best.pt files of ranking or hold_r models")
    p.add_argument("--shards", type=Path, default=Path("data/shards"), help="the models' training shards")
    p.add_argument("--batches", type=int, default=12, help="training-shaped batches (16 groups x 8 frames)")
    p.add_argument("--seed", type=int, default=123, help="the sampler's seed (not a training seed)")
    p.add_argument("--cross-view-prob", type=float, default=0.5, help="as in training")
    a = p.parse_args()
    torch.set_num_threads(1)
    loaded = [(path, *load(path)) for path in a.checkpoints]  # every file checked before any row is printed
    clips = FrameShards(a.shards).clips.clip_id.tolist()
    bins = [f"{lo:g}–{hi:g} s" if np.isfinite(hi) else f"≥ {lo:g} s" for lo, hi in zip(GAPS[:-1], GAPS[1:])]
    print("| model | frames |", " | ".join(bins), "|")
    print("|---|---|" + "---|" * len(bins))
    counts = None
    for path, name, model, selection in loaded:
        torch.manual_seed(a.seed)  # the augmentation draws: each row the same whatever else is listed
        ids = [c for c in clips if c not in selection]
        sampler = ClipGroupSampler(a.shards, ids, 16, 8, seed=a.seed, size=model.cfg.encoder.resolution,
                                   cross_view_prob=a.cross_view_prob)  # fmt: skip
        for augment in (False, True):
            res = ordered_by_gap(name, model, sampler, a.batches, augment)
            counts = [c for _, c in res]
            frames = "its training augmentation" if augment else "clean"
            print(f"| {path} | {frames} |", " | ".join(f"{s:.2f}" for s, _ in res), "|")
    print(f"\npairs per bin: {', '.join(map(str, counts))} ({a.batches} batches, sampler seed {a.seed})")


if __name__ == "__main__":
    main()
