"""A user's planner, as a user would write it: a straight line through the gaps, built
only from the protocol (no conesim base class). Used by ``test_autonomy.py``."""

from __future__ import annotations

import numpy as np

from conesim.msgs import Path2D, Pose2D


class WeavePlanner:
    """Straight segments from the start to ``offset_m`` beside each mapped cone in x
    order, first cone on the car's right, then alternating; a run-out after the last."""

    def __init__(self, offset_m: float = 2.0, spacing_m: float = 0.25) -> None:
        self.offset_m, self.spacing_m = offset_m, spacing_m
        self.calls = 0
        self._path = Path2D()
        self._n = -1

    def update(self, cones_xy_map_m: np.ndarray, pose: Pose2D) -> Path2D:
        self.calls += 1
        if len(cones_xy_map_m) == self._n:
            return self._path
        self._n = len(cones_xy_map_m)
        order = np.argsort(cones_xy_map_m[:, 0], kind="stable")
        sides = np.zeros(len(cones_xy_map_m), dtype=np.int8)
        corners = [np.zeros(2)]
        for k, i in enumerate(order):
            side = -1 if k % 2 == 0 else 1  # -1: the cone is right of the path
            sides[i] = side
            corners.append(cones_xy_map_m[i] + (0.0, -side * self.offset_m))
        last_x = corners[-1][0] if len(order) else 0.0
        corners.append(np.array([last_x + 15.0, 0.0]))
        pts = []
        for a, b in zip(corners[:-1], corners[1:], strict=True):
            n = max(int(np.hypot(*(b - a)) / self.spacing_m), 1)
            pts.append(a + np.linspace(0.0, 1.0, n, endpoint=False)[:, None] * (b - a))
        pts.append(corners[-1][None, :])
        self._path = Path2D(xy_map_m=np.vstack(pts), cone_sides=sides)
        return self._path
