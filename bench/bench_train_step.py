"""Milliseconds per training step (forward, backward, AdamW) of each reward model, in one process, with the image
augmentation as it is now and as it was before the 2026-12-20 rewrite (``F.affine_grid`` and step-by-step colour
jitter, kept here as the reference), alternating in blocks of steps so machine drift hits both alike. Run it with
and without ``--keep-freed-memory`` (the allocator settings the CLI applies, ``vidreward/runtime.py``) to see that
part. Batches come from the training shards, built before timing (the DataLoader is not timed)::

    .venv/bin/python bench/bench_train_step.py --keep-freed-memory --output docs/results/train-speed/step-alloc.json
    .venv/bin/python bench/bench_train_step.py --output docs/results/train-speed/step-default-malloc.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

ROOT = Path(__file__).resolve().parent.parent
MODELS = ("ranking", "discriminator", "hold_r", "hold_c")


def reference_augment(pre, x: torch.Tensor) -> torch.Tensor:
    """``Preprocess._augment`` as it was (commit 7588dfe) for the default config (no rotation)."""
    b, c, h, w = x.shape
    cfg = pre.cfg
    zoom = cfg.crop_scale + (1 - cfg.crop_scale) * torch.rand(b)
    tx, ty = [(torch.rand(b) * 2 - 1) * (1 - zoom + 2 * cfg.shift_pad / s) for s in (w, h)]
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0], theta[:, 1, 1], theta[:, 0, 2], theta[:, 1, 2] = zoom, zoom, tx, ty
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    x = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    j = cfg.color_jitter
    x = x.view(b, c // 3, 3, h, w)
    u = lambda *shape: (torch.rand(b, 1, *shape) * 2 - 1) * j
    gray = x.mean(dim=2, keepdim=True)
    x = gray + (x - gray) * (1 + u(1, 1, 1))
    mean = x.mean(dim=(2, 3, 4), keepdim=True)
    x = (x - mean) * (1 + u(1, 1, 1)) + mean
    x = x * (1 + u(1, 1, 1)) * (1 + 0.5 * u(3, 1, 1))
    return x.clamp(0, 1).view(b, c, h, w)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shards", type=Path, default=ROOT / "data" / "shards")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--batches", type=int, default=20, help="distinct batches, cycled")
    ap.add_argument("--blocks", type=int, default=6, help="blocks per implementation, alternating")
    ap.add_argument("--block-steps", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--keep-freed-memory", action="store_true", help="apply vidreward.runtime.keep_freed_memory")
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    if a.keep_freed_memory:
        from vidreward.runtime import keep_freed_memory

        keep_freed_memory()
    from vidreward.datasets.sampler import ClipGroupSampler
    from vidreward.datasets.shards import FrameShards
    from vidreward.models import build_model
    from vidreward.models.encoder import Preprocess
    from vidreward.pipeline.train import TrainConfig

    if not (a.shards / "manifest.parquet").exists():
        sys.exit(f"bench_train_step: no manifest.parquet in {a.shards} (run `make shards` first)")
    torch.set_num_threads(a.threads)
    cfg = TrainConfig(shards=a.shards, output=Path("unused"), precision="bf16")
    ids = list(FrameShards(a.shards).clips.clip_id)
    sampler = ClipGroupSampler(a.shards, ids, cfg.groups, cfg.frames_per_group, seed=0, size=cfg.resolution,
                               cross_view_prob=cfg.cross_view_prob)  # fmt: skip
    batches = [sampler.batch(i) for i in range(a.batches)]
    impls = {"now": Preprocess._augment, "before": reference_augment}
    result = {"command": " ".join(sys.argv), "threads": a.threads, "keep_freed_memory": a.keep_freed_memory,
              "torch": torch.__version__, "models": {}}  # fmt: skip
    for name in a.models.split(","):
        torch.manual_seed(0)
        model = build_model(name, cfg.model_config())
        model.train_bf16 = True
        model.train()
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr)
        ms: dict[str, list[float]] = {k: [] for k in impls}
        i = 0
        for block in range(-1, a.blocks):  # block -1 warms up both
            for impl, fn in impls.items():
                Preprocess._augment = fn
                for _ in range(a.block_steps):
                    t0 = time.perf_counter()
                    loss, _ = model(dict(batches[i % len(batches)]))
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    if block >= 0:
                        ms[impl].append((time.perf_counter() - t0) * 1e3)
                    i += 1
        Preprocess._augment = impls["now"]
        med = {k: round(statistics.median(v), 2) for k, v in ms.items()}
        result["models"][name] = {"median_step_ms": med, "speedup": round(med["before"] / med["now"], 3)}
        print(name, result["models"][name], flush=True)
    a.output.parent.mkdir(parents=True, exist_ok=True)
    a.output.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
