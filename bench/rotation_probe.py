"""Are the learned rewards tied to image orientation? VOC with the true goal (the clip's last frame) on the held-out
clips of the trained tasks, per camera, as stored, rotated 180 degrees in the image plane and mirrored left-right
(frames and goal alike; the pixel distance is unchanged by either). Meta-World renders its named corner cameras
upside down, the free random and hand views upright, so a model that learned one orientation per viewpoint shows it
here; a mirrored clip is the clip of a mirrored scene, so a model that keeps which way the arm moves on screen
(a cue that reverses for a camera on the other side of the workspace) loses its order there.

    .venv/bin/python bench/rotation_probe.py --run runs/default --shards data/shards-eval [--transforms stored,rot180,hflip]
"""

from __future__ import annotations

import argparse

import numpy as np

from vidreward.datasets import FrameShards
from vidreward.datasets.image import resize_frames
from vidreward.eval.metrics import value_order_correlation
from vidreward.models.frozen import load_reward

# name: (table label, (T, H, W, 3) frames -> the same frames transformed)
TRANSFORMS = {
    "stored": ("as stored", lambda f: f),
    "rot180": ("180°", lambda f: np.rot90(f, 2, axes=(1, 2))),
    "hflip": ("mirrored", lambda f: f[:, :, ::-1]),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", default="runs/default")
    ap.add_argument("--shards", default="data/shards-eval")
    ap.add_argument("--models", default="ranking,hold_r,rank2reward")
    ap.add_argument("--cameras", default="corner,corner2,gripperPOV")
    ap.add_argument("--holdout", default="window-open-v3,faucet-close-v3", help="tasks left out (not trained)")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--transforms", default="stored,rot180", help=f"comma-separated, of {', '.join(TRANSFORMS)}")
    a = ap.parse_args()
    bad = set(a.transforms.split(",")) - set(TRANSFORMS)
    if bad:
        ap.error(f"unknown transform(s) {', '.join(sorted(bad))}; choose from {', '.join(TRANSFORMS)}")
    shards = FrameShards(a.shards)
    models = {m: load_reward(f"{a.run}/{m}") for m in a.models.split(",")}
    clips = shards.clips[~shards.clips["task"].isin(a.holdout.split(","))]
    print(f"VOC, true goal, {a.run} on {a.shards}\n\n| camera | clips | image | " + " | ".join(models) + " |")
    print("|---|---|---|" + "---|" * len(models))
    for cam in a.cameras.split(","):
        ids = clips[clips["camera"] == cam]["clip_id"].tolist()
        for name in a.transforms.split(","):
            voc = {m: [] for m in models}
            for cid in ids:
                f = np.ascontiguousarray(TRANSFORMS[name][1](resize_frames(shards.frames(cid), a.size)))
                start = np.repeat(f[:1], len(f), 0)
                for m, rm in models.items():
                    voc[m].append(value_order_correlation(rm.reward(f, f[-1], start)))
            cells = " | ".join(f"{np.mean(v):.2f}" for v in voc.values())
            print(f"| {cam} | {len(ids)} | {TRANSFORMS[name][0]} | {cells} |", flush=True)


if __name__ == "__main__":
    main()
