"""Reward-quality metrics. Each takes plain arrays, so training validation and the eval stage share them."""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata, spearmanr


def value_order_correlation(rewards: np.ndarray) -> float:
    """VOC: Spearman rank correlation between a clip's rewards and the frame index.

    Source: Ma et al. 2024, "Vision Language Models are In-Context Value Learners" (GVL). For a clip with
    its true goal, 1 means the reward rises monotonically towards the goal. A constant reward counts as 0.
    """
    r = np.asarray(rewards, dtype=np.float64)
    if r.size < 2 or np.ptp(r) == 0:
        return 0.0
    return float(spearmanr(np.arange(r.size), r).statistic)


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


def cf_margin(true_curves: list[np.ndarray], cf_curves: list[list[np.ndarray]]) -> float:
    """Mean over clips of (mean true-goal reward - mean counterfactual reward), in units of the standard
    deviation of the true-goal rewards (pooled over all clips) so models on different scales compare."""
    if not true_curves:
        return float("nan")
    scale = np.std(np.concatenate(true_curves)) or 1.0
    diffs = [np.mean(t) - np.mean([np.mean(c) for c in cfs]) for t, cfs in zip(true_curves, cf_curves) if cfs]
    return float(np.mean(diffs) / scale) if diffs else float("nan")


def misorder_rate(curves: list[np.ndarray]) -> float:
    """Fraction of consecutive frame pairs whose reward decreases along the true-goal curve (HOLD's
    misclassification rate of temporal order, Alakuijala et al. Sec. 4)."""
    dec = tot = 0
    for c in curves:
        d = np.diff(np.asarray(c, float))
        dec += int((d < 0).sum())
        tot += d.size
    return float(dec / tot) if tot else float("nan")
