"""Does the online expert-vs-policy discriminator pay a policy to stop short of its goal?

The RL stage's ``D`` (Rank2Reward Eq. 5, GAIL) takes expert video frames as positives. Video clips end at the task's
success (render-demos keeps 8 control steps, about one frame at 10 fps, after it), while a policy that succeeds stays
at its goal for the rest of a fixed-horizon episode. Uniform clip frames then hold about one goal frame per clip, and
``D`` can learn that a reached goal is the policy's.

This probe trains ``D`` exactly as ``vidreward rl`` does (``OnlineDiscriminator``, its resolution, batch and number
of updates over a 30k-step run) on a task's expert clips against a replay of three simulated policies, rendered
like the RL env renders (camera, 128 px, resize + JPEG to 64 px):

- ``expert``: Meta-World's scripted expert at full speed for the whole horizon (it reaches the goal and stays);
- ``stall``: the same expert for half of the steps it needs to succeed, then zero actions (the arm coasts to a stop;
  it never succeeds);
- ``random``: uniform random actions.

Then it scores every rollout with the trained ``D``: the per-step D term of Eq. 5 (``logit``) and of GAIL
(``softplus(logit)``), summed over the horizon, for each positives scheme (``--holds``: the share of positives drawn
from the clips' goal states, ``vidreward rl --expert-hold``). A D term that prefers ``stall`` to ``expert`` pays the
policy to stop short of the goal, whatever the frozen progress term adds.

    .venv/bin/python bench/disc_occupancy.py --tasks door-close-v3,button-press-v3,coffee-button-v3 \\
        --expert-shards data/shards,data/shards-eval,data/shards-bench --output docs/results/disc-occupancy
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

POLICIES = ("expert", "stall", "random")


def rollout(task: str, policy: str, seed: int, horizon: int, camera: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """(horizon, size, size, 3) frames after each step and the success flags of one rollout, rendered like
    ``vidreward.rl_finetune.envs``."""
    from vidreward.datasets.image import shard_frame
    from vidreward.datasets.metaworld_render import FrameRenderer, expert_policy, make_env

    env = make_env(task, seed, max_episode_steps=horizon + 1)
    renderer = FrameRenderer(env, 128, 128)
    rng = np.random.default_rng(seed)
    try:
        obs, _ = env.reset(seed=seed)
        scripted = expert_policy(task)
        stop_at = horizon
        if policy == "stall":  # when the expert succeeds on this seed, simulated once without rendering
            probe = make_env(task, seed, max_episode_steps=horizon + 1)
            o, _ = probe.reset(seed=seed)
            for t in range(horizon):
                o, _, _, _, info = probe.step(np.clip(scripted.get_action(o), -1, 1))
                if info["success"]:
                    stop_at = (t + 1) // 2
                    break
            probe.close()
        frames, success = [], []
        for t in range(horizon):
            if policy == "random":
                action = rng.uniform(-1, 1, env.action_space.shape)
            elif t < stop_at:
                action = np.clip(scripted.get_action(obs), -1, 1)
            else:
                action = np.zeros(env.action_space.shape)
            obs, _, _, _, info = env.step(action.astype(np.float32))
            frames.append(shard_frame(renderer.render(camera), size))
            success.append(bool(info["success"]))
        return np.stack(frames), np.asarray(success)
    finally:
        renderer.close()
        env.close()


def train_disc(positives, negatives: np.ndarray, updates: int, batch: int, resolution: int, seed: int,
               grad_penalty: float = 0.0):  # fmt: skip
    import torch

    from vidreward.rl_finetune.discriminator import OnlineDiscriminator

    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    disc = OnlineDiscriminator(resolution, grad_penalty=grad_penalty)
    for _ in range(updates):
        disc.update(positives.sample(rng, batch), negatives[rng.integers(0, len(negatives), batch)])
    return disc


def probe(task: str, a) -> list[dict]:
    from vidreward.rl_finetune.expert import ExpertPositives, expert_frames

    frames, _, ends = expert_frames(a.expert_shards, task, a.camera, a.size)
    runs = {p: [rollout(task, p, a.seed + 100 * i + j, a.horizon, a.camera, a.size) for j in range(a.rollouts)]
            for i, p in enumerate(POLICIES)}  # fmt: skip
    negatives = np.concatenate([f for p in POLICIES for f, _ in runs[p]])
    rows = []
    for hold, gp in [(h, g) for g in a.grad_penalties for h in a.holds]:
        for s in range(a.disc_seeds):
            disc = train_disc(ExpertPositives(frames, ends, hold), negatives, a.updates, a.batch, a.resolution, s, gp)
            row = {"task": task, "hold": hold, "grad_penalty": gp, "disc_seed": s, "expert_clip_logit": float(disc.logit(frames).mean()),
                   "expert_goal_logit": float(disc.logit(ends).mean())}  # fmt: skip
            for p in POLICIES:
                logits = np.stack([disc.logit(f) for f, _ in runs[p]])  # (rollouts, horizon)
                row[f"{p}_return_logit"] = float(logits.sum(1).mean())
                row[f"{p}_return_gail"] = float(np.logaddexp(0, logits).sum(1).mean())
                row[f"{p}_success"] = float(np.mean([succ.any() for _, succ in runs[p]]))
                if p == "expert":
                    done = np.concatenate([succ for _, succ in runs[p]])
                    row["expert_logit_before_success"] = float(logits.ravel()[~done].mean())
                    row["expert_logit_after_success"] = float(logits.ravel()[done].mean()) if done.any() else None
            rows.append(row)
            print(json.dumps(row), flush=True)
    return rows


def table(rows: list[dict]) -> str:
    head = ("| task | goal-state share of positives (`--expert-hold`) | D gradient penalty | D seeds | Eq. 5 D-term return: expert / stall / "
            "random | GAIL return: expert / stall / random | expert before / after success (mean logit) | "
            "D term prefers stopping short (Eq. 5 / GAIL) |")  # fmt: skip
    out = [head, "|---|---|---|---|---|---|---|---|"]
    for task in dict.fromkeys(r["task"] for r in rows):
        for hold, gp in dict.fromkeys((r["hold"], r["grad_penalty"]) for r in rows if r["task"] == task):
            rs = [r for r in rows if r["task"] == task and r["hold"] == hold and r["grad_penalty"] == gp]
            m = {k: float(np.mean([r[k] for r in rs])) for k in rs[0] if isinstance(rs[0][k], float)}
            short = [sum(r["stall_return_" + f] > r["expert_return_" + f] for r in rs) for f in ("logit", "gail")]
            out.append(
                f"| {task} | {hold:g} | {gp:g} | {len(rs)} | {m['expert_return_logit']:.0f} / {m['stall_return_logit']:.0f} / "
                f"{m['random_return_logit']:.0f} | {m['expert_return_gail']:.0f} / {m['stall_return_gail']:.0f} / "
                f"{m['random_return_gail']:.0f} | {m['expert_logit_before_success']:.2f} / "
                f"{m.get('expert_logit_after_success', float('nan')):.2f} | {short[0]} / {short[1]} of {len(rs)} |"
            )
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", default="door-close-v3,button-press-v3,coffee-button-v3")
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval,data/shards-bench")
    ap.add_argument("--holds", default="0,0.5", help="comma-separated goal-state shares of D's positives")
    ap.add_argument("--grad-penalties", default="0", help="comma-separated D gradient-penalty weights")
    ap.add_argument("--rollouts", type=int, default=6, help="rollouts per policy")
    ap.add_argument("--disc-seeds", type=int, default=3)
    ap.add_argument("--updates", type=int, default=600, help="D updates (vidreward rl: 30k steps / --disc-every 50)")
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--resolution", type=int, default=32)
    ap.add_argument("--horizon", type=int, default=150)
    ap.add_argument("--camera", default="corner")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--seed", type=int, default=5000, help="rollout seeds from here (the RL envs use 0-2001)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--output", type=Path, default=None, help="folder for rows.jsonl and table.md")
    a = ap.parse_args(argv)
    import torch

    torch.set_num_threads(a.threads)
    a.expert_shards = [Path(p) for p in a.expert_shards.split(",") if p]
    a.holds = [float(h) for h in a.holds.split(",")]
    a.grad_penalties = [float(g) for g in a.grad_penalties.split(",")]
    from vidreward.rl_finetune.discriminator import check_grad_penalty
    from vidreward.rl_finetune.expert import check_hold

    try:  # before minutes of rendering, not after
        for hold in a.holds:
            check_hold(hold)
        for gp in a.grad_penalties:
            check_grad_penalty(gp)
    except ValueError as e:
        ap.error(str(e))
    t0, rows = time.time(), []
    for task in a.tasks.split(","):
        rows += probe(task, a)
    md = table(rows)
    print(md)
    if a.output is not None:
        a.output.mkdir(parents=True, exist_ok=True)
        (a.output / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        cmd = " ".join([".venv/bin/python", "bench/disc_occupancy.py", *(argv if argv is not None else sys.argv[1:])])
        (a.output / "table.md").write_text(f"`{cmd}` ({time.time() - t0:.0f} s)\n\n{md}")


if __name__ == "__main__":
    main()
