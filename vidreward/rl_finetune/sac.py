"""Soft Actor-Critic (Haarnoja et al. 2018) on Meta-World's low-dimensional state.

The agent only exposes ``act(obs, step, eval_mode)``, ``update(batch, step) -> metrics`` and
``start_episodes(num_envs, horizon)``; the loop owns environments, replay, rewards and logging. ``batch`` holds
``state, action, reward, discount, next_state`` tensors (``discount`` already includes gamma^n).

Exploration: SAC samples ``u = mu + std * eps`` with white ``eps``; ``noise_beta > 0`` draws ``eps`` per episode
from a colored process with power spectrum ``1 / f^beta`` instead (Eberhard et al. 2023, "Pink noise is all you
need", their ``pink-noise-rl``; beta 1 = pink): the same marginal N(0, 1) at every step, correlated in time, so an
untrained policy drifts further and finds a sparse success more often. Evaluation acts on the mean either way.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from pink import ColoredNoiseProcess

from vidreward.nn import adam, mlp
from vidreward.rl_finetune.common import TwinQ, soft_update


@dataclass
class SACConfig:
    hidden: int = 256
    lr: float = 3e-4
    critic_target_tau: float = 0.005
    init_temperature: float = 0.1
    actor_update_every: int = 1
    critic_layer_norm: bool = False  # LayerNorm in the critics' hidden layers
    noise_beta: float = 0.0  # exploration noise's spectrum 1/f^beta: 0 white (SAC's own), 1 pink, 2 red


def check_noise_beta(beta: float) -> None:
    """The exploration noise's exponent, or a ValueError: 0 (white) to 2 (red)."""
    if not 0 <= beta <= 2:
        raise ValueError(f"--noise-beta must be in [0, 2] (0 white, 1 pink, 2 red noise), got {beta}")


class SACAgent:
    uses_pixels = False

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        cfg: SACConfig | None = None,
        device: str = "cpu",
        rng: np.random.Generator | None = None,
    ):
        cfg = cfg or SACConfig()
        self.cfg, self.device, self.action_dim = cfg, device, action_dim
        self.rng = rng if rng is not None else np.random.default_rng()  # colored noise only (the loop's, resumable)
        self.noise: ColoredNoiseProcess | None = None  # this episode's colored eps; None: white (torch's)
        self.actor = mlp(state_dim, cfg.hidden, 2 * action_dim).to(device)
        self.critic = TwinQ(state_dim, action_dim, cfg.hidden, cfg.critic_layer_norm).to(device)
        self.critic_target = copy.deepcopy(self.critic)
        self.log_alpha = torch.tensor(np.log(cfg.init_temperature), device=device, requires_grad=True)
        self.target_entropy = -float(action_dim)
        self.actor_opt = adam(self.actor.parameters(), cfg.lr)
        self.critic_opt = adam(self.critic.parameters(), cfg.lr)
        self.alpha_opt = adam([self.log_alpha], cfg.lr)

    def _dist(self, state: torch.Tensor):
        mu, log_std = self.actor(state).chunk(2, -1)
        log_std = torch.tanh(log_std)
        log_std = -5 + 0.5 * (2 - -5) * (log_std + 1)  # in [-5, 2]
        return torch.distributions.Normal(mu, log_std.exp())

    def _sample(self, state: torch.Tensor, eps: torch.Tensor | None = None):
        dist = self._dist(state)
        u = dist.rsample() if eps is None else dist.loc + dist.scale * eps
        a = torch.tanh(u)
        log_prob = (dist.log_prob(u) - 2 * (np.log(2) - u - F.softplus(-2 * u))).sum(-1)
        return a, log_prob

    @torch.no_grad()
    def act(self, obs: dict, step: int, eval_mode: bool) -> np.ndarray:
        state = torch.as_tensor(obs["state"], device=self.device, dtype=torch.float32)
        if eval_mode:
            a = torch.tanh(self._dist(state).mean)
        else:
            eps = (
                None
                if self.noise is None
                else torch.as_tensor(self.noise.sample(), dtype=torch.float32, device=self.device)
            )
            a, _ = self._sample(state, eps)
        return a.cpu().numpy()

    def start_episodes(self, num_envs: int, horizon: int) -> None:
        """New episodes begin in all ``num_envs`` envs: with colored noise, draw their (E, A, horizon) eps."""
        if self.cfg.noise_beta > 0:
            self.noise = ColoredNoiseProcess(self.cfg.noise_beta, (num_envs, self.action_dim, horizon), rng=self.rng)

    def update(self, batch: dict, step: int) -> dict:
        s, a, r, discount, s2 = (batch[k] for k in ("state", "action", "reward", "discount", "next_state"))
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = self._sample(s2)
            tq1, tq2 = self.critic_target(s2, a2)
            target_V = torch.min(tq1, tq2) - alpha * logp2
            target_Q = r + discount * target_V
        q1, q2 = self.critic(s, a)
        critic_loss = F.mse_loss(q1, target_Q) + F.mse_loss(q2, target_Q)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        metrics = {"critic_loss": critic_loss.item(), "q": q1.mean().item()}
        if step % self.cfg.actor_update_every == 0:
            pa, logp = self._sample(s)
            pq1, pq2 = self.critic(s, pa)
            actor_loss = (alpha * logp - torch.min(pq1, pq2)).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            alpha_loss = (self.log_alpha.exp() * (-logp.detach() - self.target_entropy)).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            metrics.update(actor_loss=actor_loss.item(), alpha=alpha.item(), entropy=-logp.mean().item())
        soft_update(self.critic, self.critic_target, self.cfg.critic_target_tau)
        return metrics

    def state_dict(self) -> dict:
        return {"actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "critic_target": self.critic_target.state_dict(), "log_alpha": self.log_alpha.detach().cpu(),
                "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "alpha_opt": self.alpha_opt.state_dict()}  # fmt: skip

    def load_state_dict(self, d: dict) -> None:
        self.actor.load_state_dict(d["actor"])
        self.critic.load_state_dict(d["critic"])
        self.critic_target.load_state_dict(d["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(d["log_alpha"])
        self.actor_opt.load_state_dict(d["actor_opt"])
        self.critic_opt.load_state_dict(d["critic_opt"])
        self.alpha_opt.load_state_dict(d["alpha_opt"])
