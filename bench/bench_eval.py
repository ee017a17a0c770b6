"""Eval-stage cost: 100 clips of 30 frames at 64x64 with 3 + 3 counterfactual goals, per model.

    .venv/bin/python bench/bench_eval.py [--run runs/default]

Clips are synthetic (64x64 colour ramps, 5 labels, written as real frame shards); the cost does not depend
on content. Target: under 60 s per model on the 2-core CPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from factories import brightness_clips, write_frame_shards

from vidreward.eval.baselines import BASELINES
from vidreward.eval.evaluate import EvalConfig, discover_models, evaluate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", type=Path, default=Path("runs/default"))
    a = ap.parse_args()
    root = Path("bench/results/eval-shards")
    if not (root / "manifest.parquet").exists():
        clips = brightness_clips(100, 30, size=64, seed=0)
        write_frame_shards(root, clips, {c: f"task{i % 5}" for i, c in enumerate(clips)},
                           {c: "validation" for c in clips})  # fmt: skip
    res = {}
    for name in [*discover_models(a.run), *BASELINES]:
        models, baselines = ([name], []) if name not in BASELINES else ([], [name])
        if not models:
            models = [discover_models(a.run)[0]]
        cfg = EvalConfig(run=a.run, shards=root, output=Path("/tmp/unused"), models=models, baselines=baselines)
        t0 = time.perf_counter()
        out = evaluate(cfg)
        dt = time.perf_counter() - t0
        if baselines:  # subtract the learned model evaluated alongside
            dt -= res.get(models[0], 0.0)
        res[name] = round(dt, 2)
        assert out["metrics"]["models"][name]["n_clips"] == 100
    print(json.dumps({"seconds_per_model": res, "clips": 100, "frames_per_clip": 30, "goals_per_clip": 7}, indent=2))
    Path("bench/results/bench_eval.json").write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
