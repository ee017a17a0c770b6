"""``vidreward rl``: learn a Meta-World policy with a frozen video reward.

``Workspace`` (drqv2's layout) creates every piece in ``__init__`` and runs them: collection
(``collect.Collector``: envs, actions, base rewards), updates (agent steps on replay batches whose rewards
``relabel.Relabeller`` recomputes with the current discriminator), the online discriminator's own updates,
evaluation (``evaluation.Evaluator``), logging (``vidreward.csvlog.CSVLog``) and checkpoints (agent,
discriminator and counters here; the replay saves itself). Agents only ``act`` and ``update``. Outputs in
``OUT``::

    config.yaml    resolved settings
    train.csv      env step, steps/s, reward statistics, share of step time spent on rewards, losses
    eval.csv       env step, success rate, mean env return, mean learned return (deterministic episodes)
    episodes.rrd   Rerun recording of the last evaluation: frames, learned reward, env reward, success
    checkpoint.pt  agent, discriminator, counters (+ replay.npz) for --resume
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from vidreward.csvlog import CSVLog
from vidreward.rl_finetune.collect import Collector, Transition
from vidreward.rl_finetune.discriminator import check_grad_penalty
from vidreward.rl_finetune.drqv2 import DrQv2Agent, DrQv2Config
from vidreward.rl_finetune.envs import EnvSpec, VecEnv
from vidreward.rl_finetune.evaluation import Evaluator
from vidreward.rl_finetune.expert import ExpertPositives, check_hold, expert_frames, goal_image
from vidreward.rl_finetune.relabel import Relabeller
from vidreward.rl_finetune.replay import ReplayBuffer
from vidreward.rl_finetune.rewards import MODEL_REWARDS, RewardFunction, RewardSpec, frozen_reward
from vidreward.rl_finetune.sac import SACAgent, SACConfig, check_noise_beta

log = logging.getLogger(__name__)
AGENTS = ("sac", "drqv2")


@dataclass
class RLConfig:
    task: str  # Meta-World v3 task, e.g. drawer-open-v3
    reward: str  # see vidreward.rl_finetune.rewards.REWARDS
    output: Path
    reward_run: Path | None = None  # a `vidreward train` run folder
    reward_model: str | None = None  # its model folder the reward reads (default the reward's own, MODEL_REWARDS;
    # e.g. hold_r-ens, a `train --ensemble` mean)
    expert_shards: list[Path] | None = None  # frame shards holding expert clips of the task
    goal_image: Path | None = None  # overrides the goal taken from the expert shards
    agent: str = "sac"  # sac (state) | drqv2 (pixels)
    steps: int = 3000  # env steps in total (over all envs)
    seed: int = 0
    num_envs: int = 2
    horizon: int = 150
    camera: str = "corner"
    size: int = 64  # frame size the agent and rewards see (the reward model's resolution)
    render_size: int = 128  # rendered at the demos' size, then resized and JPEG'd like the shards
    batch_size: int = 256
    utd: float = 0.5  # gradient updates per env step
    seed_steps: int = 1000  # uniform random actions before learning starts
    gamma: float = 0.99
    n_step: int = 1  # n-step returns (DrQ-v2 uses 3)
    critic_layer_norm: bool = False  # SAC: LayerNorm in the critics' hidden layers
    init_temperature: float = SACConfig.init_temperature  # SAC: the entropy temperature alpha before tuning
    noise_beta: float = SACConfig.noise_beta  # SAC: exploration noise 1/f^beta per episode (0 white, 1 pink)
    frame_stack: int = 3  # DrQ-v2 only
    alpha: float = 0.5  # Rank2Reward Eq. 5 weight
    plus_sparse: bool = False  # HOLD: add the sparse success reward
    disc_every: int = 50  # env steps between online discriminator updates
    disc_batch: int = 128
    disc_resolution: int = 32  # the online D sees frames downsampled to this size (relabelling cost)
    disc_grad_penalty: float = 0.0  # WGAN-GP weight on the online D (discriminator.OnlineDiscriminator)
    expert_hold: float = 0.0  # share of D's positives from the expert clips' goal states (expert.ExpertPositives)
    eval_every: int = 1500  # env steps between evaluations (at episode boundaries)
    eval_episodes: int = 4
    eval_learned_return: bool = True  # render every evaluation to score it with the learned reward (else only the last)
    always_render: bool = False  # render training steps even when nothing looks at the frames (speed comparisons)
    deferred_scoring: bool = False  # score training frames with the frozen reward a batch per episode (when sampled
    # or at the episode's end; relabel.Relabeller) instead of one frame per env at every step: the same rewards to
    # float rounding, so not the same run to the bit
    log_every: int = 500
    device: str = "cpu"
    threads: int = 1  # torch threads in the learner (env workers use one each)
    export_lerobot: Path | None = None  # write the last evaluation's episodes as a LeRobot dataset
    resume: bool = False

    def __post_init__(self) -> None:
        self.output = Path(self.output)
        spec = RewardSpec(self.reward, self.alpha, self.plus_sparse)  # validates the name and its success term
        if self.agent not in AGENTS:
            raise ValueError(f"--agent must be one of {', '.join(AGENTS)}, got {self.agent!r}")
        if self.steps < 1 or self.num_envs < 1 or self.horizon < 2:
            raise ValueError("--steps, --num-envs must be positive and --horizon at least 2")
        if self.n_step < 1:
            raise ValueError(f"--n-step must be at least 1, got {self.n_step}")
        if self.render_size < self.size:
            raise ValueError(f"--render-size ({self.render_size}) must be at least --size ({self.size})")
        if self.size < 16 or self.disc_resolution < 16:
            raise ValueError(
                f"--size and --disc-resolution must be at least 16, got {self.size}, {self.disc_resolution}"
            )
        if self.reward in MODEL_REWARDS and self.reward_run is None:
            raise ValueError(f"--reward {self.reward} needs --reward-run (a `vidreward train` run folder)")
        if self.reward_run is not None and not Path(self.reward_run).is_dir():
            raise ValueError(f"--reward-run folder not found: {self.reward_run}")
        if self.reward_model is not None:
            if self.reward not in MODEL_REWARDS:
                raise ValueError(
                    f"--reward-model is for the trained rewards ({', '.join(MODEL_REWARDS)}), not {self.reward}"
                )
            if not (Path(self.reward_run) / self.reward_model).is_dir():
                raise ValueError(f"--reward-model {self.reward_model}: no such model folder in {self.reward_run}")
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError("--device cuda asked for, but no CUDA device is available")
        if self.agent == "drqv2" and self.critic_layer_norm:
            raise ValueError("--critic-layer-norm is a SAC option (DrQ-v2's critics keep DrQ-v2's architecture)")
        if not (math.isfinite(self.init_temperature) and self.init_temperature > 0):
            raise ValueError(f"--init-temperature must be positive and finite, got {self.init_temperature}")
        if self.agent == "drqv2" and self.init_temperature != SACConfig.init_temperature:
            raise ValueError("--init-temperature is a SAC option (DrQ-v2 explores with scheduled action noise)")
        check_noise_beta(self.noise_beta)
        check_hold(self.expert_hold)
        check_grad_penalty(self.disc_grad_penalty)
        uses_disc = spec.uses_disc
        if self.deferred_scoring and not spec.scores_frames:
            raise ValueError(
                f"--deferred-scoring is for the rewards a frozen model or a baseline scores per frame, not {self.reward}"
            )
        if self.disc_grad_penalty and not uses_disc:
            raise ValueError(f"--disc-grad-penalty is for the rewards with an online D, not {self.reward}")
        if self.expert_hold and (not uses_disc or self.reward == "vice"):
            raise ValueError(
                f"--expert-hold is for the rewards with an online expert-vs-policy D (rank2reward, gail, airl), "
                f"not {self.reward}"
                + (" (VICE's positives are the goal states already)" if self.reward == "vice" else "")
            )
        if self.agent == "drqv2" and self.noise_beta != SACConfig.noise_beta:
            raise ValueError("--noise-beta is a SAC option (DrQ-v2 explores with scheduled action noise)")
        if self.agent == "drqv2" and self.n_step == 1:
            self.n_step = 3


# What a resumed run may change: how long and where it runs, what it logs; not what it learns or measures.
RESUMABLE = ("steps", "resume", "threads", "device", "log_every", "eval_learned_return", "export_lerobot")


def config_record(cfg: RLConfig) -> dict:
    """``cfg`` as ``config.yaml`` holds it (paths as strings)."""
    return {k: str(v) if isinstance(v, Path) else ([str(x) for x in v] if isinstance(v, list) else v)
            for k, v in asdict(cfg).items()}  # fmt: skip


def check_resumable(cfg: RLConfig) -> None:
    """Refuse a ``--resume`` whose settings differ from the saved run's beyond ``RESUMABLE`` (its checkpoint and
    replay were made under those settings)."""
    path = cfg.output / "config.yaml"
    if not path.exists():
        return
    saved, now = yaml.safe_load(path.read_text()), config_record(cfg)
    changed = [
        f"{k} {saved[k]!r} -> {now[k]!r}" for k in saved if k in now and k not in RESUMABLE and saved[k] != now[k]
    ]
    if changed:
        raise ValueError(f"--resume with other settings than the run in {cfg.output}: {', '.join(changed)}")


class Workspace:
    def __init__(self, cfg: RLConfig):
        self.cfg = cfg
        out = cfg.output
        self.resumed = cfg.resume and (out / "checkpoint.pt").exists()
        if not self.resumed and (out / "eval.csv").exists() and not cfg.resume:
            raise FileExistsError(f"{out} already holds a run; pass --resume to continue it")
        if self.resumed:
            check_resumable(cfg)
        torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        self.spec = spec = RewardSpec(cfg.reward, cfg.alpha, cfg.plus_sparse)
        self.reward_fn, positives = self._reward(spec)
        self.discriminator = None
        if spec.uses_disc:
            from vidreward.rl_finetune.discriminator import OnlineDiscriminator

            self.discriminator = OnlineDiscriminator(cfg.disc_resolution, device=cfg.device,
                                                     grad_penalty=cfg.disc_grad_penalty)  # fmt: skip
        self.env = VecEnv(self._env_spec(), cfg.num_envs)
        if cfg.agent == "sac":
            sac_cfg = SACConfig(critic_layer_norm=cfg.critic_layer_norm, init_temperature=cfg.init_temperature,
                                noise_beta=cfg.noise_beta)  # fmt: skip
            self.agent = SACAgent(self.env.state_dim, self.env.action_dim, sac_cfg, cfg.device, self.rng)
        else:
            self.agent = DrQv2Agent((3 * cfg.frame_stack, cfg.size, cfg.size), self.env.action_dim, DrQv2Config(),
                                    cfg.device)  # fmt: skip
        self.collector = Collector(self.env, self.reward_fn, cfg.horizon, cfg.frame_stack, self.agent.uses_pixels)
        self.render_train = cfg.always_render or self.collector.needs_frames
        side = cfg.size if self.render_train else 0  # sparse/oracle with state SAC store no frames
        self.replay = ReplayBuffer(cfg.steps + cfg.num_envs * cfg.horizon, cfg.num_envs, self.env.state_dim,
                                   self.env.action_dim, (side, side, 3), cfg.horizon)  # fmt: skip
        # deferred scoring: RLConfig refuses it where the base reward scores no frame
        self.relabeller = Relabeller(self.reward_fn, self.replay, self.discriminator, positives, cfg.deferred_scoring)
        out.mkdir(parents=True, exist_ok=True)
        self.train_log, eval_log = CSVLog(out / "train.csv", self.resumed), CSVLog(out / "eval.csv", self.resumed)
        self.evaluator = Evaluator(self.collector, self.agent, self.relabeller.online, cfg.eval_episodes, eval_log)
        self.step = 0  # env steps
        self.updates = 0  # agent gradient updates
        self._pending = 0.0  # updates owed (utd x env steps since learning started)
        self._metrics: dict = {}  # latest losses, logged every log_every steps
        self._t_start, self._step_start = time.time(), 0
        self._bar = None

    def _reward(self, spec: RewardSpec) -> tuple[RewardFunction, np.ndarray | None]:
        """The reward function, and the discriminator's positives (expert frames; VICE: their goal frames)."""
        cfg = self.cfg
        goal, positives = None, None
        if spec.uses_disc or spec.scores_frames:
            if not cfg.expert_shards:
                raise ValueError(f"--reward {cfg.reward} needs --expert-shards with clips of {cfg.task}")
            frames, goal, ends = expert_frames(cfg.expert_shards, cfg.task, cfg.camera, cfg.size)
            hold = cfg.expert_hold
            positives = ExpertPositives(ends, ends) if cfg.reward == "vice" else ExpertPositives(frames, ends, hold)
        if cfg.goal_image is not None:
            goal = goal_image(cfg.goal_image, cfg.size)
        return frozen_reward(spec, goal, cfg.size, cfg.reward_run, cfg.device, cfg.reward_model), positives

    def _env_spec(self) -> EnvSpec:
        c = self.cfg
        return EnvSpec(c.task, c.camera, c.size, c.horizon, c.seed, c.render_size)

    # --- updates ----------------------------------------------------------------------------------------
    def sample_batch(self) -> dict:
        cfg, rb = self.cfg, self.replay
        idx = rb.sample_indices(self.rng, cfg.batch_size, cfg.n_step)
        ret, discount, last = rb.nstep(idx, cfg.n_step, cfg.gamma, self.relabeller.rewards)
        batch = {"state": rb.state[idx], "action": rb.action[idx], "reward": ret, "discount": discount,
                 "next_state": rb.next_state[last]}  # fmt: skip
        batch = {k: torch.as_tensor(v, device=cfg.device, dtype=torch.float32) for k, v in batch.items()}
        if self.agent.uses_pixels:
            batch["pixels"] = torch.as_tensor(rb.stack(idx, cfg.frame_stack), device=cfg.device)
            batch["next_pixels"] = torch.as_tensor(rb.stack(last, cfg.frame_stack, next_obs=True), device=cfg.device)
        return batch

    def update_agent(self) -> None:
        """The gradient updates owed for this vector step (``utd`` per env step); runs while the envs step."""
        if self.step < self.cfg.seed_steps:
            return
        self._pending += self.cfg.utd * self.cfg.num_envs
        while self._pending >= 1:
            self._metrics.update(self.agent.update(self.sample_batch(), self.updates))
            self.updates += 1
            self._pending -= 1

    # --- collection ---------------------------------------------------------------------------------------
    def act(self, obs: dict) -> np.ndarray:
        if self.step < self.cfg.seed_steps:
            return self.rng.uniform(-1, 1, (self.cfg.num_envs, self.env.action_dim)).astype(np.float32)
        return self.agent.act(obs, self.step, False)

    def store(self, tr: Transition) -> bool:
        """Keep a training transition; update D and log on schedule. True once the step budget is spent."""
        cfg, E = self.cfg, self.cfg.num_envs
        self.replay.add(tr.state, tr.action, tr.next_state, tr.next_frame, tr.base, tr.env_reward, tr.success,
                        tr.t, tr.ids)  # fmt: skip
        self.step += E
        if self.discriminator is not None and self.step % cfg.disc_every < E:
            self._metrics.update(self.relabeller.update_discriminator(self.rng, cfg.disc_batch))
        if self._bar is not None:
            self._bar.update(E)
        if self.step % cfg.log_every < E:
            self.log_train()
        return self.step >= cfg.steps

    def start_episodes(self, ids: np.ndarray, frame: np.ndarray | None) -> None:
        self.replay.start_episodes(ids, frame)
        self.agent.start_episodes(len(ids), self.cfg.horizon)

    def train_episode(self) -> None:
        self._metrics = {}
        self.collector.episode(self.act, on_reset=self.start_episodes, during_step=self.update_agent,
                               after_step=self.store, render=self.render_train, defer=self.cfg.deferred_scoring)  # fmt: skip
        t0 = time.perf_counter()
        self.relabeller.score_pending()  # the episode's frames no sampled batch has needed yet
        self.collector.time_total += time.perf_counter() - t0

    def evaluate(self) -> dict:
        """An evaluation; rendered when it is the last (its frames are recorded), when the agent acts on pixels, or
        when the learned return is asked for with a reward computed from frames."""
        cfg, c = self.cfg, self.collector
        render = self.step >= cfg.steps or c.uses_pixels or (cfg.eval_learned_return and c.needs_frames)
        return self.evaluator(self.step, render=render)

    def log_train(self) -> None:
        self.relabeller.score_pending()  # the logged base rewards include this episode's latest frames
        n = self.replay.size
        recent = self.replay.base[max(0, n - self.cfg.log_every) : n]
        elapsed = time.time() - self._t_start
        c = self.collector
        row = {"step": self.step, "steps_per_s": round((self.step - self._step_start) / max(elapsed, 1e-9), 2),
               "reward_time_frac": round((c.time_reward + self.relabeller.time_scoring) / max(c.time_total, 1e-9), 4),
               "base_reward_mean": float(recent.mean()) if len(recent) else math.nan,
               "base_reward_std": float(recent.std()) if len(recent) else math.nan,
               "updates": self.updates, **{k: float(v) for k, v in self._metrics.items()}}  # fmt: skip
        self.train_log.write(row)

    # --- checkpoints --------------------------------------------------------------------------------------
    def save(self) -> None:
        out = self.cfg.output
        self.relabeller.score_pending()  # a saved replay holds no unscored frame
        state = {"agent": self.agent.state_dict(), "step": self.step, "updates": self.updates,
                 "episode_counter": self.collector.episodes, "rng": self.rng.bit_generator.state,
                 "reward_scale": self.reward_fn.scale, "torch_rng": torch.get_rng_state()}  # fmt: skip
        if self.discriminator is not None:
            state["disc"] = self.discriminator.state_dict()
            state["disc_opt"] = self.discriminator.opt.state_dict()
        torch.save(state, out / "checkpoint.pt.tmp")
        self.replay.save(out / "replay.npz")
        os.replace(out / "checkpoint.pt.tmp", out / "checkpoint.pt")

    def load(self) -> None:
        out = self.cfg.output
        state = torch.load(out / "checkpoint.pt", map_location="cpu", weights_only=False)
        self.agent.load_state_dict(state["agent"])
        self.step, self.updates, self.collector.episodes = state["step"], state["updates"], state["episode_counter"]
        self.rng.bit_generator.state = state["rng"]
        self.reward_fn.scale = state["reward_scale"]
        self.collector.calibrated = True
        torch.set_rng_state(state["torch_rng"])
        if self.discriminator is not None:
            self.discriminator.load_state_dict(state["disc"])
            self.discriminator.opt.load_state_dict(state["disc_opt"])
        self.replay.load(out / "replay.npz")
        self.relabeller.scored = self.replay.size  # saved after an episode: every stored frame is scored

    # --- the run ------------------------------------------------------------------------------------------
    def run(self) -> dict:
        cfg, out = self.cfg, self.cfg.output
        (out / "config.yaml").write_text(yaml.safe_dump(config_record(cfg), sort_keys=False))
        if self.resumed:
            self.load()
        self._t_start, self._step_start = time.time(), self.step
        next_eval = (self.step // cfg.eval_every + 1) * cfg.eval_every
        self._bar = tqdm(total=cfg.steps, initial=self.step, desc=f"rl {cfg.task} {cfg.reward}", unit="step",
                         dynamic_ncols=True)  # fmt: skip
        try:
            if self.step == 0:
                self.evaluate()
            while self.step < cfg.steps:
                self.train_episode()
                if self.step >= next_eval or self.step >= cfg.steps:
                    row = self.evaluate()
                    self._bar.set_postfix(success=f"{row['success_rate']:.2f}")
                    next_eval += cfg.eval_every
                    self.save()
        finally:
            self._bar.close()
            self.env.close()
        if not self.evaluator.last:  # resumed at the end: evaluate once more for the recording
            self.env = self.collector.env = VecEnv(self._env_spec(), cfg.num_envs)
            try:
                self.evaluator(self.step)
            finally:
                self.env.close()
        self.write_outputs()
        summary = {"step": self.step, "final_success_rate": self._last_eval_row()}
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def write_outputs(self) -> None:
        cfg = self.cfg
        from vidreward.rl_finetune.outputs import write_episodes_rrd

        episodes = self.evaluator.episodes(cfg.task, cfg.camera)
        write_episodes_rrd(cfg.output / "episodes.rrd", episodes, cfg.camera, cfg.reward)
        if cfg.export_lerobot is not None:
            from vidreward.datasets.lerobot_io import write_lerobot

            write_lerobot(cfg.export_lerobot, ({k: v for k, v in e.items() if k != "learned"} for e in episodes),
                          fps=80, cameras=[cfg.camera], size=cfg.size, repo_id=f"vidreward/rl-{cfg.task}")  # fmt: skip

    def _last_eval_row(self) -> float:
        with (self.cfg.output / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
        return float(rows[-1]["success_rate"]) if rows else math.nan


def run_rl(cfg: RLConfig) -> dict:
    return Workspace(cfg).run()
