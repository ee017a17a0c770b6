"""Encoder speed on this CPU: feature extraction (trunk) and ``FrozenReward.reward`` frames/s at batch 1, 2 and
256, for the from-scratch conv, EfficientNet-Lite0 and DINOv2 ViT-S/14 (frozen; no feature cache, as for RL frames
the cache has never seen), side by side in one process. Prints a markdown table and writes JSON. No DINOv2 weights
are available offline: ``dinov2`` here is the released ViT-S/14 layout with random weights (speed does not depend
on the weights; its features mean nothing).

    .venv/bin/python bench/bench_encoders.py --threads 1 --output docs/results/encoder_speed.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from vidreward.models import FrozenReward, ModelConfig, build_model
from vidreward.models.encoder import EncoderConfig


def rate(fn, n_frames: int, min_s: float = 1.5) -> float:
    fn()  # warm-up
    t, reps = time.perf_counter(), 0
    while time.perf_counter() - t < min_s:
        fn()
        reps += 1
    return n_frames * reps / (time.perf_counter() - t)


def vits14_layout() -> str:
    """A state_dict file with the layout of ``dinov2_vits14_pretrain.pth`` (384 wide, 12 blocks, 37x37 grid), random."""
    import tempfile

    from vidreward.models.vit import DinoViT

    path = Path(tempfile.mkdtemp()) / "vits14_random.pth"
    torch.save(DinoViT(dim=384, depth=12, patch=14, n_pos=1 + 37 * 37).state_dict(), path)
    return str(path)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--resolution", type=int, default=64)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--batches", default="1,2,256")
    p.add_argument("--encoders", default="conv,efficientnet_lite0,dinov2")
    p.add_argument("--output", type=Path, default=None)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    rng = np.random.default_rng(0)
    rows = []
    for kind in a.encoders.split(","):
        enc = EncoderConfig(
            kind=kind, resolution=a.resolution, pretrained_path=vits14_layout() if kind == "dinov2" else None
        )
        model = build_model("hold_r", ModelConfig(encoder=enc)).eval()
        frozen = FrozenReward(model)
        for b in map(int, a.batches.split(",")):
            frames = rng.integers(0, 255, (b, a.resolution, a.resolution, 3), dtype=np.uint8)
            goal = frames[0]
            x = torch.from_numpy(frames)
            with torch.no_grad():
                feat = rate(lambda: model.encoder.trunk(model.pre(x)), b)
            rew = rate(lambda: frozen.reward(frames, goal), b)
            rows.append({"encoder": kind, "batch": b, "features_fps": round(feat, 1), "reward_fps": round(rew, 1)})
            print(rows[-1], flush=True)
    lines = ["| encoder | batch | features frames/s | rm.reward frames/s |", "|---|---|---|---|"]
    lines += [f"| {r['encoder']} | {r['batch']} | {r['features_fps']:.0f} | {r['reward_fps']:.0f} |" for r in rows]
    print("\n".join(lines))
    if a.output:
        a.output.write_text(
            json.dumps({"threads": a.threads, "resolution": a.resolution, "rows": rows}, indent=1) + "\n"
        )


if __name__ == "__main__":
    main()
