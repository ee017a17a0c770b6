"""Eval outputs: ``metrics.json``, ``reward_curves.rrd`` (Rerun), ``curves.png``, ``summary.png``, ``report.md``."""

from __future__ import annotations

import json
import platform
import shlex
import sys
from pathlib import Path

import numpy as np

METRIC_COLUMNS = [
    "voc",
    "cf_auroc",
    "cf_auroc_same_label",
    "cf_margin",
    "misorder_rate",
    "n_clips",
    "n_counterfactuals",
]


def _entity(clip_id: str) -> str:
    return "clips/" + "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in clip_id)


def write_rrd(path: Path, result: dict, n_clips: int) -> list[str]:
    """Per clip: frames on a ``frame`` timeline, and per model the true-goal and counterfactual reward
    curves beside them; a default blueprint with one tab (image + time series) per clip."""
    import rerun as rr
    import rerun.blueprint as rrb

    curves, cache = result["curves"], result["cache"]
    clip_ids = list(result["clips"]["clip_id"][:n_clips])
    tabs = [
        rrb.Horizontal(
            rrb.Spatial2DView(origin=f"{_entity(c)}/frame", name="frames"),
            rrb.TimeSeriesView(origin=f"{_entity(c)}/reward", name="reward"),
            column_shares=[1, 2],
            name=c,
        )
        for c in clip_ids
    ]
    rec = rr.RecordingStream("vidreward_eval")
    rec.save(str(path), default_blueprint=rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True))
    by_clip = {m: {c["clip_id"]: c for c in cs} for m, cs in curves.items()}
    for cid in clip_ids:
        frames = cache(cid)
        base = _entity(cid)
        for t, frame in enumerate(frames):
            rec.set_time("frame", sequence=t)
            rec.log(f"{base}/frame", rr.Image(frame))
            for model, clips in by_clip.items():
                c = clips[cid]
                rec.log(f"{base}/reward/{model}/true_goal", rr.Scalars(float(c["true"][t])))
                for k, curve in enumerate(c["cf"]):
                    rec.log(f"{base}/reward/{model}/counterfactual_{k}", rr.Scalars(float(curve[t])))
                for k, curve in enumerate(c["hard"]):
                    rec.log(f"{base}/reward/{model}/same_label_cf_{k}", rr.Scalars(float(curve[t])))
    rec.flush()
    return clip_ids


def plot_curves(path: Path, result: dict, n_clips: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves = result["curves"]
    models = list(curves)
    clip_ids = list(result["clips"]["clip_id"][:n_clips])
    fig, axes = plt.subplots(
        len(clip_ids), len(models), figsize=(2.6 * len(models), 2.1 * len(clip_ids)), squeeze=False
    )
    for r, cid in enumerate(clip_ids):
        for c, m in enumerate(models):
            ax = axes[r][c]
            entry = next(e for e in curves[m] if e["clip_id"] == cid)
            x = np.arange(len(entry["true"]))
            for k, cf in enumerate(entry["cf"]):
                ax.plot(x, cf, color="0.6", lw=1, ls="--", label="other-label goal" if k == 0 else None)
            for k, cf in enumerate(entry["hard"]):
                ax.plot(x, cf, color="tab:orange", lw=1, ls=":", label="same-label goal" if k == 0 else None)
            ax.plot(x, entry["true"], color="tab:blue", lw=2, label="true goal")
            if r == 0:
                ax.set_title(m, fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{cid[:22]}\nreward", fontsize=7)
            if r == len(clip_ids) - 1:
                ax.set_xlabel("frame (10 fps)", fontsize=8)
            ax.tick_params(labelsize=6)
    axes[0][0].legend(fontsize=6, loc="best")
    fig.suptitle("Reward along held-out clips: true goal vs counterfactual goals", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_summary(path: Path, metrics: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(metrics["models"])
    keys = ["voc", "cf_auroc", "cf_auroc_same_label", "misorder_rate"]
    width = 0.8 / len(models)
    fig, ax = plt.subplots(figsize=(1.8 * len(keys) + 2, 3.6))
    for i, m in enumerate(models):
        vals = [metrics["models"][m][k] for k in keys]
        ax.bar(np.arange(len(keys)) + i * width, vals, width, label=m)
    ax.set_xticks(np.arange(len(keys)) + 0.4 - width / 2, keys)
    ax.axhline(0.5, color="0.7", lw=0.8, ls=":")
    ax.set_ylabel("score")
    ax.set_ylim(min(-0.1, min(metrics["models"][m]["voc"] for m in models) - 0.05), 1.05)
    ax.set_title(
        f"Reward quality per model ({metrics['models'][models[0]]['n_clips']} clips, split {metrics['split']})"
    )
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _table(models: dict) -> list[str]:
    lines = ["| model | " + " | ".join(METRIC_COLUMNS) + " |", "|---" * (len(METRIC_COLUMNS) + 1) + "|"]
    for m, v in models.items():
        cells = [f"{v[k]:.3f}" if isinstance(v[k], float) else str(v[k]) for k in METRIC_COLUMNS]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return lines


def versions() -> dict:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("vidreward", "torch", "numpy", "rerun-sdk", "av", "mcap"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            pass
    return out


def write_report(out: Path, result: dict, argv: list[str] | None = None) -> None:
    m = result["metrics"]
    cmd = "vidreward " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    lines = ["# vidreward eval report", "", f"- run: `{m['run']}`", f"- shards: `{m['shards']}` (split `{m['split']}`)",
             f"- command: `{cmd}`", "- versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()), "",
             "## All evaluated clips", "", *_table(m["models"]), ""]  # fmt: skip
    for key in ("by_seen_task_camera", "by_seen_task", "by_camera", "by_task"):
        for group, models in m.get(key, {}).items():
            lines += [f"## {key.removeprefix('by_').replace('_', ' ')}: {group}", "", *_table(models), ""]
    lines += ["## Plots", "", "![curves](curves.png)", "", "![summary](summary.png)", "",
              "Open the curves with every frame in Rerun: `rerun reward_curves.rrd`.", "",
              "Metric definitions: `vidreward/eval/metrics.py`.", ""]  # fmt: skip
    (out / "report.md").write_text("\n".join(lines))


def write_outputs(out: Path, result: dict, rrd_clips: int, plot_clips: int, argv: list[str] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(result["metrics"], indent=2))
    write_rrd(out / "reward_curves.rrd", result, rrd_clips)
    plot_curves(out / "curves.png", result, plot_clips)
    plot_summary(out / "summary.png", result["metrics"])
    write_report(out, result, argv)
