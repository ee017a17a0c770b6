"""Where do the learned rewards stop transferring? VOC against camera azimuth, a fixed free camera every 30 degrees
around the workspace, on held-out episodes of the trained tasks, beside the baselines on the same clips.

    .venv/bin/python bench/view_sweep.py --run runs/default --train-shards data/shards --work bench/results/view-sweep
        [--azimuths 0,30,...] [--elevation -35] [--distance 1.85] [--copy docs/results/view-sweep]

Steps, each skipped when its output exists (so a rerun only redraws): ``vidreward render-demos`` of the 7 trained
tasks' held-out episodes (seed 1, the same episodes and demonstrator timing as ``make shards``' held-out clips,
default appearance) from the named ``corner``, ``corner2`` and ``corner3`` cameras plus ``--orbit`` cameras at
the azimuths, ``vidreward shards``, ``vidreward eval --split test`` (the per-camera breakdown is the sweep). Then ``sweep.csv``
(camera, azimuth, metric per model and baseline), ``sweep.md`` and ``sweep.png``: VOC against azimuth, the
training data's random free views as ticks (azimuth; ``corner2``'s excluded band shaded) and the named cameras as
points. The orbit cameras share ``corner2``'s elevation and distance by default, with the free camera's 45-degree
field of view and upright image (Meta-World's named corner cameras render upside down), so the azimuth is the one
thing that changes along the curve.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from vidreward.datasets.metaworld_render import VIEW_LOOKAT, VIEW_RANGES, make_env
from vidreward.eval.report import BASELINE_NAMES
from vidreward.pipeline.render_demos import orbit_name

REPO = Path(__file__).resolve().parents[1]
VR = [sys.executable, "-m", "vidreward"]
NAMED = ("corner", "corner3", "corner2")  # Meta-World's named cameras in the sweep (render order)
NOT_PLOTTED = (
    "discriminator",
    "random_encoder",
    "imagenet_lite0",
)  # in the table; the discriminator's VOC is not its job
OFFSET = {"corner2": 5.0, "corner3": -5.0}  # plotting only: corner2 and corner3 share an azimuth
METRICS = ("voc", "voc_other_goal", "cross_view_voc", "progress_corr")


def make(var: str) -> str:
    return subprocess.run(["make", "-s", f"print-{var}"], cwd=REPO, check=True, capture_output=True,
                          text=True).stdout.strip()  # fmt: skip


def run(cmd: list[str]) -> None:
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, check=True)


def build(a, work: Path) -> Path:
    """Render, shard and evaluate the sweep clips (each step once); returns the eval's metrics.json."""
    demos, shards, ev = work / "demos", work / "shards", work / "eval"
    if not (demos / "labels" / "test.json").exists():
        time_flags = make("TIME_FLAGS").split()
        run([*VR, "render-demos", "--tasks", a.tasks, "--episodes", str(a.episodes), "--seed", "1",
             "--cameras", "corner,corner2,corner3", "--orbit", a.azimuths, "--orbit-elevation", str(a.elevation),
             "--orbit-distance", str(a.distance), *time_flags, "--val-fraction", "0", "--test-fraction", "1",
             "--size", "128", "--workers", str(a.workers), "--output", str(demos)])  # fmt: skip
    if not (shards / "manifest.parquet").exists():
        run([*VR, "shards", "--source", "ssv2", "--input", str(demos), "--output", str(shards), "--size", "64",
             "--workers", str(a.workers)])  # fmt: skip
    if a.clips_only:
        sys.exit(f"view_sweep: clips in {shards} (--clips-only: no eval)")
    if not (ev / "metrics.json").exists():
        run([*VR, "eval", "--run", a.run, "--shards", str(shards), "--split", "test", "--output", str(ev)])
    return ev / "metrics.json"


def training_views(train_shards: Path) -> pd.DataFrame:
    """Azimuth and elevation of every distinct random free view in the training split."""
    clips = pd.read_parquet(train_shards / "manifest.parquet")
    if not {"camera", "pose", "view_params"} <= set(clips.columns):  # e.g. real video: no free views to mark
        return pd.DataFrame(columns=["azimuth", "elevation"])
    clips = clips[(clips["split"] == "train") & (clips["camera"] == "random")]
    rows = {}
    for pose, params in zip(clips["pose"], clips["view_params"]):
        p = json.loads(params) if isinstance(params, str) else dict(params)
        rows[pose] = (p["azimuth"], p["elevation"])
    return pd.DataFrame(sorted(rows.values()), columns=["azimuth", "elevation"])


@functools.cache
def named_azimuths(task: str = "reach-v3") -> dict[str, float]:
    """Azimuth (deg, free-camera convention) of each named camera's position about ``VIEW_LOOKAT``, read from
    Meta-World's model: where it stands on the orbit (corner 42, corner3 146, corner2 148 in metaworld 3.1)."""
    env = make_env(task, seed=0)
    try:
        env.reset()
        model, data = env.unwrapped.model, env.unwrapped.data
        out = {}
        for cam in NAMED:
            rel = np.asarray(VIEW_LOOKAT) - data.cam_xpos[model.camera(cam).id]
            out[cam] = float(np.degrees(np.arctan2(rel[1], rel[0])) % 360.0)
        return out
    finally:
        env.close()


def table(metrics: dict, azimuths: list[float], named: dict[str, float] | None = None) -> list[dict]:
    by_cam = metrics["by_camera"]
    named = named_azimuths() if named is None else named
    cams = [(orbit_name(az), az) for az in azimuths] + [(c, az) for c, az in named.items() if c in by_cam]
    rows = []
    for cam, az in cams:
        for name, m in by_cam[cam].items():
            rows.append({"camera": cam, "azimuth": az, "reward": name, "n_clips": m.get("n_clips"),
                         **{k: m.get(k) for k in METRICS}})  # fmt: skip
    return rows


def nearest_training_view(views: pd.DataFrame, azimuth: float, elevation: float) -> float:
    """Angle (deg) between a camera's viewing direction and the nearest training random view's."""

    def direction(az, el):
        az, el = np.deg2rad(np.asarray(az, float)), np.deg2rad(np.asarray(el, float))
        return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], -1)

    if views.empty:
        return float("nan")
    cos = direction(views["azimuth"], views["elevation"]) @ direction(azimuth, elevation)
    return float(np.degrees(np.arccos(np.clip(cos.max(), -1.0, 1.0))))


def write_md(rows: list[dict], path: Path, cmd: str, seen: dict, nearest: dict | None = None) -> None:
    df = pd.DataFrame(rows)
    rewards = [r for r in dict.fromkeys(df["reward"]) if r != "task_reward"]
    learned = [r for r in rewards if r not in BASELINE_NAMES]
    base = [r for r in rewards if r in BASELINE_NAMES]
    lines = [f"VOC (true goal) per camera, held-out episodes of the trained tasks; `{cmd}`", "",
             "| camera | azimuth | seen in training | nearest training random view (deg) | clips | " + " | ".join(learned)
             + " ‖ " + " | ".join(base) + " |", "|---|---|---|---|---|" + "---|" * len(rewards)]  # fmt: skip
    nearest = nearest or {}
    for cam, g in df.groupby("camera", sort=False):
        v = g.set_index("reward")["voc"]
        best = max(v[b] for b in base)
        cells = [f"{v[r]:.2f}" + ("" if v[r] > best else "✗") for r in learned] + [f"{v[b]:.2f}" for b in base]
        near = f"{nearest[cam]:.0f}" if cam in nearest else ""
        lines.append(f"| {cam} | {round(g['azimuth'].iloc[0], 1):g} | {seen.get(cam, '')} | {near} | {g['n_clips'].iloc[0]} | "
                     + " | ".join(cells[: len(learned)]) + " ‖ " + " | ".join(cells[len(learned):]) + " |")  # fmt: skip
    lines += [
        "",
        "✗: not above the best baseline on the same clips. Orbit cameras: upright free cameras, 45° field of view.",
    ]
    path.write_text("\n".join(lines) + "\n")


def plot(rows: list[dict], views: pd.DataFrame, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    df = pd.DataFrame(rows)
    df = df[~df["reward"].isin(NOT_PLOTTED)]
    orbit = df[df["camera"].str.startswith("orbit")]
    fig, ax = plt.subplots(figsize=(10, 5))
    lo, hi = VIEW_RANGES["azimuth_excluded"]
    ax.axvspan(lo, hi, color="0.9", label="azimuths no training view has (corner2 ± 25°)")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    learned = [r for r in dict.fromkeys(df["reward"]) if r not in BASELINE_NAMES and r != "task_reward"]
    styles = {r: dict(color=colors[i % len(colors)], lw=2, marker="o") for i, r in enumerate(learned)}
    styles.update({"pixel": dict(color="k", ls="--", marker="s"), "random_encoder": dict(color="0.5", ls=":", marker="^"),
                   "imagenet_lite0": dict(color="0.35", ls="-.", marker="v"),
                   "task_reward": dict(color="0.7", ls=(0, (1, 3)), marker=".")})  # fmt: skip
    for name, g in orbit.groupby("reward", sort=False):
        g = g.sort_values("azimuth")
        label = f"{name} (privileged reference)" if name == "task_reward" else name
        ax.plot(g["azimuth"], g["voc"], label=label, ms=4, **styles.get(name, {}))
    named = df[~df["camera"].str.startswith("orbit") & df["reward"].isin([*learned, "pixel"])]
    for name, g in named.groupby("reward", sort=False):
        st = styles.get(name, {})
        ax.scatter(g["azimuth"] + g["camera"].map(OFFSET).fillna(0), g["voc"], marker="*", s=120,
                   color=st.get("color", "k"), edgecolor="k", zorder=5)  # fmt: skip
    ymin = min(-0.2, float(np.nanmin(df["voc"].astype(float))) - 0.05)
    if len(views):
        ax.plot(views["azimuth"], np.full(len(views), ymin + 0.02), "|", color="tab:red", ms=14, mew=1.5,
                label=f"training random views ({len(views)}; elevation {views['elevation'].min():.0f}° to "
                      f"{views['elevation'].max():.0f}°)")  # fmt: skip
    g_az = named.groupby("camera")["azimuth"].first()
    for cam in named["camera"].unique():
        ax.annotate(cam + (" (unseen)" if cam == "corner2" else " (trained)"), (g_az[cam] + OFFSET.get(cam, 0), ymin + 0.06),
                    rotation=90, fontsize=7, ha="center", va="bottom")  # fmt: skip
    ax.scatter(
        [],
        [],
        marker="*",
        s=120,
        color="w",
        edgecolor="k",
        label="named camera (upside down, its own lens):\nlearned models and pixel",
    )
    ax.set(xlim=(-5, 365), ylim=(ymin, 1.0), xlabel="camera azimuth (deg; free camera, corner2's elevation and distance)",
           ylabel="VOC, true goal", title=title)  # fmt: skip
    ax.set_xticks(range(0, 361, 30))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", default="runs/default")
    ap.add_argument("--train-shards", type=Path, default=Path("data/shards"), help="the run's training shards (views)")
    ap.add_argument("--work", type=Path, default=Path("bench/results/view-sweep"))
    ap.add_argument("--tasks", default=None, help="default: make demo's DEMO_TASKS")
    ap.add_argument("--episodes", type=int, default=3, help="held-out episodes per task (seed 1)")
    ap.add_argument("--azimuths", default=",".join(str(a) for a in range(0, 360, 30)))
    ap.add_argument("--elevation", type=float, default=-35.0, help="orbit elevation (deg; corner2's)")
    ap.add_argument("--distance", type=float, default=1.85, help="orbit distance (m; corner2's)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--clips-only", action="store_true", help="render and shard the clips, then stop (no models needed)"
    )
    ap.add_argument("--copy", type=Path, default=None, help="also copy the eval, tables and plot here")
    a = ap.parse_args()
    a.tasks = a.tasks or make("DEMO_TASKS")
    azimuths = [float(v) for v in a.azimuths.split(",")]
    a.work.mkdir(parents=True, exist_ok=True)
    metrics = json.loads(build(a, a.work).read_text())
    rows = table(metrics, azimuths)
    with open(a.work / "sweep.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    cmd = " ".join(["bench/view_sweep.py", "--run", a.run, "--train-shards", str(a.train_shards), "--azimuths",
                    a.azimuths, "--elevation", f"{a.elevation:g}", "--distance", f"{a.distance:g}"])  # fmt: skip
    seen = {c: ("yes" if s else "no") for c, s in metrics.get("camera_seen_in_training", {}).items()}
    views = training_views(a.train_shards)
    nearest = {orbit_name(az): nearest_training_view(views, az, a.elevation) for az in azimuths}
    write_md(rows, a.work / "sweep.md", cmd, seen, nearest)
    plot(rows, views, a.work / "sweep.png", f"VOC by camera azimuth, held-out episodes of the trained tasks ({a.run})")
    print((a.work / "sweep.md").read_text())
    if a.copy:
        a.copy.mkdir(parents=True, exist_ok=True)
        for name in ("sweep.csv", "sweep.md", "sweep.png"):
            shutil.copy(a.work / name, a.copy / name)
        (a.copy / "eval").mkdir(exist_ok=True)
        for name in ("metrics.json", "report.md"):  # the evidence; the eval's plots and recording stay in --work
            shutil.copy(a.work / "eval" / name, a.copy / "eval" / name)


if __name__ == "__main__":
    main()
