"""The headline RL benchmark: success rate vs env steps per reward and task. Resumable: runs whose
``summary.json`` exists are skipped, so it can be completed over several sittings; run it in the
background (``nohup .venv/bin/python bench/bench_rl.py ... &``).

    .venv/bin/python bench/bench_rl.py --tasks reach-v3,drawer-close-v3 \
        --rewards oracle,sparse,rank2reward,hold_c --seeds 0 --steps 20000 --utd 1

Writes ``bench/results/rl/<task>/<reward>/seed<k>/`` (the ``vidreward rl`` outputs), then
``bench/results/rl/results.md`` (success at each evaluated budget, steps to 80 % success, steps/s) and
``bench/results/rl/curves.png`` (``vidreward rl-compare``).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent / "results" / "rl"


def run_one(task: str, reward: str, seed: int, a) -> Path:
    out = ROOT / task / reward / f"seed{seed}"
    if (out / "summary.json").exists():
        return out
    cmd = [sys.executable, "-m", "vidreward", "rl", "--task", task, "--reward", reward, "--seed", str(seed),
           "--steps", str(a.steps), "--eval-every", str(a.eval_every), "--eval-episodes", str(a.eval_episodes),
           "--reward-run", a.reward_run, "--expert-shards", a.expert_shards, "--output", str(out),
           "--utd", str(a.utd), "--log-every", "2500"]  # fmt: skip
    if reward in ("hold_r", "hold_c"):
        cmd.append("--plus-sparse")
    if (out / "checkpoint.pt").exists():
        cmd.append("--resume")
    print(" ".join(cmd), flush=True)
    subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
    return out


def rows(path: Path) -> list[dict]:
    with path.open() as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def table(outs: list[Path]) -> str:
    lines = ["| task | reward | seed | " + " | ".join(f"success @{int(s)}" for s in _budgets(outs)) +
             " | steps to 80 % | steps/s |", ""]  # fmt: skip
    lines[1] = "|---" * (4 + len(_budgets(outs)) + 1) + "|"
    for out in outs:
        ev, tr = rows(out / "eval.csv"), rows(out / "train.csv")
        by_step = {r["step"]: r["success_rate"] for r in ev}
        hit = next((int(r["step"]) for r in ev if r["success_rate"] >= 0.8), None)
        sps = tr[-1]["steps_per_s"] if tr else float("nan")
        task, reward, seed = out.parts[-3], out.parts[-2], out.parts[-1]
        cells = [f"{by_step[s]:.2f}" if s in by_step else "-" for s in _budgets(outs)]
        lines.append(
            f"| {task} | {reward} | {seed[4:]} | "
            + " | ".join(cells)
            + f" | {hit if hit else '> budget'} | {sps:.1f} |"
        )
    return "\n".join(lines)


def _budgets(outs: list[Path]) -> list[float]:
    steps = sorted({r["step"] for o in outs for r in rows(o / "eval.csv")})
    return [s for s in steps if s > 0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="drawer-close-v3,reach-v3")
    ap.add_argument("--rewards", default="sparse,oracle,rank2reward,hold_c")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--eval-every", type=int, default=2500)
    ap.add_argument("--eval-episodes", type=int, default=4)
    ap.add_argument("--utd", type=float, default=1.0)
    ap.add_argument("--reward-run", default="runs/default")
    ap.add_argument("--expert-shards", default="data/shards,data/shards-eval")
    a = ap.parse_args()
    outs = []
    for seed in map(int, a.seeds.split(",")):
        for task in a.tasks.split(","):
            for reward in a.rewards.split(","):
                outs.append(run_one(task, reward, seed, a))
    ROOT.mkdir(parents=True, exist_ok=True)
    md = table(outs)
    (ROOT / "results.md").write_text(md + "\n")
    subprocess.run([sys.executable, "-m", "vidreward", "rl-compare", *map(str, outs), "--output", str(ROOT / "curves.png")],
                   check=True)  # fmt: skip
    (ROOT / "results.json").write_text(json.dumps({"args": vars(a), "runs": [str(o) for o in outs]}, indent=2))
    print(md)


if __name__ == "__main__":
    main()
