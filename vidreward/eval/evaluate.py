"""``vidreward eval``: true-goal versus counterfactual-goal reward curves for every held-out clip.

For each clip (its last frame is the true goal) and each model: the reward at every frame with the true
goal, with K counterfactual goals from clips of other classes, and with K hard counterfactual goals from
other episodes of the same class (never the same source video). Counterfactual goals come from the clips
being evaluated, from the positive's view (pose, else camera) where there is one, chosen with ``--seed``. Every
clip is first resized to the run's resolution (``resize_frames``), so clips of any size and aspect ratio
share one evaluation. Metrics, paired and with bootstrap intervals: ``vidreward/eval/metrics.py``. Where every
clip carries the task's own reward per frame (``task_reward``: rendered Meta-World clips, LeRobot datasets that log
one), each reward is also ranked against it (``progress_corr``) and it is scored as a privileged reference row.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from vidreward.datasets.sampler import ClipCache
from vidreward.datasets.shards import FrameShards, clip_classes, clip_sources, clip_views, same_view_first
from vidreward.eval.baselines import BASELINES
from vidreward.eval.metrics import (
    TAIL_FRACTION,
    bootstrap_ci,
    per_clip_margin,
    per_clip_misorder,
    per_clip_paired_auroc,
    pooled_cf_auroc,
    progress_correlation,
    value_order_correlation,
    weighted_mean,
)
from vidreward.models.feature_cache import attach_feature_cache

log = logging.getLogger(__name__)
PROGRESS_COLUMN = "task_reward"  # the clip's own reward per frame in the manifest (render-demos, LeRobot next.reward)
REFERENCE = "task_reward"  # the row that scores it as a reward


@dataclass
class EvalConfig:
    run: Path  # a `vidreward train` run folder
    shards: Path  # frame shards to evaluate on
    output: Path
    split: str = "val"  # val | test | all (all: every clip; for shards never trained on)
    models: list[str] | None = None  # default: every model in the run plus the combined rank2reward
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    clips: int | None = None  # evaluate at most this many clips (a seeded sample)
    counterfactuals: int = 3  # K goals from other labels and K from the same label
    seed: int = 0
    holdout_labels: list[str] = field(default_factory=list)  # evaluate only clips of these labels/tasks
    device: str = "cpu"
    rrd_clips: int = 8  # clips logged to the Rerun recording
    plot_clips: int = 4  # clips shown in curves.png

    def __post_init__(self) -> None:
        self.run, self.shards, self.output = Path(self.run), Path(self.shards), Path(self.output)
        if self.split not in ("val", "test", "all"):
            raise ValueError(f"--split must be val, test or all, got {self.split!r}")
        if self.counterfactuals < 1:
            raise ValueError("--counterfactuals must be at least 1")
        bad = [b for b in self.baselines if b not in BASELINES]
        if bad:
            raise ValueError(f"unknown baseline(s) {', '.join(bad)}; choose from {', '.join(BASELINES)}")


def discover_models(run: Path) -> list[str]:
    """Model folders of a run: those holding a checkpoint or a rank2reward spec."""
    if not run.is_dir():
        raise FileNotFoundError(f"run folder not found: {run}")
    names = sorted(p.name for p in run.iterdir() if p.is_dir() and ((p / "best.pt").exists() or (p / "last.pt").exists()
                                                                     or (p / "spec.yaml").exists()))  # fmt: skip
    if not names:
        raise FileNotFoundError(f"no trained models in {run} (expected <model>/best.pt from `vidreward train`)")
    return names


def select_clips(shards: FrameShards, cfg: EvalConfig) -> pd.DataFrame:
    df = shards.clips
    if cfg.split == "val":
        df = df[df["split"].isin(["validation", "val"])]
    elif cfg.split == "test":
        df = df[df["split"] == "test"]
    if cfg.holdout_labels:
        mask = np.zeros(len(df), bool)
        for col in ("label", "task", "class"):
            if col in df:
                mask |= df[col].astype(str).isin(cfg.holdout_labels).to_numpy()
        df = df[mask]
    if len(df) < 2:
        raise ValueError(f"only {len(df)} clips in {cfg.shards} for --split {cfg.split}; need at least 2")
    if cfg.clips and len(df) > cfg.clips:
        df = df.sample(cfg.clips, random_state=cfg.seed).sort_values("clip_id")
    return df.reset_index(drop=True)


def choose_counterfactuals(df: pd.DataFrame, k: int, seed: int) -> list[tuple[list[int], list[int]]]:
    """For each clip: (K indices of clips of other classes, K indices of other clips of the same class).

    Never a clip of the same source video (another view of the same episode, an overlapping window of the
    same Ego4D video); the same view where there is one (``clip_views``: the jittered pose, else the camera);
    nothing for an unlabelled clip.
    The same-class goals are also the goals of ``voc_other_goal``: the last frame of another episode of the
    task, as a policy's goal image would be."""
    rng = np.random.default_rng(seed)
    classes, sources = clip_classes(df), clip_sources(df)
    views = clip_views(df)  # the same pose (or camera) where there is one: the view never gives a goal away
    out = []
    idx = np.arange(len(df))
    for i in range(len(df)):
        if classes[i] == "":
            out.append(([], []))
            continue
        usable = (sources != sources[i]) & (classes != "")
        other = idx[usable & (classes != classes[i])]
        same = idx[usable & (classes == classes[i])]
        picks = []
        for pool in (other, same):
            pool = same_view_first(pool, views, views[i])
            picks.append([int(j) for j in rng.choice(pool, size=min(k, len(pool)), replace=False)] if len(pool) else [])
        out.append((picks[0], picks[1]))
    return out


def cross_view_goals(df: pd.DataFrame, k: int) -> list[list[int]]:
    """For each clip: up to K other clips of the same source video seen from another view (the same episode,
    another camera): their last frames are the goals of ``cross_view_voc``."""
    sources, views = clip_sources(df), clip_views(df)
    out = []
    for i in range(len(df)):
        pool = np.flatnonzero((sources == sources[i]) & (views != views[i]))
        out.append([int(j) for j in pool[:k]])
    return out


def run_configs(run: Path) -> list[dict]:
    """The ``config.yaml`` of every model folder of a run, parsed once per eval."""
    import yaml

    return [yaml.safe_load(p.read_text()) or {} for p in sorted(run.glob("*/config.yaml"))]


def run_resolution(configs: list[dict], default: int = 64) -> int:
    """The input resolution the run's models were trained at (baselines are scored at the same one)."""
    for meta in configs:
        res = (meta.get("model_config") or {}).get("encoder", {}).get("resolution")
        if res:
            return int(res)
    return default


def selection_clips(configs: list[dict]) -> tuple[str | None, set[str]]:
    """(manifest fingerprint, clip ids) the run's checkpoints were selected on."""
    for meta in configs:
        if "selection_clips" in meta:
            return meta.get("manifest_fingerprint"), set(meta["selection_clips"])
    return None, set()


def load_models(cfg: EvalConfig, resolution: int) -> dict:
    from vidreward.models import load_reward

    names = cfg.models or discover_models(cfg.run)
    models, loaded = {}, {}  # a model inside an ensemble or Eq. 5 is the same object as its own folder's
    for name in names:
        try:
            models[name] = load_reward(cfg.run / name, device=cfg.device, loaded=loaded)
        except FileNotFoundError:
            raise
        except Exception as err:  # noqa: BLE001  (a checkpoint from another version, a corrupt file)
            raise ValueError(f"cannot load model {name} from {cfg.run / name}: {type(err).__name__}: {err}") from None
    for b in cfg.baselines:
        models[b] = BASELINES[b](resolution=resolution)
    return models


def torch_models(reward) -> list:
    """The trained ``RewardModel``s behind a frozen reward (two for Rank2Reward Eq. 5, one per member of an
    ensemble, its member's behind a test-time augmentation; none for a baseline)."""
    if hasattr(reward, "members"):
        return [m for member in reward.members for m in torch_models(member)]
    if hasattr(reward, "member"):  # a test-time augmentation's model
        return torch_models(reward.member)
    if hasattr(reward, "ranking"):  # either part may itself be an ensemble
        return torch_models(reward.ranking) + torch_models(reward.discriminator)
    return [reward.model] if hasattr(reward, "model") else []


def score_clip(model, frames: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """(len(goals), T) rewards of ``frames`` (T, S, S, 3) against each goal (G, S, S, 3), in one batched call."""
    if hasattr(model, "reward_matrix"):
        return model.reward_matrix(frames, goals)
    t = len(frames)
    tiled = np.concatenate([frames] * len(goals))
    goal_batch = np.repeat(goals, t, axis=0)
    return model.reward(tiled, goal_batch).reshape(len(goals), t)


def _stat(values, weights=None) -> tuple[float, list[float]]:
    return weighted_mean(values, weights), bootstrap_ci(values, weights)


def clip_progress(df: pd.DataFrame) -> list[np.ndarray | None]:
    """Per clip, the task's progress at each of its frames, or None where it has none or it does not align.

    ``task_reward`` holds one value per frame of the clip's source video (Meta-World's dense reward from
    ``render-demos``; a LeRobot dataset's ``next.reward``); where the shards resampled the video (``source_fps`` !=
    ``fps``), frame k takes the value of the source frame shown k / fps seconds into the clip, as
    ``decode_resampled`` picks frames. A constant reward (a dataset that logs none) says nothing: None."""
    if PROGRESS_COLUMN not in df:
        return [None] * len(df)
    out = []
    for _, row in df.iterrows():
        v, n = row[PROGRESS_COLUMN], int(row["num_frames"])
        p = None if v is None or np.isscalar(v) else np.asarray(v, np.float64)
        if p is not None and p.size != n and row.get("source_fps") and row.get("fps"):
            src = np.floor(np.arange(n) / float(row["fps"]) * float(row["source_fps"]) + 1e-6).astype(int)
            p = p[src] if src.max() < p.size else None
        ok = p is not None and p.size == n and np.isfinite(p).all() and np.ptp(p) > 0
        out.append(p if ok else None)
    return out


def reference_curve(progress: np.ndarray, n_cf: int, n_hard: int, n_cross: int) -> dict:
    """The task's progress scored like a model: goal-blind, so its curve under every goal is the same."""
    tile = lambda k: np.tile(progress, (k, 1))
    return {"true": progress, "cf": tile(n_cf), "hard": tile(n_hard), "cross": tile(n_cross), "progress": progress}


def metrics_for(curves: list[dict]) -> dict:
    """Metrics of one model over clips; each with a 95 % bootstrap interval over clips in ``<name>_ci``.
    Definitions: ``vidreward/eval/metrics.py``."""
    true = [c["true"] for c in curves]
    cf = [list(c["cf"]) for c in curves]
    hard = [list(c["hard"]) for c in curves]
    scale = (float(np.std(np.concatenate(true))) if true else 0.0) or 1.0
    misorder = [per_clip_misorder(t) for t in true]
    per_clip = {
        "voc": ([value_order_correlation(t) for t in true], None),
        "voc_other_goal": ([np.mean([value_order_correlation(h) for h in hs]) if hs else np.nan for hs in hard], None),
        "cross_view_voc": (
            [
                np.mean([value_order_correlation(x) for x in xs]) if len(xs) else np.nan
                for xs in (c.get("cross", []) for c in curves)
            ],
            None,
        ),
        "cf_auroc": ([per_clip_paired_auroc(t, c) for t, c in zip(true, cf)], None),
        "cf_auroc_same_label": ([per_clip_paired_auroc(t, h) for t, h in zip(true, hard)], None),
        "cf_margin": ([per_clip_margin(t, c) / scale for t, c in zip(true, cf)], None),
        "misorder_rate": ([m / n if n else np.nan for m, n in misorder], [n for _, n in misorder]),
        "progress_corr": (
            [
                progress_correlation(c["true"], c["progress"]) if c.get("progress") is not None else np.nan
                for c in curves
            ],
            None,
        ),
        "progress_corr_other_goal": (
            [
                np.mean([progress_correlation(h, c["progress"]) for h in c["hard"]])
                if c.get("progress") is not None and len(c["hard"])
                else np.nan
                for c in curves
            ],
            None,
        ),
    }
    out: dict = {}
    for key, (values, weights) in per_clip.items():
        out[key], out[f"{key}_ci"] = _stat(values, weights)
    out["cf_auroc_pooled"] = pooled_cf_auroc(true, cf)
    out.update({"n_clips": len(true), "n_counterfactuals": int(sum(len(c) + len(h) for c, h in zip(cf, hard))),
                "n_other_goal_pairs": int(sum(len(h) for h in hard)),
                "n_cross_view_pairs": int(sum(len(c.get("cross", [])) for c in curves))})  # fmt: skip
    return out


def evaluate(cfg: EvalConfig) -> dict:
    if not (cfg.shards / "manifest.parquet").exists():
        raise FileNotFoundError(f"no manifest.parquet in {cfg.shards} (run `vidreward shards` first)")
    shards = FrameShards(cfg.shards)
    df = select_clips(shards, cfg)
    configs = run_configs(cfg.run)
    resolution = run_resolution(configs)
    models = load_models(cfg, resolution)
    trained = list({id(m): m for r in models.values() for m in torch_models(r)}.values())  # each model once
    attach_feature_cache(trained, shards, list(df["clip_id"]), resolution)
    cache = ClipCache(shards, size=resolution)  # every clip at the models' resolution: any sizes can batch
    cfs = choose_counterfactuals(df, cfg.counterfactuals, cfg.seed)
    cross = cross_view_goals(df, cfg.counterfactuals)
    notes = [f"counterfactual metrics leave out the last {TAIL_FRACTION:.0%} of each clip (at least one frame): "
             "the goal frame and its near-copies"]  # fmt: skip
    fingerprint, selected = selection_clips(configs)
    overlap = int(df["clip_id"].isin(selected).sum()) if fingerprint == shards.fingerprint() else 0
    if overlap:
        msg = (f"{overlap} of {len(df)} evaluated clips are the clips best.pt was selected on: these numbers are "
               "optimistic; report a test split or held-out shards")  # fmt: skip
        log.warning(msg)
        notes.append("WARNING: " + msg)
    unlabelled = int((clip_classes(df) == "").sum())
    if unlabelled:
        notes.append(f"{unlabelled} clips have no class (an unlabelled split): evaluated for voc only")
    progress = clip_progress(df)
    with_progress = sum(p is not None for p in progress)
    curves: dict[str, list[dict]] = {m: [] for m in models}
    if with_progress == len(df):  # a privileged reference row: the task's own shaped reward, scored as a model
        curves[REFERENCE] = []
        notes.append(f"`{REFERENCE}` is the clips' own reward at each frame (rendered Meta-World clips: the "
                     "simulator's dense reward, the RL oracle's; a LeRobot dataset: its next.reward), privileged and "
                     "goal-blind: how far time order and the task's reward agree on these clips; `progress_corr` "
                     "ranks each reward against it")  # fmt: skip
    elif with_progress:
        notes.append(f"only {with_progress} of {len(df)} clips carry `{PROGRESS_COLUMN}`: progress_corr on those only")
    bar = tqdm(total=len(df) * len(models), desc="eval", unit="clip", dynamic_ncols=True)
    for i, row in df.iterrows():
        frames = cache(row["clip_id"])
        other, same = cfs[i]
        goals = np.stack([frames[-1]] + [cache(df.loc[j, "clip_id"])[-1] for j in other + same + cross[i]])
        n_o, n_s = len(other), len(same)
        ids = {"cf_ids": [df.loc[j, "clip_id"] for j in other], "hard_ids": [df.loc[j, "clip_id"] for j in same]}
        for name, model in models.items():
            r = score_clip(model, frames, goals)
            curves[name].append({"clip_id": row["clip_id"], "true": r[0], "cf": r[1 : 1 + n_o],
                                 "hard": r[1 + n_o : 1 + n_o + n_s], "cross": r[1 + n_o + n_s :], **ids,
                                 "progress": progress[i]})  # fmt: skip
            bar.update(1)
        if REFERENCE in curves:
            curves[REFERENCE].append({"clip_id": row["clip_id"], **reference_curve(progress[i], n_o, n_s, len(cross[i])),
                                      **ids})  # fmt: skip
    bar.close()
    result = {"models": {m: metrics_for(c) for m, c in curves.items()}, "split": cfg.split,
              "run": str(cfg.run), "shards": str(cfg.shards), "seed": cfg.seed, "resolution": resolution,
              "counterfactuals_per_kind": cfg.counterfactuals, "goal_tail_fraction": TAIL_FRACTION,
              "selection_overlap_clips": overlap, "notes": notes}  # fmt: skip
    # Breakdowns by camera, by class, and by whether the class was seen in training.
    groups = {}
    if "camera" in df:
        groups["by_camera"] = df["camera"].fillna("").astype(str).to_numpy()
    groups["by_task"] = clip_classes(df)
    seen = trained_labels(configs)
    seen_cams = trained_cameras(configs)
    if seen_cams is not None and "by_camera" in groups:
        result["camera_seen_in_training"] = {c: c in seen_cams for c in sorted(set(groups["by_camera"]))}
    if seen is not None:
        groups["by_seen_task"] = np.where(np.isin(clip_classes(df), list(seen)), "seen", "unseen")
        if "by_camera" in groups:  # e.g. "seen/corner2": trained tasks from an unseen view
            groups["by_seen_task_camera"] = np.char.add(np.char.add(groups["by_seen_task"].astype(str), "/"),
                                                        groups["by_camera"].astype(str))  # fmt: skip
    for key, values in groups.items():
        result[key] = {}
        for v in sorted(set(values)):
            sel = np.flatnonzero(values == v)
            if len(sel) >= 1:
                result[key][v] = {m: metrics_for([c[j] for j in sel]) for m, c in curves.items()}
    return {"metrics": result, "curves": curves, "clips": df, "cache": cache}


def trained_cameras(configs: list[dict]) -> set[str] | None:
    """Cameras of the run's training clips (from its config, else its training manifest); None if unknown."""
    for meta in configs:
        if meta.get("train_cameras") is not None:
            return set(meta["train_cameras"])
        shards = Path(meta.get("train", {}).get("shards", ""))
        if (shards / "manifest.parquet").exists():
            df = pd.read_parquet(shards / "manifest.parquet")
            if "camera" in df:
                return set(df.loc[df["split"] == "train", "camera"].dropna().astype(str))
    return None


def trained_labels(configs: list[dict]) -> set[str] | None:
    """Labels/tasks the run trained on, read from its config (None if unknown)."""
    for meta in configs:
        if meta.get("train_labels") is not None:
            return set(meta["train_labels"])
        shards = Path(meta.get("train", {}).get("shards", ""))
        if (shards / "manifest.parquet").exists():  # older runs: recompute from the training manifest
            df = pd.read_parquet(shards / "manifest.parquet")
            hold = set(meta["train"].get("holdout_labels") or [])
            return {lab for lab in clip_classes(df) if lab not in hold}
    return None
