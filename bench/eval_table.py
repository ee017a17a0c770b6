"""Markdown tables for README / docs/BENCHMARKS.md, written from eval outputs (never typed by hand).

    .venv/bin/python bench/eval_table.py runs/default/eval/metrics.json [--group by_seen_task_camera]
        [--metrics voc,voc_other_goal,cf_auroc,cf_auroc_same_label] [--ci]

One row per group (or one for all clips), one column per model with the baselines last; a learned number
that is not better than the best baseline on the same clips is marked ✗.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vidreward.eval.report import BASELINE_NAMES, not_above_baseline


def fmt(models: dict, model: str, key: str, ci: bool) -> str:
    v = models[model].get(key)
    if v is None:
        return "n/a"
    text = f"{v:.2f}"
    if ci and models[model].get(f"{key}_ci") and models[model][f"{key}_ci"][0] is not None:
        lo, hi = models[model][f"{key}_ci"]
        text += f" [{lo:.2f}, {hi:.2f}]"
    return text + ("✗" if not_above_baseline(models, model, key) else "")


def rows(metrics: dict, group: str | None) -> list[tuple[str, dict]]:
    if group is None:
        return [("all clips", metrics["models"])]
    return list(metrics.get(group, {}).items())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("metrics", type=Path)
    ap.add_argument("--group", default=None, help="by_seen_task_camera, by_camera, by_task ... (default: all clips)")
    ap.add_argument("--metrics", dest="keys", default="voc,voc_other_goal,cf_auroc,cf_auroc_same_label")
    ap.add_argument("--ci", action="store_true", help="add 95 %% bootstrap intervals")
    a = ap.parse_args()
    m = json.loads(a.metrics.read_text())
    keys = a.keys.split(",")
    groups = rows(m, a.group)
    models = list(groups[0][1])
    order = [x for x in models if x not in BASELINE_NAMES] + [x for x in BASELINE_NAMES if x in models]
    print(
        f"Cells: {' / '.join(keys)}. ✗: not better than the best baseline ({', '.join(b for b in BASELINE_NAMES if b in models)}) on the same clips.\n"
    )
    print("| clips | n | " + " | ".join(order) + " |")
    print("|---" * (len(order) + 2) + "|")
    for name, ms in groups:
        cells = [" / ".join(fmt(ms, x, k, a.ci) for k in keys) for x in order]
        print(f"| {name} | {ms[order[0]]['n_clips']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
