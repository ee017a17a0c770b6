"""Vectorised Meta-World environments in subprocesses, rendering frames where they step.

Each worker owns one seeded Meta-World env and a ``FrameRenderer`` with the demo clips' camera and
settings, renders at the demos' size (``render_size``, 128) and hands back ``shard_frame(frame, size)``: the
shard stage's resize and JPEG round trip, so the frames a policy is rewarded on (by the frozen models and
the online discriminator alike) come out of the same image pipeline as the video the reward was trained on. All
envs run fixed-horizon episodes in lockstep (Meta-World does not terminate on success during training),
so an episode boundary is the same step for every env.

Rendering is the main cost of a step (about 50 frames/s per core at 128 px), so ``reset`` and ``step`` take
``render``: a run whose reward and agent use no pixels (``sparse``, ``oracle``, state SAC) skips it and gets
``None`` for frames.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from dataclasses import dataclass

import numpy as np


@dataclass
class EnvSpec:
    task: str
    camera: str = "corner"
    size: int = 64
    horizon: int = 150
    seed: int = 0
    render_size: int = 128  # rendered like render-demos, then resized to ``size`` like the shard stage
    jpeg_quality: int = 90  # the shards' JPEG round trip (0: raw frames)

    def __post_init__(self) -> None:
        from vidreward.datasets.metaworld_render import CAMERAS

        if self.camera not in CAMERAS:  # else the env workers die at their first render and the learner sees EOFError
            raise ValueError(f"unknown camera {self.camera!r}; choose from {', '.join(CAMERAS)}")


def _worker(conn, spec: EnvSpec, index: int) -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import torch

    torch.set_num_threads(1)
    from vidreward.datasets.image import shard_frame
    from vidreward.datasets.metaworld_render import FrameRenderer, make_env

    env = make_env(spec.task, spec.seed + 1000 * index, max_episode_steps=spec.horizon + 1)
    renderer = FrameRenderer(env, spec.render_size, spec.render_size)
    render = lambda: shard_frame(renderer.render(spec.camera), spec.size, spec.jpeg_quality)
    episode = 0
    try:
        while True:
            cmd, data = conn.recv()
            if cmd == "reset":
                obs, _ = env.reset(seed=spec.seed + 1000 * index + episode)
                episode += 1
                conn.send((obs.astype(np.float32), render() if data else None))
            elif cmd == "step":
                action, want_frame = data
                obs, reward, _, _, info = env.step(np.asarray(action, np.float32))
                conn.send(
                    (obs.astype(np.float32), float(reward), bool(info["success"]), render() if want_frame else None)
                )
            elif cmd == "close":
                break
    finally:
        renderer.close()
        env.close()
        conn.close()


def _stack_frames(frames) -> np.ndarray | None:
    return None if frames[0] is None else np.stack(frames)


class VecEnv:
    """``num_envs`` Meta-World envs; ``reset() -> (obs (E, D), frames (E, H, W, 3))`` and
    ``step(actions) -> (obs, env_reward (E,), success (E,), frames)``; frames are ``None`` with ``render=False``."""

    def __init__(self, spec: EnvSpec, num_envs: int = 2):
        if num_envs < 1:
            raise ValueError("--num-envs must be at least 1")
        ctx = mp.get_context("spawn")
        self.spec, self.num_envs = spec, num_envs
        self.conns, self.procs = [], []
        for i in range(num_envs):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, spec, i), daemon=True)
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)
        self.action_dim = 4
        self.state_dim = 39

    def reset(self, render: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        for c in self.conns:
            c.send(("reset", render))
        obs, frames = zip(*[c.recv() for c in self.conns])
        return np.stack(obs), _stack_frames(frames)

    def step_async(self, actions: np.ndarray, render: bool = True) -> None:
        """Start a step in every env; the learner can update while they simulate and render."""
        for c, a in zip(self.conns, actions):
            c.send(("step", (a, render)))

    def step_wait(self):
        obs, rew, succ, frames = zip(*[c.recv() for c in self.conns])
        return np.stack(obs), np.asarray(rew, np.float32), np.asarray(succ), _stack_frames(frames)

    def step(self, actions: np.ndarray, render: bool = True):
        self.step_async(actions, render)
        return self.step_wait()

    def close(self) -> None:
        for c in self.conns:
            try:
                c.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
