import numpy as np
import pytest

from vidreward.eval.metrics import auroc, cf_margin, mean_voc, misorder_rate, value_order_correlation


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


def test_misorder_hand_computed():
    assert misorder_rate([np.array([0.0, 1.0, 0.5, 2.0]), np.array([3.0, 2.0])]) == pytest.approx(2 / 4)


def test_auroc_values():
    assert auroc(np.ones(5), np.ones(7)) == pytest.approx(0.5)  # identical scores
    assert auroc(np.array([2.0, 3.0]), np.array([0.0, 1.0])) == 1.0  # perfectly separated
    assert auroc(np.array([0.0]), np.array([1.0])) == 0.0
    assert auroc(np.array([1.0, 3.0]), np.array([2.0])) == pytest.approx(0.5)


def test_cf_margin_in_std_units():
    true = [np.array([0.0, 2.0]), np.array([0.0, 2.0])]  # pooled std 1, mean 1
    cf = [[np.array([-1.0, -1.0])], [np.array([0.0, 0.0]), np.array([-2.0, -2.0])]]
    assert cf_margin(true, cf) == pytest.approx(((1 - -1) + (1 - -1)) / 2 / 1.0)
