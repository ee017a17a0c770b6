"""RL outputs people look at: the Rerun recording of evaluation episodes and learning-curve plots."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path

import numpy as np
import yaml


def write_episodes_rrd(path: Path, episodes: list[dict], camera: str, reward_name: str) -> None:
    """Per evaluation episode: frames, learned reward, env reward and success on a shared ``step`` timeline,
    with a default blueprint (one tab per episode: image beside the time series)."""
    import rerun as rr
    import rerun.blueprint as rrb

    tabs = [
        rrb.Horizontal(
            rrb.Spatial2DView(origin=f"episodes/{i}/frame", name="frames"),
            rrb.TimeSeriesView(origin=f"episodes/{i}/signals", name="signals"),
            column_shares=[1, 2],
            name=f"episode {i}",
        )  # fmt: skip
        for i in range(len(episodes))
    ]
    rec = rr.RecordingStream("vidreward_rl")
    rec.save(str(path), default_blueprint=rrb.Blueprint(rrb.Tabs(*tabs), collapse_panels=True))
    for i, ep in enumerate(episodes):
        frames = ep[f"frames_{camera}"]
        for t in range(len(ep["actions"])):
            rec.set_time("step", sequence=t)
            rec.log(f"episodes/{i}/frame", rr.Image(frames[t + 1]))
            rec.log(f"episodes/{i}/signals/learned_reward_{reward_name}", rr.Scalars(float(ep["learned"][t])))
            rec.log(f"episodes/{i}/signals/env_reward", rr.Scalars(float(ep["rewards"][t])))
            rec.log(f"episodes/{i}/signals/success", rr.Scalars(float(ep["successes"][t])))
    rec.flush()


def read_eval(out: Path) -> tuple[dict, list[dict]]:
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    with (out / "eval.csv").open() as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return cfg, rows


def compare_plot(outs: list[Path], path: Path) -> dict:
    """Success rate vs env steps; runs of the same task and reward (different seeds) are averaged, with
    the min-max spread shaded. Returns the plotted curves."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups: dict[tuple[str, str], list[list[dict]]] = defaultdict(list)
    for out in outs:
        if not (Path(out) / "eval.csv").exists():
            raise FileNotFoundError(f"no eval.csv in {out} (is it a `vidreward rl` output?)")
        cfg, rows = read_eval(Path(out))
        groups[(cfg["task"], cfg["reward"])].append(rows)
    tasks = sorted({t for t, _ in groups})
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.2 * len(tasks), 3.4), squeeze=False)
    curves = {}
    for (task, reward), runs in sorted(groups.items()):
        ax = axes[0][tasks.index(task)]
        steps = sorted(set.intersection(*[{r["step"] for r in rows} for rows in runs]))
        vals = np.array([[next(r["success_rate"] for r in rows if r["step"] == s) for s in steps] for rows in runs])
        mean = vals.mean(0)
        ax.plot(steps, mean, label=f"{reward} ({len(runs)} seed{'s' if len(runs) > 1 else ''})")
        if len(runs) > 1:
            ax.fill_between(steps, vals.min(0), vals.max(0), alpha=0.2)
        ax.set_title(task)
        ax.set_xlabel("env steps")
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.02, 1.02)
        curves[f"{task}/{reward}"] = {"steps": steps, "mean": mean.tolist(), "n_seeds": len(runs)}
    for ax in axes[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return curves
