"""Issue 10's transfer table, from the cells ``bench/transfer_table.sh`` trained and evaluated (never typed by hand).

    .venv/bin/python bench/transfer_table.py bench/results/transfer [--copy docs/results/transfer]
    .venv/bin/python bench/transfer_table.py docs/results/transfer      # the committed cells

One table per slice of the held-out clips (new episodes of trained tasks from ``corner``; unseen camera
``corner2``; egocentric ``gripperPOV``; unseen tasks; hand-carried views of held-out poses where a cell was evaluated
on them), a row per cell (encoder, training data, objective), a
column per model; cells ``voc / voc_other_goal / cross_view_voc / cf_auroc``. The baselines (same clips, same
resolution in every cell) close each table; ✗ marks a learned number not above the best baseline. Cells named
``<name>-s<k>`` are seeds of one configuration: where two or more are present a ``<name> (mean of N seeds)`` row
follows them (each number the mean over the seeds, for the models every seed has; ✗ against the same clips' baselines).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

from vidreward.eval.report import BASELINE_NAMES, not_above_baseline

SLICES = {
    "new episodes of trained tasks, camera corner": ("by_seen_task_camera", "seen/corner"),
    "unseen camera corner2 (trained tasks)": ("by_seen_task_camera", "seen/corner2"),
    "egocentric gripperPOV (trained tasks)": ("by_seen_task_camera", "seen/gripperPOV"),
    "unseen tasks (corner, corner3)": ("by_seen_task", "unseen"),
    "held-out hand-carried views (trained tasks; `make shards`'s `data/shards-hand-eval`)": (
        "by_seen_task_camera",
        "seen/hand",
    ),
}
KEYS = ("voc", "voc_other_goal", "cross_view_voc", "cf_auroc")
MODELS = ("ranking", "hold_r", "hold_c", "rank2reward", "discriminator")


def cell(models: dict, model: str) -> str:
    out = []
    for k in KEYS:
        v = models.get(model, {}).get(k)
        out.append("–" if v is None else f"{v:.2f}" + ("✗" if not_above_baseline(models, model, k) else ""))
    return " / ".join(out)


def mean_cell(runs: list[dict]) -> dict:
    """The seed mean of ``metrics.json`` trees, over what every run has (a model only some seeds trained is left
    out); numbers averaged, the rest from the first run (the baselines are the same clips in every run, so their
    mean is their value)."""
    out: dict = {}
    for key in [k for k in runs[0] if all(k in r for r in runs)]:
        vals = [r[key] for r in runs]
        if all(isinstance(v, dict) for v in vals):
            out[key] = mean_cell(vals)
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            out[key] = sum(vals) / len(vals)
        else:
            out[key] = vals[0]
    return out


def with_seed_means(cells: dict[str, dict]) -> dict[str, dict]:
    """``cells`` with a mean row after each configuration that has two or more ``-s<k>`` seed cells."""
    groups: dict[str, list[str]] = {}
    for name in cells:
        m = re.fullmatch(r"(.+)-s(\d+)", name)
        if m:
            groups.setdefault(m.group(1), []).append(name)
    last = {seeds[-1]: config for config, seeds in groups.items() if len(seeds) > 1}  # mean row goes after it
    out: dict[str, dict] = {}
    for name, c in cells.items():
        out[name] = c
        if name in last:
            seeds = groups[last[name]]
            out[f"{last[name]} (mean of {len(seeds)} seeds)"] = mean_cell([cells[n] for n in seeds])
    return out


def with_baselines(ms: dict, base: dict) -> dict:
    """The baselines of ``base`` (a slice's fullest eval) that ``ms`` lacks, where both scored the same clips:
    baselines are deterministic, so every cell is marked against the same references."""
    n = lambda d: next((v.get("n_clips") for v in d.values()), None)
    return {b: base[b] for b in BASELINE_NAMES if b in base and b not in ms and n(ms) == n(base)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("root", type=Path)
    ap.add_argument("--copy", type=Path, default=None, help="also copy each cell's metrics.json here")
    a = ap.parse_args()
    # A run folder's eval/metrics.json, or a copied cell's metrics.json (docs/results/transfer/<cell>/).
    found = {p.parent.parent.name: p for p in sorted(a.root.glob("*/eval/metrics.json"))}
    found.update({p.parent.name: p for p in sorted(a.root.glob("*/metrics.json")) if p.parent.name not in found})
    cells = {name: json.loads(p.read_text()) for name, p in sorted(found.items())}
    if a.copy:
        for name, p in found.items():
            (a.copy / name).mkdir(parents=True, exist_ok=True)
            shutil.copy(p, a.copy / name / "metrics.json")
    cells = with_seed_means(cells)
    print(
        f"Cells: {' / '.join(KEYS)}; ✗: not above the best baseline ({', '.join(BASELINE_NAMES)}) on the same "
        "clips (a baseline a cell's eval did not score is taken from the slice's baseline rows below).\n"
    )
    for title, (group, key) in SLICES.items():
        having = [m for m in cells.values() if key in m.get(group, {})]
        # The slice's fullest eval: most baselines scored, then most metrics (ties would otherwise go to whichever
        # cell sorts first, and a cell scored without `imagenet_lite0` would drop that reference from the table).
        fullness = lambda m: (sum(b in m[group][key] for b in BASELINE_NAMES),
                              sum(k in m[group][key].get("pixel", {}) for k in KEYS))  # fmt: skip
        some = max(having, key=fullness, default=None)
        if some is None:
            continue
        n = next(iter(some[group][key].values()))["n_clips"]
        print(f"**{title}** ({n} clips)\n")
        print("| cell | " + " | ".join(MODELS) + " |")
        print("|---" * (len(MODELS) + 1) + "|")
        base = some[group][key]
        for name, m in cells.items():
            ms = m.get(group, {}).get(key)
            if ms:
                ms = {**with_baselines(ms, base), **ms}
                print(f"| {name} | " + " | ".join(cell(ms, x) for x in MODELS) + " |")
        for b in BASELINE_NAMES:
            if b in base:
                vals = " / ".join("–" if base[b].get(k) is None else f"{base[b][k]:.2f}" for k in KEYS)
                print(f"| *{b}* | {vals} |" + " |" * (len(MODELS) - 1))
        print()


if __name__ == "__main__":
    main()
