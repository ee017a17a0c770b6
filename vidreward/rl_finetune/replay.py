"""Replay buffer for lockstep vectorised envs, with n-step returns and frame stacks from indices.

Transitions are stored in collection order, ``num_envs`` per vector step, so the next transition of the
same env is ``E`` slots later and an episode's steps are ``E`` apart. Only the frame *after* each action
is stored (plus each episode's reset frame); observation frames and stacks are derived from that.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

STORED = ("state", "next_state", "action", "base", "env_reward", "success", "t", "next_frame", "episode")


class ReplayBuffer:
    def __init__(self, capacity: int, num_envs: int, state_dim: int, action_dim: int, frame_shape: tuple, horizon: int):
        if capacity % num_envs:
            capacity += num_envs - capacity % num_envs
        self.capacity, self.E, self.horizon = capacity, num_envs, horizon
        self.state = np.zeros((capacity, state_dim), np.float32)
        self.next_state = np.zeros((capacity, state_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.base = np.zeros(capacity, np.float32)
        self.env_reward = np.zeros(capacity, np.float32)
        self.success = np.zeros(capacity, bool)
        self.t = np.zeros(capacity, np.int32)  # step within the episode
        self.next_frame = np.zeros((capacity, *frame_shape), np.uint8)
        self.episode = np.zeros(capacity, np.int64)
        self.reset_frames: dict[int, np.ndarray] = {}
        self.size = 0

    def save(self, path: Path) -> None:
        """The filled part and the episodes' reset frames as one ``.npz``, written to a temp name then renamed."""
        path, n = Path(path), self.size
        tmp = path.with_name(path.stem + ".tmp.npz")
        resets = np.stack(list(self.reset_frames.values())) if self.reset_frames else np.zeros((0,))
        np.savez(tmp, **{k: getattr(self, k)[:n] for k in STORED}, reset_ids=np.array(list(self.reset_frames), np.int64),
                 reset_frames=resets)  # fmt: skip
        os.replace(tmp, path)

    def load(self, path: Path) -> None:
        data = np.load(path)
        n = len(data["t"])
        if n > self.capacity:
            raise ValueError(f"{path} holds {n} transitions, more than this buffer's capacity {self.capacity}")
        for k in STORED:
            getattr(self, k)[:n] = data[k]
        self.size = n
        self.reset_frames = {int(i): f for i, f in zip(data["reset_ids"], data["reset_frames"])}

    def start_episodes(self, episode_ids: list[int], frames: np.ndarray | None) -> None:
        if frames is None:
            return
        for e, f in zip(episode_ids, frames):
            self.reset_frames[int(e)] = f

    def add(self, state, action, next_state, next_frame, base, env_reward, success, t: int, episode_ids) -> None:
        if self.size + self.E > self.capacity:
            raise RuntimeError(f"replay buffer full ({self.capacity}); raise --replay-size")
        s = slice(self.size, self.size + self.E)
        self.state[s], self.action[s], self.next_state[s] = state, action, next_state
        if next_frame is not None:  # runs that render nothing keep a (capacity, 0, 0, 3) frame store
            self.next_frame[s] = next_frame
        self.base[s], self.env_reward[s], self.success[s] = base, env_reward, success
        self.t[s], self.episode[s] = t, episode_ids
        self.size += self.E

    def _obs_frame(self, idx: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Observation frame at episode time ``tau`` (0 = reset frame) of the episode of transition ``idx``,
        for ``0 <= tau <= t[idx] + 1``."""
        out = np.empty((len(idx), *self.next_frame.shape[1:]), np.uint8)
        zero = tau == 0
        j = idx - (self.t[idx] - (tau - 1)) * self.E
        out[~zero] = self.next_frame[j[~zero]]
        for z in np.flatnonzero(zero):
            out[z] = self.reset_frames[int(self.episode[idx[z]])]
        return out

    def stack(self, idx: np.ndarray, k: int, next_obs: bool = False) -> np.ndarray:
        """(B, 3k, H, W) uint8: the ``k`` latest observation frames before (or after) transition ``idx``,
        repeating the episode's first frame at its start."""
        tau = self.t[idx] + (1 if next_obs else 0)
        frames = [self._obs_frame(idx, np.maximum(tau - lag, 0)) for lag in range(k - 1, -1, -1)]
        return np.concatenate(frames, axis=-1).transpose(0, 3, 1, 2)

    def sample_indices(self, rng: np.random.Generator, batch: int, n_step: int) -> np.ndarray:
        """Uniform indices whose next ``n_step - 1`` slots exist (``nstep`` stops at the episode end)."""
        hi = self.size - (n_step - 1) * self.E
        if hi <= 0:
            raise RuntimeError("not enough transitions in the replay buffer to sample")
        return rng.integers(0, hi, size=batch)

    def nstep(
        self, idx: np.ndarray, n_step: int, gamma: float, rewards_at
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """n-step return, discount and final index; ``rewards_at(indices) -> rewards`` relabels."""
        ret = np.zeros(len(idx), np.float32)
        discount = np.ones(len(idx), np.float32)
        last = idx.copy()
        alive = np.ones(len(idx), bool)
        for k in range(n_step):
            j = idx + k * self.E
            ok = alive & (j < self.size) & (self.t[np.minimum(j, self.size - 1)] == self.t[idx] + k)
            r = np.zeros(len(idx), np.float32)
            if ok.any():
                r[ok] = rewards_at(j[ok])
            ret += np.where(ok, discount * r, 0.0)
            discount = np.where(ok, discount * gamma, discount)
            last = np.where(ok, j, last)
            alive = ok & (self.t[np.minimum(j, self.size - 1)] < self.horizon - 1)
        return ret, discount, last
