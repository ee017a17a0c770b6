"""What did a finished RL run's reward pay for? Its replay, window by window, scored as its relabelling scores it.

A ``vidreward rl`` run folder keeps every transition it collected (``replay.npz``: frames, the stored base reward,
the success flag, Meta-World's dense reward) and, for rewards with an online discriminator, ``D``'s last weights
(``checkpoint.pt``). This script scores every replay frame with that ``D`` in the run's own reward form
(``RewardFunction.total``: the stored base plus the D term, exactly what ``Relabeller.rewards`` gives a sampled
batch) and reports, per window of collection steps, the mean reward on frames where the task is done (``success``)
and where it is not, and their gap. A reward whose gap is near zero, or negative, does not pay the policy for the
task; a gap that shrinks while the policy's success falls points at the reward, not the learner.

The D term is that of the **last** D (the checkpoint keeps no earlier one), so early windows are scored by a D that
had seen later data than the policy trained on then; the base term is the run's own, stored at collection.

    .venv/bin/python bench/replay_rewards.py bench/results/rl-work/rl-pink/coffee-button-v3/gail-hold0.5-gp10/seed0 \\
        bench/results/rl-work/rl-pink/door-close-v3/gail-hold0.5-gp10/seed0 --output docs/results/replay-rewards

Writes ``OUTPUT/windows.csv`` (one row per run and window) and ``OUTPUT/windows.md`` (one table per run).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

FIELDS = ("run", "task", "reward", "window_start", "window_end", "frames", "success_share", "success_episodes",
          "episodes", "base_success", "base_failure", "d_term_success", "d_term_failure", "reward_success",
          "reward_failure", "reward_gap", "dense_success", "dense_failure")  # fmt: skip


def load_run(folder: Path):
    """The run's settings, replay arrays, ``RewardSpec`` and last D (None for a reward without one)."""
    import torch
    import yaml

    from vidreward.rl_finetune.discriminator import OnlineDiscriminator
    from vidreward.rl_finetune.rewards import RewardSpec

    for name in ("config.yaml", "replay.npz"):
        if not (folder / name).exists():
            raise FileNotFoundError(f"{folder}: no {name}; give the output folder of a vidreward rl run")
    cfg = yaml.safe_load((folder / "config.yaml").read_text())
    replay = dict(np.load(folder / "replay.npz"))
    spec = RewardSpec(cfg["reward"], cfg.get("alpha", 0.5), cfg.get("plus_sparse", False))
    disc = None
    if spec.uses_disc:
        if not (folder / "checkpoint.pt").exists():
            raise FileNotFoundError(
                f"{folder}: --reward {spec.name} has an online D but the run keeps no checkpoint.pt"
            )
        state = torch.load(folder / "checkpoint.pt", map_location="cpu", weights_only=False)
        disc = OnlineDiscriminator(cfg["disc_resolution"], grad_penalty=cfg.get("disc_grad_penalty", 0.0))
        disc.load_state_dict(state["disc"])
    return cfg, replay, spec, disc


def d_logits(disc, frames: np.ndarray, batch: int = 512) -> np.ndarray:
    return np.concatenate([disc.logit(frames[i : i + batch]) for i in range(0, len(frames), batch)])


def mean_or_nan(x: np.ndarray) -> float:
    return float(x.mean()) if len(x) else float("nan")


def score(replay: dict, spec, disc) -> tuple[np.ndarray, np.ndarray]:
    """Every replay frame's D term and reward: the stored base plus the D term, what ``Relabeller.rewards`` gives a
    sampled batch (``RewardFunction.total``)."""
    from vidreward.rl_finetune.rewards import disc_term

    base = replay["base"]
    term = disc_term(spec, d_logits(disc, replay["next_frame"])) if disc is not None else np.zeros_like(base)
    return term, base + term


def windows(cfg: dict, replay: dict, spec, term: np.ndarray, total: np.ndarray, window: int) -> list[dict]:
    """One row per ``window`` collection steps of the replay (transitions are stored in collection order)."""
    base, succ, dense, episode = replay["base"], replay["success"], replay["env_reward"], replay["episode"]
    rows = []
    for lo in range(0, len(base), window):
        s = slice(lo, min(lo + window, len(base)))
        ok, eps = succ[s], episode[s]
        done_eps = set(eps[ok].tolist())
        rows.append({
            "task": cfg["task"], "reward": spec.name, "window_start": lo, "window_end": s.stop, "frames": s.stop - lo,
            "success_share": float(ok.mean()), "success_episodes": len(done_eps), "episodes": len(set(eps.tolist())),
            "base_success": mean_or_nan(base[s][ok]), "base_failure": mean_or_nan(base[s][~ok]),
            "d_term_success": mean_or_nan(term[s][ok]), "d_term_failure": mean_or_nan(term[s][~ok]),
            "reward_success": mean_or_nan(total[s][ok]), "reward_failure": mean_or_nan(total[s][~ok]),
            "dense_success": mean_or_nan(dense[s][ok]), "dense_failure": mean_or_nan(dense[s][~ok]),
        })  # fmt: skip
        rows[-1]["reward_gap"] = rows[-1]["reward_success"] - rows[-1]["reward_failure"]
    return rows


def fmt(x: float) -> str:
    return "—" if np.isnan(x) else f"{x:.3f}"


def table(name: str, cfg: dict, rows: list[dict]) -> list[str]:
    flags = f"hold {cfg.get('expert_hold', 0.0)}, grad penalty {cfg.get('disc_grad_penalty', 0.0)}"
    flags += ", + sparse" if cfg.get("plus_sparse") else ""
    out = [f"### {name}", "", f"`{cfg['task']}`, `--reward {cfg['reward']}` ({flags}), seed {cfg['seed']}", "",
           "| steps | success share (episodes) | reward on success | reward on failure | gap | D term success / "
           "failure | base success / failure | dense success / failure |", "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in rows:
        out.append(
            f"| {r['window_start']}–{r['window_end']} | {r['success_share']:.2f} ({r['success_episodes']}/"
            f"{r['episodes']}) | {fmt(r['reward_success'])} | {fmt(r['reward_failure'])} | {fmt(r['reward_gap'])} | "
            f"{fmt(r['d_term_success'])} / {fmt(r['d_term_failure'])} | {fmt(r['base_success'])} / "
            f"{fmt(r['base_failure'])} | {fmt(r['dense_success'])} / {fmt(r['dense_failure'])} |"
        )
    return [*out, ""]


def overview(runs: list[tuple[str, dict, list[dict], np.ndarray, np.ndarray]]) -> list[str]:
    """One line per run: in how many windows (with success frames) the reward paid success above failure, the mean
    gap over them and over the second half of the run, and the reward on every success frame of the run against
    the failure frames of its second half (where the policy ended up): a run whose late failures are paid more than
    its successes ever were has found something the reward prefers to the task."""
    out = ["| run | task | reward | windows with gap > 0 | mean gap | mean gap, second half | reward on success (whole "
           "run) / on failure (second half) |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, cfg, rows, total, succ in runs:
        gaps = np.array([r["reward_gap"] for r in rows], float)
        seen = ~np.isnan(gaps)
        half = np.array([r["window_start"] >= len(total) / 2 for r in rows]) & seen
        late = np.arange(len(total)) >= len(total) / 2
        label = cfg["reward"] + (f" (hold {cfg.get('expert_hold', 0.0)}, gp {cfg.get('disc_grad_penalty', 0.0)}"
                                 f"{', + sparse' if cfg.get('plus_sparse') else ''})")  # fmt: skip
        out.append(f"| {name} | {cfg['task']} | {label} | {int((gaps[seen] > 0).sum())} of {int(seen.sum())} | "
                   f"{fmt(mean_or_nan(gaps[seen]))} | {fmt(mean_or_nan(gaps[half]))} | "
                   f"{fmt(mean_or_nan(total[succ]))} / {fmt(mean_or_nan(total[late & ~succ]))} |")  # fmt: skip
    return [*out, ""]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", type=Path, help="vidreward rl output folders (replay.npz, config.yaml)")
    p.add_argument("--window", type=int, default=2500, help="collection steps per row")
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    if a.window < 1:
        p.error(f"--window must be at least 1 step, got {a.window}")
    import torch

    torch.set_num_threads(a.threads)
    try:
        loaded = [(folder, load_run(folder)) for folder in a.runs]  # every folder checked before any scoring
    except (FileNotFoundError, ValueError) as e:
        print(f"replay_rewards: {e}", file=sys.stderr)
        return 2
    command = " ".join(["bench/replay_rewards.py", *(sys.argv[1:] if argv is None else argv)])
    rows, md = [], ["# Replay rewards per window", "", f"`{command}`",
                    "", "Reward on a replay frame = the run's stored base + the term of its last D (see the script's "
                    "docstring).", ""]  # fmt: skip
    scored, tables = [], []
    root = Path(os.path.commonpath([f.resolve() for f in a.runs])) if len(a.runs) > 1 else a.runs[0].resolve().parent
    for folder, (cfg, replay, spec, disc) in loaded:
        name = str(folder.resolve().relative_to(root)) if folder.resolve() != root else folder.name
        term, total = score(replay, spec, disc)
        got = windows(cfg, replay, spec, term, total, a.window)
        rows += [{"run": name, **r} for r in got]
        scored.append((name, cfg, got, total, replay["success"]))
        tables += table(name, cfg, got)
        print(f"{name}: {len(got)} windows", file=sys.stderr)
    md += overview(scored) + tables
    a.output.mkdir(parents=True, exist_ok=True)
    with open(a.output / "windows.csv", "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(rows)
    (a.output / "windows.md").write_text("\n".join(md))
    print(f"wrote {a.output / 'windows.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
