"""Per-seed RL runs of two or more evidence folders side by side: one row per task, reward and seed.

For comparing agents or settings run on the same seeds (e.g. white against pink exploration noise), where
``bench_rl.py summary`` aggregates one folder. Columns per folder: final success, best success, the first
evaluation step with success >= 0.5 and how many evaluations saw any success. Reads only committed eval.csv files.

    .venv/bin/python bench/rl_seed_table.py --roots rl,rl-pink --names white,pink --tasks button-press-v3 \
        --rewards sparse --seeds 0,1,2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_rl import DOCS  # noqa: E402
from rl_summary import read_eval  # noqa: E402


def cell(rows: list[dict]) -> str:
    """``final / best, first >= 0.5, k of n evaluations with a success``; "not run" without rows."""
    if not rows:
        return "not run"
    succ = [r["success_rate"] for r in rows]
    first = next((int(r["step"]) for r in rows if r["success_rate"] >= 0.5), None)
    hits = sum(s > 0 for s in succ)
    return f"{succ[-1]:.1f} / {max(succ):.1f}, {first if first is not None else 'never'}, {hits} of {len(succ)}"


def table(roots: list[Path], names: list[str], tasks: list[str], rewards: list[str], seeds: list[int]) -> str:
    head = "| task | reward | seed | " + " | ".join(names) + " |"
    lines = [
        "Cells: final / best success, first evaluation step with success >= 0.5, evaluations with any success.",
        "",
        head,
        "|---|---|---|" + "---|" * len(names),
    ]
    for task in tasks:
        for reward in rewards:
            for seed in seeds:
                cells = [cell(read_eval(r / task / reward / f"seed{seed}" / "eval.csv")) for r in roots]
                if all(c == "not run" for c in cells):
                    continue
                lines.append(f"| {task} | {reward} | {seed} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--roots", required=True, help="evidence folders under docs/results, comma-separated")
    p.add_argument("--names", default=None, help="column names (default: the folders)")
    p.add_argument("--tasks", required=True)
    p.add_argument("--rewards", default="sparse")
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--output", type=Path, default=None)
    a = p.parse_args()
    roots = [DOCS / r for r in a.roots.split(",")]
    names = a.names.split(",") if a.names else a.roots.split(",")
    missing = [str(r) for r in roots if not r.is_dir()]
    if missing:
        p.error(f"no such evidence folder: {', '.join(missing)}")
    if len(names) != len(roots):
        p.error(f"--names gives {len(names)} names for {len(roots)} --roots")
    text = table(roots, names, a.tasks.split(","), a.rewards.split(","), [int(s) for s in a.seeds.split(",")])
    print(text, end="")
    if a.output:
        a.output.write_text(text)


if __name__ == "__main__":
    main()
