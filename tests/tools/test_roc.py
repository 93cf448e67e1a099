"""ROC maths: rates at a threshold, the curve, the operating threshold."""

from __future__ import annotations

import numpy as np

from conesim.tools.roc import operating_threshold, rates, roc_curve


def test_rates_at_a_threshold():
    p = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])
    y = np.array([1, 1, 0, 1, 1, 0])
    r = rates(p, y, 0.65)
    # p >= 0.65: 0.9, 0.8 (cones) and 0.7 (a negative): TP 2, FP 1, TN 1, FN 2
    assert r["accuracy"] == (2 + 1) / 6
    assert r["tpr"] == 2 / 4 and r["fpr"] == 1 / 2
    assert r["n"] == 6 and r["positives"] == 4


def test_roc_curve_over_every_distinct_score():
    p = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])
    y = np.array([1, 1, 0, 1, 1, 0])
    fpr, tpr, thr = roc_curve(p, y)
    np.testing.assert_array_equal(thr, p)  # already distinct and descending
    # cumulative cones / 4 and negatives / 2 as the threshold falls
    np.testing.assert_allclose(tpr, [0.25, 0.5, 0.5, 0.75, 1.0, 1.0])
    np.testing.assert_allclose(fpr, [0.0, 0.0, 0.5, 0.5, 0.5, 1.0])


def test_operating_threshold_highest_tpr_at_low_fpr():
    p = np.array([0.9, 0.8, 0.7, 0.6, 0.5, 0.4])
    y = np.array([1, 1, 0, 1, 1, 0])
    # FPR <= 0: the lowest threshold before the first negative (0.7) is 0.8 -> TPR 2/4
    assert operating_threshold(p, y, 0.0) == 0.8
    # FPR <= 0.5 (one of two negatives): down to 0.5 -> TPR 4/4
    assert operating_threshold(p, y, 0.5) == 0.5
