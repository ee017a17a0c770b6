"""Are the learned rewards tied to image orientation? VOC with the true goal (the clip's last frame) on the held-out
clips of the trained tasks, per camera, as stored and rotated 180 degrees in the image plane (frames and goal
alike; the pixel distance is unchanged by it). Meta-World renders its named corner cameras upside down, the free
random and hand views upright, so a model that learned one orientation per viewpoint shows it here.

    .venv/bin/python bench/rotation_probe.py --run runs/default --shards data/shards-eval
"""

from __future__ import annotations

import argparse

import numpy as np

from vidreward.datasets import FrameShards
from vidreward.datasets.image import resize_frames
from vidreward.eval.metrics import value_order_correlation
from vidreward.models.frozen import load_reward


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default="runs/default")
    ap.add_argument("--shards", default="data/shards-eval")
    ap.add_argument("--models", default="ranking,hold_r,rank2reward")
    ap.add_argument("--cameras", default="corner,corner2,gripperPOV")
    ap.add_argument("--holdout", default="window-open-v3,faucet-close-v3", help="tasks left out (not trained)")
    ap.add_argument("--size", type=int, default=64)
    a = ap.parse_args()
    shards = FrameShards(a.shards)
    models = {m: load_reward(f"{a.run}/{m}") for m in a.models.split(",")}
    clips = shards.clips[~shards.clips["task"].isin(a.holdout.split(","))]
    print(f"VOC, true goal, {a.run} on {a.shards}\n\n| camera | clips | rotation | " + " | ".join(models) + " |")
    print("|---|---|---|" + "---|" * len(models))
    for cam in a.cameras.split(","):
        ids = clips[clips["camera"] == cam]["clip_id"].tolist()
        for k in (0, 2):
            voc = {m: [] for m in models}
            for cid in ids:
                f = np.ascontiguousarray(np.rot90(resize_frames(shards.frames(cid), a.size), k, axes=(1, 2)))
                start = np.repeat(f[:1], len(f), 0)
                for m, rm in models.items():
                    voc[m].append(value_order_correlation(rm.reward(f, f[-1], start)))
            cells = " | ".join(f"{np.mean(v):.2f}" for v in voc.values())
            print(f"| {cam} | {len(ids)} | {'180°' if k else 'as stored'} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
