"""Reward-quality metrics. Each takes plain arrays, so training validation and the eval stage share them.

Every clip-level metric is a weighted mean of per-clip values (``per_clip_*`` below), so one bootstrap over
clips (``bootstrap_ci``) gives each a 95 % interval. Counterfactual metrics leave out the last frames of a
clip (``goal_tail``): the true-goal curve ends on the goal frame itself and its near-copies, where any
distance-like reward wins for free.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import rankdata, spearmanr

TAIL_FRACTION = 0.1  # the final 10 % of a clip (at least one frame) is left out of counterfactual metrics


def value_order_correlation(rewards: np.ndarray) -> float:
    """VOC: Spearman rank correlation between a clip's rewards and the frame index.

    Source: Ma et al. 2024, "Vision Language Models are In-Context Value Learners" (GVL). For a clip with
    its true goal, 1 means the reward rises monotonically towards the goal. A constant reward counts as 0.
    """
    r = np.asarray(rewards, dtype=np.float64)
    if r.size < 2 or np.ptp(r) == 0:
        return 0.0
    return float(spearmanr(np.arange(r.size), r).statistic)


def progress_correlation(rewards: np.ndarray, progress: np.ndarray) -> float:
    """Spearman rank correlation between a clip's rewards and the task's own measure of progress at each frame
    (the simulator's dense reward, where a clip carries one). VOC orders by time, which is progress only while
    the demonstrator never hesitates, slows or retries; this orders by what the task's shaped reward measures.
    0 when either is constant (as VOC), NaN when the clip has no progress."""
    r, p = np.asarray(rewards, np.float64), np.asarray(progress, np.float64)
    if p.size != r.size or not np.isfinite(p).all():
        return float("nan")
    if r.size < 2 or np.ptp(r) == 0 or np.ptp(p) == 0:
        return 0.0
    return float(spearmanr(p, r).statistic)


def mean_voc(curves: list[np.ndarray]) -> float:
    """Mean VOC over clips (each curve: rewards along one clip with its true goal)."""
    return float(np.mean([value_order_correlation(c) for c in curves])) if curves else float("nan")


def auroc(positive: np.ndarray, negative: np.ndarray) -> float:
    """Area under the ROC curve of telling ``positive`` scores from ``negative`` ones (Mann-Whitney U,
    ties count half): 1 = perfectly separated, 0.5 = indistinguishable."""
    pos, neg = np.asarray(positive, float).ravel(), np.asarray(negative, float).ravel()
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    ranks = rankdata(np.concatenate([pos, neg]))
    u = ranks[: pos.size].sum() - pos.size * (pos.size + 1) / 2
    return float(u / (pos.size * neg.size))


def goal_tail(n_frames: int, fraction: float = TAIL_FRACTION) -> int:
    """Number of final frames left out of counterfactual metrics: ``max(1, ceil(fraction * T))``."""
    return max(1, math.ceil(fraction * n_frames))


def per_clip_paired_auroc(true: np.ndarray, cfs: list[np.ndarray], fraction: float = TAIL_FRACTION) -> float:
    """Paired counterfactual AUROC of one clip.

    For every frame ``s`` outside the goal tail and every counterfactual goal ``g'``: 1 if
    ``r(s, g_true) > r(s, g')``, 0.5 if equal, 0 otherwise; averaged over frames and goals. The same frame is
    scored under two goals, so anything that depends only on the clip (its length, its scale, its camera)
    cancels. NaN when the clip has no counterfactuals or no frame outside the tail.
    """
    true = np.asarray(true, float)
    keep = len(true) - goal_tail(len(true), fraction)
    if not cfs or keep < 1:
        return float("nan")
    t = true[:keep]
    c = np.stack([np.asarray(x, float)[:keep] for x in cfs])
    return float(np.mean((t > c) + 0.5 * (t == c)))


def per_clip_margin(true: np.ndarray, cfs: list[np.ndarray], fraction: float = TAIL_FRACTION) -> float:
    """Mean over frames outside the goal tail of ``r(s, g_true) - mean_g' r(s, g')`` (unscaled)."""
    true = np.asarray(true, float)
    keep = len(true) - goal_tail(len(true), fraction)
    if not cfs or keep < 1:
        return float("nan")
    return float(np.mean(true[:keep] - np.mean([np.asarray(x, float)[:keep] for x in cfs], axis=0)))


def per_clip_misorder(curve: np.ndarray) -> tuple[float, int]:
    """(misordered consecutive pairs, pairs) of a true-goal curve: a decrease counts 1, a tie 0.5, so a flat
    curve scores 0.5, like chance (HOLD's misclassification rate of temporal order, Alakuijala et al. Sec. 4)."""
    d = np.diff(np.asarray(curve, float))
    return float((d < 0).sum() + 0.5 * (d == 0).sum()), int(d.size)


def misorder_rate(curves: list[np.ndarray]) -> float:
    """Misordered consecutive pairs over all pairs of all clips (ties half; see ``per_clip_misorder``)."""
    counts = [per_clip_misorder(c) for c in curves]
    tot = sum(n for _, n in counts)
    return float(sum(m for m, _ in counts) / tot) if tot else float("nan")


def paired_cf_auroc(true_curves: list[np.ndarray], cf_curves: list[list[np.ndarray]]) -> float:
    """Mean over clips of ``per_clip_paired_auroc`` (clips without counterfactuals are skipped)."""
    vals = np.array([per_clip_paired_auroc(t, c) for t, c in zip(true_curves, cf_curves)])
    vals = vals[~np.isnan(vals)]
    return float(vals.mean()) if vals.size else float("nan")


def cf_margin(true_curves: list[np.ndarray], cf_curves: list[list[np.ndarray]]) -> float:
    """Mean over clips of ``per_clip_margin``, in units of the standard deviation of the true-goal rewards
    (pooled over all clips) so models on different scales compare."""
    if not true_curves:
        return float("nan")
    scale = np.std(np.concatenate(true_curves)) or 1.0
    diffs = np.array([per_clip_margin(t, c) for t, c in zip(true_curves, cf_curves)])
    diffs = diffs[~np.isnan(diffs)]
    return float(diffs.mean() / scale) if diffs.size else float("nan")


def pooled_cf_auroc(true_curves: list[np.ndarray], cf_curves: list[list[np.ndarray]]) -> float:
    """The unpaired AUROC earlier versions reported as ``cf_auroc``: one mean true-goal reward per clip
    against one mean per (clip, counterfactual goal), pooled over clips. Differences of scale between clips
    decide it as much as the goal does; kept only to compare with old reports."""
    pos = np.array([np.mean(t) for t, c in zip(true_curves, cf_curves) if c])
    neg = np.array([np.mean(x) for c in cf_curves for x in c])
    return auroc(pos, neg)


def _valid(values, weights) -> tuple[np.ndarray, np.ndarray]:
    """Per-clip values and weights without the clips a metric is undefined for (NaN value or zero weight)."""
    v = np.asarray(values, float)
    w = np.ones_like(v) if weights is None else np.asarray(weights, float)
    ok = ~np.isnan(v) & (w > 0)
    return v[ok], w[ok]


def weighted_mean(values, weights=None) -> float:
    """``sum(v w) / sum(w)`` over the clips the metric is defined for (NaN if none): every clip-level metric."""
    v, w = _valid(values, weights)
    return float((v * w).sum() / w.sum()) if v.size else float("nan")


def bootstrap_ci(values: np.ndarray, weights: np.ndarray | None = None, n_boot: int = 1000, seed: int = 0,
                 level: float = 0.95) -> list[float]:  # fmt: skip
    """Percentile bootstrap interval of ``weighted_mean``, resampling clips."""
    v, w = _valid(values, weights)
    if v.size == 0:
        return [float("nan"), float("nan")]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, v.size, size=(n_boot, v.size))
    stats = (v[idx] * w[idx]).sum(1) / w[idx].sum(1)
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return [float(lo), float(hi)]
