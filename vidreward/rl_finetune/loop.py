"""``vidreward rl``: learn a Meta-World policy with a frozen video reward.

The loop alone owns environments, replay, rewards, the online discriminator, evaluation, logging and
checkpoints; agents only ``act`` and ``update``. Outputs in ``OUT``::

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

from vidreward.rl_finetune.drqv2 import DrQv2Agent, DrQv2Config
from vidreward.rl_finetune.envs import EnvSpec, VecEnv
from vidreward.rl_finetune.replay import ReplayBuffer
from vidreward.rl_finetune.rewards import MODEL_REWARDS, RewardFunction, RewardSpec
from vidreward.rl_finetune.sac import SACAgent, SACConfig

log = logging.getLogger(__name__)
AGENTS = ("sac", "drqv2")


@dataclass
class RLConfig:
    task: str  # Meta-World v3 task, e.g. drawer-open-v3
    reward: str  # see vidreward.rl_finetune.rewards.REWARDS
    output: Path
    reward_run: Path | None = None  # a `vidreward train` run folder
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
    frame_stack: int = 3  # DrQ-v2 only
    alpha: float = 0.5  # Rank2Reward Eq. 5 weight
    plus_sparse: bool = False  # HOLD: add the sparse success reward
    disc_every: int = 50  # env steps between online discriminator updates
    disc_batch: int = 128
    disc_resolution: int = 32  # the online D sees frames downsampled to this size (relabelling cost)
    eval_every: int = 1500  # env steps between evaluations (at episode boundaries)
    eval_episodes: int = 4
    log_every: int = 500
    device: str = "cpu"
    threads: int = 1  # torch threads in the learner (env workers use one each)
    export_lerobot: Path | None = None  # write the last evaluation's episodes as a LeRobot dataset
    resume: bool = False

    def __post_init__(self) -> None:
        self.output = Path(self.output)
        RewardSpec(self.reward)  # validates the name
        if self.agent not in AGENTS:
            raise ValueError(f"--agent must be one of {', '.join(AGENTS)}, got {self.agent!r}")
        if self.steps < 1 or self.num_envs < 1 or self.horizon < 2:
            raise ValueError("--steps, --num-envs must be positive and --horizon at least 2")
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
        if self.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError("--device cuda asked for, but no CUDA device is available")
        if self.agent == "drqv2" and self.n_step == 1:
            self.n_step = 3


def expert_frames(
    shard_dirs: list[Path], task: str, camera: str, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The task's expert clips seen from ``camera``: all their frames, the goal frame (last frame of a clip
    not trained on, un-jittered where there is one), and each clip's last two frames (VICE's goal states).
    Where un-jittered clips exist, only they are returned: the policy is rendered from the named camera, and
    an expert-vs-policy discriminator must not be able to tell them apart by the viewpoint."""
    from vidreward.datasets.image import resize_frames
    from vidreward.datasets.shards import FrameShards

    clips = []  # (jitter, not-held-out, clip_id, frames)
    for d in shard_dirs:
        shards = FrameShards(d)
        df = shards.clips
        if "task" not in df:
            raise ValueError(f"{d}/manifest.parquet has no task column; cannot select expert clips of {task}")
        sel = df[(df["task"] == task) & ((df["camera"] == camera) if "camera" in df else True)]
        for _, row in sel.iterrows():
            jitter = float(row["jitter"]) if "jitter" in row and row["jitter"] == row["jitter"] else 0.0
            held_out = row["split"] in ("validation", "val", "test")  # not trained on
            clips.append((jitter, 0 if held_out else 1, row["clip_id"], resize_frames(shards.frames(row["clip_id"]), size)))
    if not clips:
        raise ValueError(f"no expert clips of task {task} from camera {camera} in {', '.join(map(str, shard_dirs))}")
    canonical = [c for c in clips if c[0] == 0]
    clips = canonical or clips
    goal = sorted(clips, key=lambda c: c[:3])[0][3][-1]
    return np.concatenate([c[3] for c in clips]), goal, np.concatenate([c[3][-2:] for c in clips])


class CSVLog:
    def __init__(self, path: Path, resume: bool):
        self.path, self.fields = path, None
        if resume and path.exists():
            with path.open() as f:
                self.fields = csv.DictReader(f).fieldnames
        elif path.exists():
            path.unlink()

    def write(self, row: dict) -> None:
        new = [k for k in row if k not in (self.fields or [])]
        if new:  # first row, or a metric that appears later (e.g. losses once updates start)
            old = []
            if self.fields is not None:
                with self.path.open() as f:
                    old = list(csv.DictReader(f))
            self.fields = [*(self.fields or []), *new]
            with self.path.open("w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=self.fields)
                w.writeheader()
                w.writerows(old)
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.fields).writerow(row)


class Trainer:
    def __init__(self, cfg: RLConfig):
        self.cfg = cfg
        torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)
        self.rng = np.random.default_rng(cfg.seed)
        spec = RewardSpec(cfg.reward, cfg.alpha, cfg.plus_sparse)
        self.spec = spec
        need_expert = spec.uses_disc or spec.uses_model or cfg.reward == "pixel"
        self.expert, self.goal = None, None
        if need_expert:
            if not cfg.expert_shards:
                raise ValueError(f"--reward {cfg.reward} needs --expert-shards with clips of {cfg.task}")
            self.expert, self.goal, self.expert_ends = expert_frames(cfg.expert_shards, cfg.task, cfg.camera, cfg.size)
        if cfg.goal_image is not None:
            import cv2

            img = cv2.imread(str(cfg.goal_image))
            if img is None:
                raise ValueError(f"cannot read --goal-image {cfg.goal_image}")
            from vidreward.datasets.image import resize_frames, shard_frame

            self.goal = resize_frames(shard_frame(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), cfg.size)[None], cfg.size)[0]
        model = None
        if spec.uses_model:
            from vidreward.models import load_reward

            model = load_reward(Path(cfg.reward_run) / MODEL_REWARDS[cfg.reward], device=cfg.device)
        pixel = None
        if cfg.reward == "pixel":
            from vidreward.eval.baselines import PixelDistance

            pixel = PixelDistance(cfg.size)
        self.reward_fn = RewardFunction(spec, model, self.goal, pixel)
        self.disc = None
        if spec.uses_disc:
            from vidreward.rl_finetune.discriminator import OnlineDiscriminator

            self.disc = OnlineDiscriminator(cfg.disc_resolution, device=cfg.device)
            # VICE: the positives are the expert goal frames only (last frame of each clip ~ goal states).
            self.disc_positives = self.expert if cfg.reward != "vice" else self.expert_ends
        self.env = VecEnv(EnvSpec(cfg.task, cfg.camera, cfg.size, cfg.horizon, cfg.seed, cfg.render_size), cfg.num_envs)
        E = cfg.num_envs
        if cfg.agent == "sac":
            self.agent = SACAgent(self.env.state_dim, self.env.action_dim, SACConfig(), cfg.device)
        else:
            self.agent = DrQv2Agent((3 * cfg.frame_stack, cfg.size, cfg.size), self.env.action_dim, DrQv2Config(),
                                    cfg.device)  # fmt: skip
        cap = cfg.steps + E * cfg.horizon
        self.replay = ReplayBuffer(
            cap, E, self.env.state_dim, self.env.action_dim, (cfg.size, cfg.size, 3), cfg.horizon
        )
        self.step = 0  # env steps
        self.updates = 0
        self.episode_counter = 0
        self.last_eval: list[dict] = []
        self._calibrated = False
        self._logit_cache, self._logit_version = np.zeros(0, np.float32), -1

    # ------------------------------------------------------------------------------------------------
    def disc_logits(self, idx: np.ndarray) -> np.ndarray:
        """D's logits of replay frames ``idx``, cached per discriminator version: a frame is scored at most
        once between two D updates (the same frame is sampled many times by n-step returns and batches)."""
        if self._logit_version != self.disc.updates or len(self._logit_cache) < self.replay.capacity:
            self._logit_cache = np.full(self.replay.capacity, np.nan, np.float32)
            self._logit_version = self.disc.updates
        cache = self._logit_cache
        flat = np.asarray(idx).ravel()
        todo = np.unique(flat[np.isnan(cache[flat])])
        if len(todo):
            cache[todo] = self.disc.logit(self.replay.next_frame[todo])
        return cache[idx]

    def rewards_at(self, idx: np.ndarray) -> np.ndarray:
        base = self.replay.base[idx]
        logit = self.disc_logits(idx) if self.disc is not None else None
        return self.reward_fn.total(base, logit)

    def sample_batch(self) -> dict:
        cfg, rb = self.cfg, self.replay
        idx = rb.sample_indices(self.rng, cfg.batch_size, cfg.n_step)
        ret, disc, last = rb.nstep(idx, cfg.n_step, cfg.gamma, self.rewards_at)
        dev = cfg.device
        batch = {"state": rb.state[idx], "action": rb.action[idx], "reward": ret, "discount": disc,
                 "next_state": rb.next_state[last]}  # fmt: skip
        batch = {k: torch.as_tensor(v, device=dev, dtype=torch.float32) for k, v in batch.items()}
        if self.agent.uses_pixels:
            batch["pixels"] = torch.as_tensor(rb.stack(idx, cfg.frame_stack), device=dev)
            batch["next_pixels"] = torch.as_tensor(rb.stack(last, cfg.frame_stack, next_obs=True), device=dev)
        return batch

    def obs(self, state: np.ndarray, stack: list[np.ndarray]) -> dict:
        out = {"state": state}
        if self.agent.uses_pixels:
            out["pixels"] = np.concatenate(stack[-self.cfg.frame_stack :], axis=-1).transpose(0, 3, 1, 2)
        return out

    def update_disc(self) -> dict:
        n = self.cfg.disc_batch
        pos = self.disc_positives[self.rng.integers(0, len(self.disc_positives), n)]
        neg = self.replay.next_frame[self.rng.integers(0, self.replay.size, n)]
        return self.disc.update(pos, neg)

    # ------------------------------------------------------------------------------------------------
    def run_episode(self, eval_mode: bool, record: bool = False, bar=None) -> dict:
        cfg, E = self.cfg, self.cfg.num_envs
        state, frame = self.env.reset()
        ids = np.arange(self.episode_counter, self.episode_counter + E)
        self.episode_counter += E
        if not eval_mode:
            self.replay.start_episodes(list(ids), frame)
        stack = [frame] * cfg.frame_stack
        if not self._calibrated:  # HOLD's T, from the first reset frames
            self.reward_fn.calibrate(frame)
            self._calibrated = True
        ret_env, ret_learned = np.zeros(E), np.zeros(E)
        success = np.zeros(E, bool)
        rec = {"states": [state], "frames": [frame], "actions": [], "env_reward": [], "learned": [], "success": []}
        t_reward = t_total = 0.0
        metrics: dict = {}
        for t in range(cfg.horizon):
            t0 = time.perf_counter()
            if not eval_mode and self.step < cfg.seed_steps:
                action = self.rng.uniform(-1, 1, (E, self.env.action_dim)).astype(np.float32)
            else:
                action = self.agent.act(self.obs(state, stack), self.step, eval_mode)
            self.env.step_async(action)
            if not eval_mode and self.step >= cfg.seed_steps:
                # Gradient updates run while the envs simulate and render this step.
                self._pending += cfg.utd * E
                while self._pending >= 1:
                    metrics.update(self.agent.update(self.sample_batch(), self.updates))
                    self.updates += 1
                    self._pending -= 1
            next_state, env_r, succ, next_frame = self.env.step_wait()
            t1 = time.perf_counter()
            base = self.reward_fn.base(next_frame, env_r, succ, start=frame)  # frame: the reset frames (s_0)
            t_reward += time.perf_counter() - t1
            success |= succ
            ret_env += env_r
            if eval_mode:
                logit = self.disc.logit(next_frame) if self.disc is not None else None
                learned = self.reward_fn.total(base, logit)
                ret_learned += learned
                if record:
                    for k, v in (("states", next_state), ("frames", next_frame), ("actions", action),
                                 ("env_reward", env_r), ("learned", learned), ("success", succ)):  # fmt: skip
                        rec[k].append(v)
            else:
                self.replay.add(state, action, next_state, next_frame, base, env_r, succ, t, ids)
                self.step += E
                if self.disc is not None and self.step % cfg.disc_every < E:
                    metrics.update(self.update_disc())
                if bar is not None:
                    bar.update(E)
                if self.step % cfg.log_every < E:
                    self._log_train(metrics)
                if self.step >= cfg.steps:
                    t_total += time.perf_counter() - t0
                    break
            state, stack = next_state, stack[1:] + [next_frame]
            t_total += time.perf_counter() - t0
        self._t_reward += t_reward
        self._t_total += t_total
        return {"success": success, "ret_env": ret_env, "ret_learned": ret_learned, "record": rec}

    def _log_train(self, metrics: dict) -> None:
        n = self.replay.size
        recent = self.replay.base[max(0, n - self.cfg.log_every) : n]
        elapsed = time.time() - self._t_start
        row = {"step": self.step, "steps_per_s": round((self.step - self._step_start) / max(elapsed, 1e-9), 2),
               "reward_time_frac": round(self._t_reward / max(self._t_total, 1e-9), 4),
               "base_reward_mean": float(recent.mean()) if len(recent) else math.nan,
               "base_reward_std": float(recent.std()) if len(recent) else math.nan,
               "updates": self.updates, **{k: float(v) for k, v in metrics.items()}}  # fmt: skip
        self.train_log.write(row)

    def evaluate(self) -> dict:
        rounds = math.ceil(self.cfg.eval_episodes / self.cfg.num_envs)
        results = [self.run_episode(eval_mode=True, record=True) for _ in range(rounds)]
        succ = np.concatenate([r["success"] for r in results])[: self.cfg.eval_episodes]
        row = {"step": self.step, "success_rate": float(succ.mean()),
               "return_env": float(np.concatenate([r["ret_env"] for r in results]).mean()),
               "return_learned": float(np.concatenate([r["ret_learned"] for r in results]).mean()),
               "episodes": len(succ)}  # fmt: skip
        self.eval_log.write(row)
        self.last_eval = results
        return row

    # ------------------------------------------------------------------------------------------------
    def save(self) -> None:
        out = self.cfg.output
        state = {"agent": self.agent.state_dict(), "step": self.step, "updates": self.updates,
                 "episode_counter": self.episode_counter, "rng": self.rng.bit_generator.state,
                 "reward_scale": self.reward_fn.scale, "torch_rng": torch.get_rng_state()}  # fmt: skip
        if self.disc is not None:
            state["disc"] = self.disc.state_dict()
            state["disc_opt"] = self.disc.opt.state_dict()
        torch.save(state, out / "checkpoint.pt.tmp")
        rb, n = self.replay, self.replay.size
        np.savez(out / "replay.tmp.npz", state=rb.state[:n], next_state=rb.next_state[:n], action=rb.action[:n],
                 base=rb.base[:n], env_reward=rb.env_reward[:n], success=rb.success[:n], t=rb.t[:n],
                 next_frame=rb.next_frame[:n], episode=rb.episode[:n],
                 reset_ids=np.array(list(rb.reset_frames), np.int64),
                 reset_frames=np.stack(list(rb.reset_frames.values())) if rb.reset_frames else np.zeros((0,)))  # fmt: skip
        os.replace(out / "replay.tmp.npz", out / "replay.npz")
        os.replace(out / "checkpoint.pt.tmp", out / "checkpoint.pt")

    def load(self) -> None:
        out = self.cfg.output
        state = torch.load(out / "checkpoint.pt", map_location="cpu", weights_only=False)
        self.agent.load_state_dict(state["agent"])
        self.step, self.updates, self.episode_counter = state["step"], state["updates"], state["episode_counter"]
        self.rng.bit_generator.state = state["rng"]
        self.reward_fn.scale = state["reward_scale"]
        self._calibrated = True
        torch.set_rng_state(state["torch_rng"])
        if self.disc is not None:
            self.disc.load_state_dict(state["disc"])
            self.disc.opt.load_state_dict(state["disc_opt"])
        data = np.load(out / "replay.npz")
        rb, n = self.replay, len(data["t"])
        for k in ("state", "next_state", "action", "base", "env_reward", "success", "t", "next_frame", "episode"):
            getattr(rb, k)[:n] = data[k]
        rb.size = n
        rb.reset_frames = {int(i): f for i, f in zip(data["reset_ids"], data["reset_frames"])}

    def run(self) -> dict:
        cfg, out = self.cfg, self.cfg.output
        out.mkdir(parents=True, exist_ok=True)
        resumed = cfg.resume and (out / "checkpoint.pt").exists()
        if not resumed and (out / "eval.csv").exists() and not cfg.resume:
            raise FileExistsError(f"{out} already holds a run; pass --resume to continue it")
        (out / "config.yaml").write_text(yaml.safe_dump({k: str(v) if isinstance(v, Path) else
                                                         ([str(x) for x in v] if isinstance(v, list) else v)
                                                         for k, v in asdict(cfg).items()}, sort_keys=False))  # fmt: skip
        self.train_log, self.eval_log = CSVLog(out / "train.csv", resumed), CSVLog(out / "eval.csv", resumed)
        if resumed:
            self.load()
        self._pending, self._t_reward, self._t_total = 0.0, 0.0, 0.0
        self._t_start, self._step_start = time.time(), self.step
        next_eval = (self.step // cfg.eval_every + 1) * cfg.eval_every
        bar = tqdm(
            total=cfg.steps, initial=self.step, desc=f"rl {cfg.task} {cfg.reward}", unit="step", dynamic_ncols=True
        )
        try:
            if self.step == 0:
                self.evaluate()
            while self.step < cfg.steps:
                self.run_episode(eval_mode=False, bar=bar)
                if self.step >= next_eval or self.step >= cfg.steps:
                    row = self.evaluate()
                    bar.set_postfix(success=f"{row['success_rate']:.2f}")
                    next_eval += cfg.eval_every
                    self.save()
        finally:
            bar.close()
            self.env.close()
        if not self.last_eval:
            self.env = VecEnv(EnvSpec(cfg.task, cfg.camera, cfg.size, cfg.horizon, cfg.seed, cfg.render_size), cfg.num_envs)
            try:
                self.evaluate()
            finally:
                self.env.close()
        episodes = self.eval_episodes()
        from vidreward.rl_finetune.outputs import write_episodes_rrd

        write_episodes_rrd(out / "episodes.rrd", episodes, cfg.camera, cfg.reward)
        if cfg.export_lerobot is not None:
            from vidreward.datasets.lerobot_io import write_lerobot

            write_lerobot(cfg.export_lerobot, ({k: v for k, v in e.items() if k != "learned"} for e in episodes),
                          fps=80, cameras=[cfg.camera], size=cfg.size, repo_id=f"vidreward/rl-{cfg.task}")  # fmt: skip
        summary = {"step": self.step, "final_success_rate": self._last_eval_row()}
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
        return summary

    def _last_eval_row(self) -> float:
        with (self.cfg.output / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
        return float(rows[-1]["success_rate"]) if rows else math.nan

    def eval_episodes(self) -> list[dict]:
        """The last evaluation's episodes, one dict per episode (LeRobot/Rerun layout)."""
        eps = []
        for res in self.last_eval:
            rec = res["record"]
            for e in range(self.cfg.num_envs):
                eps.append({
                    "states": np.stack([s[e] for s in rec["states"]]),
                    "actions": np.stack([a[e] for a in rec["actions"]]),
                    "rewards": np.array([r[e] for r in rec["env_reward"]], np.float32),
                    "learned": np.array([r[e] for r in rec["learned"]], np.float32),
                    "successes": np.array([s[e] for s in rec["success"]], bool),
                    f"frames_{self.cfg.camera}": np.stack([f[e] for f in rec["frames"]]),
                    "task": self.cfg.task,
                })  # fmt: skip
        return eps[: self.cfg.eval_episodes]


def run_rl(cfg: RLConfig) -> dict:
    return Trainer(cfg).run()
