"""The four classifiers on the committed fixture (40 crops from the validation split made
by ``conesim dataset``: 20 cones, 20 negatives), and the batched interface."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from conesim.stack.perception.classifiers import (
    ColourClassifier,
    FilteredCnnClassifier,
    TriangleClassifier,
    best_enclosed_angle_score,
    make_classifier,
    orange_fraction,
)
from conesim.stack.perception.config import ColourConfig, TriangleConfig


@pytest.fixture(scope="module")
def fixture(crops40_npz):
    with np.load(crops40_npz) as z:
        return z["crops"], z["labels"].astype(bool), z["cone_kind"]


@pytest.mark.parametrize("name", ["cnn", "colour", "triangle", "filtered_cnn"])
def test_batched_interface(name, fixture):
    crops, _, _ = fixture
    clf = make_classifier(name)
    p, d = clf.classify(crops)
    assert p.shape == d.shape == (len(crops),) and d.dtype == bool
    assert ((p >= 0) & (p <= 1)).all()
    np.testing.assert_array_equal(d, p >= clf.threshold)
    # batched = one at a time
    one = np.array([clf.classify(crops[i : i + 1])[0][0] for i in range(5)])
    np.testing.assert_allclose(one, p[:5], atol=1e-5)
    assert clf.classify(crops[:0])[0].shape == (0,)


def test_cnn_on_fixture(fixture):
    crops, y, _ = fixture
    _, d = make_classifier("cnn").classify(crops)
    assert (d == y).mean() >= 0.975  # at most one of 40 wrong


def test_colour_finds_orange_cones_and_not_grey(fixture):
    crops, y, kind = fixture
    clf = ColourClassifier()
    _, d = clf.classify(crops)
    orange = y & np.isin(kind, [0, 3, 4])  # thesis_cone, fs_small_orange, fs_large_orange
    assert d[orange].mean() >= 0.9
    grey = np.full((3, 32, 32, 3), 90, np.uint8)
    assert not clf.classify(grey)[1].any()


def test_orange_fraction_hand_made():
    img = np.zeros((1, 10, 10, 3), np.uint8)
    img[0, :, :3] = (255, 110, 0)  # orange: H = 13 (OpenCV), S = 255, V = 255
    # 3 of 10 columns orange -> 0.3
    assert orange_fraction(img, ColourConfig())[0] == pytest.approx(0.3)


def _triangle_image(apex_deg: float) -> np.ndarray:
    img = np.full((64, 64, 3), 60, np.uint8)
    h = 50
    half = h * np.tan(np.radians(apex_deg / 2))
    pts = np.array([[32, 7], [32 - half, 57], [32 + half, 57]], np.int32)
    cv2.fillPoly(img, [pts], (255, 120, 0))
    return img


def test_triangle_accepts_a_cone_angle_and_rejects_a_box():
    clf = TriangleClassifier()
    cone = _triangle_image(26.0)  # the thesis cone: 2 atan(0.105 / 0.48) = 24.7 deg
    box = np.full((64, 64, 3), 60, np.uint8)
    cv2.rectangle(box, (16, 10), (48, 56), (255, 120, 0), -1)
    _, d = clf.classify(np.stack([cone, box]))
    assert d.tolist() == [True, False]


def test_enclosed_angle_score_hand_made_lines():
    c = TriangleConfig()
    # "/" tilted +15 deg and "\" tilted -15 deg from vertical: enclosed 30 deg -> 1.0
    t = np.tan(np.radians(15.0))
    lines = np.array([[10, 50, 10 + 40 * t, 10], [40, 50, 40 - 40 * t, 10]], float)
    assert best_enclosed_angle_score(lines, c) == 1.0
    # both leaning the same way: no pair
    assert best_enclosed_angle_score(lines[[0, 0]], c) == 0.0


def test_filtered_cnn_rejects_what_the_prefilter_rejects(fixture):
    crops, _, _ = fixture
    f = make_classifier("filtered_cnn")
    assert isinstance(f, FilteredCnnClassifier)
    p, _ = f.classify(crops)
    _, col = f.colour.classify(crops)
    _, tri = f.triangle.classify(crops)
    assert (p[~(col & tri)] == 0).all()
    both = col & tri
    np.testing.assert_allclose(p[both], f.cnn.predict_proba(crops[both]), atol=1e-6)


@pytest.mark.parametrize("weights", ["thesis", "fs"])
def test_infer_gives_the_forward_pass_bit_for_bit(weights):
    # ConeNet.infer calls the same torch functions on the same weights as forward()
    # without nn.Module.__call__: not one bit may differ, for any batch size, in either
    # memory layout the classifiers use.
    import torch

    from conesim.stack.perception.cnn import load_cnn
    from conesim.stack.perception.config import DEFAULT_WEIGHTS, FS_WEIGHTS

    net, meta = load_cnn(DEFAULT_WEIGHTS if weights == "thesis" else FS_WEIGHTS)
    net.eval()
    gen = torch.Generator().manual_seed(3)
    with torch.inference_mode():
        for n in (1, 3, 8):
            x = torch.randn(n, 3, meta.input_px, meta.input_px, generator=gen)
            for layout in (torch.contiguous_format, torch.channels_last):
                net = net.to(memory_format=layout)
                xl = x.contiguous(memory_format=layout)
                want = net(xl)
                assert want.shape[0] == n
                assert torch.equal(net.infer(xl), want)


def test_normalised_lab_inputs_are_the_cast_subtract_divide_floats():
    # to_input's table of 256 values per channel holds (float32(v) - mean) / std, the
    # float32 operations once made on every pixel: the same tensor, bit for bit, for
    # crops with every 8-bit value; the channels-last input is the same numbers in the
    # layout the convolutions want, and the classifier's probabilities are unchanged.
    import torch

    from conesim.stack.perception.classifiers import CnnClassifier
    from conesim.stack.perception.cnn import (
        CnnMeta,
        rgb_to_lab,
        to_input,
        to_input_channels_last,
    )

    rng = np.random.default_rng(4)
    crops = rng.integers(0, 256, (7, 32, 32, 3), dtype=np.uint8)
    crops[0].reshape(-1)[:768] = np.arange(768) % 256  # every value in every channel
    for meta in (CnnMeta(), CnnMeta(lab_mean=(137.3, 121.9, 140.2), lab_std=(51.7, 9.3, 17.1))):
        lab = rgb_to_lab(crops).astype(np.float32)
        lab -= np.asarray(meta.lab_mean, dtype=np.float32)
        lab /= np.asarray(meta.lab_std, dtype=np.float32)
        want = torch.from_numpy(np.ascontiguousarray(lab.transpose(0, 3, 1, 2)))
        got = to_input(crops, meta)
        assert got.is_contiguous() and torch.equal(got, want)
        last = to_input_channels_last(crops, meta)
        assert last.is_contiguous(memory_format=torch.channels_last)
        assert torch.equal(last, want)
    assert to_input(crops[:0], CnnMeta()).shape == (0, 3, 32, 32)
    clf = CnnClassifier.load()
    with torch.inference_mode():
        old = torch.sigmoid(
            clf.net.infer(to_input(crops, clf.meta).contiguous(memory_format=torch.channels_last))
        )
    np.testing.assert_array_equal(clf.predict_proba(crops), old.double().numpy())
