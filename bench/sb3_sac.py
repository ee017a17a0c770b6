"""The reference agent: stable-baselines3's SAC on the same Meta-World env, reward, budget and number of envs as
``vidreward rl --agent sac``, evaluated the same way (deterministic episodes every ``--eval-every`` env steps),
so the two learning curves can be laid side by side. Writes ``OUT/eval.csv`` (step, success_rate, return_env,
episodes) and ``OUT/run.json``.

    MUJOCO_GL=egl .venv/bin/python bench/sb3_sac.py --task reach-v3 --reward oracle --steps 20000 --output OUT

Matched settings (``vidreward.rl_finetune``): 2 envs, horizon 150, 1000 uniform random steps, batch 256,
gamma 0.99, tau 0.005, lr 3e-4, two 256-unit layers, initial temperature 0.1 with automatic tuning, one
gradient update per vector step (0.5 per env step, ``--utd 0.5``), each env reset with seed ``seed + 1000 i + k``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")


class MetaWorldTask(gym.Wrapper):
    """A seeded env with vidreward's reward forms: ``oracle`` (Meta-World's dense reward) or ``sparse`` (success)."""

    def __init__(self, task: str, seed: int, horizon: int, reward: str):
        from vidreward.datasets.metaworld_render import make_env

        super().__init__(make_env(task, seed, max_episode_steps=horizon))
        self.seed0, self.episode, self.reward = seed, 0, reward

    def reset(self, **kw):
        kw["seed"] = self.seed0 + self.episode
        self.episode += 1
        return self.env.reset(**kw)

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        r = float(info["success"]) if self.reward == "sparse" else float(r)
        return obs.astype(np.float32), r, term, trunc, info


def evaluate(model, env: MetaWorldTask, episodes: int) -> tuple[float, float]:
    succ, rets = [], []
    for _ in range(episodes):
        obs, _ = env.reset()
        done, ok, ret = False, False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, info = env.step(action)
            ok, ret, done = ok or bool(info["success"]), ret + r, term or trunc
        succ.append(ok)
        rets.append(ret)
    return float(np.mean(succ)), float(np.mean(rets))


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--task", required=True)
    p.add_argument("--reward", default="oracle", choices=["oracle", "sparse"])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--horizon", type=int, default=150)
    p.add_argument("--eval-every", type=int, default=2500)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--output", type=Path, required=True)
    a = p.parse_args()
    import stable_baselines3
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    a.output.mkdir(parents=True, exist_ok=True)
    make = lambda i: lambda: MetaWorldTask(a.task, a.seed + 1000 * i, a.horizon, a.reward)
    env = DummyVecEnv([make(i) for i in range(a.num_envs)])
    eval_env = MetaWorldTask(a.task, a.seed + 10_000_000, a.horizon, a.reward)
    model = SAC("MlpPolicy", env, learning_rate=3e-4, buffer_size=a.steps + 1000, learning_starts=1000, batch_size=256,
                tau=0.005, gamma=0.99, train_freq=1, gradient_steps=1, ent_coef="auto_0.1",
                policy_kwargs={"net_arch": [256, 256]}, seed=a.seed, device="cpu", verbose=0)  # fmt: skip
    rows, t0 = [], time.time()
    with (a.output / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["step", "success_rate", "return_env", "episodes"])
        w.writeheader()
        for step in range(0, a.steps + 1, a.eval_every):
            if step:
                model.learn(total_timesteps=a.eval_every, reset_num_timesteps=False)
            sr, ret = evaluate(model, eval_env, a.eval_episodes)
            rows.append({"step": step, "success_rate": sr, "return_env": round(ret, 3), "episodes": a.eval_episodes})
            w.writerow(rows[-1])
            f.flush()
            print(f"sb3 sac {a.task} {a.reward} seed {a.seed}: step {step} success {sr:.2f}", flush=True)
    meta = {"agent": "stable-baselines3 SAC", "sb3_version": stable_baselines3.__version__, "args": vars(a) | {"output": str(a.output)},
            "wall_s": round(time.time() - t0, 1), "steps_per_s": round(a.steps / (time.time() - t0), 1)}  # fmt: skip
    (a.output / "run.json").write_text(json.dumps(meta, indent=1))


if __name__ == "__main__":
    main()
