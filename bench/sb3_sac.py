"""The reference agent: stable-baselines3's SAC on the same Meta-World env, reward, budget and number of envs as
``vidreward rl --agent sac``, evaluated the same way (deterministic episodes every ``--eval-every`` env steps),
so the two learning curves can be laid side by side. Writes ``OUT/eval.csv`` (step, success_rate, return_env,
episodes) and ``OUT/run.json``.

    MUJOCO_GL=egl .venv/bin/python bench/sb3_sac.py --task reach-v3 --reward oracle --steps 20000 --output OUT

Matched settings (``vidreward.rl_finetune``): 2 envs, horizon 150, 1000 uniform random steps, batch 256,
gamma 0.99, tau 0.005, lr 3e-4, two 256-unit layers, initial temperature 0.1 with automatic tuning, one
gradient update per vector step (0.5 per env step, ``--utd 0.5``), each env reset with seed ``seed + 1000 i + k``.
``--noise-beta B`` explores like ``vidreward rl --noise-beta B``: the ``eps`` of the sampled actions is colored noise
(1/f^B, ``pink.ColoredNoiseProcess``), one sequence of ``horizon`` steps per env and action dimension drawn at every
episode start, in collection only; the actor's loss keeps SAC's white reparameterised samples. (``pink.sb3``'s own
``ColoredNoiseDist`` also colors the actor-loss samples, one ``eps`` for the whole batch, and runs its sequence on
across episodes and gradient steps.)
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
import torch
from pink import ColoredNoiseProcess
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

from vidreward.rl_finetune.sac import check_noise_beta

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


class CollectionColoredNoise(SquashedDiagGaussianDistribution):
    """SAC's squashed Gaussian whose *collection* samples use colored ``eps``; its training samples stay white."""

    def __init__(self, action_dim: int, beta: float, num_envs: int, horizon: int, rng: np.random.Generator):
        super().__init__(action_dim)
        self.noise = ColoredNoiseProcess(beta, (num_envs, action_dim, horizon), rng=rng)
        self.training_sample = False

    def start_episodes(self) -> None:
        self.noise.reset()

    def sample(self) -> torch.Tensor:
        if self.training_sample:
            return super().sample()
        mean, std = self.distribution.mean, self.distribution.stddev
        eps = torch.as_tensor(self.noise.sample(), dtype=mean.dtype, device=mean.device).reshape(mean.shape)
        self.gaussian_actions = mean + std * eps
        return torch.tanh(self.gaussian_actions)

    def log_prob_from_params(self, mean_actions: torch.Tensor, log_std: torch.Tensor):
        self.training_sample = True  # the actor's loss: SAC's white reparameterised samples
        try:
            return super().log_prob_from_params(mean_actions, log_std)
        finally:
            self.training_sample = False


class EpisodeStart(BaseCallback):
    """Draws the colored sequences anew when the envs start new episodes (they share the horizon)."""

    def __init__(self, dist: CollectionColoredNoise):
        super().__init__()
        self.dist = dist

    def _on_step(self) -> bool:
        if np.all(self.locals["dones"]):
            self.dist.start_episodes()
        return True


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser()
    p.add_argument("--task", required=True)
    p.add_argument("--reward", default="oracle", choices=["oracle", "sparse"])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=2)
    p.add_argument("--horizon", type=int, default=150)
    p.add_argument("--eval-every", type=int, default=2500)
    p.add_argument("--eval-episodes", type=int, default=10)
    p.add_argument("--noise-beta", type=float, default=0.0,
                   help="colored exploration noise 1/f^beta, as vidreward rl's (0 white, SAC's own; 1 pink)")  # fmt: skip
    p.add_argument("--output", type=Path, required=True)
    return p


def main() -> None:
    p = build_parser()
    a = p.parse_args()
    try:
        check_noise_beta(a.noise_beta)
    except ValueError as e:
        p.error(str(e))
    import stable_baselines3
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
    callback = None
    if a.noise_beta > 0:
        action_dim = env.action_space.shape[0]
        rng = np.random.default_rng(a.seed)
        model.actor.action_dist = CollectionColoredNoise(action_dim, a.noise_beta, a.num_envs, a.horizon, rng)
        callback = EpisodeStart(model.actor.action_dist)
    rows, t0 = [], time.time()
    with (a.output / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["step", "success_rate", "return_env", "episodes"])
        w.writeheader()
        for step in range(0, a.steps + 1, a.eval_every):
            if step:
                model.learn(total_timesteps=a.eval_every, reset_num_timesteps=False, callback=callback)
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
