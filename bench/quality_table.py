"""The README's reward-quality table, written from eval outputs (never typed by hand).

    .venv/bin/python bench/quality_table.py runs/default [--compare OTHER_RUN [--compare-name NAME]]...

One row per (clips, metric): the run's learned models beside the baselines scored on the same clips, then the
learned models of each ``--compare`` run where its eval scored the same clips (as many, and the pixel baseline
scores them alike; else "other clips"), then the target.
Reads RUN/eval (held-out clips), RUN/eval-test (test episodes of the training shards) and RUN/eval-hand (held-out
hand-carried views), whichever exist; ✗ marks a learned number not above the best baseline.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from eval_table import fmt  # bench/ is on sys.path when this runs as a script

from vidreward.eval.report import BASELINE_NAMES, REFERENCE_NAME

VOC_MODELS = ("ranking", "hold_r", "hold_r-ens", "hold_c", "rank2reward")  # hold_r-ens: `train --ensemble hold_r=3`
# discriminator-ens: `train --ensemble discriminator=3`
CF_MODELS = ("discriminator", "discriminator-ens", "rank2reward")
# label, eval folder, breakdown, group, metric, models, target
ROWS = [
    (
        "VOC, new episodes of trained tasks, `corner`",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "voc",
        VOC_MODELS,
        "≥ 0.98",
    ),
    (
        "`voc_other_goal` (another episode's goal), same clips",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "voc_other_goal",
        VOC_MODELS,
        "≥ 0.9",
    ),
    (
        "`cross_view_voc` (goal from `corner2`/`gripperPOV`), same episodes",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "cross_view_voc",
        VOC_MODELS,
        "≥ 0.85",
    ),
    (
        "VOC, unseen camera `corner2`",
        "eval",
        "by_seen_task_camera",
        "seen/corner2",
        "voc",
        VOC_MODELS,
        "≥ 0.9, above baselines",
    ),
    ("VOC, egocentric `gripperPOV`", "eval", "by_seen_task_camera", "seen/gripperPOV", "voc", VOC_MODELS, "≥ 0.8"),
    ("VOC, unseen tasks (`corner`, `corner3`)", "eval", "by_seen_task", "unseen", "voc", VOC_MODELS, "≥ 0.95"),
    (
        "VOC, held-out hand-carried views (hand poses never trained on)",
        "eval-hand",
        "by_seen_task_camera",
        "seen/hand",
        "voc",
        VOC_MODELS,
        "reported",
    ),
    (
        "`voc_other_goal`, same hand-view clips",
        "eval-hand",
        "by_seen_task_camera",
        "seen/hand",
        "voc_other_goal",
        VOC_MODELS,
        "reported",
    ),
    (
        "`progress_corr` (against the task's dense reward per frame), new episodes, `corner`",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "progress_corr",
        VOC_MODELS,
        "reported",
    ),
    (
        "`progress_corr`, unseen camera `corner2`",
        "eval",
        "by_seen_task_camera",
        "seen/corner2",
        "progress_corr",
        VOC_MODELS,
        "reported",
    ),
    (
        "`progress_corr`, egocentric `gripperPOV`",
        "eval",
        "by_seen_task_camera",
        "seen/gripperPOV",
        "progress_corr",
        VOC_MODELS,
        "reported",
    ),
    (
        "VOC of the dense reward itself (privileged `task_reward`), new episodes, `corner`",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "voc",
        (REFERENCE_NAME,),
        "reference",
    ),
    ("same, unseen tasks", "eval", "by_seen_task", "unseen", "voc", (REFERENCE_NAME,), "reference"),
    (
        "paired `cf_auroc`, new episodes, `corner`: discriminator / discriminator-ens / rank2reward",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "cf_auroc",
        CF_MODELS,
        "≥ 0.95",
    ),
    (
        "paired `cf_auroc_same_label`, same clips",
        "eval",
        "by_seen_task_camera",
        "seen/corner",
        "cf_auroc_same_label",
        CF_MODELS,
        "≥ 0.8",
    ),
    (
        "paired `cf_auroc` / same-task, test split (unseen pose groups, pose-matched)",
        "eval-test",
        None,
        None,
        "cf_auroc",
        CF_MODELS,
        "reported",
    ),
    ("same, `cf_auroc_same_label`", "eval-test", None, None, "cf_auroc_same_label", CF_MODELS, "reported"),
]


def group(run: Path, folder: str, breakdown: str | None, name: str | None) -> dict | None:
    path = run / folder / "metrics.json"
    if not path.exists():
        return None
    m = json.loads(path.read_text())
    return m["models"] if breakdown is None else m.get(breakdown, {}).get(name)


def cell(models: dict | None, names: tuple[str, ...], key: str) -> str:
    """``a / b / c`` for the named models (eval_table's number format, ✗ on learned ones only)."""
    if models is None:
        return "–"
    if all(models.get(n, {}).get(key) is None for n in names):  # an eval from before the metric existed
        return "not measured"
    return " / ".join(fmt(models, n, key, ci=False) if n in models else "–" for n in names)


def clip_count(models: dict) -> int | None:
    return next((v.get("n_clips") for v in models.values() if "n_clips" in v), None)


def same_clips(a: dict, b: dict, key: str) -> bool:
    """Whether two evals scored the same clips: as many clips, and the pixel baseline (a function of the clips
    alone) scores them alike (equal counts alone would pair the test splits of two training shards)."""
    if clip_count(a) != clip_count(b):
        return False
    pa, pb = a.get("pixel", {}).get(key), b.get("pixel", {}).get(key)
    return pa is None or pb is None or abs(pa - pb) < 1e-9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("run", type=Path)
    ap.add_argument("--compare", type=Path, action="append", default=[],
                    help="another run evaluated on the same clips (repeatable: one column each)")  # fmt: skip
    ap.add_argument("--name", default="default", help="column name of RUN")
    ap.add_argument("--compare-name", action="append", default=[], help="column name of each --compare, in order")
    a = ap.parse_args()
    if len(a.compare_name) > len(a.compare):
        ap.error(f"{len(a.compare_name)} --compare-name for {len(a.compare)} --compare")
    folders = sorted({row[1] for row in ROWS})
    for run in [a.run, *a.compare]:  # a mistyped path would otherwise fill its column with "other clips"
        if not any((run / f / "metrics.json").exists() for f in folders):
            ap.error(f"{run}: no metrics.json in {', '.join(f + '/' for f in folders)} (run `vidreward eval` first)")
    names_of = a.compare_name + [c.name for c in a.compare[len(a.compare_name) :]]
    head = [f"{a.name}: learned ‖ baselines"] + [f"{n}: learned" for n in names_of]
    print("| metric, clips | " + " | ".join(head) + " | target |")
    print("|---" * (len(head) + 2) + "|")
    for label, folder, breakdown, name, key, names, target in ROWS:
        ms = group(a.run, folder, breakdown, name)
        if ms is None:
            continue
        base = [b for b in BASELINE_NAMES if b in ms]
        cells = [f"{cell(ms, names, key)} ‖ {cell(ms, tuple(base), key)}"]
        for run in a.compare:  # only on the same clips (the test split of other training shards is not)
            other = group(run, folder, breakdown, name)
            same = other is not None and same_clips(ms, other, key)
            cells.append(cell(other, names, key) if same else "other clips")
        print(f"| {label} | " + " | ".join(cells) + f" | {target} |")
    print(
        f"\nLearned: {' / '.join(VOC_MODELS)} (VOC rows) or {' / '.join(CF_MODELS)} (cf rows); baselines: "
        f"{' / '.join(BASELINE_NAMES)}. ✗: not above the best baseline on the same clips."
    )


if __name__ == "__main__":
    main()
