"""Off-expert states without an RL run: Meta-World's scripted expert with Gaussian action noise, and uniform actions.

``bench/reward_alignment.py`` found the learned rewards anti-correlated with the task's dense reward on the states
RL policies visit on a task they never trained on, while offline eval on expert clips did not show it. Those
buffers cost an RL run each (12-20 min here). This script makes states of the same kind in a minute or two: each
episode plays the expert with per-step action noise N(0, sigma^2) (clipped to [-1, 1]; sigma cycles over
``--noise``; ``random``: uniform actions as in SAC's warm-up; ``drift``: one uniform action drawn per episode and
held, plus N(0, 0.3) per step, as an untrained actor whose mean barely depends on the state sends the arm one way to
the edge of the workspace; ``park``: the hand moved to a uniform point of ``PARK_BOX`` and held there, the task
left undone unless the path does it, which asks whether a reward ranks arm poses the way the task does), so the
episodes range from expert to aimless, and the dense reward varies both across and within them. The frames come
through the RL stage's own ``VecEnv`` (same camera, size and JPEG round trip as the frames a policy is rewarded on)
and are written as an RL run folder (``replay.npz`` + ``config.yaml``) that ``reward_alignment.py`` scores like any other::

    MUJOCO_GL=egl .venv/bin/python bench/perturbed_rollouts.py --tasks drawer-close-v3,faucet-close-v3 \\
        --output bench/results/perturbed --expert-shards data/shards,data/shards-eval
    MUJOCO_GL=egl .venv/bin/python bench/reward_alignment.py bench/results/perturbed/*/ --output OUT

Each ``OUT/<task>/`` also holds ``episodes.csv``: per episode its noise level, dense return and success.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from vidreward.datasets.metaworld_render import expert_policy  # noqa: E402
from vidreward.rl_finetune.envs import EnvSpec, VecEnv  # noqa: E402
from vidreward.rl_finetune.replay import ReplayBuffer  # noqa: E402

AIMLESS = ("random", "drift", "park")  # noise levels that ignore the expert
PARK_BOX = ((-0.5, 0.4, 0.05), (0.5, 0.95, 0.45))  # where "park" sends the hand (m): about the arm's reach
PARK_GAIN = 10.0  # action per metre of error: full speed (1 cm a step) until 10 cm away, then slowing


def parse_noise(text: str) -> list[float | str]:
    """``"0,0.5,random"`` -> ``[0.0, 0.5, "random"]``; one line naming a bad entry."""
    out = []
    for x in text.split(","):
        if x in AIMLESS:
            out.append(x)
            continue
        try:
            v = float(x)
        except ValueError:
            raise ValueError(f"--noise: {x!r} is neither a number nor one of {', '.join(AIMLESS)}") from None
        if v < 0:
            raise ValueError(f"--noise: {x!r} is negative")
        out.append(v)
    return out


def act(policies: list, obs: np.ndarray, noise: float | str, rng: np.random.Generator,
        held: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """One action per env: the expert's plus N(0, noise^2), uniform for ``"random"``, ``held`` (E, 4) plus
    N(0, 0.3^2) for ``"drift"``, or for ``"park"`` a move of the hand (``obs[:, :3]``) to the point ``held[:, :3]``
    and a hold there, gripper open; clipped to [-1, 1]."""
    if noise == "park":
        move = np.clip(PARK_GAIN * (held[:, :3] - obs[:, :3]), -1, 1)
        return np.concatenate([move, -np.ones((len(obs), 1))], 1).astype(np.float32)
    if noise == "random":
        return rng.uniform(-1, 1, (len(obs), 4)).astype(np.float32)
    if noise == "drift":
        return np.clip(held + rng.normal(0, 0.3, held.shape), -1, 1).astype(np.float32)
    a = np.stack([np.clip(p.get_action(o), -1, 1) for p, o in zip(policies, obs)])
    return np.clip(a + rng.normal(0, noise, a.shape), -1, 1).astype(np.float32) if noise else a.astype(np.float32)


def rollouts(
    task: str, noise: list, episodes: int, seed: int, spec_kw: dict, out: Path, expert_shards: list[str]
) -> None:
    """``episodes`` per noise level (a multiple of the env count), written to ``out`` as an RL run folder."""
    spec = EnvSpec(task=task, seed=seed, **spec_kw)
    rng = np.random.default_rng(seed)
    with VecEnv(spec, num_envs=2) as env:
        E = env.num_envs
        per_level = -(-episodes // E)
        n = per_level * E * len(noise) * spec.horizon
        buf = ReplayBuffer(n, E, env.state_dim, env.action_dim, (spec.size, spec.size, 3), spec.horizon)
        policies = [expert_policy(task) for _ in range(E)]
        rows, ep = [], 0
        bar = tqdm(total=per_level * len(noise), desc=task, unit="ep pair", dynamic_ncols=True)
        for level in noise:
            for _ in range(per_level):
                state, frame = env.reset()
                ids = np.arange(ep, ep + E)
                ep += E
                buf.start_episodes(ids.tolist(), frame)
                ret, succ = np.zeros(E), np.zeros(E, bool)
                held = rng.uniform(*PARK_BOX, (E, 3)) if level == "park" else rng.uniform(-1, 1, (E, 4))
                for t in range(spec.horizon):
                    action = act(policies, state, level, rng, held)
                    nxt, env_r, success, next_frame = env.step(action)
                    buf.add(state, action, nxt, next_frame, env_r, env_r, success, t, ids)
                    ret, succ, state = ret + env_r, succ | success, nxt
                rows += [{"episode": int(i), "noise": level, "return": round(float(r), 2), "success": int(s)}
                         for i, r, s in zip(ids, ret, succ)]  # fmt: skip
                bar.update()
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    buf.save(out / "replay.npz")
    cfg = {"task": task, "reward": "perturbed_expert", "seed": seed, "camera": spec.camera, "size": spec.size,
           "horizon": spec.horizon, "noise": [str(x) for x in noise], "episodes_per_noise": per_level * E,
           "expert_shards": expert_shards, "reward_run": None}  # fmt: skip
    (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    with (out / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for level in noise:
        r = [x for x in rows if x["noise"] == level]
        print(f"{task} noise {level}: success {np.mean([x['success'] for x in r]):.2f}, "
              f"dense return {np.mean([x['return'] for x in r]):.0f}", flush=True)  # fmt: skip


def main() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    warnings.filterwarnings("ignore", message="Constant", module="metaworld.policies.policy")  # every expert step
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", required=True, help="comma-separated Meta-World v3 tasks with a scripted expert")
    ap.add_argument(
        "--noise", default="0,0.3,0.6,1.0,random,drift", help="per-episode action noise levels (std), cycled"
    )
    ap.add_argument("--episodes", type=int, default=8, help="episodes per noise level (rounded up to the 2 envs)")
    ap.add_argument(
        "--seed", type=int, default=500, help="env seeds start here (RL runs use seeds 0-2 and up to +1000)"
    )
    ap.add_argument("--camera", default="corner")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--horizon", type=int, default=150)
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval",
                    help="comma-separated; recorded for reward_alignment.py (goal frame)")  # fmt: skip
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    try:
        noise = parse_noise(a.noise)
    except ValueError as e:
        ap.error(str(e))
    if a.episodes < 1:
        ap.error("--episodes must be positive")
    if a.size < 16:
        ap.error(f"--size must be at least 16, got {a.size}")
    spec_kw = {"camera": a.camera, "size": a.size, "horizon": a.horizon}
    tasks = a.tasks.split(",")
    try:
        EnvSpec(task=tasks[0], **spec_kw)
        for task in tasks:
            expert_policy(task)
    except ValueError as e:
        ap.error(str(e))
    for task in tasks:
        rollouts(task, noise, a.episodes, a.seed, spec_kw, a.output / task, a.expert_shards.split(","))


if __name__ == "__main__":
    main()
