"""Training and serving throughput at 64x64 on the CPU, measured side by side in one process.

    .venv/bin/python bench/bench_train.py [--shards data/shards] [--run runs/default]

- per model: training samples/s (frames per batch x steps/s) with batches already in memory;
- the data loader alone (ClipGroupSampler through a DataLoader with 1 worker) in samples/s, against the
  fastest model's consumption: the target is loader >= 3x model;
- ``rm.reward`` frames/s at batch 1, 32 and 256 for each trained model (target >= 2000 at 256).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from vidreward.datasets.sampler import ClipGroupSampler
from vidreward.datasets.shards import FrameShards
from vidreward.models import REWARD_MODELS, build_model, load_reward
from vidreward.pipeline.train import TrainConfig, split_clips


def timed(fn, n: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shards", type=Path, default=Path("data/shards"))
    ap.add_argument("--run", type=Path, default=Path("runs/default"))
    ap.add_argument("--steps", type=int, default=30)
    a = ap.parse_args()
    torch.set_num_threads(2)
    cfg = TrainConfig(shards=a.shards, output=Path("/tmp/unused"))
    shards = FrameShards(a.shards)
    train_ids, _ = split_clips(shards, [], cfg.val_fraction, 0)
    sampler = ClipGroupSampler(a.shards, train_ids, cfg.groups, cfg.frames_per_group)
    batches = [sampler.batch(i) for i in range(8)]
    per_batch = cfg.groups * cfg.frames_per_group
    res = {"frames_per_batch": per_batch, "train_samples_per_s": {}, "reward_frames_per_s": {}}
    for name in REWARD_MODELS:
        model = build_model(name, cfg.model_config())
        opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
        i = [0]

        def step():
            b = {k: v for k, v in batches[i[0] % 8].items() if k != "step"}
            i[0] += 1
            loss, _ = model(b)
            opt.zero_grad()
            loss.backward()
            opt.step()

        res["train_samples_per_s"][name] = round(per_batch / timed(step, a.steps), 1)
    loader = iter(DataLoader(ClipGroupSampler(a.shards, train_ids, cfg.groups, cfg.frames_per_group), batch_size=None,
                             num_workers=1, prefetch_factor=4))  # fmt: skip
    dt = timed(lambda: next(loader), 200, warmup=10)
    res["loader_samples_per_s"] = round(per_batch / dt, 1)
    fastest = max(res["train_samples_per_s"].values())
    res["loader_vs_fastest_model"] = round(res["loader_samples_per_s"] / fastest, 2)
    frames = np.stack([shards.frames(c)[0] for c in shards.clips["clip_id"][:16]])
    goal = frames[-1]
    for name in [*REWARD_MODELS, "rank2reward"]:
        path = a.run / name
        if not path.exists():
            continue
        rm = load_reward(path)
        res["reward_frames_per_s"][name] = {}
        for bs in (1, 32, 256):
            batch = frames[np.arange(bs) % len(frames)]
            n = 50 if bs < 256 else 10
            res["reward_frames_per_s"][name][bs] = round(bs / timed(lambda: rm.reward(batch, goal), n), 1)
    print(json.dumps(res, indent=2))
    out = Path("bench/results")
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_train.json").write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
