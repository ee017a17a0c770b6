"""Eval outputs: ``metrics.json``, ``reward_curves.rrd`` (Rerun), ``curves.png``, ``summary.png``, ``report.md``."""

from __future__ import annotations

import json
import platform
import shlex
import sys
from pathlib import Path

import numpy as np

from vidreward.eval.baselines import BASELINES
from vidreward.eval.evaluate import REFERENCE
from vidreward.eval.metrics import goal_tail

METRIC_COLUMNS = ["voc", "voc_other_goal", "cross_view_voc", "cf_auroc", "cf_auroc_same_label", "cf_margin",
                  "misorder_rate"]  # fmt: skip
PROGRESS_COLUMNS = ["progress_corr", "progress_corr_other_goal"]  # where clips carry the task's progress
REFERENCE_NAME = REFERENCE  # the privileged row: never a bar to beat nor a learned model
COUNT_COLUMNS = ["n_clips", "n_other_goal_pairs", "n_cross_view_pairs", "n_counterfactuals"]
LOWER_IS_BETTER = {"misorder_rate"}
BASELINE_NAMES = tuple(BASELINES)
# One colour per kind of goal in every plot: the true goal bold blue, same-task goals orange, other-task grey.
GOAL_KEY = "true goal (bold blue), same-task goals (orange), other-task goals (grey)"
GOAL_STYLE = {
    "true_goal": ((31, 119, 180), 3.0),
    "same_task": ((255, 127, 14), 1.2),
    "other_task": ((150, 150, 150), 1.0),
}


def _entity(clip_id: str) -> str:
    return "clips/" + "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in clip_id)


def write_rrd(path: Path, result: dict, n_clips: int) -> list[str]:
    """Per clip: frames on a ``frame`` timeline and, per model, its own time-series panel with the true-goal
    curve (bold blue), the same-task counterfactual goals (orange) and the other-task ones (grey); a default
    blueprint with one tab per clip (frames beside the model panels), opening on the ``frame`` timeline.
    Each model keeps its own y axis: discriminator logits and HOLD distances never share a scale."""
    import rerun as rr
    import rerun.blueprint as rrb

    curves, cache = result["curves"], result["cache"]
    models = list(curves)
    clip_ids = list(result["clips"]["clip_id"][:n_clips])
    cols = 2 if len(models) > 3 else 1
    tabs = [
        rrb.Horizontal(
            rrb.Spatial2DView(origin=f"{_entity(c)}/frame", name="frames"),
            rrb.Grid(
                *[
                    rrb.TimeSeriesView(
                        origin=f"{_entity(c)}/reward/{m}",
                        name=f"{m}: {GOAL_KEY}",
                        plot_legend=rrb.PlotLegend(visible=False),
                    )
                    for m in models
                ],
                grid_columns=cols,
            ),
            column_shares=[1, 3],
            name=c,
        )
        for c in clip_ids
    ]
    blueprint = rrb.Blueprint(rrb.Tabs(*tabs), rrb.TimePanel(timeline="frame", state="expanded", fps=10),
                              rrb.SelectionPanel(state="collapsed"), rrb.BlueprintPanel(state="collapsed"))  # fmt: skip
    rec = rr.RecordingStream("vidreward_eval")
    rec.save(str(path), default_blueprint=blueprint)
    by_clip = {m: {c["clip_id"]: c for c in cs} for m, cs in curves.items()}
    for cid in clip_ids:
        base = _entity(cid)
        series = {}  # entity -> per-frame values
        for model, clips in by_clip.items():
            c = clips[cid]
            named = [("true_goal", "true_goal", "true goal", c["true"])]
            named += [(f"same_task_{k}", "same_task", f"same-task goal {k}", x) for k, x in enumerate(c["hard"])]
            named += [(f"other_task_{k}", "other_task", f"other-task goal {k}", x) for k, x in enumerate(c["cf"])]
            for leaf, kind, label, values in named:
                entity = f"{base}/reward/{model}/{leaf}"
                color, width = GOAL_STYLE[kind]
                rec.log(entity, rr.SeriesLines(names=f"{model}: {label}", colors=[color], widths=width), static=True)
                series[entity] = values
        for t, frame in enumerate(cache(cid)):
            rec.set_time("frame", sequence=t)
            rec.log(f"{base}/frame", rr.Image(frame))
            for entity, values in series.items():
                rec.log(entity, rr.Scalars(float(values[t])))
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
                ax.plot(x, cf, color="0.6", lw=1, ls="--", label="other-task goal" if k == 0 else None)
            for k, cf in enumerate(entry["hard"]):
                ax.plot(x, cf, color="tab:orange", lw=1, ls=":", label="same-task goal" if k == 0 else None)
            ax.plot(x, entry["true"], color="tab:blue", lw=2, label="true goal")
            ax.axvspan(len(x) - goal_tail(len(x)) - 0.5, len(x) - 0.5, color="0.92", lw=0)  # left out of cf metrics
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
    """Bars per metric and model with 95 % bootstrap intervals; baselines hatched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(metrics["models"])
    keys = ["voc", "voc_other_goal", "cf_auroc", "cf_auroc_same_label", "misorder_rate"]
    keys += ["progress_corr"] if has_progress(metrics["models"]) else []
    width = 0.8 / len(models)
    fig, ax = plt.subplots(figsize=(1.9 * len(keys) + 4, 3.8))
    for i, m in enumerate(models):
        v = metrics["models"][m]
        vals = np.array([_num(v.get(k)) for k in keys])
        ci = np.array([v.get(f"{k}_ci") or [np.nan, np.nan] for k in keys], float)
        err = np.abs(np.stack([vals - ci[:, 0], ci[:, 1] - vals]))
        ref = m == REFERENCE_NAME  # privileged: dotted, so it is not read as a model to beat
        ax.bar(np.arange(len(keys)) + i * width, np.nan_to_num(vals), width, yerr=np.nan_to_num(err), capsize=2,
               label=f"{m} (privileged)" if ref else m, hatch="//" if m in BASELINE_NAMES else ".." if ref else None,
               edgecolor="0.3" if m in BASELINE_NAMES or ref else None, color="white" if ref else None)  # fmt: skip
    ax.set_xticks(np.arange(len(keys)) + 0.4 - width / 2, keys, fontsize=8)
    ax.axhline(0.5, color="0.7", lw=0.8, ls=":")
    ax.set_ylabel("score (misorder: lower is better)")
    lows = [_num(metrics["models"][m]["voc"]) for m in models]
    ax.set_ylim(min(-0.1, np.nanmin(lows) - 0.05) if np.isfinite(np.nanmin(lows)) else -0.1, 1.05)
    ax.set_title(f"Reward quality per model ({metrics['models'][models[0]]['n_clips']} clips, split {metrics['split']}), "
                 "95 % bootstrap intervals", fontsize=9)  # fmt: skip
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))  # beside the bars, never over them
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _num(x) -> float:
    return float("nan") if x is None else float(x)


def best_baseline(models: dict, key: str) -> float | None:
    vals = [_num(models[b].get(key)) for b in BASELINE_NAMES if b in models]
    vals = [v for v in vals if np.isfinite(v)]
    if not vals:
        return None
    return min(vals) if key in LOWER_IS_BETTER else max(vals)


def not_above_baseline(models: dict, model: str, key: str) -> bool:
    """Whether a learned model's ``key`` fails to beat the best baseline on the same clips."""
    ref, v = best_baseline(models, key), _num(models[model].get(key))
    if model in BASELINE_NAMES or model == REFERENCE_NAME or ref is None or not np.isfinite(v):
        return False
    return v >= ref if key in LOWER_IS_BETTER else v <= ref


def cell(models: dict, model: str, key: str) -> str:
    v = models[model].get(key)
    if v is None or not np.isfinite(_num(v)):
        return "n/a"
    ci = models[model].get(f"{key}_ci")
    text = f"{v:.3f}" + (
        f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci and ci[0] is not None and np.isfinite(_num(ci[0])) else ""
    )
    return text + (" ✗" if not_above_baseline(models, model, key) else "")


def table(models: dict) -> list[str]:
    """Markdown: learned models first, then the baselines on the same clips; ✗ marks a learned number that is
    not better than the best baseline."""
    special = set(BASELINE_NAMES) | {REFERENCE_NAME}
    order = [m for m in models if m not in special] + [m for m in BASELINE_NAMES if m in models]
    order += [REFERENCE_NAME] if REFERENCE_NAME in models else []
    metric_cols = METRIC_COLUMNS + (PROGRESS_COLUMNS if has_progress(models) else [])
    cols = metric_cols + COUNT_COLUMNS
    lines = ["| model | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for m in order:
        cells = [cell(models, m, k) for k in metric_cols] + [str(models[m].get(k, "")) for k in COUNT_COLUMNS]
        name = f"{m} (baseline)" if m in BASELINE_NAMES else f"{m} (privileged reference)" if m == REFERENCE_NAME else m
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


PROGRESS_NOTE = (
    " `progress_corr` ranks each reward against the clip's own reward at each frame (rendered "
    "Meta-World clips: the simulator's shaped reward, the one RL's `oracle` uses; LeRobot datasets: "
    "their `next.reward`; true goal, `_other_goal`: another episode's goal), and `task_reward` is that "
    "reward scored as a model: privileged, goal-blind (its cf metrics are 0.5 by construction), shaped "
    "rather than an exact progress measure (Meta-World drawer-close's stays near 0 until the drawer "
    "shuts)."
)


def has_progress(models: dict) -> bool:
    return any(np.isfinite(_num(v.get("progress_corr"))) for v in models.values())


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
             f"- command: `{cmd}`", "- versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()),
             *[f"- {note}" for note in m.get("notes", [])], "",
             "Each cell: value [95 % bootstrap interval over clips]. ✗: a learned model not better than the best "
             f"baseline ({', '.join(b for b in BASELINE_NAMES if b in m['models'])}) on the same clips. `cf_auroc*` are paired (each frame under its true "
             "goal vs under a counterfactual goal); `voc_other_goal` is VOC with the last frame of another episode "
             "of the same task as the goal, as in RL." + (PROGRESS_NOTE if has_progress(m["models"]) else "") +
             " Definitions: `vidreward/eval/metrics.py`.", "",
             "## All evaluated clips", "", *table(m["models"]), ""]  # fmt: skip
    seen_cams = m.get("camera_seen_in_training", {})
    for key in ("by_seen_task_camera", "by_seen_task", "by_camera", "by_task"):
        for group, models in m.get(key, {}).items():
            cam = group.split("/")[-1] if key in ("by_camera", "by_seen_task_camera") else None
            mark = f" ({'seen' if seen_cams[cam] else 'unseen'} camera)" if cam in seen_cams else ""
            lines += [f"## {key.removeprefix('by_').replace('_', ' ')}: {group}{mark}", "", *table(models), ""]
    lines += ["## Plots", "", "![curves](curves.png)", "", "![summary](summary.png)", "",
              "Open the curves with every frame in Rerun: `rerun reward_curves.rrd`.", ""]  # fmt: skip
    (out / "report.md").write_text("\n".join(lines))


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not np.isfinite(x):
        return None
    return x


def write_outputs(out: Path, result: dict, rrd_clips: int, plot_clips: int, argv: list[str] | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    result["metrics"] = _json_safe(result["metrics"])  # NaN (no counterfactuals) as null: valid JSON
    (out / "metrics.json").write_text(json.dumps(result["metrics"], indent=2))
    write_rrd(out / "reward_curves.rrd", result, rrd_clips)
    plot_curves(out / "curves.png", result, plot_clips)
    plot_summary(out / "summary.png", result["metrics"])
    write_report(out, result, argv)
