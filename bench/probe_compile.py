"""One training step of a reward model, eager against ``torch.compile`` (inductor), in one process: the same
batches, alternating blocks of 15 steps, ms per step and the speed-up per block. Run from the repository root:

    .venv/bin/python bench/probe_compile.py [hold_r|ranking|discriminator|hold_c]

(docs/BENCHMARKS.md, "Augmentation and allocator settings": no speed-up on the 2-core CPU, so training stays eager.)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import torch

from vidreward.datasets.sampler import ClipGroupSampler
from vidreward.datasets.shards import FrameShards
from vidreward.models import build_model
from vidreward.pipeline.train import TrainConfig, split_clips


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "hold_r"
    torch.set_num_threads(2)
    cfg = TrainConfig(shards=Path("data/shards"), output=Path("/tmp/unused"))
    mcfg = cfg.model_config(name)
    shards = FrameShards(cfg.shards)
    train_ids, _ = split_clips(shards, [], cfg.val_fraction, 0)
    sampler = ClipGroupSampler(cfg.shards, train_ids, cfg.groups, cfg.frames_per_group,
                               pos_window_s=mcfg.pos_window_s, size=cfg.resolution,
                               cross_view_prob=cfg.cross_view_prob)  # fmt: skip
    batches = [{k: v for k, v in sampler.batch(i).items() if k != "step"} for i in range(8)]
    models = {}
    for label in ("eager", "compiled"):
        torch.manual_seed(0)
        model = build_model(name, mcfg)
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
        models[label] = (torch.compile(model) if label == "compiled" else model, opt)

    def step(label: str, i: int) -> None:
        model, opt = models[label]
        torch.manual_seed(i)
        loss, _ = model(batches[i % len(batches)])
        opt.zero_grad()
        loss.backward()
        opt.step()

    t0 = time.perf_counter()
    step("compiled", 0)
    print(f"first compiled step (compilation) {time.perf_counter() - t0:.1f} s", flush=True)
    for label in models:
        for i in range(3):
            step(label, i)
    ms = {label: [] for label in models}
    for _ in range(4):
        for label in models:
            t0 = time.perf_counter()
            for i in range(15):
                step(label, i)
            ms[label].append((time.perf_counter() - t0) / 15 * 1000)
    for label, v in ms.items():
        print(label, " ".join(f"{x:.0f}" for x in v), "ms/step")
    ratio = [a / b for a, b in zip(ms["eager"], ms["compiled"])]
    print("speed-up per block:", " ".join(f"{x:.2f}" for x in ratio), f"median {np.median(ratio):.2f}")


if __name__ == "__main__":
    main()
