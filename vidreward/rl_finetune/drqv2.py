"""DrQ-v2 (Yarats et al. 2021) from pixels: frame stack, random-shift augmentation, n-step returns (the
replay buffer provides them), scheduled exploration noise, clipped double Q.

Same interface as SAC: ``act(obs, step, eval_mode)``, ``update(batch, step) -> metrics``; ``obs["pixels"]``
is ``(B, 3 * stack, H, W) uint8``. The encoder learns only through the critic, as in the paper.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vidreward.nn import adam, mlp, random_crop_shift
from vidreward.rl_finetune.common import TwinQ, soft_update


@dataclass
class DrQv2Config:
    feature_dim: int = 50
    hidden: int = 256
    lr: float = 1e-4
    critic_target_tau: float = 0.01
    std_start: float = 1.0
    std_end: float = 0.1
    std_steps: int = 100_000  # linear schedule of the exploration std
    stddev_clip: float = 0.3
    shift_pad: int = 4


class PixelEncoder(nn.Module):
    def __init__(self, channels: int, size: int):
        super().__init__()
        self.convnet = nn.Sequential(
            nn.Conv2d(channels, 32, 3, stride=2), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
            nn.Conv2d(32, 32, 3, stride=1), nn.ReLU(),
        )  # fmt: skip
        with torch.no_grad():
            self.repr_dim = self.convnet(torch.zeros(1, channels, size, size)).numel()

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.convnet(obs.float() / 255.0 - 0.5).flatten(1)


class Actor(nn.Module):
    def __init__(self, repr_dim: int, action_dim: int, feature_dim: int, hidden: int):
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(repr_dim, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
        self.policy = mlp(feature_dim, hidden, action_dim)

    def forward(self, h: torch.Tensor, std: float):
        mu = torch.tanh(self.policy(self.trunk(h)))
        return mu, std


class Critic(nn.Module):
    def __init__(self, repr_dim: int, action_dim: int, feature_dim: int, hidden: int):
        super().__init__()
        self.trunk = nn.Sequential(nn.Linear(repr_dim, feature_dim), nn.LayerNorm(feature_dim), nn.Tanh())
        self.q = TwinQ(feature_dim, action_dim, hidden)

    def forward(self, h, a):
        return self.q(self.trunk(h), a)


class DrQv2Agent:
    uses_pixels = True

    def __init__(self, pixel_shape: tuple[int, int, int], action_dim: int, cfg: DrQv2Config | None = None,
                 device: str = "cpu"):  # fmt: skip
        cfg = cfg or DrQv2Config()
        c, h, _ = pixel_shape
        self.cfg, self.device = cfg, device
        self.encoder = PixelEncoder(c, h).to(device)
        self.actor = Actor(self.encoder.repr_dim, action_dim, cfg.feature_dim, cfg.hidden).to(device)
        self.critic = Critic(self.encoder.repr_dim, action_dim, cfg.feature_dim, cfg.hidden).to(device)
        self.critic_target = copy.deepcopy(self.critic)
        self.encoder_opt = adam(self.encoder.parameters(), cfg.lr)
        self.actor_opt = adam(self.actor.parameters(), cfg.lr)
        self.critic_opt = adam(self.critic.parameters(), cfg.lr)

    def stddev(self, step: int) -> float:
        frac = min(1.0, step / max(1, self.cfg.std_steps))
        return self.cfg.std_start + frac * (self.cfg.std_end - self.cfg.std_start)

    @torch.no_grad()
    def act(self, obs: dict, step: int, eval_mode: bool) -> np.ndarray:
        pix = torch.as_tensor(obs["pixels"], device=self.device)
        mu, std = self.actor(self.encoder(pix), self.stddev(step))
        if eval_mode:
            return mu.cpu().numpy()
        return (mu + torch.randn_like(mu) * std).clamp(-1, 1).cpu().numpy()

    def start_episodes(self, num_envs: int, horizon: int) -> None:
        """DrQ-v2 explores with white noise on a schedule of steps, not episodes: nothing to draw."""

    def _sample(self, mu: torch.Tensor, std: float) -> torch.Tensor:
        noise = (torch.randn_like(mu) * std).clamp(-self.cfg.stddev_clip, self.cfg.stddev_clip)
        return (mu + noise).clamp(-1, 1)

    def update(self, batch: dict, step: int) -> dict:
        obs = random_crop_shift(batch["pixels"].float(), 1.0, self.cfg.shift_pad, whole_pixels=True)  # DrQ's shift
        next_obs = random_crop_shift(batch["next_pixels"].float(), 1.0, self.cfg.shift_pad, whole_pixels=True)
        a, r, discount = batch["action"], batch["reward"], batch["discount"]
        h = self.encoder(obs * 1.0)
        with torch.no_grad():
            h2 = self.encoder(next_obs)
            std = self.stddev(step)
            mu2, _ = self.actor(h2, std)
            a2 = self._sample(mu2, std)
            tq1, tq2 = self.critic_target(h2, a2)
            target_Q = r + discount * torch.min(tq1, tq2)
        q1, q2 = self.critic(h, a)
        critic_loss = F.mse_loss(q1, target_Q) + F.mse_loss(q2, target_Q)
        self.encoder_opt.zero_grad(set_to_none=True)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.encoder_opt.step()
        mu, _ = self.actor(h.detach(), std)
        pa = self._sample(mu, std)
        pq1, pq2 = self.critic(h.detach(), pa)
        actor_loss = -torch.min(pq1, pq2).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        soft_update(self.critic, self.critic_target, self.cfg.critic_target_tau)
        return {"critic_loss": critic_loss.item(), "actor_loss": actor_loss.item(), "q": q1.mean().item(), "std": std}

    def state_dict(self) -> dict:
        return {k: getattr(self, k).state_dict() for k in
                ("encoder", "actor", "critic", "critic_target", "encoder_opt", "actor_opt", "critic_opt")}  # fmt: skip

    def load_state_dict(self, d: dict) -> None:
        for k, v in d.items():
            getattr(self, k).load_state_dict(v)
