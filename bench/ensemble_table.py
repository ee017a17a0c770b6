"""The seed-ensemble table of docs/BENCHMARKS.md from four ``vidreward eval`` outputs of one run folder.

    .venv/bin/python bench/ensemble_table.py --eval E --hand H --test T --sweep S --models hold_r,hold_r-ens3,pixel
    .venv/bin/python bench/ensemble_table.py --eval E ... --run NAME=DIR ... --models hold_r,NAME:hold_r,pixel

``E``: ``--shards data/shards-eval`` (new episodes, ``corner2``, ``gripperPOV``, unseen tasks); ``H``: the held-out hand
views; ``T``: the test split of the training shards; ``S``: ``bench/view_sweep.py``'s orbit shards (``--test`` and
``--sweep`` may be left out: their rows are then "–"). ``--run NAME=DIR`` adds another run's evals (``DIR/eval``,
``DIR/eval-hand``, ``DIR/eval-test``, ``DIR/sweep``, whichever exist), its models named ``NAME:model``, in the groups
where it scored the same clips (the pixel baseline's VOC equal); its other cells are "–".
Cells are VOC (true goal) unless the row says otherwise; a model a file lacks is shown as "–".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def load(folder: Path | None, required: bool = False) -> dict:
    """``folder/metrics.json``; {} for an optional folder that is not given or holds none."""
    path = None if folder is None else Path(folder) / "metrics.json"
    if path is None or not path.exists():
        if required:
            raise FileNotFoundError(f"no metrics.json in {folder} (a `vidreward eval --output` folder)")
        return {}
    return json.loads(path.read_text())


RUN_FOLDERS = ("eval", "eval-hand", "eval-test", "sweep")  # --eval, --hand, --test, --sweep of another run


def same_clips(a: dict, b: dict) -> bool:
    """Two groups of model scores are of the same clips unless both hold the pixel baseline and it scores them
    differently (pixel is deterministic: the same clips give the same VOC to the last digit)."""
    pa, pb = a.get("pixel", {}).get("voc"), b.get("pixel", {}).get("voc")
    return pa is None or pb is None or pa == pb


def merge(into: dict, other: dict, prefix: str) -> dict:
    """``into`` with ``other``'s models added as ``prefix:model``: in ``models`` and in every group of each
    ``by_*`` breakdown (``by_camera`` -> group -> model -> metrics), where both scored the same clips; elsewhere the
    other run's cells stay empty ("–"), so a table never sets numbers of other clips side by side."""
    out = dict(into)
    for key, val in other.items():
        if key == "models" and same_clips(into.get(key, {}), val):
            out[key] = {**into.get(key, {}), **{f"{prefix}:{m}": v for m, v in val.items()}}
        elif key.startswith("by_") and isinstance(val, dict):
            groups = dict(into.get(key, {}))
            for g, models in val.items():
                if same_clips(groups.get(g, {}), models):
                    groups[g] = {**groups.get(g, {}), **{f"{prefix}:{m}": v for m, v in models.items()}}
            out[key] = groups
    return out


def cell(d: dict, name: str, key: str = "voc") -> float:
    v = d.get(name, {}).get(key)
    return np.nan if v is None else float(v)


def pixel_cell(group: dict) -> float:
    """The pixel baseline's VOC in a group: its own, or another run's (it scores the same clips alike)."""
    key = "pixel" if "pixel" in group else next((k for k in group if k.endswith(":pixel")), "pixel")
    return cell(group, key)


def rows(ev: dict, hand: dict, test: dict, sweep: dict, names: list[str]) -> list[tuple[str, list[float]]]:
    stc = ev["by_seen_task_camera"]
    orbit = [c for c in sweep.get("by_camera", {}) if c.startswith("orbit")]
    pixel = [pixel_cell(sweep["by_camera"][c]) for c in orbit]

    def orbit_mean(n: str) -> float:
        return float(np.mean([cell(sweep["by_camera"][c], n) for c in orbit])) if orbit else np.nan

    def orbit_above(n: str) -> float:
        vals = [cell(sweep["by_camera"][c], n) for c in orbit]
        return (
            np.nan
            if not orbit or np.isnan(vals).any() or n.split(":")[-1] == "pixel"
            else float(sum(v > p for v, p in zip(vals, pixel)))
        )

    return [
        ("VOC, new episodes of trained tasks, `corner`", [cell(stc["seen/corner"], n) for n in names]),
        ("`voc_other_goal`, same clips", [cell(stc["seen/corner"], n, "voc_other_goal") for n in names]),
        ("`cross_view_voc`, same episodes", [cell(stc["seen/corner"], n, "cross_view_voc") for n in names]),
        ("VOC, unseen camera `corner2`", [cell(stc["seen/corner2"], n) for n in names]),
        ("VOC, egocentric `gripperPOV`", [cell(stc["seen/gripperPOV"], n) for n in names]),
        ("VOC, unseen tasks (`corner`, `corner3`)", [cell(ev["by_seen_task"]["unseen"], n) for n in names]),
        ("VOC, held-out hand-carried views", [cell(hand.get("by_camera", {}).get("hand", {}), n) for n in names]),
        ("VOC, test split of the training shards", [cell(test.get("models", {}), n) for n in names]),
        ("same, its unseen random views", [cell(test.get("by_camera", {}).get("random", {}), n) for n in names]),
        (f"VOC, {len(orbit)} orbit cameras never trained on, mean", [orbit_mean(n) for n in names]),
        ("orbit cameras where it is above the pixel distance", [orbit_above(n) for n in names]),
    ]


def markdown(table: list[tuple[str, list[float]]], names: list[str]) -> str:
    lines = ["| metric, clips | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, vals in table:
        fmt = (lambda v: f"{v:.0f}") if label.startswith("orbit cameras where") else (lambda v: f"{v:.2f}")
        lines.append(f"| {label} | " + " | ".join("–" if v != v else fmt(v) for v in vals) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for flag in ("--eval", "--hand"):
        ap.add_argument(flag, type=Path, required=True)
    for flag in ("--test", "--sweep"):
        ap.add_argument(flag, type=Path, default=None)
    ap.add_argument("--run", action="append", default=[], metavar="NAME=DIR",
                    help="another run folder whose evals of the same clips add columns NAME:model")  # fmt: skip
    ap.add_argument("--models", required=True, help="comma-separated model and baseline names, the table's columns")
    a = ap.parse_args()
    names = a.models.split(",")
    try:
        files = [load(a.eval, required=True), load(a.hand, required=True), load(a.test, required=a.test is not None),
                 load(a.sweep, required=a.sweep is not None)]  # fmt: skip
    except FileNotFoundError as e:
        ap.error(str(e))
    for spec in a.run:
        name, sep, folder = spec.partition("=")
        if not sep or not name or not folder:
            ap.error(f"--run wants NAME=DIR, got {spec!r}")
        other = [load(Path(folder) / sub) for sub in RUN_FOLDERS]
        if not any(other):
            ap.error(f"--run {spec}: no {', '.join(RUN_FOLDERS)} folder with a metrics.json in {folder}")
        files = [merge(f, o, name) for f, o in zip(files, other)]
    print(markdown(rows(*files, names), names))


if __name__ == "__main__":
    main()
