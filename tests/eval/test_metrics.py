import numpy as np
import pytest

from vidreward.eval.metrics import (
    auroc,
    bootstrap_ci,
    cf_margin,
    goal_tail,
    mean_voc,
    misorder_rate,
    paired_cf_auroc,
    per_clip_paired_auroc,
    pooled_cf_auroc,
    progress_correlation,
    value_order_correlation,
)


def test_perfect_curve():
    c = np.arange(10.0)
    assert value_order_correlation(c) == pytest.approx(1.0)
    assert misorder_rate([c]) == 0.0


def test_reversed_and_constant_curves():
    assert value_order_correlation(-np.arange(5.0)) == pytest.approx(-1.0)
    assert value_order_correlation(np.ones(5)) == 0.0
    assert mean_voc([np.arange(4.0), np.ones(4)]) == pytest.approx(0.5)


def test_voc_hand_computed():
    # ranks of [1, 3, 2, 4] vs [1, 2, 3, 4]: d = [0, 1, -1, 0], rho = 1 - 6*2 / (4*15) = 0.8
    assert value_order_correlation(np.array([1.0, 3.0, 2.0, 4.0])) == pytest.approx(0.8)


def test_progress_correlation_ranks_against_the_tasks_progress_not_time():
    # A demonstrator that pauses then retries: progress [0, 1, 1, 1, 0.5, 2]; a reward that copies it is 1 here
    # while its VOC (time order) is below 1.
    progress = np.array([0.0, 1.0, 1.0, 1.0, 0.5, 2.0])
    assert progress_correlation(progress, progress) == pytest.approx(1.0)
    assert value_order_correlation(progress) < 0.9
    # Hand-computed: ranks of r = [1, 2, 3, 4] vs ranks of p = [1, 3, 2, 4]: rho = 0.8.
    assert progress_correlation(np.arange(4.0), np.array([0.0, 2.0, 1.0, 3.0])) == pytest.approx(0.8)
    assert progress_correlation(np.arange(4.0), -np.arange(4.0)) == pytest.approx(-1.0)
    assert progress_correlation(np.ones(4), np.arange(4.0)) == 0.0  # a flat reward, as VOC counts it
    assert progress_correlation(np.arange(4.0), np.ones(4)) == 0.0
    assert np.isnan(progress_correlation(np.arange(4.0), np.arange(5.0)))  # misaligned: undefined, not a number
    assert np.isnan(progress_correlation(np.arange(3.0), np.array([0.0, np.nan, 1.0])))


def test_misorder_hand_computed_ties_count_half():
    assert misorder_rate([np.array([0.0, 1.0, 0.5, 2.0]), np.array([3.0, 2.0])]) == pytest.approx(2 / 4)
    assert misorder_rate([np.ones(7)]) == pytest.approx(0.5)  # a flat curve is chance, not perfect
    assert misorder_rate([np.array([0.0, 0.0, 1.0])]) == pytest.approx(0.25)


def test_auroc_values():
    assert auroc(np.ones(5), np.ones(7)) == pytest.approx(0.5)  # identical scores
    assert auroc(np.array([2.0, 3.0]), np.array([0.0, 1.0])) == 1.0  # perfectly separated
    assert auroc(np.array([0.0]), np.array([1.0])) == 0.0
    assert auroc(np.array([1.0, 3.0]), np.array([2.0])) == pytest.approx(0.5)


def test_goal_tail():
    assert goal_tail(5) == 1 and goal_tail(10) == 1 and goal_tail(11) == 2 and goal_tail(30) == 3


def test_paired_auroc_ignores_anything_that_depends_only_on_the_clip():
    """A reward that is a constant per clip (different between clips, any scale) cannot tell goals apart:
    paired AUROC 0.5."""
    true = [np.full(12, 10.0**clip) for clip in range(6)]  # scales of 1 .. 1e5
    cf = [[np.full(12, 10.0**clip)] * 3 for clip in range(6)]  # the same frames: same reward, whatever the goal
    assert paired_cf_auroc(true, cf) == pytest.approx(0.5)


def test_paired_auroc_is_not_fooled_by_scale_between_clips():
    """The true goal always scores 10 % higher than a counterfactual one, on clips of very different scales:
    paired AUROC 1; the old pooled AUROC mixes clips and gives (1 + 2 + ... + 6) * 3 / (6 * 18)."""
    true = [np.full(12, 10.0**clip) for clip in range(6)]
    cf = [[np.full(12, 0.9 * 10.0**clip)] * 3 for clip in range(6)]
    assert paired_cf_auroc(true, cf) == 1.0
    assert pooled_cf_auroc(true, cf) == pytest.approx(63 / 108)


def test_paired_auroc_leaves_out_the_goal_tail():
    # The true goal wins only on the last frame (the goal frame itself): no credit.
    true = np.zeros(10)
    true[-1] = 1.0
    assert per_clip_paired_auroc(true, [np.zeros(10)]) == pytest.approx(0.5)
    # Wins everywhere else: 1; loses on half of the kept frames, ties on the other half: 0.25.
    assert per_clip_paired_auroc(np.ones(10), [np.zeros(10)]) == 1.0
    cf = np.concatenate([np.full(5, 2.0), np.ones(5)])
    assert per_clip_paired_auroc(np.ones(10), [cf]) == pytest.approx((5 * 0 + 4 * 0.5) / 9)
    assert np.isnan(per_clip_paired_auroc(np.ones(4), []))


def test_cf_margin_in_std_units_without_the_tail():
    true = [np.array([0.0, 2.0, 5.0]), np.array([0.0, 2.0, 5.0])]  # the last frame is the tail
    cf = [[np.array([-1.0, -1.0, 0.0])], [np.array([0.0, 0.0, 0.0]), np.array([-2.0, -2.0, 0.0])]]
    scale = np.std(np.concatenate(true))
    assert cf_margin(true, cf) == pytest.approx(((1 - -1) + (1 - -1)) / 2 / scale)


def test_bootstrap_ci():
    lo, hi = bootstrap_ci(np.full(20, 0.7))
    assert lo == pytest.approx(0.7) and hi == pytest.approx(0.7)
    v = np.random.default_rng(1).normal(0.5, 0.1, 200)
    lo, hi = bootstrap_ci(v)
    assert lo < v.mean() < hi and hi - lo < 0.05
    lo, hi = bootstrap_ci(np.array([0.0, 1.0]), weights=np.array([1.0, 3.0]), n_boot=2000)
    assert lo == 0.0 and hi == 1.0
    assert bootstrap_ci(np.array([np.nan])) == [pytest.approx(np.nan, nan_ok=True)] * 2
