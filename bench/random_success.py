"""How often do untrained policies succeed on each Meta-World task? A cheap filter for issue 11's calibration.

A sparse reward can only teach what exploration finds: SAC sees a success signal only after some episode
succeeds by chance. Two chance policies, no rendering, the RL stage's horizon and seeding:

- ``uniform``: i.i.d. uniform actions in [-1, 1]^4 every step (SAC's warm-up steps);
- ``constant``: one uniform action drawn per episode and held, plus N(0, 0.3) noise per step (an untrained
  tanh-Gaussian actor is close to this: its mean barely depends on the state, so the arm drifts one way).

``--noise-colors`` adds two more that differ only in time correlation: ``tanh(eps_t)`` with ``eps`` white
N(0, 1) (``white``) or a 1/f process with the same N(0, 1) marginal, drawn per episode (``pink``, what
``vidreward rl --noise-beta 1`` explores with).

A task is a calibration candidate when chance success is rare but not zero (1-20 % of episodes): `sparse` then
gets a foothold and a better reward has room above it. Prints a markdown table (and writes it with --output).

    .venv/bin/python bench/random_success.py --episodes 20 --output docs/results/rl-calibration/random_success.md
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from pink import ColoredNoiseProcess  # noqa: E402

from vidreward.datasets.metaworld_render import make_env  # noqa: E402

POLICIES = ("uniform", "constant")
COLORS = ("white", "pink")


def all_tasks() -> list[str]:
    import metaworld

    return sorted(metaworld.ALL_V3_ENVIRONMENTS)


def chance_success(task: str, policy: str, episodes: int, horizon: int, seed: int) -> float:
    """Share of ``episodes`` in which ``info["success"]`` is set at any of ``horizon`` steps."""
    env = make_env(task, seed, max_episode_steps=horizon + 1)
    rng = np.random.default_rng(seed)
    wins = 0
    try:
        for ep in range(episodes):
            env.reset(seed=seed + ep)
            held = rng.uniform(-1, 1, 4)
            pink = ColoredNoiseProcess(1.0, (4, horizon), rng=rng) if policy == "pink" else None
            for _ in range(horizon):
                if policy == "uniform":
                    action = rng.uniform(-1, 1, 4)
                elif policy == "constant":
                    action = np.clip(held + rng.normal(0, 0.3, 4), -1, 1)
                else:
                    action = np.tanh(rng.normal(0, 1, 4) if pink is None else pink.sample())
                _, _, _, _, info = env.step(action.astype(np.float32))
                if info["success"]:
                    wins += 1
                    break
    finally:
        env.close()
    return wins / episodes


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", default=None, help="comma-separated Meta-World v3 tasks (default: all of them)")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--horizon", type=int, default=150, help="the RL stage's episode length")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", type=Path, default=None)
    p.add_argument("--noise-colors", action="store_true", help="also tanh of white and of pink N(0, 1) noise")
    a = p.parse_args()
    if a.episodes < 1 or a.horizon < 1:
        p.error(f"--episodes and --horizon must be at least 1, got {a.episodes}, {a.horizon}")
    tasks = a.tasks.split(",") if a.tasks else all_tasks()
    unknown = sorted(set(tasks) - set(all_tasks()))
    if unknown:
        p.error(f"unknown Meta-World v3 task(s): {', '.join(unknown)}")
    lines = [
        f"Chance success per Meta-World task: share of {a.episodes} episodes (horizon {a.horizon}, seed {a.seed}) with a "
        "success at any step.",
        "",
    ]
    policies = POLICIES + (COLORS if a.noise_colors else ())
    names = ["uniform", "constant + noise"] + (["tanh(white)", "tanh(pink)"] if a.noise_colors else [])
    lines += ["| task | " + " | ".join(names) + " | candidate |", "|---|" + "---|" * (len(names) + 1)]
    t0 = time.time()
    for i, task in enumerate(tasks):
        rates = [chance_success(task, pol, a.episodes, a.horizon, a.seed) for pol in policies]
        best = max(rates)
        mark = "yes" if 0 < best <= 0.2 else ("too easy" if best > 0.2 else "")
        lines.append(f"| {task} | " + " | ".join(f"{r:.2f}" for r in rates) + f" | {mark} |")
        print(f"[{i + 1}/{len(tasks)} {time.time() - t0:.0f}s] {lines[-1]}", file=sys.stderr, flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if a.output:
        a.output.parent.mkdir(parents=True, exist_ok=True)
        a.output.write_text(text)


if __name__ == "__main__":
    main()
