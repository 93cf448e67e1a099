"""The four crop classifiers of the thesis behind one batched interface.

Every classifier takes crops ``(N, S, S, 3)`` uint8 RGB and returns
``(probability (N,) float in [0, 1], decision (N,) bool)``; ``decision`` is
``probability >= threshold``.

Sources (the thesis, "Alternative Approaches" and "Experimental Results"):
- ``colour``: convert to HSV, the fraction of orange pixels against a threshold.
- ``triangle``: grayscale, Canny edges, probabilistic Hough lines; a cone is a pair of
  lines leaning towards each other above (apex up) with the cone's enclosed angle.
- ``cnn``: the small LAB CNN (:mod:`conesim.stack.perception.cnn`).
- ``filtered_cnn``: colour *and* triangle as a cheap prefilter; the CNN only sees what
  passes (thesis table "Comparison CNN with filtered CNN").
- ``fs_cnn`` (beyond the thesis): the LAB CNN with one output per Formula Student class
  (background, blue, yellow, small orange, large orange); the probability is that of
  *a* cone (1 - background), and :meth:`FsCnnClassifier.predict_classes` names which.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import torch

from conesim.stack.interfaces import CropClassifier
from conesim.stack.perception.cnn import (
    CnnMeta,
    ConeNet,
    load_cnn,
    to_input,
    to_input_channels_last,
)
from conesim.stack.perception.config import (
    CLASSIFIER_NAMES,
    DEFAULT_WEIGHTS,
    FS_WEIGHTS,
    ColourConfig,
    TriangleConfig,
)


class _Thresholded:
    name = ""
    threshold = 0.5

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def classify(self, crops_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.predict_proba(crops_rgb)
        return p, p >= self.threshold


def orange_fraction(crops_rgb: np.ndarray, config: ColourConfig) -> np.ndarray:
    """(N,) fraction of pixels inside the HSV orange window."""
    c = np.ascontiguousarray(crops_rgb, dtype=np.uint8)
    n, h, w, _ = c.shape
    if n == 0:
        return np.zeros(0)
    hsv = cv2.cvtColor(c.reshape(n * h, w, 3), cv2.COLOR_RGB2HSV).reshape(n, h * w, 3)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    mask = (
        (hue >= config.hue_min)
        & (hue <= config.hue_max)
        & (sat >= config.saturation_min)
        & (val >= config.value_min)
    )
    return mask.mean(axis=1)


class ColourClassifier(_Thresholded):
    """The thesis' colour detector: orange fraction >= threshold. The probability is the
    fraction mapped so that the threshold sits at 0.5 (monotone, for the ROC)."""

    name = "colour"

    def __init__(self, config: ColourConfig | None = None) -> None:
        self.config = config or ColourConfig()
        self.threshold = 0.5

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        f = orange_fraction(crops_rgb, self.config)
        t = max(self.config.fraction_threshold, 1e-6)
        return np.where(f < t, 0.5 * f / t, 0.5 + 0.5 * (f - t) / max(1.0 - t, 1e-6))


def _lines(crop_rgb: np.ndarray, c: TriangleConfig) -> np.ndarray:
    gray = cv2.cvtColor(crop_rgb, cv2.COLOR_RGB2GRAY)
    edges = cv2.Canny(gray, c.canny_low, c.canny_high)
    side = gray.shape[0]
    lines = cv2.HoughLinesP(
        edges,
        1,
        np.pi / 180.0,
        c.hough_threshold,
        minLineLength=max(3.0, c.min_line_frac * side),
        maxLineGap=max(1.0, c.max_gap_frac * side),
    )
    return np.zeros((0, 4)) if lines is None else lines.reshape(-1, 4).astype(np.float64)


def best_enclosed_angle_score(lines: np.ndarray, c: TriangleConfig) -> float:
    """1.0 if two lines form a cone's sides (apex up, enclosed angle in range), else
    a score < 1 falling off with how far the best pair misses the window; 0 if no pair.

    Args:
        lines: (M, 4) segments ``x0, y0, x1, y1`` in image coordinates (y down).
        c: the angle window.
    """
    if len(lines) < 2:
        return 0.0
    # Orient every segment upward (y decreasing) and measure its tilt from vertical:
    # positive leans right towards the top ("/"), negative leans left ("\").
    dx = lines[:, 2] - lines[:, 0]
    dy = lines[:, 3] - lines[:, 1]
    flip = dy > 0
    dx, dy = np.where(flip, -dx, dx), np.where(flip, -dy, dy)
    tilt_deg = np.degrees(np.arctan2(dx, -dy))
    ok = (np.abs(tilt_deg) >= c.side_tilt_min_deg) & (np.abs(tilt_deg) <= c.side_tilt_max_deg)
    left = tilt_deg[ok & (tilt_deg > 0)]  # the cone's left side leans right ("/")
    right = tilt_deg[ok & (tilt_deg < 0)]
    if len(left) == 0 or len(right) == 0:
        return 0.0
    enclosed = left[:, None] - right[None, :]
    mid = 0.5 * (c.angle_min_deg + c.angle_max_deg)
    half = 0.5 * (c.angle_max_deg - c.angle_min_deg)
    miss = np.maximum(np.abs(enclosed - mid) - half, 0.0).min()
    return float(1.0 if miss == 0.0 else 0.5 * math.exp(-miss / 10.0))


class TriangleClassifier(_Thresholded):
    """The thesis' angle detector: Canny + Hough + enclosed-angle test."""

    name = "triangle"

    def __init__(self, config: TriangleConfig | None = None) -> None:
        self.config = config or TriangleConfig()
        self.threshold = 1.0

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        c = np.ascontiguousarray(crops_rgb, dtype=np.uint8)
        return np.array(
            [best_enclosed_angle_score(_lines(x, self.config), self.config) for x in c],
            dtype=np.float64,
        )


class CnnClassifier(_Thresholded):
    """The LAB CNN; ``threshold`` from the sidecar (the validation ROC's operating point)."""

    name = "cnn"

    def __init__(self, net: ConeNet, meta: CnnMeta, threshold: float | None = None) -> None:
        # channels-last runs these small convolutions ~1.5x faster on a CPU (measured)
        self.net = net.eval().to(memory_format=torch.channels_last)
        self.meta = meta
        self.threshold = meta.threshold if threshold is None else threshold

    @classmethod
    def load(cls, weights_path: Path = DEFAULT_WEIGHTS, threshold: float | None = None):
        net, meta = load_cnn(weights_path)
        return cls(net, meta, threshold)

    @torch.inference_mode()
    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        if len(crops_rgb) == 0:
            return np.zeros(0)
        x = to_input_channels_last(crops_rgb, self.meta)
        return torch.sigmoid(self.net.infer(x)).double().numpy()


class FilteredCnnClassifier(_Thresholded):
    """Colour and triangle prefilter (both must pass), then the CNN on the survivors."""

    name = "filtered_cnn"

    def __init__(
        self, cnn: CnnClassifier, colour: ColourClassifier, triangle: TriangleClassifier
    ) -> None:
        self.cnn, self.colour, self.triangle = cnn, colour, triangle
        self.threshold = cnn.threshold

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        out = np.zeros(len(crops_rgb))
        _, col_ok = self.colour.classify(crops_rgb)
        idx = np.flatnonzero(col_ok)
        if idx.size:
            _, tri_ok = self.triangle.classify(crops_rgb[idx])
            idx = idx[tri_ok]
        if idx.size:
            out[idx] = self.cnn.predict_proba(crops_rgb[idx])
        return out


class FsCnnClassifier(_Thresholded):
    """The Formula Student colour CNN: ``predict_proba`` = 1 - P(background), accepted
    when the most probable class is a cone; :meth:`predict_classes` gives each crop's
    most probable cone class and its probability."""

    name = "fs_cnn"

    def __init__(self, net: ConeNet, meta: CnnMeta) -> None:
        if len(meta.classes) < 2:
            raise ValueError("fs_cnn needs a multi-class network (classes in its sidecar)")
        self.net, self.meta = net, meta
        self.classes = tuple(meta.classes)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def load(cls, weights_path: Path = FS_WEIGHTS) -> FsCnnClassifier:
        return cls(*load_cnn(weights_path))

    @torch.inference_mode()
    def softmax(self, crops_rgb: np.ndarray) -> np.ndarray:
        """(N, C) class probabilities."""
        if len(crops_rgb) == 0:
            return np.zeros((0, len(self.classes)))
        return torch.softmax(self.net.infer(to_input(crops_rgb, self.meta)), dim=1).double().numpy()

    def predict_proba(self, crops_rgb: np.ndarray) -> np.ndarray:
        return 1.0 - self.softmax(crops_rgb)[:, 0]

    def classify(self, crops_rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.softmax(crops_rgb)
        self._last = (p, np.asarray(crops_rgb).shape[:1])
        return 1.0 - p[:, 0], p.argmax(axis=1) > 0

    def predict_classes(self, crops_rgb: np.ndarray) -> tuple[list[str | None], np.ndarray]:
        """Each crop's most probable cone class (``None`` for the background) and its
        probability (reuses the last :meth:`classify` of the same crops)."""
        last = self._last
        p = last[0] if last is not None and last[1] == np.asarray(crops_rgb).shape[:1] else None
        if p is None:
            p = self.softmax(crops_rgb)
        k = p.argmax(axis=1)
        names = [self.classes[i] if i > 0 else None for i in k.tolist()]
        return names, p[np.arange(len(k)), k]


def make_classifier(
    name: str,
    weights_path: Path = DEFAULT_WEIGHTS,
    cnn_threshold: float | None = None,
    colour: ColourConfig | None = None,
    triangle: TriangleConfig | None = None,
) -> CropClassifier:
    """A classifier by name (``cnn``, ``colour``, ``triangle``, ``filtered_cnn``,
    ``fs_cnn``: its own weights unless ``weights_path`` names others)."""
    if name == "fs_cnn":
        return FsCnnClassifier.load(FS_WEIGHTS if weights_path == DEFAULT_WEIGHTS else weights_path)
    if name == "colour":
        return ColourClassifier(colour)
    if name == "triangle":
        return TriangleClassifier(triangle)
    if name not in ("cnn", "filtered_cnn"):
        raise ValueError(f"unknown classifier {name!r}; allowed: {', '.join(CLASSIFIER_NAMES)}")
    cnn = CnnClassifier.load(weights_path, cnn_threshold)
    if name == "cnn":
        return cnn
    return FilteredCnnClassifier(cnn, ColourClassifier(colour), TriangleClassifier(triangle))
