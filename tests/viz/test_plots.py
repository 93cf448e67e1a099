"""camera.png and timeline.png are written and show something."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np


def _rgb(path):
    return (mpimg.imread(path)[:, :, :3] * 255).astype(np.int32)


def _orange(a: np.ndarray) -> np.ndarray:
    # The thesis cone's orange is rgb (1.0, 0.33, 0.0); lit and shaded, r high, b low.
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return (r > 150) & (g > 30) & (g < 150) & (b < 70) & (r > 2 * g)


def test_camera_png_shows_cones_and_boxes(recorded_run):
    a = _rgb(recorded_run / "camera.png")
    assert a.shape[0] > 400 and a.shape[1] > 800
    # The snapshot has a cone in view: a 0.5 m cone at 4-20 m is > 10 px tall at 960 px.
    assert _orange(a).sum() > 40
    # Boxes are drawn in lime (accepted / true cones) or red (rejected).
    lime = (a[..., 1] > 200) & (a[..., 0] < 80) & (a[..., 2] < 80)
    assert lime.sum() > 40
    assert len(np.unique(a.reshape(-1, 3), axis=0)) > 500  # a rendered scene, not a flat fill


def test_timeline_png_has_four_panels_of_curves(recorded_run):
    p = recorded_run / "timeline.png"
    assert p.stat().st_size > 20_000
    a = _rgb(p)
    # Matplotlib's default blue (C0: 31,119,180) and orange (C1: 255,127,14) curves.
    blue = (np.abs(a - [31, 119, 180]).sum(-1) < 40).sum()
    orange = (np.abs(a - [255, 127, 14]).sum(-1) < 40).sum()
    assert blue > 500 and orange > 300


def test_run_writes_map_beside_the_plots(recorded_run):
    for name in ("results.json", "map.png", "timeline.png", "camera.png", "replay.html"):
        assert (recorded_run / name).stat().st_size > 500, name
