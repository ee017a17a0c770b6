"""Does the online RL discriminator judge behaviour, not the image pipeline or the viewpoint?

    .venv/bin/python bench/bench_disc_pipeline.py [--task drawer-close-v3] [--expert-shards data/shards,data/shards-eval]

Trains the online D (as `vidreward rl` does: expert shard frames = 1, policy frames = 0) against a random
policy's frames, then scores three sets of frames: the expert shard frames, frames of Meta-World's scripted
expert acting in the RL env (the behaviour D should call expert), and fresh random-policy frames. Run twice:
with the RL env's frames as they were (rendered at 64 px, no JPEG; positives from every expert clip,
jittered ones included) and through the shared image pipeline (rendered at 128 px, the shards' resize and
JPEG round trip; positives from un-jittered clips). Target: mean D on the expert-in-env frames within 0.1 of
the expert shard frames' mean, and random-policy frames clearly below. Writes bench/results/disc_pipeline.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


def rollout(spec, policy, episodes: int, rng: np.random.Generator) -> np.ndarray:
    from vidreward.rl_finetune.envs import VecEnv

    env = VecEnv(spec, 1)
    frames = []
    try:
        for _ in range(episodes):
            obs, f = env.reset()
            frames.append(f[0])
            for _ in range(spec.horizon - 1):
                a = policy(obs[0]) if policy is not None else rng.uniform(-1, 1, env.action_dim)
                obs, _, _, f = env.step(np.clip(a, -1, 1)[None])
                frames.append(f[0])
    finally:
        env.close()
    return np.stack(frames)


def measure(task: str, shard_dirs: list[Path], pipeline: bool, updates: int, seed: int) -> dict:
    import torch

    from vidreward.datasets.image import resize_frames
    from vidreward.datasets.metaworld_render import expert_policy
    from vidreward.datasets.shards import FrameShards
    from vidreward.rl_finetune.discriminator import OnlineDiscriminator
    from vidreward.rl_finetune.envs import EnvSpec
    from vidreward.rl_finetune.expert import expert_frames

    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    if pipeline:
        expert, _, _ = expert_frames(shard_dirs, task, "corner", 64)
        spec = EnvSpec(task, "corner", 64, horizon=150, seed=seed)
    else:  # the earlier behaviour: every expert clip, raw 64 px renders
        expert = np.concatenate([resize_frames(FrameShards(d).frames(c), 64) for d in shard_dirs
                                 for c, t, cam in FrameShards(d).clips[["clip_id", "task", "camera"]].itertuples(index=False)
                                 if t == task and cam == "corner"])  # fmt: skip
        spec = EnvSpec(task, "corner", 64, horizon=150, seed=seed, render_size=64, jpeg_quality=0)
    policy = expert_policy(task)
    random_train = rollout(spec, None, 4, rng)
    t0 = time.time()
    disc = OnlineDiscriminator(resolution=32)
    small = lambda x: resize_frames(x, 32)
    for _ in range(updates):
        disc.update(
            small(expert[rng.integers(0, len(expert), 128)]),
            small(random_train[rng.integers(0, len(random_train), 128)]),
        )
    spec_eval = EnvSpec(**{**spec.__dict__, "seed": seed + 500})
    expert_env = rollout(spec_eval, lambda o: policy.get_action(o), 2, rng)
    random_eval = rollout(spec_eval, None, 2, rng)
    d = lambda x: float((1 / (1 + np.exp(-disc.logit(small(x))))).mean())
    out = {"expert_shard_frames": d(expert), "expert_policy_in_env": d(expert_env), "random_policy": d(random_eval),
           "n_expert_frames": int(len(expert)), "updates": updates, "train_s": round(time.time() - t0, 1)}  # fmt: skip
    out["expert_gap"] = abs(out["expert_shard_frames"] - out["expert_policy_in_env"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="drawer-close-v3")
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval")
    ap.add_argument("--updates", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    dirs = [Path(x) for x in a.expert_shards.split(",")]
    result = {"task": a.task, "command": " ".join([Path(sys.executable).name, *sys.argv])}
    for name, pipeline in (("before: raw 64 px env frames, all expert clips", False),
                           ("after: shared image pipeline, un-jittered expert clips", True)):  # fmt: skip
        result[name] = measure(a.task, dirs, pipeline, a.updates, a.seed)
        print(name, json.dumps(result[name]))
    out = Path("bench/results/disc_pipeline.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
