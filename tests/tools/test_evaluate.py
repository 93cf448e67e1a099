"""eval-classifiers on the committed 40-crop fixture: the table's rates against counts
made here from the classifiers' own scores, and the written outputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from conesim.stack.perception.classifiers import make_classifier
from conesim.tools.dataset import write_split
from conesim.tools.evaluate import THESIS, _grid, crop_grids, evaluate_classifiers, markdown_table


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory, crops40_npz):
    with np.load(crops40_npz) as z:
        arrays = {k: z[k] for k in z.files}
    meta = {"split": "validation", "seed": 0, "n": 40, "positives": 20, "scenes": 1}
    data = tmp_path_factory.mktemp("crops")
    write_split(data, "validation", arrays, meta)
    threads = torch.get_num_threads()
    try:
        res = evaluate_classifiers(data, "validation")  # sets one torch thread
    finally:
        torch.set_num_threads(threads)
    return res, arrays


def test_rates_match_counts_from_the_scores(evaluated):
    res, arrays = evaluated
    y = arrays["labels"].astype(bool)
    assert res["n"] == 40 and res["positives"] == 20 == int(y.sum())
    assert set(res["classifiers"]) == set(THESIS)
    for name, row in res["classifiers"].items():
        p, _ = make_classifier(name).classify(arrays["crops"])
        d = p >= row["threshold"]
        tp, tn = int((d & y).sum()), int((~d & ~y).sum())
        fp = int((d & ~y).sum())
        # accuracy = (TP + TN) / N, TPR = TP / 20 cones, FPR = FP / 20 negatives
        assert row["accuracy"] == pytest.approx((tp + tn) / 40), name
        assert row["tpr"] == pytest.approx(tp / 20), name
        assert row["fpr"] == pytest.approx(fp / 20), name
        assert row["single_ms"] > 0 and row["batched_ms"] > 0
    # the shipped CNN gets at most one of the 40 wrong (as tests/stack/perception)
    assert res["classifiers"]["cnn"]["accuracy"] >= 39 / 40


def test_roc_ends_at_the_corner_and_the_table_has_every_row(evaluated):
    res, _ = evaluated
    for name, roc in res["roc"].items():
        # the lowest threshold is the lowest score: every crop is called a cone
        assert roc["tpr"][-1] == 1.0 and roc["fpr"][-1] == 1.0, name
        assert np.all(np.diff(roc["tpr"]) >= 0) and np.all(np.diff(roc["fpr"]) >= 0)
    table = markdown_table(res)
    assert table.startswith("Split `validation`: 40 crops (20 cones)")
    assert all(f"| {name} |" in table for name in THESIS)
    assert res["mobilenet_v2_ms_per_crop_batched"] > 0


def test_empty_crop_grid_says_so() -> None:
    img = _grid(np.zeros((0, 32, 32, 3), np.uint8), np.zeros(0), np.zeros(0), empty="none here")
    # a white strip with dark text on it, not a blank one
    assert img.shape[0] >= 60 and img.shape[1] >= 600
    assert int((img.max(axis=-1) < 128).sum()) > 200


def test_crop_grids_write_every_picture_non_blank(evaluated, tmp_path) -> None:
    import cv2

    res, arrays = evaluated
    data = tmp_path / "crops"
    meta = {"split": "validation", "seed": 0, "n": 40, "positives": 20, "scenes": 1}
    write_split(data, "validation", arrays, meta)
    for path in crop_grids(data, tmp_path):
        img = cv2.imread(str(path))
        assert int((img.max(axis=-1) < 128).sum()) > 200, path.name  # crops or words
