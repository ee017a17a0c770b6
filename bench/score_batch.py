"""Scoring 2 frames a call (RL collection, one per env) against a whole episode's frames in one call.

    .venv/bin/python bench/score_batch.py --run runs/default --models hold_r,hold_r-ens,hold_c

For each model folder of the run: frames/s scoring 300 random 64x64 frames against one goal, 2 at a time and in
one call, twice, and the largest difference between the two paths' scores.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vidreward.models import load_reward  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, default=Path("runs/default"))
    ap.add_argument("--models", default="hold_r,hold_r-ens,hold_c")
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    frames = np.random.default_rng(0).integers(0, 255, (a.frames, a.size, a.size, 3), dtype=np.uint8)
    goal = frames[-1].copy()
    for folder in a.models.split(","):
        m = load_reward(a.run / folder)
        for rep in range(2):
            t0 = time.perf_counter()
            pairs = np.concatenate([m.reward(frames[i : i + 2], goal) for i in range(0, a.frames, 2)])
            t1 = time.perf_counter()
            whole = m.reward(frames, goal)
            t2 = time.perf_counter()
            print(f"{folder} {rep}: 2 a call {a.frames / (t1 - t0):.0f} frames/s, one call {a.frames / (t2 - t1):.0f}"
                  f" frames/s, {(t1 - t0) / (t2 - t1):.2f}x; max |difference| {np.abs(pairs - whole).max():.1e}",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
