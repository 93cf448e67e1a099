"""Binary-classifier rates and the ROC curve of scores against 0/1 labels."""

from __future__ import annotations

import numpy as np


def rates(p: np.ndarray, y: np.ndarray, threshold: float) -> dict[str, float]:
    """Accuracy, TPR and FPR of ``p >= threshold`` against labels ``y``."""
    d = p >= threshold
    pos, neg = y == 1, y == 0
    return {
        "accuracy": float((d == pos).mean()) if len(y) else float("nan"),
        "tpr": float(d[pos].mean()) if pos.any() else float("nan"),
        "fpr": float(d[neg].mean()) if neg.any() else float("nan"),
        "n": int(len(y)),
        "positives": int(pos.sum()),
    }


def roc_curve(p: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fpr, tpr, thresholds) over every distinct score, thresholds descending."""
    thr = np.unique(p)[::-1]
    pos, neg = max(int((y == 1).sum()), 1), max(int((y == 0).sum()), 1)
    tpr = np.array([((p >= t) & (y == 1)).sum() / pos for t in thr])
    fpr = np.array([((p >= t) & (y == 0)).sum() / neg for t in thr])
    return fpr, tpr, thr


def operating_threshold(p: np.ndarray, y: np.ndarray, fpr_max: float) -> float:
    """The threshold with the highest TPR at FPR <= fpr_max (the lowest such threshold)."""
    fpr, _, thr = roc_curve(p, y)
    ok = np.flatnonzero(fpr <= fpr_max)
    return float(thr[ok[-1]]) if ok.size else float(thr[0])
